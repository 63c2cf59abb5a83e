"""Time the ProcTHOR importer per house.

Usage: ``python benchmarks/bench_import.py [--repeat N] [HOUSE.json ...]`` (default: every house in
``../shared/data/procthor-houses``). For each house prints the median over N runs of

* ``import``: read + parse + validate_house + house_to_scene + validate_scene + format round trip
  (everything :func:`import_houses` does before writing),
* ``write``: save_scene (atomic write with fsync),

then the mean over houses. The asset database is loaded once beforehand and reported separately.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import statistics
import tempfile
import time
from pathlib import Path

from epog_cli.scene.assets import assets
from epog_cli.scene.io import save_scene
from epog_cli.scene.procthor import checked_scene

HOUSES = Path(__file__).resolve().parents[2] / "shared" / "data" / "procthor-houses"


def _import_once(path: Path):
    data = path.read_bytes()
    house = json.loads(data)
    return checked_scene(house, f"bench/{path.stem}", str(path), hashlib.sha256(data).hexdigest())


def bench(paths: list[Path], repeat: int) -> list[tuple[str, int, float, float]]:
    """Return (house, nodes, median import ms, median write ms) per house."""
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for p in paths:
            t_imp, t_write = [], []
            for _ in range(repeat):
                t0 = time.perf_counter()
                scene = _import_once(p)
                t1 = time.perf_counter()
                save_scene(scene, Path(tmp) / f"{p.stem}.json")
                t2 = time.perf_counter()
                t_imp.append((t1 - t0) * 1e3)
                t_write.append((t2 - t1) * 1e3)
            rows.append((p.name, len(scene.graph), statistics.median(t_imp), statistics.median(t_write)))
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("houses", nargs="*", type=Path)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    paths = args.houses or sorted(HOUSES.glob("house_*.json"), key=lambda p: int(p.stem.split("_")[1]))
    t0 = time.perf_counter()
    n_assets = len(assets())
    print(f"asset database: {n_assets} assets loaded in {(time.perf_counter() - t0) * 1e3:.0f} ms (once per process)")
    rows = bench(paths, args.repeat)
    print(f"{'house':<14}{'nodes':>7}{'import ms':>11}{'write ms':>10}")
    for name, nodes, ti, tw in rows:
        print(f"{name:<14}{nodes:>7}{ti:>11.1f}{tw:>10.1f}")
    print(f"{'mean':<14}{statistics.mean(r[1] for r in rows):>7.0f}"
          f"{statistics.mean(r[2] for r in rows):>11.1f}{statistics.mean(r[3] for r in rows):>10.1f}")


if __name__ == "__main__":
    main()
