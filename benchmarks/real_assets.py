"""Real-asset audit of the shared ProcTHOR houses: what a robot meets picking each object.

For every house: objects (level 3+), how many are not pickupable (``not_pick``; ``misjudged``: of
a category that is pickupable among the iTHOR assets), L/U counters, the surfaces on which a 6 cm probe collides with *other
furniture* somewhere on a 9 × 9 grid of the top face (false collisions: real furniture does not
reach into another's top; a chair tucked under a table does it in box form), and for
every pickupable object not inside a closed container the outcome of ``Pick(object, parent)``:
out of reach from every approach pose (``no_reach``), blocked from every pose in reach
(``blocked``; ``blk_nearest``: from the nearest pose alone), unstable, or ok (``enclosed``: inside a
closed container, not tried).
Run with ``.venv/bin/python benchmarks/real_assets.py [--houses N]``.
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from pathlib import Path

from epog_cli.executor import checks

from epog_cli.executor import check_rays

from epog_cli.executor import check_place
from epog_cli.executor.observe import closed_enclosure
from epog_cli.executor.world import World
from epog_cli.planning.primitives import Action
from epog_cli.scene.assets import assets
from epog_cli.scene.navigation import build_navmap
from epog_cli.scene.procthor import house_to_scene

HOUSES = Path(__file__).resolve().parents[2] / "shared" / "data" / "procthor-houses"
COLUMNS = ("objects", "not_pick", "misjudged", "enclosed", "no_reach", "blk_nearest", "blocked", "unstable",
           "ok", "false_surf")


def _ithor_pickupable() -> set[str]:
    return {a.object_type for a in assets().values()
            if not a.asset_id.startswith("RoboTHOR") and a.primary == "CanPickup"}


def _false_surfaces(w: World) -> int:
    """Return how many supporting surfaces have a grid point where a small probe object put on the
    surface penetrates a piece of furniture other than the surface's own (see the module doc)."""
    from epog_cli.executor.geometry import grid_points, top_face
    from epog_cli.executor.inject import Obstacle
    from epog_cli.scene.model import Box, Node
    probe = Node(id="Probe|audit", category="Box", kind="object", level=3, box=Box((0, 0, -5), (0.06, 0.06, 0.06)),
                 pickupable=True)
    w.add_obstacle(Obstacle(probe, w.scene.house, "in"))
    furniture = {n.id for n in w.scene.receptacles()}
    bad = 0
    for y in w.scene.receptacles():
        if not y.supports or y.container or y.category == "ParkingArea" or y.box is None:
            continue
        ignore = check_place._place_ignore(w, y.id) if hasattr(checks, "_place_ignore") else {w.bodies[y.id], w.robot, w.floor}
        for x, yy in grid_points(top_face(y.box, 0.03), 9):
            box = Box((x, yy, y.box.top + 0.031), (0.06, 0.06, 0.06))
            w.pose_bodies({probe.id: box})
            if check_place.colliding(w, {probe.id: box}, ignore) & furniture:
                bad += 1
                break
    w.remove_node(probe.id)
    return bad


def audit_house(path: Path) -> dict:
    """Return the audit counts of one house (see the module doc)."""
    scene = house_to_scene(json.loads(path.read_text()), path.stem, str(path))
    nav = build_navmap(scene)
    kinds: Counter = Counter()
    pick_types = _ithor_pickupable()
    counters = sorted(n.asset_id for n in scene.receptacles() if (n.asset_id or "").startswith(
        ("Countertop_L", "Countertop_C")))
    with World(scene, nav, start_room=nav.rooms[0]) as w:
        for n in w.scene.objects():
            kinds["objects"] += 1
            if not n.pickupable:
                kinds["not_pick"] += 1
                kinds["misjudged"] += n.category in pick_types
                continue
            if closed_enclosure(w.scene, n.id):
                kinds["enclosed"] += 1
                continue
            a = Action("Pick", n.id, w.scene.parent(n.id))
            why = checks.invalid(w, a)
            if why:
                kinds["no_reach" if "reach" in why else "invalid"] += 1
                continue
            near = check_rays.blocked(w, a, n.box, set(w.scene.subtree(n.id)), n.id)  # the nearest pose only
            kinds["blk_nearest"] += near is not None
            exc = w.check(a)
            kinds[exc.type if exc else "ok"] += 1
        kinds["false_surf"] = _false_surfaces(w)
    return {"house": path.stem, "counts": kinds, "counters": counters}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--houses", type=int, default=14)
    args = ap.parse_args()
    files = sorted(HOUSES.glob("house_*.json"), key=lambda p: int(p.stem.split("_")[1]))[: args.houses]
    rows = [audit_house(f) for f in files]
    print(f"{'house':<10}" + "".join(f"{c:>12}" for c in COLUMNS) + "  L/U counters")
    total: Counter = Counter()
    for r in rows:
        total += r["counts"]
        print(f"{r['house']:<10}" + "".join(f"{r['counts'][c]:>12}" for c in COLUMNS) + "  " + " ".join(r["counters"]))
    print(f"{'all':<10}" + "".join(f"{total[c]:>12}" for c in COLUMNS)
          + f"  {sum(1 for r in rows if r['counters'])} houses")


if __name__ == "__main__":
    main()
