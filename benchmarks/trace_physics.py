"""Every geometric check of the offline paper sweep, written down, to show a speed-up changed no outcome.

Runs the sweep's cells serially in this process (cold scene cache, as ``bench_episode_profile``)
and records, in call order, what every motion check returned (``checks.motion``: the exception and
the chosen Place pose; ``check_place.place_pose``), what every simulated lift measured
(``check_lift._simulate_lift``: per free body, by node id, the distance it fell behind — exact floats)
and each record without timings. Two trees' traces are then compared line by line:

    PYTHONPATH=TREE_A python benchmarks/trace_physics.py --out a.jsonl [OVERRIDES]
    PYTHONPATH=TREE_B python benchmarks/trace_physics.py --out b.jsonl [OVERRIDES]
    python benchmarks/trace_physics.py --compare a.jsonl b.jsonl

``--compare`` prints how many lines agree and the first outcome that differs (exit status 1); a
simulated lift whose bodies fell the same way but by a different distance is reported, not an error.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile

SKIP = ("wall_time_s", "planner_time_s", "cell_id", "versions", "git_commit", "config")


def _exc(e) -> dict | None:
    return None if e is None else {"type": e.type, "action": str(e.action), "objects": list(e.objects)}


def trace(out: str, overrides: list[str]) -> None:
    """Run the sweep with the checks wrapped; write one JSON line per check and per record."""
    import epog_cli.bench.episode as episode
    import epog_cli.executor.check_lift as check_lift
    import epog_cli.executor.check_place as check_place
    import epog_cli.executor.checks as checks
    from epog_cli.commands.ablate import plan_ablation

    lines: list[str] = []
    motion, place_pose, lift = checks.motion, check_place.place_pose, check_lift._simulate_lift

    def t_motion(w, a):
        exc, plan = motion(w, a)
        lines.append(json.dumps({"motion": str(a), "exc": _exc(exc), "plan": plan}, sort_keys=True))
        return exc, plan

    def t_place(w, a):
        plan, exc = place_pose(w, a)
        lines.append(json.dumps({"place_pose": str(a), "exc": _exc(exc), "plan": plan}, sort_keys=True))
        return plan, exc

    def t_lift(w, carried, free, anchor):
        moved = lift(w, carried, free, anchor)
        lines.append(json.dumps({"lift": sorted((w.node_at[b], repr(d)) for b, d in moved.items())}))
        return moved

    checks.motion, check_place.place_pose, check_lift._simulate_lift = t_motion, t_place, t_lift
    _, cells = plan_ablation(["llm=offline", "ablation.seeds=[0]", "ablation.methods=[explore_pog,epog,oracle]",
                              *overrides])
    cache = tempfile.mkdtemp(prefix="epog-trace-")
    for c in cells:
        lines.append(json.dumps({"cell": [c.scene, c.task, c.method, c.seed]}))
        rec = episode.run_cell(c, scene_cache=cache)
        lines.append(json.dumps({"record": {k: v for k, v in rec.items() if k not in SKIP}}, sort_keys=True))
    with open(out, "w") as f:
        f.write("\n".join(lines) + "\n")
    print(f"{len(cells)} episodes, {len(lines)} lines -> {out}")


def _fell(line: str) -> list | None:
    """Return a lift line's outcome (which free bodies fell), or None for other lines."""
    d = json.loads(line)
    return [(n, float(v) > 0) for n, v in d["lift"]] if "lift" in d else None


def compare(a: str, b: str) -> int:
    """Print how two traces agree; return 0 when every line is equal, or differs only in how far
    a fallen body fell (the same bodies fell), else 1."""
    la, lb = open(a).read().splitlines(), open(b).read().splitlines()
    same = sum(x == y for x, y in zip(la, lb))
    print(f"{same} of {max(len(la), len(lb))} lines equal ({len(la)} in {a}, {len(lb)} in {b})")
    drift, bad = 0.0, None
    for i, (x, y) in enumerate(zip(la, lb)):
        if x == y:
            continue
        fx, fy = _fell(x), _fell(y)
        if fx is not None and fx == fy:
            dx, dy = json.loads(x)["lift"], json.loads(y)["lift"]
            drift = max(drift, *(abs(float(u[1]) - float(v[1])) for u, v in zip(dx, dy)))
            continue
        bad = i
        break
    lifts = sum(1 for x in la if x.startswith('{"lift"'))
    drifted = sum(1 for x, y in zip(la[:bad], lb[:bad]) if x != y)
    print(f"simulated lifts: {lifts}; differing only in fall distance: {drifted} (at most {drift:.2e} m)")
    if bad is not None:
        cell = next((json.loads(la[j])["cell"] for j in range(bad, -1, -1) if la[j].startswith('{"cell"')), None)
        print(f"first difference in an outcome at line {bad + 1} (cell {cell}):\n  {la[bad][:600]}\n  {lb[bad][:600]}")
        return 1
    if len(la) != len(lb):
        print("the traces have different lengths")
        return 1
    print("every check and every record agrees")
    return 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out")
    ap.add_argument("--compare", nargs=2, metavar=("A", "B"))
    args, overrides = ap.parse_known_args()
    if args.compare:
        return compare(*args.compare)
    if not args.out:
        ap.error("give --out FILE or --compare A B")
    trace(args.out, overrides)
    return 0


if __name__ == "__main__":
    sys.exit(main())
