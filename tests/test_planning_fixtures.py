"""Random small planning instances for the planning tests (scenes, goals, distance tables)."""

from __future__ import annotations

import math
import random

from epog_cli.planning.belief import Belief
from epog_cli.planning.edits import GoalEdge
from epog_cli.scene.model import Node, Scene


def random_instance(rng: random.Random, n_objects: int, metric: bool = True, p_closed: float = 0.3,
                    p_nested: float = 0.3, hold: bool = False):
    """Return (belief, goal edges, dist) for a random house: rooms, receptacles (some closed
    containers), objects (some nested on others), a goal over distinct objects."""
    s = Scene.empty("rand")
    rooms = [f"Room|{i}" for i in range(rng.randint(1, 3))]
    for r in rooms:
        s.add(Node(id=r, category="Kitchen", kind="room", level=1), None)
    recs = []
    for i in range(rng.randint(2, 5)):
        r = rng.choice(rooms)
        closed = rng.random() < p_closed
        rid = f"{'Fridge' if closed else 'CounterTop'}|{i}"
        s.add(Node(id=rid, category=rid.split("|")[0], kind="receptacle", level=2, room=r, supports=True,
                   container=closed, open=False if closed else None), r, "on")
        recs.append(rid)
    objs = []
    for i in range(n_objects):
        if objs and rng.random() < p_nested:
            parent = rng.choice(objs)
        else:
            parent = rng.choice(recs)
        pn = s.node(parent)
        oid = f"Obj|{i}"
        s.add(Node(id=oid, category=f"Cat{i}", kind="object", level=pn.level + 1, room=pn.room,
                   pickupable=True, supports=True), parent, "in" if pn.container else "on")
        objs.append(oid)
    goal = []
    movers = rng.sample(objs, k=rng.randint(1, n_objects))
    assigned: dict[str, str] = {}
    for x in movers:
        options = list(recs) + [o for o in objs if not _reaches(s, assigned, o, x)]
        assigned[x] = rng.choice(options)
    goal = tuple(GoalEdge(x, "in" if s.node(p).container else "on", p) for x, p in sorted(assigned.items()))
    places = rooms + recs
    pts = {p: (rng.uniform(0, 10), rng.uniform(0, 10)) for p in places}
    table = {}
    for a in places:
        for b in places:
            if metric:
                table[(a, b)] = math.dist(pts[a], pts[b])
            else:
                table[(a, b)] = 0.0 if a == b else rng.uniform(0.5, 10)
    start = rng.choice(rooms)
    holding = None
    if hold:
        free = [g.child for g in goal if s.node(g.parent).kind != "object"]
        if free:
            holding = free[0]
    b = Belief(scene=s, robot_place=start, holding=holding)
    return b, goal, (lambda a, c: table[(a, c)])


def _reaches(s: Scene, assigned: dict[str, str], start: str, target: str) -> bool:
    """Return whether ``start`` would end up in ``target``'s subtree: following final parents
    (the goal parent if assigned, else the current one) from ``start`` meets ``target``."""
    cur: str | None = start
    while cur is not None:
        if cur == target:
            return True
        cur = assigned.get(cur, s.parent(cur))
    return False
