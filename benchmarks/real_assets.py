"""Real-asset audit of the shared ProcTHOR houses: what a robot meets picking each object.

For every house: objects (level 3+), how many are not pickupable (and how many of those are of a
category that is pickupable among the iTHOR assets), L/U counters, receptacle pairs whose bodies
interpenetrate in the PyBullet world (false collisions from overlapping source boxes), and for
every pickupable object not inside a closed container the outcome of ``Pick(object, parent)``:
out of reach, blocked (by another object, between the approach pose and it), unstable, or ok.
Run with ``.venv/bin/python benchmarks/real_assets.py [--houses N]``.
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from pathlib import Path

from epog_cli.executor import checks
from epog_cli.executor.observe import closed_enclosure
from epog_cli.executor.world import World
from epog_cli.planning.primitives import Action
from epog_cli.scene.assets import assets
from epog_cli.scene.navigation import build_navmap
from epog_cli.scene.procthor import house_to_scene

HOUSES = Path(__file__).resolve().parents[2] / "shared" / "data" / "procthor-houses"
COLUMNS = ("objects", "not_pickupable", "misjudged", "enclosed", "out_of_reach", "blocked", "unstable",
           "ok", "overlaps")


def _ithor_pickupable() -> set[str]:
    return {a.object_type for a in assets().values()
            if not a.asset_id.startswith("RoboTHOR") and a.primary == "CanPickup"}


def _penetrating_receptacles(w: World) -> int:
    """Return how many pairs of receptacle bodies interpenetrate by more than 1 cm."""
    import pybullet as p
    recs = [n.id for n in w.scene.receptacles() if n.id in w.bodies and n.category != "ParkingArea"]
    pairs = 0
    for i, a in enumerate(recs):
        for b in recs[i + 1:]:
            pts = p.getClosestPoints(w.bodies[a], w.bodies[b], 0.0, physicsClientId=w.cid)
            if any(pt[8] < -0.01 for pt in pts):
                pairs += 1
    return pairs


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
                kinds["not_pickupable"] += 1
                kinds["misjudged"] += n.category in pick_types
                continue
            if closed_enclosure(w.scene, n.id):
                kinds["enclosed"] += 1
                continue
            a = Action("Pick", n.id, w.scene.parent(n.id))
            why = checks.invalid(w, a)
            if why:
                kinds["out_of_reach" if "reach" in why else "invalid"] += 1
                continue
            exc = w.check(a)
            kinds[exc.type if exc else "ok"] += 1
        kinds["overlaps"] = _penetrating_receptacles(w)
    return {"house": path.stem, "counts": kinds, "counters": counters}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--houses", type=int, default=14)
    args = ap.parse_args()
    files = sorted(HOUSES.glob("house_*.json"), key=lambda p: int(p.stem.split("_")[1]))[: args.houses]
    rows = [audit_house(f) for f in files]
    print(f"{'house':<10}" + "".join(f"{c:>15}" for c in COLUMNS) + "  L/U counters")
    total: Counter = Counter()
    for r in rows:
        total += r["counts"]
        print(f"{r['house']:<10}" + "".join(f"{r['counts'][c]:>15}" for c in COLUMNS) + "  " + " ".join(r["counters"]))
    print(f"{'all':<10}" + "".join(f"{total[c]:>15}" for c in COLUMNS)
          + f"  {sum(1 for r in rows if r['counters'])} houses")


if __name__ == "__main__":
    main()
