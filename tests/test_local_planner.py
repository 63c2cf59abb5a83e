"""The local planner reasons on belief (DESIGN.md §6.6): repairs are tried in the robot's model world,
built from what it has seen, never in the true world; answers run as given in the true world, and a
failure there goes back to the planner.

* an object hidden in a closed container is absent from the model world: the search's repair passes
  there, fails in the true world, and the new exception is re-planned (and repaired);
* nothing reachable from what a repair planner is handed is the true world, and the true world is not
  stepped while a planner thinks;
* ``method.repair=llm`` executes the model's answer as given and feeds its failure back; ``llm_checked``
  rejects an answer in the model world without executing it; both are counted per exception.
"""

from __future__ import annotations

import gc
import types
from dataclasses import dataclass, field

import pytest

from schema_defaults import planner_config
from test_executor import APPLE, BREAD, BREAKFAST, COUNTER, FRIDGE, PLATE, add_object, two_rooms

from epog_cli.executor.config import ExecutorConfig
from epog_cli.executor.model import ModelWorlds, model_scene
from epog_cli.executor.world import World
from epog_cli.llm.predictor import make_agents
from epog_cli.llm.settings import LLMSettings
from epog_cli.planning import local
from epog_cli.planning.belief import initial_belief, initial_knowledge, update_belief
from epog_cli.planning.interfaces import RepairProposal
from epog_cli.planning.loop import EpisodeState
from epog_cli.planning.primitives import Action
from epog_cli.scene.navigation import build_navmap

BOOK = "Book|x|1"


class SpyModels(ModelWorlds):
    """ModelWorlds that remembers the node ids of every model world it built."""

    def __init__(self, nav, config) -> None:
        super().__init__(nav, config)
        self.scenes: list[set[str]] = []

    def _world_for(self, belief):
        w = super()._world_for(belief)
        if not self.scenes or self.scenes[-1] != set(w.scene.graph.nodes):
            self.scenes.append(set(w.scene.graph.nodes))
        return w


def _episode(w: World, nav, models=None) -> EpisodeState:
    b = initial_belief(initial_knowledge(w.scene), BREAKFAST, w.robot_place)
    return EpisodeState(w, BREAKFAST, planner_config(), update_belief(b, w.observe(), BREAKFAST).belief,
                        dist=nav.distance, model=(models or ModelWorlds(nav, w.cfg)).checker)


def test_model_scene_holds_what_was_seen_where_it_was_seen_and_nothing_else():
    s = two_rooms()
    nav = build_navmap(s)
    with World(s, nav, start_room="room|1") as w:
        st = _episode(w, nav)
        m = model_scene(st.belief)
        assert BREAD in m and m.node(BREAD).box == w.scene.node(BREAD).box  # seen: at its observed pose
        assert APPLE not in m  # in the closed fridge: never seen
        assert all(not n.id.startswith("?") for n in m.nodes())  # no placeholder of a predicted object
        assert st.belief.scene is not w.scene and m is not w.scene


def test_a_hidden_object_is_absent_from_the_model_so_the_repair_fails_in_the_world_and_is_replanned():
    """A book lies on the apple inside the closed fridge. The search's repair of the inaccessible
    Pick (open, then pick) passes in the model world, which has no book; in the true world the Pick
    then raises ``unstable`` (the book), which goes back to the planner: now the book is seen, the
    model has it, and the repair moves it first."""
    s = two_rooms()
    add_object(s, BOOK, APPLE, (3.6, 0.5, 0.166), (0.2, 0.15, 0.03))  # its centre of mass off the apple
    nav = build_navmap(s)
    _, search, _ = make_agents(LLMSettings(backend="offline"), "search")
    models = SpyModels(nav, ExecutorConfig())
    with World(s, nav, start_room="room|1") as w:
        st = _episode(w, nav, models)
        res = st.execute(Action("Pick", APPLE, FRIDGE))
        assert res.exception.type == "inaccessible"
        assert local.resolve(st, res.exception, search, max_depth=3, asks=3) is None
        first, second = st.exceptions
        assert first["type"] == "inaccessible" and first["resolved"] and first["attempts"] == 1
        assert second["type"] == "unstable" and second["objects"] == [BOOK] and second["resolved"]
        assert second["during"] == 0 and first["during"] is None  # raised by the repair of the first
        assert BOOK not in models.scenes[0] and BOOK in models.scenes[-1]
        assert st.actions == ["Open(Fridge|1|1)", f"Pick({BOOK}, {APPLE})", f"Place({BOOK}, ParkingArea|1)",
                              f"Pick({APPLE}, {FRIDGE})"]
        assert w.holding == APPLE


def _reachable(roots, limit: int = 300_000) -> list:
    """Return the objects reachable from ``roots`` by references, not following modules, classes or
    a function's globals (a function reaches what its closure and defaults hold)."""
    seen, out, todo = set(), [], list(roots)
    while todo and len(out) < limit:
        o = todo.pop()
        if id(o) in seen or isinstance(o, (types.ModuleType, type)):
            continue
        seen.add(id(o))
        out.append(o)
        if isinstance(o, types.FunctionType):
            todo += [c.cell_contents for c in (o.__closure__ or ()) if c.cell_contents is not None]
            todo += list(o.__defaults__ or ())
            continue
        todo += gc.get_referents(o)
    return out


@dataclass
class Watched:
    """Wraps a repair planner: on every ask, checks that the true world is out of its reach and is
    not stepped while it answers."""

    inner: object
    world: World
    asked: int = 0
    name: str = "search"

    def repair(self, exception, context):
        self.asked += 1
        steps = self.world.state.travel, list(self.world.state.path), self.world.state.holding
        got = self.inner.repair(exception, context)
        assert (self.world.state.travel, list(self.world.state.path), self.world.state.holding) == steps
        reach = {id(o) for o in _reachable([exception, context])}
        for truth in (self.world, self.world.state, self.world.scene, self.world.scene.graph):
            assert id(truth) not in reach, f"a repair planner can reach the true world's {type(truth).__name__}"
        return got


def test_no_repair_planner_can_reach_or_step_the_true_world():
    s = two_rooms()
    add_object(s, "Statue|x|1", PLATE, (0.8, 3.6, 1.0), (0.1, 0.1, 0.2))
    nav = build_navmap(s)
    _, search, _ = make_agents(LLMSettings(backend="offline"), "search")
    with World(s, nav, start_room="room|1") as w:
        st = _episode(w, nav)
        watched = Watched(search, w)
        assert st.execute(Action("Pick", BREAD, COUNTER)).ok
        res = st.execute(Action("Place", BREAD, PLATE))
        assert res.exception.type == "collision"
        assert local.resolve(st, res.exception, watched, max_depth=3, asks=3) is None
        assert watched.asked == 1 and w.scene.parent(BREAD) == PLATE
        assert id(w.scene) in {id(o) for o in _reachable([st])}  # the walk finds the world where it is


@dataclass
class Scripted:
    """A stand-in for the LLM repair planner: scripted answers; records the feedback each ask saw."""

    answers: list
    check_first: bool = False
    takes_feedback: bool = True
    name: str = "llm"
    shown: list = field(default_factory=list)

    def repair(self, exception, context):
        self.shown.append(context.findings)
        return self.answers.pop(0) if self.answers else RepairProposal((), failure="no_answer")


def _collision_episode(w: World, nav):
    st = _episode(w, nav)
    assert st.execute(Action("Pick", BREAD, COUNTER)).ok
    res = st.execute(Action("Place", BREAD, PLATE))
    assert res.exception.type == "collision"
    return st, res.exception


FIG5 = (Action("Place", BREAD, "ParkingArea|1"), Action("Pick", "Statue|x|1", PLATE),
        Action("Place", "Statue|x|1", "ParkingArea|1"), Action("Pick", BREAD, "ParkingArea|1"),
        Action("Place", BREAD, PLATE))
WRONG = (Action("Pick", "Statue|x|1", PLATE), Action("Place", BREAD, PLATE))  # the hand is full


@pytest.mark.parametrize("check_first", [False, True], ids=["llm", "llm_checked"])
def test_llm_answers_run_as_given_or_are_checked_in_the_model_and_failures_are_fed_back(check_first):
    s = two_rooms()
    add_object(s, "Statue|x|1", PLATE, (0.8, 3.6, 1.0), (0.1, 0.1, 0.2))
    nav = build_navmap(s)
    with World(s, nav, start_room="room|1") as w:
        st, exc = _collision_episode(w, nav)
        llm = Scripted([RepairProposal(WRONG), RepairProposal(FIG5)], check_first=check_first)
        travel_before = w.travel_distance_m
        assert local.resolve(st, exc, llm, max_depth=3, asks=3) is None
        e = st.exceptions[0]
        assert e["resolved"] and e["asks"] == 2 and len(llm.shown) == 2 and llm.shown[0] == ()
        assert len(llm.shown[1]) == 1 and "Pick(Statue|x|1" in llm.shown[1][0] and "not possible" in llm.shown[1][0]
        if check_first:  # rejected in the model world, never executed
            assert e["model_rejections"] == 1 and e["attempts"] == 1 and e["failed_attempts"] == 0
            assert "model of the world" in llm.shown[1][0]
        else:  # executed as given: the invalid Pick is an executed, failed attempt
            assert e["model_rejections"] == 0 and e["attempts"] == 2 and e["failed_attempts"] == 1
            assert "was executed" in llm.shown[1][0]
        assert e["feedback"] == [llm.shown[1][0]]
        assert w.scene.parent(BREAD) == PLATE and w.travel_distance_m >= travel_before


def test_asks_are_bounded_and_only_a_planner_that_takes_feedback_is_asked_again():
    s = two_rooms()
    add_object(s, "Statue|x|1", PLATE, (0.8, 3.6, 1.0), (0.1, 0.1, 0.2))
    nav = build_navmap(s)
    with World(s, nav, start_room="room|1") as w:
        st, exc = _collision_episode(w, nav)
        stubborn = Scripted([RepairProposal(WRONG)] * 5)
        assert local.resolve(st, exc, stubborn, max_depth=3, asks=2) == "unresolved_exception"
        assert st.exceptions[0]["asks"] == 2 and len(stubborn.answers) == 3
        mute = Scripted([RepairProposal((), failure="unparseable")] * 3, takes_feedback=False, name="rules")
        assert local.resolve(st, exc, mute, max_depth=3, asks=3) == "unresolved_exception"
        assert st.exceptions[1]["asks"] == 1  # the same answer would come again: not re-asked
        talky = Scripted([RepairProposal((), failure="unparseable"), RepairProposal(FIG5)])
        assert local.resolve(st, exc, talky, max_depth=3, asks=3) is None
        assert st.exceptions[2]["asks"] == 2 and "could not be used (unparseable)" in talky.shown[1][0]


def test_the_real_llm_repair_planner_runs_its_answer_as_given_and_is_told_why_it_failed():
    """``method.repair=llm`` end to end through the LLM layer (a scripted provider stands in for the
    model): the first answer picks the statue with a full hand and is executed, fails, and the second
    prompt carries that failure; no two asks of the episode send the same messages."""
    from llm_doubles import ScriptedBackend

    from epog_cli.llm.client import LLMClient
    from epog_cli.llm.predictor import LLMRepairPlanner

    s = two_rooms()
    add_object(s, "Statue|x|1", PLATE, (0.8, 3.6, 1.0), (0.1, 0.1, 0.2))
    nav = build_navmap(s)
    answers = ["[Pick(Statue|x|1, Plate|1|2), Place(Bread|1|4, Plate|1|2)]",
               "[" + ", ".join(map(str, FIG5)) + "]"]
    backend = ScriptedBackend(answers)
    client = LLMClient(LLMSettings(backend="litellm", model="openai/gpt-4o-mini"), backend=backend, check=False)
    llm = LLMRepairPlanner(client, structured=False)
    with World(s, nav, start_room="room|1") as w:
        st, exc = _collision_episode(w, nav)
        assert local.resolve(st, exc, llm, max_depth=3, asks=3) is None
        e = st.exceptions[0]
        assert (e["planner"], e["repaired_by"], e["asks"], e["attempts"], e["failed_attempts"]) == \
            ("llm", "llm", 2, 2, 1)
        sent = [tuple((m["role"], m["content"]) for m in r.messages) for r in backend.requests]
        assert len(sent) == 2 and len(set(sent)) == 2
        assert "was executed" in sent[1][-1][1] and "Pick(Statue|x|1" in sent[1][-1][1]
        assert w.scene.parent(BREAD) == PLATE
