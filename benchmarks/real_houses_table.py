"""The per-house table on the shared real ProcTHOR houses: every house × task × seed × method, with what
the house supports (``epog_cli.scene.feasibility``) beside what each method did.

A feasible pair should succeed for every method; when a method fails it must fail for a reason that is
true. What this script can check of a failure's truth, from the record and the true scene alone:

* ``object_not_found`` on a feasible pair is false when a usable instance of every named category exists
  (and always false when it names nothing);
* ``unresolved_exception`` / ``repair_budget`` must show an exception the record leaves unresolved
  (or the budget spent);
* every other reason is printed for a reader to judge.

An infeasible pair must fail ``object_not_found`` naming the categories with no usable instance: the
oracle exactly those, the others every one of them too once they have walked (searched: the "every
missing category named" rule, DESIGN.md §5), or a non-empty subset when they stop before any step
(absent furniture); or stop ``unresolved_exception`` on an exception left unresolved, before they
could know.

Run: ``.venv/bin/python benchmarks/real_houses_table.py [--set NAME=DIR ...] [--seeds 0,1,2,3]
[--methods epog,epog_uninformed,explore_pog,oracle] [--out DIR] [--workers N]`` (imports the houses,
runs ``epog ablate ablation=offline`` on them, prints Markdown). ``--records DIR`` reads an existing
sweep (with the imported sets beside it under ``DIR/../sets``) instead of running one.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from collections import Counter, defaultdict
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared" / "data"
TASKS = ("breakfast", "bedroom_work", "movie_snack", "tea_relax", "bath")
METHODS = ("epog", "epog_uninformed", "explore_pog", "oracle")
SETS = {"procthor": SHARED / "procthor-houses", "procthor10k": SHARED / "procthor10k-houses",
        "generated": SHARED / "procthor-generated-houses"}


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


def verdict(missing: tuple[str, ...], rec: dict | None, method: str) -> str:
    """Return ``ok`` (as it should be), ``FALSE: ...`` (a reason shown untrue) or ``judge: ...``."""
    if rec is None:
        return "FALSE: missing record"
    reason, named = rec["failure_reason"], set(rec.get("missing_categories") or [])
    if not missing:
        if rec["success"]:
            return "ok"
        if reason == "object_not_found":
            return f"FALSE: object_not_found {sorted(named)} on a feasible pair"
        if reason == "unresolved_exception":
            open_ = [e for e in rec.get("exceptions", []) if not e.get("resolved")]
            return "ok" if open_ else "FALSE: unresolved_exception with every exception resolved"
        if reason == "repair_budget":
            return "ok"
        return f"judge: {reason}"
    if rec["success"]:
        return f"FALSE: success (lacks {', '.join(missing)})"
    if reason != "object_not_found":
        open_ = [e for e in rec.get("exceptions", []) if not e.get("resolved")]
        if reason == "unresolved_exception" and open_:
            return "ok"  # it stopped on an exception it could not repair, before it could know
        return f"FALSE: {reason} {sorted(named)} (lacks {', '.join(missing)})"
    if not named or not named <= set(missing):
        return f"FALSE: names {sorted(named)} (lacks {', '.join(missing)})"
    walked = rec.get("travel_distance_m", 0.0) > 0
    if named != set(missing) and (method == "oracle" or walked):
        return f"FALSE: names {sorted(named)} of {sorted(missing)}" + (" after walking" if walked else "")
    return "ok"


def cell_text(rec: dict | None) -> str:
    """Return a method's cell: ``ok 12.3 m`` or the failure reason with the named categories."""
    if rec is None:
        return "(missing)"
    if rec["success"]:
        return f"ok {rec['travel_distance_m']:.1f} m"
    named = rec.get("missing_categories") or []
    extra = f" [{', '.join(named)}]" if named else ""
    return f"{rec['failure_reason']}{extra}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--set", action="append", default=None, help="NAME=DIR (default: the three shared sets)")
    ap.add_argument("--seeds", default="0,1,2,3")
    ap.add_argument("--methods", default=",".join(METHODS))
    ap.add_argument("--out", default="/tmp/epog_real_houses")
    ap.add_argument("--records", default=None, help="read this sweep directory instead of running one")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--all-rows", action="store_true", help="print every row, not only those with a failure")
    args = ap.parse_args()
    sets = dict(s.split("=", 1) for s in args.set) if args.set else {k: str(v) for k, v in SETS.items()}
    methods = args.methods.split(",")
    seeds = [int(s) for s in args.seeds.split(",")]
    out = Path(args.out)
    set_root = out / "sets"
    t_import = 0.0
    houses = {name: sorted(Path(d).glob("*.json")) for name, d in sets.items()}
    if not args.records:  # one set of every house (a sweep runs one set); the file stems are distinct
        t_import = epog("scenes", "import", *(str(h) for hs in houses.values() for h in hs),
                        "--out", str(set_root / "real"), "--skip-invalid")
    sweep = Path(args.records) if args.records else out / "sweep"
    if args.records:
        set_root = sweep.parent / "sets"
    t_sweep = 0.0
    if not args.records:
        t_sweep = epog("ablate", "ablation=offline", f"workers={args.workers}", "ablation.scene_set=real",
                       f"ablation.tasks=[{','.join(TASKS)}]", f"ablation.methods=[{','.join(methods)}]",
                       f"ablation.seeds=[{','.join(map(str, seeds))}]", "--out", str(sweep),
                       env={"EPOG_SCENES": str(set_root)})
    recs: dict[tuple[str, str, int], dict[str, dict]] = defaultdict(dict)
    for f in (sweep / "records").glob("*.json"):
        r = json.loads(f.read_text())
        recs[(r["scene"], r["task"], r["seed"])][r["method"]] = r
    tasks = load_tasks()
    rows, counts, reasons = [], Counter(), Counter()
    for files in houses.values():
        for scene_file in sorted(set_root / "real" / f"{h.stem}.json" for h in files):
            if not scene_file.is_file():
                continue  # not imported (--skip-invalid)
            sid = f"real/{scene_file.stem}"
            for t, missing in truth(scene_file, tasks).items():
                for seed in seeds:
                    cells = {m: recs[(sid, t, seed)].get(m) for m in methods}
                    verdicts = {m: verdict(missing, cells[m], m) for m in methods}
                    kind = "feasible" if not missing else "infeasible"
                    for m in methods:
                        counts[(kind, "episodes")] += 1
                        counts[(kind, "success")] += bool(cells[m] and cells[m]["success"])
                        counts[(kind, "true")] += verdicts[m] == "ok"
                        counts[(kind, "false")] += verdicts[m].startswith("FALSE")
                        if cells[m] and not cells[m]["success"] and not missing:
                            reasons[(m, cells[m]["failure_reason"])] += 1
                    if args.all_rows or any(v != "ok" for v in verdicts.values()) or any(
                            c and not c["success"] for c in cells.values()) and not missing:
                        inj = next((c.get("injected") for c in cells.values() if c), [])
                        rows.append([sid, t, str(seed), "feasible" if not missing else "lacks " + ", ".join(missing),
                                     ", ".join(inj or []) or "-",
                                     *(cell_text(cells[m]) + ("" if verdicts[m] == "ok" else f" — {verdicts[m]}")
                                       for m in methods)])
    head = ["House", "Task", "Seed", "Supports", "Injected", *methods]
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for r in rows:
        print("| " + " | ".join(r) + " |")
    for kind in ("feasible", "infeasible"):
        n = counts[(kind, "episodes")]
        print(f"\n{kind}: {n} episodes, {counts[(kind, 'success')]} succeeded, {counts[(kind, 'true')]} as they "
              f"should be, {counts[(kind, 'false')]} with a reason shown false.")
    if reasons:
        print("failures on feasible pairs: " + ", ".join(f"{m} {r}: {n}" for (m, r), n in sorted(reasons.items())))
    print(f"import {t_import:.1f} s; sweep {t_sweep:.1f} s (workers={args.workers}).")


if __name__ == "__main__":
    main()
