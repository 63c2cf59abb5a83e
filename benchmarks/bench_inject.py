"""CPU time of the obstacle search (``executor/inject.py`` ``plan_obstacles``) per paper scene, split
into its PyBullet worlds, the executor's checks it calls, and its own Python; optionally every plan
written down or compared with a file of another tree's plans (the same obstacles, floats exact).

    PYTHONPATH=TREE python benchmarks/bench_inject.py [--seeds 0,1,2] [--out plans.json] [--compare plans.json]

Scenes, tasks and seeds are the offline paper sweep's (``ablation=paper``); ``EPOG_SCENES`` picks the
scene set as for ``epog``. The asset database is loaded before timing (once per process anyway).
"""

from __future__ import annotations

import argparse
import collections
import json
import sys
import time

SPENT: collections.Counter = collections.Counter()
DEPTH = [0]


def _timed(owner, name: str, key: str) -> None:
    """Replace ``owner.name`` by a wrapper adding its outermost CPU time to ``SPENT[key]``."""
    fn = getattr(owner, name)

    def wrapper(*a, **k):
        if DEPTH[0]:
            return fn(*a, **k)
        DEPTH[0] += 1
        t = time.process_time()
        try:
            return fn(*a, **k)
        finally:
            DEPTH[0] -= 1
            SPENT[key] += time.process_time() - t

    setattr(owner, name, wrapper)


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="0", help="comma-separated seeds (default 0, the sweep's)")
    ap.add_argument("--out", help="write every plan (repr of its obstacles) to this JSON file")
    ap.add_argument("--compare", help="compare every plan with this JSON file (--out of another tree)")
    args = ap.parse_args(argv)

    from epog_cli.bench.episode import read_true_scene
    from epog_cli.commands.ablate import plan_ablation
    from epog_cli.executor import checks, inject
    from epog_cli.executor import world as W
    from epog_cli.executor.config import ExecutorConfig
    from epog_cli.scene.navigation import build_navmap
    from epog_cli.scene.tasks import Task

    _, cells = plan_ablation(["llm=offline", f"ablation.seeds=[{args.seeds}]", "ablation.methods=[oracle]"])
    jobs = []
    for c in cells:
        cfg = c.settings()
        scene, _ = read_true_scene(str(cfg["scene"]["id"]))
        task = Task.from_mapping(cfg["task"])
        jobs.append((f"{c.scene}#{c.seed}", scene, task, c.seed, ExecutorConfig.from_mapping(cfg.get("executor")),
                     build_navmap(scene)))
        inject.obstacle_assets(task)  # the asset database, loaded once per process
    _timed(W.World, "__init__", "PyBullet world builds")
    _timed(W.World, "close", "PyBullet world closes")
    for name in ("motion", "place_pose", "invalid", "pick_blocked"):
        _timed(checks, name, "executor checks (lifts, place poses, rays)")
    for name in ("add_obstacle", "remove_obstacle", "shut", "reopen"):
        _timed(W.World, name, "world edits")
    plans = {}
    t0 = time.process_time()
    for key, scene, task, seed, ex, nav in jobs:
        plans[key] = [repr(o) for o in inject.plan_obstacles(scene, task, seed, nav=nav, config=ex)]
    total = time.process_time() - t0
    n = len(jobs)
    print(f"{n} plans (scene x seed), CPU per plan {1000 * total / n:.1f} ms")
    for k, v in sorted(SPENT.items()):
        print(f"  {k:<44}{1000 * v / n:7.1f} ms")
    print(f"  {'the search itself (Python)':<44}{1000 * (total - sum(SPENT.values())) / n:7.1f} ms")
    if args.out:
        with open(args.out, "w") as f:
            json.dump(plans, f, indent=0)
    if args.compare:
        with open(args.compare) as f:
            ref = json.load(f)
        bad = sorted(k for k in set(ref) | set(plans) if ref.get(k) != plans.get(k))
        print(f"{len(ref)} plans compared, {len(bad)} differ{': ' + ', '.join(bad[:8]) if bad else ''}")
        return 1 if bad else 0
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
