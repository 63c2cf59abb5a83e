"""Import and filter a ProcTHOR-10k-sized dataset file: houses/s and peak memory (issue 12 point 4).

Usage: ``python benchmarks/bench_import_10k.py [--houses 10000] [--keep DIR [--reuse]] [--only import|filter]``.

Builds a synthetic ``train.jsonl.gz`` of ``--houses`` lines by cycling through the real houses of
``../shared/data/procthor-houses`` and ``../shared/data/procthor10k-houses`` (16 houses, compact
JSON, one a line as the release ships them), then, each in a fresh single-threaded process:

* ``import``: ``import_sources(train.jsonl.gz)`` of every house (parse, validate, convert, check,
  round trip, stage, sync, rename, manifest), at 1/10 and all of the houses, so peak memory
  (``ru_maxrss`` of that process) can be compared across file lengths: constant memory means
  the two peaks agree;
* ``filter paper``: the released protocol's selection; it stops once 10/10/10/10/6 are found, which
  in these houses never happens (none passes the bath filter), so every house is read and the
  4-room ones are converted and checked.

Prints one row per run: houses read, kept, wall and CPU seconds, houses per wall second and per
CPU second (the machine may be shared: the CPU rate is what one core does), peak MB.
"""

from __future__ import annotations

import argparse
import gzip
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared" / "data"

CHILD = r"""
import json, resource, sys, time
from pathlib import Path
from epog_cli.scene.dataset import import_sources
from epog_cli.scene.assets import assets
assets()  # the asset database loads once per process; not part of the per-house rate
data, out, filt, limit = sys.argv[1], sys.argv[2], sys.argv[3] or None, int(sys.argv[4]) or None
t0, c0 = time.perf_counter(), time.process_time()
r = import_sources([Path(data)], Path(out), filter=filt, limit=limit)
dt, cpu = time.perf_counter() - t0, time.process_time() - c0
print(json.dumps({"read": r.read, "imported": r.imported, "seconds": dt, "cpu": cpu,
                  "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""


def build_dataset(path: Path, n: int) -> int:
    """Write ``n`` houses (cycling through the shared ones) to ``path``; return its size in bytes."""
    files = sorted((SHARED / "procthor-houses").glob("house_*.json")) + sorted((SHARED / "procthor10k-houses").glob("*.json"))
    lines = [json.dumps(json.loads(f.read_text()), separators=(",", ":")).encode() + b"\n" for f in files]
    with gzip.open(path, "wb") as f:
        for i in range(n):
            f.write(lines[i % len(lines)])
    return path.stat().st_size


def run(data: Path, out: Path, filt: str | None, limit: int | None) -> dict:
    """Run one import in a fresh process; return its figures."""
    env = {"PYTHONPATH": str(REPO), "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
           "PATH": "/usr/bin:/bin"}
    p = subprocess.run([sys.executable, "-c", CHILD, str(data), str(out), filt or "", str(limit or 0)],
                       capture_output=True, text=True, env=env, check=False)
    if p.returncode != 0:
        raise SystemExit(p.stderr)
    return json.loads(p.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--houses", type=int, default=10_000)
    ap.add_argument("--keep", type=Path, help="build the dataset and outputs here instead of a temp folder")
    ap.add_argument("--reuse", action="store_true", help="reuse the dataset file already in --keep")
    ap.add_argument("--only", choices=["import", "filter"], help="run only the import or only the filter rows")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        root = args.keep or Path(tmp)
        root.mkdir(parents=True, exist_ok=True)
        data = root / "train.jsonl.gz"
        t0 = time.perf_counter()
        size = data.stat().st_size if args.reuse and data.is_file() else build_dataset(data, args.houses)
        print(f"dataset: {args.houses} houses, {size / 1e6:.1f} MB gzip, ready in {time.perf_counter() - t0:.1f} s")
        print(f"load average before: {' '.join(f'{x:.1f}' for x in os.getloadavg())} ({os.cpu_count()} cores)")
        print(f"{'run':<16}{'read':>7}{'kept':>7}{'wall s':>8}{'cpu s':>8}{'houses/s wall':>14}"
              f"{'houses/cpu-s':>13}{'peak MB':>9}")
        runs = [("import 1/10", None, args.houses // 10), ("import all", None, None), ("filter paper", "paper", None)]
        for k, (name, filt, limit) in enumerate(runs):
            if args.only and not name.startswith(args.only):
                continue
            shutil.rmtree(root / f"out{k}", ignore_errors=True)
            r = run(data, root / f"out{k}", filt, limit)
            print(f"{name:<16}{r['read']:>7}{r['imported']:>7}{r['seconds']:>8.1f}{r['cpu']:>8.1f}"
                  f"{r['read'] / r['seconds']:>14.1f}{r['read'] / r['cpu']:>13.1f}{r['peak_mb']:>9.0f}")


if __name__ == "__main__":
    main()
