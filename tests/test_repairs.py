"""A repaired exception of every type: the real PyBullet world raises it from geometry, EPoG's
local planner (offline: the rule set behind the LLM layer's offline backend) repairs it, and the
failed action then succeeds."""

from __future__ import annotations

import pytest

from epog_cli.llm.predictor import make_agents
from epog_cli.llm.settings import LLMSettings
from epog_cli.planning import local
from epog_cli.planning.belief import initial_belief, initial_knowledge, update_belief
from schema_defaults import planner_config

from epog_cli.planning.loop import EpisodeState
from epog_cli.planning.primitives import Action
from epog_cli.executor.model import ModelWorlds
from epog_cli.executor.world import World
from epog_cli.scene.navigation import build_navmap

from test_executor import APPLE, BREAD, BREAKFAST, COUNTER, FRIDGE, PLATE, _screens, add_object, two_rooms


BOOK_ON_RIM = ((0.97, 3.6, 0.935), (0.25, 0.2, 0.03))  # centre of mass beyond the plate's rim


def scenario(kind: str):
    """Return (scene, actions to do first, the action that must fail) for exception ``kind``."""
    s = two_rooms()
    if kind == "inaccessible":
        return s, [], Action("Pick", APPLE, FRIDGE)
    if kind == "blocked":
        add_object(s, "Statue|x|1", COUNTER, (1.5, 3.365, 1.005), (0.27, 0.13, 0.21))
        _screens(s)  # every other approach pose's view is cut off: only the statue is in the way
        return s, [], Action("Pick", BREAD, COUNTER)
    if kind == "collision":
        add_object(s, "Box|x|1", PLATE, (0.8, 3.6, 1.08), (0.44, 0.5, 0.32))
        return s, [Action("Pick", BREAD, COUNTER)], Action("Place", BREAD, PLATE)
    add_object(s, "Book|x|1", PLATE, *BOOK_ON_RIM)
    return s, [], Action("Pick", PLATE, COUNTER)


@pytest.mark.parametrize("repair", ["rules", "search"])
@pytest.mark.parametrize("kind", ["inaccessible", "blocked", "collision", "unstable"])
def test_local_planner_repairs_each_exception_type(kind, repair):
    scene, before, failing = scenario(kind)
    _, repairer, _ = make_agents(LLMSettings(backend="offline"), repair)
    nav = build_navmap(scene)
    with World(scene, nav, start_room="room|1") as w:
        b = initial_belief(initial_knowledge(w.scene), BREAKFAST, w.robot_place)
        st = EpisodeState(w, BREAKFAST, planner_config(), update_belief(b, w.observe(), BREAKFAST).belief,
                          dist=nav.distance, model=ModelWorlds(nav, w.cfg).checker)
        for a in before:
            assert st.execute(a).ok
        res = st.execute(failing)
        assert res.exception is not None and res.exception.type == kind
        assert local.resolve(st, res.exception, repairer, max_depth=3) is None
        assert st.exceptions == [{**res.exception.to_dict(), "resolved": True, "planner": repair,
                                  "repaired_by": repair, "asks": 1, "attempts": 1, "failed_attempts": 0,
                                  "model_rejections": 0, "feedback": [], "during": None}]
        assert str(failing) in st.actions  # the failed action was retried and ran
        if failing.kind == "Pick":
            assert w.holding == failing.obj
        else:
            assert w.scene.parent(failing.obj) == failing.target


@pytest.mark.parametrize("repair", ["rules", "search"])
def test_local_planner_repairs_an_injected_blocking_shield(repair):
    """The injected shield (bodies on every side the bread is reached from) blocks the Pick from
    every pose; the local planner moves the body it names and the Pick then runs."""
    from test_inject_block import _shield

    scene = two_rooms()
    nav = build_navmap(scene)
    ob = _shield(scene, nav)
    assert ob.companions  # more than one body: a single one in front would be reached around
    _, repairer, _ = make_agents(LLMSettings(backend="offline"), repair)
    with World(scene, nav, start_room="room|1", obstacles=[ob]) as w:
        b = initial_belief(initial_knowledge(w.scene), BREAKFAST, w.robot_place)
        st = EpisodeState(w, BREAKFAST, planner_config(), update_belief(b, w.observe(), BREAKFAST).belief,
                          dist=nav.distance, model=ModelWorlds(nav, w.cfg).checker)
        pick = Action("Pick", BREAD, COUNTER)
        res = st.execute(pick)
        assert res.exception is not None and res.exception.type == "blocked"
        assert res.exception.objects == (ob.node.id,)
        assert local.resolve(st, res.exception, repairer, max_depth=3) is None
        assert st.exceptions[0]["resolved"] and st.exceptions[0]["repaired_by"] == repair
        assert w.holding == BREAD and w.scene.parent(ob.node.id) != COUNTER  # the named body was moved
        assert all(w.scene.parent(c.id) == COUNTER for c in ob.companions)  # the others stayed
