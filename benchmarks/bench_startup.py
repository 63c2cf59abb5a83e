"""Where a sweep's fixed cost goes: wall and CPU seconds from process start to each phase of
``epog ablate`` (composition, the offline filter, the cells, the manifest, the first episode, the
end of the sweep, the table), for the tree on ``PYTHONPATH``.

Usage: ``python benchmarks/bench_startup.py [--out DIR] [OVERRIDES...]``: the offline paper sweep
of ``benchmarks/bench_paper_sweep.py``, serial, with the OVERRIDES added (``workers=2`` for a pool,
whose episodes then run in other processes). CPU is this process's only (``time.process_time``), the
figure to compare on a shared machine; wall counts from the process's creation (to 10 ms: the
kernel's start tick against the boot-time clock; psutil's ``create_time`` adds the whole-second
rounding of the boot time, up to 1 s).
"""

from __future__ import annotations

import functools
import importlib
import os
import shutil
import sys
import tempfile
import time


def _started_ago() -> float:
    """Return the seconds since this process was created (Linux: its start tick in /proc/self/stat,
    field 22, against CLOCK_BOOTTIME, the clock that tick counts on)."""
    with open("/proc/self/stat") as f:
        start_ticks = int(f.read().rsplit(")", 1)[1].split()[19])
    return time.clock_gettime(time.CLOCK_BOOTTIME) - start_ticks / os.sysconf("SC_CLK_TCK")


START = time.time() - _started_ago()
MARKS: list[tuple[str, float, float]] = []
SWEEP = ["ablation=paper", "llm=offline", "ablation.seeds=[0]", "ablation.methods=[explore_pog,epog,oracle]"]
PHASES = [("epog_cli.config", "load_config"), ("epog_cli.commands.ablate", "usable_methods"),
          ("epog_cli.commands.ablate", "expand"), ("epog_cli.commands.ablate", "cell_settings"),
          ("epog_cli.bench.sweep", "sweep_manifest"), ("epog_cli.bench.sweep", "run_sweep"),
          ("epog_cli.commands.report", "load_groups"), ("epog_cli.commands.report", "print_rich")]


def mark(name: str) -> None:
    """Note ``name`` with the wall time since process start and this process's CPU time."""
    MARKS.append((name, time.time() - START, time.process_time()))


def timed(module: str, name: str) -> None:
    """Replace ``module.name`` by a wrapper that marks its start and end."""
    mod = importlib.import_module(module)
    f = getattr(mod, name)

    @functools.wraps(f)
    def wrapper(*a, **k):
        mark(f"{name} starts")
        try:
            return f(*a, **k)
        finally:
            mark(f"{name} ends")

    setattr(mod, name, wrapper)


def main(argv: list[str]) -> None:
    out = None
    if "--out" in argv:
        i = argv.index("--out")
        out, argv = argv[i + 1], argv[:i] + argv[i + 2:]
    tmp = None if out else tempfile.mkdtemp(prefix="epog-startup-")
    out = out or os.path.join(tmp, "sweep")
    mark("python started, harness imported")
    from epog_cli.cli import main as epog

    for module, name in PHASES:
        timed(module, name)
    import epog_cli.bench.episode as episode

    run_cell, first = episode.run_cell, []

    def first_marked(*a, **k):
        if not first:
            mark("first episode starts (this process)")
        first.append(1)
        return run_cell(*a, **k)

    episode.run_cell = first_marked
    mark("epog's CLI imported")
    try:
        epog(["ablate", *SWEEP, *argv, "--out", out])
    except SystemExit as e:
        if e.code not in (0, None):
            raise
    finally:
        mark("done")
        for name, wall, cpu in MARKS:
            print(f"{wall:8.3f} s wall {cpu:8.3f} s CPU  {name}", file=sys.stderr)
        if tmp:
            shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main(sys.argv[1:])
