"""The search local planner (``method.repair=search``): trials in a PyBullet world leave it exactly as
it was; the search returns the cheapest sequence its checker (the model world) accepts and widens
its vocabulary from what the trials meet. (The local planner's asks, execution as given and the model
world: tests/test_local_planner.py.)"""

from __future__ import annotations

import sys
from pathlib import Path

import pybullet as p

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_executor import APPLE, BREAD, COUNTER, FRIDGE, PLATE, add_object, two_rooms  # noqa: E402

from epog_cli.executor.world import World  # noqa: E402
from epog_cli.planning.belief import Belief  # noqa: E402
from epog_cli.planning.interfaces import RepairContext, TrialResult  # noqa: E402
from epog_cli.planning.primitives import Action, MotionException  # noqa: E402
from epog_cli.planning.repair_search import SearchRepairer, candidates  # noqa: E402
from epog_cli.scene.navigation import build_navmap  # noqa: E402


def _poses(w):
    return {nid: p.getBasePositionAndOrientation(b, physicsClientId=w.cid) for nid, b in w.bodies.items()}


def test_a_trial_leaves_the_world_exactly_as_it_was():
    s = two_rooms()
    with World(s, build_navmap(s), start_room="room|2") as w:
        before = (_poses(w), dict(w.lids), w.robot_place, w.holding, w.travel_distance_m, w.explored, w.path)
        scene = w.scene
        seq = [Action("Open", FRIDGE), Action("Pick", APPLE, FRIDGE), Action("Place", APPLE, PLATE),
               Action("Close", FRIDGE)]
        t = w.trial(seq)
        assert t.ok and t.failed_at is None and t.travel_m > 0
        assert (_poses(w), dict(w.lids), w.robot_place, w.holding, w.travel_distance_m, w.explored, w.path) == before
        assert w.scene is scene and w.scene.parent(APPLE) == FRIDGE and w.scene.node(FRIDGE).open is False
        # the fridge is still really closed: picking the apple raises inaccessible, as before the trial
        assert w.step(Action("Pick", APPLE, FRIDGE)).exception.type == "inaccessible"
        bad = w.trial([Action("Pick", BREAD, COUNTER), Action("Pick", PLATE, COUNTER)])
        assert not bad.ok and bad.failed_at == 1 and "not possible" in bad.finding
        assert w.holding is None and w.scene.parent(BREAD) == COUNTER
        # the real run then does exactly what the trial said
        assert w.trial([Action("Open", FRIDGE), Action("Pick", APPLE, FRIDGE)]).ok
        assert w.step(Action("Open", FRIDGE)).ok and w.step(Action("Pick", APPLE, FRIDGE)).ok


def _ctx(belief, checker, holding=None, parking="ParkingArea|1"):
    return RepairContext(holding=holding, parking=parking, robot_place="CounterTop|1|0", belief=belief,
                         dist=lambda a, b: 0.0 if a == b else 1.0, checker=checker)


def _belief_with_obstacle():
    s = two_rooms()
    add_object(s, "Statue|x|1", PLATE, (0.8, 3.6, 1.0), (0.1, 0.1, 0.2))
    from epog_cli.scene.model import Node
    s.add(Node("ParkingArea|1", "ParkingArea", "receptacle", 2, room="room|1", supports=True), parent="room|1")
    return Belief(scene=s, robot_place=COUNTER, holding=BREAD)


def test_candidates_end_with_the_failed_action_and_fig5_is_among_the_cheapest():
    b = _belief_with_obstacle()
    exc = MotionException("collision", Action("Place", BREAD, PLATE), ("Statue|x|1",))
    cands = candidates(exc, _ctx(b, None, holding=BREAD), b)
    assert cands and all(c.actions[-1] == exc.action for c in cands)
    assert all(c.actions.count(exc.action) == 1 for c in cands)
    fig5 = (Action("Place", BREAD, "ParkingArea|1"), Action("Pick", "Statue|x|1", PLATE),
            Action("Place", "Statue|x|1", "ParkingArea|1"), Action("Pick", BREAD, "ParkingArea|1"), exc.action)
    assert fig5 in [c.actions for c in cands]
    assert cands == sorted(cands, key=lambda c: c.key())


def test_search_runs_the_cheapest_sequence_the_checker_accepts():
    b = _belief_with_obstacle()
    exc = MotionException("collision", Action("Place", BREAD, PLATE), ("Statue|x|1",))
    ranked = candidates(exc, _ctx(b, None, holding=BREAD), b)
    tried = []

    def checker(actions):  # reject the first two candidates
        tried.append(tuple(actions))
        ok = len(tried) > 2
        return TrialResult(ok, None if ok else 0, "" if ok else "it still collides")

    got = SearchRepairer().repair(exc, _ctx(b, checker, holding=BREAD))
    assert got.failure is None and got.actions == ranked[2].actions and tried == [c.actions for c in ranked[:3]]
    never = SearchRepairer(max_checks=4).repair(exc, _ctx(b, lambda a: TrialResult(False, 0, "no"), holding=BREAD))
    assert never.failure == "no_clearing_sequence" and "checked 4 in the model world" in never.raw
    assert SearchRepairer().repair(exc, _ctx(b, None, holding=BREAD)).failure == "no_checker"


def test_acting_on_the_container_in_the_hand_happens_where_the_robot_is():
    from epog_cli.scene.model import Box, Node

    s = two_rooms()
    s.add(Node("Box|x|1", "Box", "object", 3, room="room|1", box=Box((1.9, 3.3, 0.95), (0.2, 0.2, 0.1)),
               pickupable=True, container=True, open=False), parent=COUNTER)
    with World(s, build_navmap(s), start_room="room|1") as w:
        assert w.step(Action("Pick", "Box|x|1", COUNTER)).ok
        assert w.action_place(Action("Open", "Box|x|1")) == w.robot_place
        assert w.trial([Action("Open", "Box|x|1")]).failed_at in (None, 0)  # an answer, not a crash


def test_a_trial_that_meets_another_obstacle_widens_the_next_round():
    """The statue to move has a vase on it (the trials say so): the next round also moves the vase."""
    b = _belief_with_obstacle()
    add_object(b.scene, "Vase|x|2", "Statue|x|1", (0.8, 3.6, 1.15), (0.05, 0.05, 0.1))
    exc = MotionException("collision", Action("Place", BREAD, PLATE), ("Statue|x|1",))
    vase_first = Action("Pick", "Vase|x|2", "Statue|x|1")

    def checker(actions):
        if vase_first in actions:
            return TrialResult(True)
        return TrialResult(False, 0, "lifting Statue|x|1 would make Vase|x|2 fall", objects=("Vase|x|2",))

    got = SearchRepairer(max_len=7, max_checks=200).repair(exc, _ctx(b, checker, holding=BREAD))
    assert got.failure is None and vase_first in got.actions and got.actions[-1] == exc.action
    once = SearchRepairer(max_len=7, max_checks=200, rounds=1).repair(exc, _ctx(b, checker, holding=BREAD))
    assert once.failure == "no_clearing_sequence"
