"""Success is decided once, by the true world (``methods.base.judge``); the true scene reaches
only a method that declares it needs it (the oracle); the record is built once, with the cell's
identity."""

from __future__ import annotations

from dataclasses import dataclass

import pytest

from epog_cli.methods.base import judge
from epog_cli.planning.loop import EpisodeOutcome
from epog_cli.scene.tasks import GoalRelation, Task

TASK = Task("t", "T", (GoalRelation("Apple", "on", "Plate"),))


def outcome(reason):
    return EpisodeOutcome(failure_reason=reason, actions=(), exceptions=(), replans=0, predictions=(),
                          planner_time_s=0.0, travel_m=0.0, explored_nodes=0, steps=0, repairs=0)


@dataclass
class Referee:
    holds: bool
    asked: int = 0

    def goal_reached(self, task):
        self.asked += 1
        return self.holds


@pytest.mark.parametrize("holds, stopped, verdict", [
    (True, None, (True, None)),
    (True, "step_limit", (True, None)),        # the goal came to hold on the last step
    (False, None, (False, "goal_not_reached")),  # the method believed it was done
    (False, "replan_budget", (False, "replan_budget")),
])
def test_the_true_world_decides_success_once(holds, stopped, verdict):
    ref = Referee(holds)
    assert judge(outcome(stopped), ref, TASK) == verdict
    assert ref.asked == 1


def test_only_a_method_that_needs_it_gets_the_true_scene(monkeypatch):
    from epog_cli import methods
    from epog_cli.bench.cells import cell_from_config, cell_id
    from epog_cli.bench.episode import run_episode
    from epog_cli.bench.records import validate_record
    from epog_cli.config import load_config, to_container

    seen = []

    class Spy:
        needs_generative_model = False
        needs_true_scene = False

        def run(self, ctx):
            seen.append(ctx.true_scene)
            return outcome(None)

    class TrueSpy(Spy):
        needs_true_scene = True

    cfg = to_container(load_config("run"))
    for cls in (Spy, TrueSpy):
        monkeypatch.setattr(methods.METHODS, "get", lambda name, cls=cls: cls)
        rec = run_episode(cfg)
        assert (rec["success"], rec["failure_reason"], rec["actions"]) == (False, "goal_not_reached", [])
        # the record is built once, its identity the cell's (as `epog run` and a sweep name it)
        cell = cell_from_config(cfg)
        assert rec["cell_id"] == cell_id(cell) and validate_record(rec, expected_id=cell_id(cell))
        assert (rec["scene"], rec["task"], rec["method"], rec["llm"], rec["seed"]) == \
            (cell.scene, cell.task, cell.method, cell.llm, cell.seed)
    assert seen[0] is None
    assert seen[1] is not None and {n.category for n in seen[1].objects()} >= {"Apple", "Bread", "Fork", "Plate"}
