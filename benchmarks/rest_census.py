"""The rest test over houses (DESIGN.md §7 "At rest"): build each world as an episode builds it and leave
it under gravity for 2 s with no action (``epog_cli.executor.rest.settle``); count the bodies that moved
more than ``executor.fall_threshold_m`` or turned more than ``executor.fall_tilt_deg``: the scene's own
objects (no injection), and the injected obstacles per type (injection on, per task and seed).

Run: ``.venv/bin/python benchmarks/rest_census.py [--paper] [--real] [--seeds 0,1,2]`` (both sets by
default). Real houses are imported into a temporary folder first; each is tried with every task it is
feasible for.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from collections import Counter
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared" / "data"
TASKS = ("breakfast", "bedroom_work", "movie_snack", "tea_relax", "bath")


def _tasks():
    from epog_cli.config import load_config, to_container
    from epog_cli.scene.tasks import Task
    return {t: Task.from_mapping(to_container(load_config("run", [f"task={t}"]))["task"]) for t in TASKS}


def census(pairs, seeds, show: int = 8) -> None:
    """Print the rest test's counts over ``pairs`` ((scene file, [task names]) each)."""
    from epog_cli.bench.episode import read_true_scene
    from epog_cli.executor.config import ExecutorConfig
    from epog_cli.executor.inject import plan_obstacles
    from epog_cli.executor.rest import settle
    from epog_cli.executor.world import World
    from epog_cli.scene.navigation import build_navmap
    from epog_cli.scene.tasks import start_room

    tasks = _tasks()
    cfg = ExecutorConfig()
    own = own_moved = 0
    inj, inj_moved = Counter(), Counter()
    examples = []
    for path, names in pairs:
        scene, _ = read_true_scene(str(path))
        nav = build_navmap(scene)
        first = tasks[names[0]] if names else tasks["breakfast"]
        with World(scene, nav, start_room=start_room(scene, first), config=cfg) as w:
            objs = [n.id for n in w.scene.objects() if n.id in w.bodies]
            moved = settle(w)
            own += len(objs)
            own_moved += len(moved)
            examples += [(scene.id, m) for m in moved[:2]]
        for t in names:
            for seed in seeds:
                obs = plan_obstacles(scene, tasks[t], seed, nav=nav, config=cfg)
                with World(scene, nav, start_room=start_room(scene, tasks[t]), obstacles=obs, config=cfg) as w:
                    ids = {n.id: o.purpose for o in obs for n in o.nodes()}
                    moved = {m.node: m for m in settle(w, nodes=set(ids))}
                    for nid, kind in ids.items():
                        inj[kind] += 1
                        if nid in moved:
                            inj_moved[kind] += 1
                            examples.append((f"{scene.id} {t} seed {seed}", moved[nid]))
    print(f"  scenes' own objects: {own_moved} of {own} moved")
    for k in sorted(inj):
        print(f"  injected {k}: {inj_moved[k]} of {inj[k]} bodies moved")
    for where, m in examples[:show]:
        print(f"    e.g. {where}: {m.node} moved {m.distance_m:.3f} m, turned {m.tilt_deg:.1f} deg")


def paper_pairs():
    from epog_cli.scene.catalog import list_scenes, resolve_scene
    rows = [r for r in list_scenes() if r["set"] == "paper"]
    return [(resolve_scene(r["id"]), [r["task"]]) for r in rows]


def real_pairs(tmp: Path):
    from epog_cli.bench.episode import read_true_scene
    from epog_cli.scene.feasibility import task_feasibility
    from epog_cli.scene.navigation import build_navmap
    tasks = _tasks()
    out = []
    for name, d in (("procthor", "procthor-houses"), ("procthor10k", "procthor10k-houses"),
                    ("generated", "procthor-generated-houses")):
        files = sorted(str(p) for p in (SHARED / d).glob("*.json"))
        subprocess.run([sys.executable, "-m", "epog_cli.cli", "scenes", "import", *files, "--out", str(tmp / name),
                        "--skip-invalid"], check=True, capture_output=True)
        for f in sorted((tmp / name).glob("*.json")):
            if f.name == "manifest.json":
                continue
            scene, _ = read_true_scene(str(f))
            nav = build_navmap(scene)
            ok = [t for t in TASKS if not task_feasibility(scene, tasks[t], nav).unusable()]
            out.append((f, ok))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--paper", action="store_true")
    ap.add_argument("--real", action="store_true")
    ap.add_argument("--seeds", default="0,1,2")
    args = ap.parse_args()
    seeds = [int(s) for s in args.seeds.split(",")]
    both = not (args.paper or args.real)
    if args.paper or both:
        print("paper set (46 scenes, each with its task):")
        census(paper_pairs(), seeds)
    if args.real or both:
        with tempfile.TemporaryDirectory() as tmp:
            os.environ.setdefault("EPOG_SCENES", tmp)
            print("shared real houses (each with every task it is feasible for):")
            census(real_pairs(Path(tmp)), seeds)


if __name__ == "__main__":
    main()
