"""A world built after another one closed takes over that world's PyBullet bodies (by what each is
made of) instead of making them again; it must answer every question exactly like a world built
from nothing: where each body is, which lids are on, every motion check, a simulated lift, and an
episode's whole record, whatever ran in the client before (another episode of the same house,
another house)."""

from __future__ import annotations

import pytest


import pybullet as p  # noqa: E402

from epog_cli.executor import bodies as B  # noqa: E402
from epog_cli.executor.inject import Obstacle  # noqa: E402
from epog_cli.planning.primitives import Action, parse_action  # noqa: E402
from epog_cli.scene.model import Box, Node  # noqa: E402
from epog_cli.scene.navigation import build_navmap  # noqa: E402
from test_executor import COUNTER, FRIDGE, PLATE, add_object, two_rooms, world  # noqa: E402

BOOK = "Book|x|1"
QUESTIONS = [Action("Pick", PLATE, COUNTER), Action("Pick", BOOK, PLATE), Action("Pick", "Bread|1|4", COUNTER),
             Action("Pick", "Apple|1|3", FRIDGE), Action("Open", FRIDGE)]


@pytest.fixture()
def house():
    s = two_rooms()
    add_object(s, BOOK, PLATE, (0.97, 3.6, 0.935), (0.25, 0.2, 0.03))  # falls when the plate is lifted
    return s, build_navmap(s)


def state(w) -> dict:
    """Return what the world's checks read: every body's pose and mass (by node), the lids (on or
    parked, where), robot and floor, and how many bodies the client holds."""
    cid = w.cid
    return {"bodies": {n: (B.pose(cid, b), p.getDynamicsInfo(b, -1, physicsClientId=cid)[0])
                       for n, b in w.bodies.items()},
            "lids": {c: B.pose(cid, b) for c, b in w.lids.items()},
            "parked": {c: B.pose(cid, b) for c, b in w.state.parked_lids.items()},
            "robot": B.pose(cid, w.robot), "floor": B.pose(cid, w.floor), "count": B.body_count(cid)}


def answers(w) -> list:
    """Return the motion checks of QUESTIONS, a trial's outcome and which bodies a lift of the
    plate drops, in ``w``."""
    out = [w.check(a) for a in QUESTIONS]
    res = w.trial([parse_action("Pick(Bread|1|4, CounterTop|1|0)"), parse_action("Place(Bread|1|4, Plate|1|2)")])
    out.append(res)
    from epog_cli.executor.check_lift import _lift
    fell = _lift(w, [w.bodies[PLATE]], {w.bodies[BOOK], w.bodies["Fork|1|5"]}, w.bodies[PLATE])
    out.append({w.node_at[b]: d > 0 for b, d in fell.items()})  # which fell (not how far: module doc)
    return out


def fresh(scene, nav, **kw):
    """Return (state, answers) of a world built in a new, empty client."""
    B.close_idle()
    with world(scene, nav, **kw) as w:
        return state(w), answers(w)


def made_bodies(monkeypatch) -> list:
    """Count PyBullet createMultiBody calls from now on (the returned list grows by one a call)."""
    calls = []
    real = p.createMultiBody
    monkeypatch.setattr(p, "createMultiBody", lambda *a, **k: calls.append(1) or real(*a, **k))
    return calls


def mess_up(w) -> None:
    """Move things, open the fridge, simulate lifts, run a trial: leave the world far from new."""
    for a in ["Pick(Bread|1|4, CounterTop|1|0)", "Place(Bread|1|4, ParkingArea|1)", "Open(Fridge|1|1)",
              "Pick(Book|x|1, Plate|1|2)", "Walk(room|2)"]:
        assert w.step(parse_action(a)).error is None
    w.check(Action("Place", BOOK, "DiningTable|2|0"))
    w.trial([parse_action("Place(Book|x|1, DiningTable|2|0)"), parse_action("Pick(Plate|1|2, CounterTop|1|0)")])


def test_a_reused_world_answers_like_a_fresh_one(house, monkeypatch):
    scene, nav = house
    want = fresh(scene, nav)
    with world(scene, nav) as w:
        assert w.check(Action("Pick", PLATE, COUNTER)).type == "unstable"  # a lift simulated here
        mess_up(w)
        cid = w.cid
    calls = made_bodies(monkeypatch)
    with world(scene, nav) as w:
        assert w.cid == cid and calls == []  # the closed world's client and every one of its bodies
        assert state(w) == want[0]
        assert answers(w) == want[1]
    B.close_idle()


def test_obstacles_the_new_world_lacks_go_and_those_it_has_are_made(house, monkeypatch):
    scene, nav = house
    box = Obstacle(Node("Box|inj|0", "Box", "object", 4, room="room|1", box=Box((1.9, 3.6, 0.96), (0.2, 0.2, 0.08)),
                        pickupable=True), COUNTER, "on", "collision", "Place(Fork|1|5, CounterTop|1|0)")
    want_plain, want_box = fresh(scene, nav), fresh(scene, nav, obstacles=[box])
    with world(scene, nav, obstacles=[box]) as w:
        mess_up(w)
    with world(scene, nav) as w:  # the obstacle's body is removed
        assert "Box|inj|0" not in w.bodies
        assert (state(w), answers(w)) == want_plain
    calls = made_bodies(monkeypatch)
    with world(scene, nav, obstacles=[box]) as w:  # and made again: only it
        assert len(calls) == 1
        assert (state(w), answers(w)) == want_box
    B.close_idle()


def test_another_house_starts_from_an_empty_client(house, monkeypatch):
    scene, nav = house
    want = fresh(scene, nav)
    other = two_rooms()
    for n in list(other.nodes()):
        if n.kind == "object":
            other.remove(n.id)
    with world(scene, nav) as w:
        mess_up(w)
    with world(other, build_navmap(other)) as w:  # shares only furniture: keeps it, the objects go
        assert not (set(w.bodies) & {PLATE, BOOK}) and state(w)["count"] == len(w.pool.spec_at)
    with world(scene, nav) as w:
        assert (state(w), answers(w)) == want
    B.close_idle()


@pytest.fixture(scope="module")
def cells():
    from epog_cli.commands.ablate import plan_ablation
    _, cells = plan_ablation(["llm=offline", "ablation.seeds=[0]", "ablation.methods=[epog,oracle]"])
    return cells


def _record(cell) -> dict:
    from epog_cli.bench.episode import run_cell
    rec = run_cell(cell)
    return {k: v for k, v in rec.items() if k not in ("wall_time_s", "planner_time_s")}


def test_an_episode_after_others_equals_it_run_alone(cells):
    """The oracle's episode of a house after the epog episode of the same house (its world takes
    over the bodies, lifts were simulated in them) and after another house's episode."""
    from epog_cli.bench import scene_cache
    first = cells[0]
    same = next(c for c in cells if (c.scene, c.task) == (first.scene, first.task) and c.method != first.method)
    other = next(c for c in cells if c.scene != first.scene)
    scene_cache._MEMORY.clear()
    B.close_idle()
    alone = _record(same)
    B.close_idle()
    _record(first)
    assert _record(same) == alone
    _record(other)
    assert _record(same) == alone
    B.close_idle()
