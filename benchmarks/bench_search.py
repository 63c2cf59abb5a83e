"""Ordering search: time and nodes expanded for ``exact`` vs ``dfs`` (uncapped and capped) as
the number of objects to move grows from 2 to 16 (uncapped dfs only while it stays feasible).

Instances: a 4-room house with 12 receptacles (two of them closed containers), ``n`` objects all
to be moved, about a third of them onto another moved object (nested carry, like fruit onto a
plate that goes to the table); travel distance = Euclidean between random place positions. The
same seeded instances are given to every search. Uncapped dfs is stopped at ``--dfs-limit``
expansions (then reported as infeasible). Times are CPU time of this process.

``--against REV`` (default: 8e39b43, the code before the lead-in assignment bound) also runs that
revision's ``exact`` (its ``planning/search/exact.py`` read with ``git show``, run on today's
compiled problems) on the same instances and prints both side by side: time, nodes expanded and
the optimal cost of every instance (they must be equal); ``--against none`` skips it (the old
search takes minutes from 14 objects on).

Run: ``.venv/bin/python benchmarks/bench_search.py [--sizes 12,14,16] [--against none]``.
"""

from __future__ import annotations

import argparse
import math
import random
import statistics
import subprocess
import time
import types
from pathlib import Path

from epog_cli.planning.belief import Belief
from epog_cli.planning.edits import GoalEdge
from epog_cli.planning.search import build_problem, dfs_search, exact_search
from epog_cli.scene.model import Node, Scene


def instance(rng: random.Random, n: int):
    """Return (belief, goal, dist) of a random house with ``n`` objects to move."""
    s = Scene.empty("bench")
    rooms = [f"Room|{i}" for i in range(4)]
    for r in rooms:
        s.add(Node(id=r, category="Room", kind="room", level=1), None)
    recs = []
    for i in range(12):
        room, closed = rooms[i % 4], i in (0, 5)
        rid = f"{'Fridge' if closed else 'Table'}|{i}"
        s.add(Node(id=rid, category=rid.split("|")[0], kind="receptacle", level=2, room=room, supports=True,
                   container=closed, open=False if closed else None), room)
        recs.append(rid)
    objs = [f"Obj|{i}" for i in range(n)]
    for o in objs:
        p = rng.choice(recs)
        s.add(Node(id=o, category="Obj", kind="object", level=3, room=s.node(p).room, pickupable=True,
                   supports=True), p, "in" if s.node(p).container else "on")
    carriers = objs[: max(1, n // 4)]
    goal = []
    for o in objs:
        if o not in carriers and rng.random() < 0.4:
            goal.append(GoalEdge(o, "on", rng.choice(carriers)))
        else:
            t = rng.choice([r for r in recs if r != s.parent(o) and not s.node(r).container])
            goal.append(GoalEdge(o, "on", t))
    pts = {p: (rng.uniform(0, 12), rng.uniform(0, 12)) for p in rooms + recs}
    return Belief(scene=s, robot_place=rooms[0]), tuple(goal), (lambda a, b: math.dist(pts[a], pts[b]))


def timed(fn):
    """Return (fn(), CPU seconds it took): CPU time, so other processes on the machine do not count."""
    t = time.process_time()
    r = fn()
    return r, time.process_time() - t


def old_exact(rev: str):
    """Return ``exact_search`` of revision ``rev`` (its exact.py from git, importing today's
    problem and result modules), or ``None`` for ``none``."""
    if rev == "none":
        return None
    path = "epog_cli/planning/search/exact.py"
    src = subprocess.run(["git", "show", f"{rev}:{path}"], cwd=Path(__file__).resolve().parent.parent,
                         check=True, capture_output=True, text=True).stdout
    mod = types.ModuleType(f"exact_{rev}")
    exec(compile(src, f"{rev}:{path}", "exec"), mod.__dict__)
    return mod.exact_search


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--instances", type=int, default=5)
    ap.add_argument("--sizes", default="2,4,6,7,8,10,12,14,16", help="numbers of objects, comma-separated")
    ap.add_argument("--cap", type=int, default=1000, help="expansion cap of the capped dfs")
    ap.add_argument("--dfs-limit", type=int, default=200_000, help="give up uncapped dfs after this many expansions")
    ap.add_argument("--against", default="8e39b43", help="a revision whose exact search to run beside (or none)")
    args = ap.parse_args()
    before = old_exact(args.against)
    print(f"{'n':>3} {'acts':>5} | {'exact ms':>9} {'exact exp':>10} | {'before ms':>9} {'before exp':>10} {'same':>4} | "
          f"{'dfs ms':>9} {'dfs exp':>10} | {'dfs@cap ms':>10} {'dfs@cap exp':>11} {'gap %':>6} {'opt':>4}")
    costs = []
    dfs_dead = False
    for n in [int(x) for x in args.sizes.split(",")]:
        rows = []
        for k in range(args.instances):
            b, goal, dist = instance(random.Random(args.seed * 1000 + n * 37 + k), n)
            p = build_problem(b, goal, dist)
            ex, t_ex = timed(lambda: exact_search(p))
            old, t_old = timed(lambda: before(p)) if before is not None else (None, float("nan"))
            if dfs_dead:
                full, t_full = None, float("nan")
            else:
                full, t_full = timed(lambda: dfs_search(p, max_expansions=args.dfs_limit))
                if full is not None and not full.optimal:
                    full = None
            cap, t_cap = timed(lambda: dfs_search(p, max_expansions=args.cap))
            rows.append((len(p.actions), t_ex, ex.expanded, t_full, full, t_cap, cap, ex.cost, t_old, old))
            if full is not None:
                assert abs(full.cost - ex.cost) < 1e-6, "uncapped dfs must match exact"
        acts = statistics.mean(r[0] for r in rows)
        feasible = all(r[4] is not None for r in rows)
        if not feasible:
            dfs_dead = True
        dfs_ms = f"{1000 * statistics.mean(r[3] for r in rows):9.1f}" if feasible else f"{'>limit':>9}"
        dfs_exp = f"{statistics.mean(r[4].expanded for r in rows):10.0f}" if feasible else f"{'>' + str(args.dfs_limit):>10}"
        gap = statistics.mean(100 * (r[6].cost - r[7]) / r[7] if r[7] else 0.0 for r in rows)
        opt = sum(abs(r[6].cost - r[7]) < 1e-6 for r in rows)
        if before is not None:
            same = sum(abs(r[9].cost - r[7]) < 1e-9 for r in rows)
            old_cols = (f"{1000 * statistics.mean(r[8] for r in rows):9.1f} "
                        f"{statistics.mean(r[9].expanded for r in rows):10.0f} {same:>2}/{len(rows)}")
            costs.append(f"{n:>3}: " + "  ".join(f"{r[7]:.9f}={r[9].cost:.9f}" if abs(r[9].cost - r[7]) < 1e-9
                                                else f"{r[7]:.9f}!={r[9].cost:.9f}" for r in rows))
        else:
            old_cols = f"{'-':>9} {'-':>10} {'-':>4}"
        print(f"{n:>3} {acts:5.1f} | {1000 * statistics.mean(r[1] for r in rows):9.1f} "
              f"{statistics.mean(r[2] for r in rows):10.0f} | {old_cols} | {dfs_ms} {dfs_exp} | "
              f"{1000 * statistics.mean(r[5] for r in rows):10.1f} {statistics.mean(r[6].expanded for r in rows):11.0f} "
              f"{gap:6.1f} {opt:>2}/{len(rows)}")
    print(f"(means over {args.instances} instances per row; dfs@cap = dfs with max_expansions={args.cap}; "
          f"gap = its travel above the optimum; opt = instances where it was optimal; before = exact at "
          f"{args.against}, same = instances where both found the same optimal cost)")
    if costs:
        print("optimal cost per instance, now=before:")
        print("\n".join(costs))


if __name__ == "__main__":
    main()
