"""How close ``workers=2`` comes to what this machine's two cores can give the offline paper sweep.

Usage: ``python benchmarks/bench_parallel_ceiling.py [--repeat N] [--seeds 0]`` (this tree's paper set).

Per round (rounds alternate, so a change in the host's speed hits every mode alike) it times,
wall seconds from start to the last process's exit:

* ``serial``: the sweep of ``bench_paper_sweep.py`` (46 paper scenes, seed 0, ``explore_pog``,
  ``epog``, ``oracle``) in one process;
* ``workers=2``: the same sweep with a local pool of two workers;
* ``two halves at once``: two independent serial sweeps started together, each of every other
  scene (23 + 23, into separate folders), so nothing is shared, nothing waits for anything and
  each pays its own start-up — the most two processes of this code can get out of the machine
  short of a faster start-up, the *ceiling* for ``workers=2``;
* ``loop x1`` / ``loop x2``: a pure-Python arithmetic loop in one process, then in two at once (the
  same work each): how the two cores slow each other down with no memory traffic to speak of.

It prints each round, then the medians: ``serial / workers=2`` (the issue's figure),
``serial / halves`` (the ceiling) and their quotient (how much of the ceiling the pool reaches),
and compares the pool's records and the union of the halves' records with the serial ones.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench_paper_sweep import CLI, ROOT, compare, epog, paper_ids, records, sweep_command, tree_env

LOOP = "s = 0\nfor i in range(12_000_000):\n    s += i * i % 7\n"


def together(cmds: list[list[str]], env: dict[str, str]) -> float:
    """Start every command at once (from ``ROOT``, output discarded, stderr kept in a file so that
    no process waits on a full pipe); return the wall seconds until the last one has exited
    (SystemExit if one fails)."""
    errs = [tempfile.TemporaryFile() for _ in cmds]
    try:
        t0 = time.perf_counter()
        procs = [subprocess.Popen(c, cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=e) for c, e in zip(cmds, errs)]
        for p in procs:
            p.wait()
        wall = time.perf_counter() - t0
        for p, e in zip(procs, errs):
            if p.returncode != 0:
                e.seek(0)
                raise SystemExit(f"{' '.join(p.args[:6])}... exited {p.returncode}: {e.read().decode()[-800:]}")
        return wall
    finally:
        for e in errs:
            e.close()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="rounds (default 3)")
    ap.add_argument("--seeds", default="0", help="the seeds to sweep, comma-separated (default: 0)")
    args = ap.parse_args()
    sweep = sweep_command(args.seeds)
    ids = paper_ids(ROOT / "epog_cli" / "scenes")
    halves = [ids[0::2], ids[1::2]]
    env = tree_env(ROOT)
    tmp = Path(tempfile.mkdtemp(prefix="epog-bench-ceiling-"))
    runs: dict[str, list[float]] = {k: [] for k in ("serial", "w2", "halves", "loop1", "loop2")}
    try:
        for i in range(max(1, args.repeat)):
            runs["serial"].append(epog(ROOT, sweep, tmp / f"serial-{i}")[0])
            runs["w2"].append(epog(ROOT, [*sweep, "workers=2"], tmp / f"w2-{i}")[0])
            runs["halves"].append(together(
                [[*CLI, *sweep_command(args.seeds, half), "--out", str(tmp / f"h{j}-{i}")] for j, half in enumerate(halves)],
                env))
            runs["loop1"].append(together([[sys.executable, "-c", LOOP]], env))
            runs["loop2"].append(together([[sys.executable, "-c", LOOP]] * 2, env))
            print(f"round {i + 1}: serial {runs['serial'][-1]:.2f} s, workers=2 {runs['w2'][-1]:.2f} s, "
                  f"two halves at once {runs['halves'][-1]:.2f} s; loop x1 {runs['loop1'][-1]:.2f} s, "
                  f"x2 {runs['loop2'][-1]:.2f} s; load {os.getloadavg()[0]:.2f}", flush=True)
        med = {k: statistics.median(v) for k, v in runs.items()}
        pool, ceiling = med["serial"] / med["w2"], med["serial"] / med["halves"]
        serial = records(tmp / "serial-0")
        n = len(serial)
        print(f"{n} episodes, {os.cpu_count()} cores, medians of {len(runs['serial'])} rounds: serial {med['serial']:.2f} s, "
              f"workers=2 {med['w2']:.2f} s, two halves at once {med['halves']:.2f} s")
        print(f"  serial / workers=2          {pool:.2f}x")
        print(f"  serial / two halves (ceiling) {ceiling:.2f}x   -> the pool reaches {pool / ceiling:.0%} of it")
        print(f"  two loops at once: each at {med['loop1'] / med['loop2']:.2f} of its speed alone, "
              f"{2 * med['loop1'] / med['loop2']:.2f}x the work per second (x1 {med['loop1']:.2f} s, x2 {med['loop2']:.2f} s)")
        halves_recs = {**records(tmp / "h0-0"), **records(tmp / "h1-0")}
        print("records, serial vs workers=2:", compare(serial, records(tmp / "w2-0")))
        print("records, serial vs the two halves:", compare(serial, halves_recs))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
