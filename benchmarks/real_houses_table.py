"""The per-house table on real ProcTHOR houses: every house × task × method, with what the house
supports (``epog_cli.scene.feasibility``) beside what each method did.

A feasible pair must succeed for every method; an infeasible one must fail ``object_not_found``
naming missing categories: the oracle (which knows the truth) exactly the categories with no
usable instance, the others a non-empty subset of them (what they could prove: furniture at once,
small objects after covering the house). The last column says whether the row holds.

Run: ``.venv/bin/python benchmarks/real_houses_table.py [--houses DIR] [--out DIR] [--workers N]``
(imports the houses, runs ``epog ablate ablation=offline`` on them, prints Markdown).
``--records DIR`` reads an existing sweep instead of running one.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from collections import defaultdict
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
TASKS = ("breakfast", "bedroom_work", "movie_snack", "tea_relax", "bath")
METHODS = ("epog", "oracle", "explore_pog")


def epog(*args: str, env: dict | None = None) -> float:
    """Run the epog CLI with ``args``; return its wall time (exit on failure)."""
    t0 = time.perf_counter()
    p = subprocess.run([sys.executable, "-m", "epog_cli.cli", *args], env={**os.environ, **(env or {})},
                       capture_output=True, text=True)
    if p.returncode != 0:
        sys.exit(f"epog {' '.join(args)} failed:\n{p.stderr[-2000:]}")
    return time.perf_counter() - t0


def truth(scene_file: Path, tasks) -> dict[str, tuple[str, ...]]:
    """Return {task: categories with no usable instance} of one imported house (empty: feasible)."""
    from epog_cli.scene.feasibility import task_feasibility
    from epog_cli.scene.io import load_scene
    from epog_cli.scene.navigation import build_navmap

    scene = load_scene(scene_file)
    nav = build_navmap(scene)
    out = {}
    for t in tasks:
        f = task_feasibility(scene, t, nav)
        out[t.name] = tuple(c for c in t.categories() if c in set(f.unusable()))
    return out


def load_tasks():
    """Return the five tasks from the shipped task configs."""
    from epog_cli.config import load_config, to_container
    from epog_cli.scene.tasks import Task

    return [Task.from_mapping(to_container(load_config("run", [f"task={t}"]))["task"]) for t in TASKS]


def cell_text(rec: dict | None) -> str:
    """Return a method's cell: ``ok 12.3 m`` or the failure reason with the named categories."""
    if rec is None:
        return "(missing)"
    if rec["success"]:
        return f"ok {rec['travel_distance_m']:.1f} m"
    named = rec.get("missing_categories") or []
    extra = f" [{', '.join(named)}]" if named else ""
    return f"{rec['failure_reason']}{extra} {rec['travel_distance_m']:.1f} m"


def holds(missing: tuple[str, ...], recs: dict[str, dict]) -> bool:
    """Return whether a row is as it should be (see the module doc)."""
    for m, r in recs.items():
        if r is None:
            return False
        if not missing:
            if not r["success"]:
                return False
            continue
        named = set(r.get("missing_categories") or [])
        if r["success"] or r["failure_reason"] != "object_not_found" or not named or not named <= set(missing):
            return False
        if m == "oracle" and named != set(missing):
            return False
    return True


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--houses", default=str(REPO.parent / "shared" / "data" / "procthor-houses"))
    ap.add_argument("--out", default="/tmp/epog_real_houses")
    ap.add_argument("--records", default=None, help="read this sweep directory instead of running one")
    ap.add_argument("--workers", type=int, default=1)
    args = ap.parse_args()
    out = Path(args.out)
    sets = out / "sets"
    houses = sorted(Path(args.houses).glob("*.json"))
    t_import = epog("scenes", "import", *map(str, houses), "--out", str(sets / "procthor"))
    sweep = Path(args.records) if args.records else out / "sweep"
    t_sweep = 0.0
    if not args.records:
        t_sweep = epog("ablate", "ablation=offline", "ablation.scene_set=procthor", f"workers={args.workers}",
                       f"ablation.tasks=[{','.join(TASKS)}]", f"ablation.methods=[{','.join(METHODS)}]",
                       "--out", str(sweep), env={"EPOG_SCENES": str(sets)})
    recs: dict[tuple[str, str], dict[str, dict]] = defaultdict(dict)
    for f in (sweep / "records").glob("*.json"):
        r = json.loads(f.read_text())
        recs[(r["scene"], r["task"])][r["method"]] = r
    tasks = load_tasks()
    rows, good, feasible = [], 0, 0
    for scene_file in sorted((sets / "procthor").glob("house_*.json"), key=lambda p: int(p.stem.split("_")[-1])):
        sid = f"procthor/{scene_file.stem}"
        for t, missing in truth(scene_file, tasks).items():
            cells = {m: recs[(sid, t)].get(m) for m in METHODS}
            ok = holds(missing, cells)
            good += ok
            feasible += not missing
            rows.append([scene_file.stem, t, "feasible" if not missing else "lacks " + ", ".join(missing),
                         *(cell_text(cells[m]) for m in METHODS), "yes" if ok else "NO"])
    head = ["House", "Task", "Supports", *METHODS, "As it should be"]
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for r in rows:
        print("| " + " | ".join(r) + " |")
    print(f"\n{len(rows)} pairs ({feasible} feasible): {good} as they should be. "
          f"Import {t_import:.1f} s; sweep {t_sweep:.1f} s ({len(rows) * len(METHODS)} episodes, "
          f"workers={args.workers}).")


if __name__ == "__main__":
    main()
