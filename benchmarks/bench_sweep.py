"""Sweep throughput: episodes per second and peak memory per worker process, serial, in a local
process pool (a fresh process per episode, and reused processes) and on a Dask LocalCluster, plus
the time a resumed sweep takes to find that every cell is already recorded.

The episode is the real one (``epog_cli.bench.episode.run_cell`` on cells of the paper ablation,
``--methods``/``--scenes`` narrow it) when that module exists; otherwise, or with
``--episode synthetic``, a synthetic CPU-bound episode (a fixed amount of hashing, no planning)
measures the sweep machinery alone, and the table says so.
Run: ``.venv/bin/python benchmarks/bench_sweep.py [--cells 12] [--episode auto|real|synthetic]``.
"""

from __future__ import annotations

import argparse
import hashlib
import importlib.util
import resource
import shutil
import sys
import tempfile
import time
from pathlib import Path

from epog_cli.bench.cells import Cell
from epog_cli.bench.sweep import run_sweep


def synthetic_episode(cell: Cell) -> dict:
    """Return a record after ~20 ms of hashing (a stand-in load for the sweep machinery only)."""
    t0 = time.perf_counter()
    h = hashlib.sha256(f"{cell.scene}|{cell.method}|{cell.seed}".encode())
    for _ in range(40_000):
        h = hashlib.sha256(h.digest())
    n = int(h.hexdigest()[:6], 16)
    return {"success": True, "failure_reason": None, "explored_nodes": n % 50, "travel_distance_m": float(n % 97),
            "actions": [], "exceptions": [], "replans": 0, "llm_calls": 0, "tokens_in": 0, "tokens_out": 0,
            "cost_usd": 0.0, "planner_time_s": time.perf_counter() - t0, "path": [],
            "bench_maxrss_kb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss}


def real_episode(cell: Cell) -> dict:
    """Run the real episode of ``cell`` and add the worker's peak RSS to its record."""
    from epog_cli.bench.episode import run_cell

    rec = dict(run_cell(cell))
    rec["bench_maxrss_kb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return rec


def real_cells(n: int, methods: list[str]) -> list[Cell]:
    """Return the first ``n`` cells of the paper ablation restricted to ``methods``."""
    from epog_cli.commands.ablate import plan_ablation

    _, cells = plan_ablation([f"ablation.methods=[{','.join(methods)}]", "ablation.seeds=[0]"])
    return cells[:n]


def synthetic_cells(n: int) -> list[Cell]:
    """Return ``n`` distinct cells for the synthetic episode."""
    return [Cell(scene=f"bench/s{i:03d}", task="breakfast", method="epog").with_settings({"bench": True})
            for i in range(n)]


VOLATILE = ("wall_time_s", "planner_time_s", "bench_maxrss_kb")


def read_records(out: Path) -> dict[str, dict]:
    """Return {cell id: record} of a sweep directory."""
    import json

    return {p.stem: json.loads(p.read_text()) for p in sorted((out / "records").glob("*.json"))}


def peak_rss_mb(records: dict[str, dict]) -> float:
    """Return the largest worker peak RSS (MiB) the records carry."""
    return max((r.get("bench_maxrss_kb", 0) for r in records.values()), default=0) / 1024.0


def stable(records: dict[str, dict]) -> dict[str, dict]:
    """Return the records without their timing and memory fields (what must not depend on the launcher)."""
    return {k: {f: v for f, v in r.items() if f not in VOLATILE} for k, r in records.items()}


def measure(cells, episode, launcher: str, workers: int, **kw) -> tuple[float, float, dict, float]:
    """Return (episodes/s, wall s, records, resume s) of one fresh sweep and its resumption."""
    out = Path(tempfile.mkdtemp(prefix="epog-bench-sweep-"))
    try:
        t0 = time.perf_counter()
        summary = run_sweep(cells, episode, out, launcher=launcher, workers=workers, progress=False, **kw)
        wall = time.perf_counter() - t0
        if summary.errors:
            raise SystemExit(f"{launcher}/{workers}: {len(summary.errors)} episodes crashed: {summary.errors[0][1]}")
        records = read_records(out)
        t1 = time.perf_counter()
        again = run_sweep(cells, episode, out, launcher=launcher, workers=workers, progress=False, **kw)
        assert again.ran == 0
        return len(cells) / wall, wall, records, time.perf_counter() - t1
    finally:
        shutil.rmtree(out, ignore_errors=True)


def main() -> None:
    """Print the throughput table."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cells", type=int, default=12)
    ap.add_argument("--episode", choices=("auto", "real", "synthetic"), default="auto")
    ap.add_argument("--methods", default="epog,oracle")
    ap.add_argument("--no-dask", action="store_true")
    args = ap.parse_args()
    has_real = importlib.util.find_spec("epog_cli.bench.episode") is not None
    use_real = args.episode == "real" or (args.episode == "auto" and has_real)
    if use_real and not has_real:
        raise SystemExit("epog_cli.bench.episode does not exist yet: use --episode synthetic")
    if use_real:
        cells, episode, kind = real_cells(args.cells, args.methods.split(",")), real_episode, "real episodes"
    else:
        cells, episode, kind = synthetic_cells(args.cells), synthetic_episode, "SYNTHETIC episodes (~20 ms hashing)"
        if not has_real:
            print("note: epog_cli.bench.episode.run_cell does not exist yet; measuring the sweep machinery "
                  "with a synthetic episode")
    runs = [("local serial", "local", 1, {}), ("local pool, reused processes", "local", 2, {}),
            ("local pool, fresh process/episode", "local", 2, {"tasks_per_child": 1})]
    if not args.no_dask:
        runs.append(("dask LocalCluster", "dask", 2, {}))
    print(f"sweep of {len(cells)} cells, {kind}, python {sys.version.split()[0]}")
    print(f"{'launcher':<36}{'workers':>8}{'episodes/s':>12}{'wall s':>9}{'peak RSS/worker MiB':>21}"
          f"{'resume s':>10}{'same records':>14}")
    reference = None
    for label, launcher, workers, kw in runs:
        rate, wall, records, resume_s = measure(cells, episode, launcher, workers, **kw)
        reference = stable(records) if reference is None else reference
        same = "yes" if stable(records) == reference else "NO"
        print(f"{label:<36}{workers:>8}{rate:>12.2f}{wall:>9.2f}{peak_rss_mb(records):>21.1f}{resume_s:>10.3f}{same:>14}")
    print("peak RSS: the largest ru_maxrss among the processes that ran episodes (serial: the coordinator); "
          "resume s: a second run over the same directory, which finds every record and runs nothing; "
          "same records: equal to the serial run's records except timings")


if __name__ == "__main__":
    main()
