"""Time the navigation grid and the all-pairs travel-distance table per house (DESIGN.md §4).

Usage: ``python benchmarks/bench_navigation.py [--repeat N] [--cell M] [HOUSE.json ...]`` (default:
every house in ``../shared/data/procthor-houses``, 0.25 m cells). For each house prints the grid
size (rows x cols), its free cells, the number of places (rooms + receptacles), the distinct
standing cells (one Dijkstra each), and the median over N runs of

* ``grid``: rasterise rooms and footprints, build the 8-connected move graph with its wall and door
  rules, label connected regions,
* ``table``: choose standing cells and run one Dijkstra per standing cell (the all-pairs table),

then the mean over houses. Scenes are imported once beforehand (not timed here).
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

from epog_cli.scene import navigation as nav
from epog_cli.scene.nav_grid import build_grid
from epog_cli.scene.procthor import house_to_scene

HOUSES = Path(__file__).resolve().parents[2] / "shared" / "data" / "procthor-houses"


def bench_one(scene, cell: float, repeat: int) -> dict:
    """Return the figures of one scene: sizes and median grid / table times in ms."""
    t_grid, t_table = [], []
    for _ in range(repeat):
        t0 = time.perf_counter()
        built = build_grid(scene, cell)
        t1 = time.perf_counter()
        nm = nav.navmap_on_grid(scene, *built)
        t2 = time.perf_counter()
        t_grid.append((t1 - t0) * 1e3)
        t_table.append((t2 - t1) * 1e3)
    rows, cols = nm.shape
    return {
        "grid": f"{rows}x{cols}",
        "cells": rows * cols,
        "free": int(nm.free.sum()),
        "places": len(nm.places),
        "sources": len({nm.cell_of(p) for p in nm.places}),
        "grid_ms": statistics.median(t_grid),
        "table_ms": statistics.median(t_table),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("houses", nargs="*", type=Path)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--cell", type=float, default=0.25)
    args = ap.parse_args()
    paths = args.houses or sorted(HOUSES.glob("house_*.json"), key=lambda p: int(p.stem.split("_")[1]))
    if not paths:
        raise SystemExit(f"no houses found at {HOUSES}")
    scenes = [(p.name, house_to_scene(json.loads(p.read_text()), f"bench/{p.stem}", str(p))) for p in paths]
    head = (f"{'house':<14}{'grid':>8}{'cells':>7}{'free':>6}{'places':>8}{'sources':>9}"
            f"{'grid ms':>10}{'table ms':>10}")
    print(f"navigation, cell {args.cell} m, median of {args.repeat} runs")
    print(head)
    print("-" * len(head))
    figures = []
    for name, scene in scenes:
        f = bench_one(scene, args.cell, args.repeat)
        figures.append(f)
        print(f"{name:<14}{f['grid']:>8}{f['cells']:>7}{f['free']:>6}{f['places']:>8}{f['sources']:>9}"
              f"{f['grid_ms']:>10.1f}{f['table_ms']:>10.1f}")
    print("-" * len(head))

    def mean(k: str) -> float:
        return statistics.fmean(f[k] for f in figures)

    print(f"{'mean':<14}{'':>8}{mean('cells'):>7.0f}{mean('free'):>6.0f}{mean('places'):>8.1f}"
          f"{mean('sources'):>9.1f}{mean('grid_ms'):>10.1f}{mean('table_ms'):>10.1f}")


if __name__ == "__main__":
    main()
