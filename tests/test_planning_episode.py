"""EPoG's global loop driving the real PyBullet executor on a real ProcTHOR house and on a
generated house: success from zero object knowledge, with injected exceptions repaired by the
rule set, and the planner's travel matching the executor's."""

from __future__ import annotations

import json
from pathlib import Path

import pytest


from epog_cli.executor.inject import plan_obstacles  # noqa: E402
from epog_cli.executor.world import World  # noqa: E402
from epog_cli.planning.belief import initial_knowledge  # noqa: E402
from epog_cli.planning.interfaces import Prediction  # noqa: E402
from epog_cli.planning.loop import run_epog  # noqa: E402
from schema_defaults import planner_config  # noqa: E402
from test_planning_world import judged  # noqa: E402
from epog_cli.planning.rules import RuleRepairer  # noqa: E402
from epog_cli.scene.navigation import build_navmap  # noqa: E402
from epog_cli.scene.tasks import Task, start_room  # noqa: E402

HOUSES = Path(__file__).resolve().parents[2] / "shared" / "data" / "procthor-houses"
TASKS = Path(__file__).resolve().parents[1] / "epog_cli" / "conf" / "task"


def load_task(name: str) -> Task:
    import yaml
    return Task.from_mapping(yaml.safe_load((TASKS / f"{name}.yaml").read_text()))


class RoomTypePredictor:
    """A test double: kitchen things in the Kitchen, the rest in the LivingRoom; receptacle
    answers left to the loop's deterministic fallback (ungroundable)."""

    def predict_room(self, category, rooms, excluded):
        want = "Kitchen" if category in ("Bread", "Plate", "Apple", "Fork", "Kettle", "Cup") else "LivingRoom"
        for r in rooms:
            if r.category == want:
                return Prediction(r.id, raw=want)
        return Prediction(None, raw=want, failure="ungrounded")

    def predict_receptacle(self, category, room, receptacles, excluded):
        return Prediction(None, raw="", failure="ungrounded")


@pytest.fixture(scope="module")
def house_11():
    from epog_cli.scene.procthor import house_to_scene
    f = HOUSES / "house_11.json"
    scene = house_to_scene(json.loads(f.read_text()), "procthor/house_11", str(f))
    return scene, build_navmap(scene)


def _episode(scene, nav, task, obstacles=(), config=None):
    with World(scene, nav, start_room=start_room(scene, task), obstacles=obstacles) as w:
        out = run_epog(w, initial_knowledge(w.scene), task, RoomTypePredictor(), RuleRepairer(),
                       nav.distance, config or planner_config())
        return judged(w, task, out), w.goal_reached(task), w.travel_distance_m, w.explored_nodes


def test_epog_solves_movie_snack_on_procthor_house_11(house_11):
    scene, nav = house_11
    task = load_task("movie_snack")
    out, reached, travel, en = _episode(scene, nav, task)
    assert out.success and reached and out.failure_reason is None
    assert abs(out.travel_m - travel) < 1e-6 and travel > 0
    assert any(a.startswith("Place(Bread") for a in out.actions)
    assert out.predictions and out.planner_time_s >= 0


def test_epog_repairs_injected_exceptions_on_procthor_house_11(house_11):
    scene, nav = house_11
    task = load_task("movie_snack")
    obs = plan_obstacles(scene, task, 0, nav=nav)
    out, reached, _, _ = _episode(scene, nav, task, obstacles=obs)
    assert out.success and reached
    assert out.exceptions and all(e["resolved"] for e in out.exceptions)
    assert {e["type"] for e in out.exceptions} <= {"collision", "blocked", "unstable", "inaccessible"}


def test_epog_on_a_generated_breakfast_house():
    from epog_cli.scene.generator import generate_task_houses
    task = load_task("breakfast")
    scene = generate_task_houses(task, 1, 3, "test")[0]
    nav = build_navmap(scene)
    out, reached, _, _ = _episode(scene, nav, task, obstacles=plan_obstacles(scene, task, 1, nav=nav))
    assert out.success and reached, (out.failure_reason, out.actions[-6:], out.exceptions)


def test_epog_with_the_offline_predictor_and_rule_repairs(house_11):
    from epog_cli.llm.predictor import OfflineLocationPredictor
    from epog_cli.planning.interfaces import Usage
    scene, nav = house_11
    task = load_task("movie_snack")
    obs = plan_obstacles(scene, task, 1, nav=nav)
    with World(scene, nav, start_room=start_room(scene, task), obstacles=obs) as w:
        out = run_epog(w, initial_knowledge(w.scene), task, OfflineLocationPredictor(Usage()), RuleRepairer(),
                       nav.distance, planner_config(search="dfs", max_expansions=5000))
        out = judged(w, task, out)
        assert out.success and w.goal_reached(task)
        assert all(p["failure"] is None for p in out.predictions)
