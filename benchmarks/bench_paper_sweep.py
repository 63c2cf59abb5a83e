"""The offline paper sweep, this code beside the code before the performance work, in one run.

Usage: ``python benchmarks/bench_paper_sweep.py [--base 96dd2a0] [--scenes N] [--seeds 0,1,2]
[--scenes-from base|now] [--skip-parallel] [--only-now [--repeat N]]``. The base commit is checked out as a detached ``git worktree`` in a temporary
folder (removed at the end); both trees run with this Python and their own package on
``PYTHONPATH``, the same command, on the SAME scene files (``--scenes-from base``, the default: a
copy of the base tree's ``scenes/`` given to both through ``EPOG_SCENES``; ``now``: this tree's):

    epog ablate ablation=paper llm=offline ablation.seeds=[0] "ablation.methods=[explore_pog,epog,oracle]" [workers=2] --out DIR

(seed 0 and the three offline methods: the base ran exactly these, 138 episodes; ``--seeds 0,1,2``
runs the paper's three seeds instead, 414 episodes, where the sweep's fixed start-up weighs less). Per tree it prints
the wall and CPU time of a fresh sweep serially and with ``workers=2`` (CPU: all processes of the
sweep, the figure to compare on a shared machine), the peak resident memory of the largest process
(sampled every 50 ms over the process tree; serially that process is the worker), and the median of
7 ``epog --help`` runs. For this tree it also times a second serial sweep into a new folder that
holds the first one's scene cache (later sweeps) and, when this tree's own ``scenes/paper`` differs
from the compared one, a serial sweep of its own set; and it compares the two trees' records field
by field (timings, identity and provenance left out).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import psutil

ROOT = Path(__file__).resolve().parents[1]
SWEEP = ["ablate", "ablation=paper", "llm=offline", "ablation.seeds=[0]", "ablation.methods=[explore_pog,epog,oracle]"]


CLI = [sys.executable, "-c", "from epog_cli.cli import main; main()"]  # the tree on PYTHONPATH, not an install


def paper_ids(scenes: Path) -> list[str]:
    """Return the scene ids (``paper/<stem>``) of the paper set in the scene folder ``scenes``."""
    return sorted(f"paper/{p.stem}" for p in (scenes / "paper").glob("*.json") if p.name != "manifest.json")


def sweep_command(seeds: str = "0", scene_ids: list[str] | None = None) -> list[str]:
    """Return the sweep's ``epog`` arguments with ``seeds`` ("0,1,2") in place of seed 0 and, when
    given, only the scenes ``scene_ids``."""
    out = [a if not a.startswith("ablation.seeds=") else f"ablation.seeds=[{seeds}]" for a in SWEEP]
    return [*out, f"ablation.scenes=[{','.join(scene_ids)}]"] if scene_ids is not None else out


def tree_env(tree: Path, scenes: Path | None = None) -> dict[str, str]:
    """Return the environment that runs ``tree``'s package (on ``scenes`` when given, else its own)."""
    env = dict(os.environ, PYTHONPATH=str(tree), LITELLM_LOCAL_MODEL_COST_MAP="True")
    env.pop("EPOG_SCENES", None)
    if scenes is not None:
        env["EPOG_SCENES"] = str(scenes)
    return env


SKIP = ("wall_time_s", "planner_time_s", "cell_id", "versions", "git_commit", "config")


def epog(tree: Path, args: list[str], out: Path | None = None, scenes: Path | None = None) -> tuple[float, float, float]:
    """Run ``epog ARGS`` from ``tree`` (with ``EPOG_SCENES=scenes`` when given); return (wall s,
    peak RSS MiB of the largest process, CPU s of the processes it waited for)."""
    env = tree_env(tree, scenes)
    cmd = [*CLI, *args]
    if out is not None:
        cmd += ["--out", str(out)]
    peak: dict[int, int] = {}
    used: dict[int, float] = {}  # CPU s per process of the tree, as last sampled (pool workers are
    # the forkserver's children, which this process never waits for, so rusage misses them)
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = psutil.Popen(cmd, cwd=tree, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    while proc.poll() is None:
        try:
            for p in [proc, *proc.children(recursive=True)]:
                try:
                    peak[p.pid] = max(peak.get(p.pid, 0), p.memory_info().rss)
                    t = p.cpu_times()
                    used[p.pid] = t.user + t.system
                except psutil.Error:
                    pass
        except psutil.Error:
            pass
        time.sleep(0.05)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"{tree}: epog {' '.join(args)} exited {proc.returncode}: {proc.stderr.read().decode()[-800:]}")
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (r1.ru_utime + r1.ru_stime) - (r0.ru_utime + r0.ru_stime)
    return wall, max(peak.values(), default=0) / 2**20, max(cpu, sum(used.values()))


def help_time(tree: Path, n: int = 7) -> float:
    """Return the median wall time (s) of ``epog --help`` from ``tree``."""
    env = tree_env(tree)
    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        subprocess.run([*CLI, "--help"], cwd=tree, env=env,
                       stdout=subprocess.DEVNULL, check=True)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def records(out: Path) -> dict[tuple, dict]:
    """Return {(scene, task, method, seed): record without timings, identity, provenance}."""
    got = {}
    for p in (out / "records").glob("*.json"):
        r = json.loads(p.read_text())
        got[(r["scene"], r["task"], r["method"], r["seed"])] = {k: v for k, v in r.items() if k not in SKIP}
    return got


def compare(old: dict, new: dict) -> str:
    """Return a sentence: how many records match, and which fields differ elsewhere."""
    if old.keys() != new.keys():
        return f"different cells: {len(old)} old, {len(new)} new"
    fields: dict[str, int] = {}
    for k in old:
        for f in set(old[k]) | set(new[k]):
            if old[k].get(f) != new[k].get(f):
                fields[f] = fields.get(f, 0) + 1
    same = sum(old[k] == new[k] for k in old)
    diff = ", ".join(f"{f} in {n}" for f, n in sorted(fields.items())) or "none"
    return f"{same} of {len(old)} records equal in every field; fields that differ: {diff}"


def same_files(a: Path, b: Path) -> bool:
    """Return whether two scene-set folders hold the same files with the same bytes."""
    names = sorted(p.name for p in a.glob("*.json"))
    return names == sorted(p.name for p in b.glob("*.json")) and all(
        (a / n).read_bytes() == (b / n).read_bytes() for n in names)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", default="96dd2a0", help="the commit before the performance work")
    ap.add_argument("--scenes", type=int, default=0, help="only the first N paper scenes (0: all 46)")
    ap.add_argument("--seeds", default="0", help="the seeds to sweep, comma-separated (default: 0)")
    ap.add_argument("--scenes-from", choices=("base", "now"), default="base",
                    help="whose scene files both trees run on (default: the base tree's)")
    ap.add_argument("--skip-parallel", action="store_true")
    ap.add_argument("--repeat", type=int, default=1,
                    help="run this tree's serial and workers=2 sweeps N times, alternating, and print each run")
    ap.add_argument("--only-now", action="store_true",
                    help="time this tree only (serial, workers=2, the records compared), no base tree")
    args = ap.parse_args()
    if args.only_now:
        return only_now(args)
    tmp = Path(tempfile.mkdtemp(prefix="epog-bench-paper-"))
    base = tmp / "base"
    subprocess.run(["git", "worktree", "add", "--detach", str(base), args.base], cwd=ROOT, check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    trees = {"before": base, "now": ROOT}
    scenes = tmp / "scenes"  # one copy both trees read (EPOG_SCENES), so they run the same houses
    shutil.copytree((trees["before"] if args.scenes_from == "base" else ROOT) / "epog_cli" / "scenes", scenes)
    def narrowed(folder: Path) -> list[str]:
        """Return the sweep command, on the first ``--scenes`` paper scenes of ``folder`` when asked."""
        return sweep_command(args.seeds, paper_ids(folder)[: args.scenes] if args.scenes else None)

    sweep = narrowed(scenes)
    rows: dict[str, dict[str, float]] = {k: {} for k in trees}
    try:
        for name, tree in trees.items():  # one after the other, same machine, same command, same scenes
            rows[name]["help"] = help_time(tree)
            rows[name]["serial"], rows[name]["mem"], rows[name]["cpu"] = epog(tree, sweep, tmp / f"{name}-serial", scenes)
            if not args.skip_parallel:
                rows[name]["w2"], rows[name]["mem2"], rows[name]["cpu2"] = epog(tree, [*sweep, "workers=2"],
                                                                                tmp / f"{name}-w2", scenes)
        shutil.copytree(tmp / "now-serial" / "scene-cache", tmp / "now-later" / "scene-cache")
        rows["now"]["later"], _, rows["now"]["later_cpu"] = epog(ROOT, sweep, tmp / "now-later", scenes)
        own = not same_files(scenes / "paper", ROOT / "epog_cli" / "scenes" / "paper")
        if own:  # this tree's own (regenerated) set, serially
            rows["now"]["own"], rows["now"]["own_mem"], rows["now"]["own_cpu"] = epog(
                ROOT, narrowed(ROOT / "epog_cli" / "scenes"), tmp / "now-own")
        n = len(records(tmp / "now-serial"))
        print(f"offline paper sweep, {n} episodes (seeds {args.seeds}), {os.cpu_count()} cores; before = {args.base}; "
              f"scene files: the {'base' if args.scenes_from == 'base' else 'current'} tree's paper set, for both")
        print(f"{'':<30}{'before':>10}{'now':>10}{'ratio':>9}")
        b, a = rows["before"], rows["now"]
        print(f"{'serial wall s':<30}{b['serial']:>10.1f}{a['serial']:>10.1f}{b['serial'] / a['serial']:>8.2f}x")
        print(f"{'serial CPU s':<30}{b['cpu']:>10.1f}{a['cpu']:>10.1f}{b['cpu'] / a['cpu']:>8.2f}x")
        if not args.skip_parallel:
            print(f"{'workers=2 wall s':<30}{b['w2']:>10.1f}{a['w2']:>10.1f}{b['w2'] / a['w2']:>8.2f}x")
            print(f"{'workers=2 CPU s':<30}{b['cpu2']:>10.1f}{a['cpu2']:>10.1f}{b['cpu2'] / a['cpu2']:>8.2f}x")
            print(f"{'  speed-up over serial (wall)':<30}{b['serial'] / b['w2']:>9.2f}x{a['serial'] / a['w2']:>9.2f}x")
            print(f"{'peak RSS MiB, workers=2':<30}{b['mem2']:>10.0f}{a['mem2']:>10.0f}")
        print(f"{'peak RSS MiB, serial':<30}{b['mem']:>10.0f}{a['mem']:>10.0f}")
        print(f"{'epog --help s (median of 7)':<30}{b['help']:>10.3f}{a['help']:>10.3f}")
        print(f"{'later sweep, warm cache s':<30}{'':>10}{a['later']:>10.1f}  (CPU {a['later_cpu']:.1f} s)")
        if own:
            print(f"{'now, its own paper set, serial':<30}{'':>10}{a['own']:>10.1f}  (CPU {a['own_cpu']:.1f} s, "
                  f"peak {a['own_mem']:.0f} MiB, {len(records(tmp / 'now-own'))} episodes)")
        else:
            print("this tree's own paper set is the compared one")
        print("records, serial before vs now:", compare(records(tmp / "before-serial"), records(tmp / "now-serial")))
        if not args.skip_parallel:
            print("records, now serial vs now workers=2:", compare(records(tmp / "now-serial"), records(tmp / "now-w2")))
    finally:
        subprocess.run(["git", "worktree", "remove", "--force", str(base)], cwd=ROOT, stdout=subprocess.DEVNULL,
                       stderr=subprocess.DEVNULL)
        shutil.rmtree(tmp, ignore_errors=True)


def only_now(args) -> None:
    """Time this tree alone on its own paper set: ``--repeat`` times serially and with
    ``workers=2`` (alternating), each run printed, then the medians, the spread and the records
    compared."""
    tmp = Path(tempfile.mkdtemp(prefix="epog-bench-paper-"))
    sweep = sweep_command(args.seeds, paper_ids(ROOT / "epog_cli" / "scenes")[: args.scenes] if args.scenes else None)
    runs: dict[str, list[float]] = {"serial": [], "w2": []}
    try:
        for i in range(max(1, args.repeat)):
            for name, extra in (("serial", []), ("w2", ["workers=2"])):
                wall, mem, cpu = epog(ROOT, [*sweep, *extra], tmp / f"{name}-{i}")
                runs[name].append(wall)
                print(f"run {i + 1} {name:<7} wall {wall:6.2f} s  CPU {cpu:6.2f} s  peak {mem:4.0f} MiB  "
                      f"load {os.getloadavg()[0]:.2f}", flush=True)
        s, w = statistics.median(runs["serial"]), statistics.median(runs["w2"])
        print(f"serial wall s: median {s:.2f} (min {min(runs['serial']):.2f}, max {max(runs['serial']):.2f}); "
              f"workers=2: median {w:.2f} (min {min(runs['w2']):.2f}, max {max(runs['w2']):.2f}); "
              f"speed-up of the medians {s / w:.2f}x, of the minima {min(runs['serial']) / min(runs['w2']):.2f}x")
        print("records, serial vs workers=2:", compare(records(tmp / "serial-0"), records(tmp / "w2-0")))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
