"""The LLM-only baselines on infeasible tasks end with the true reason, like EPoG: a furniture
category the initial graph lacks fails ``object_not_found`` before any step (and before any model
call); ``explore_llm`` fails on a small object its tour did not find before asking the model;
``llm`` keeps walking where the model says, and a limit reached after it searched every room is
``object_not_found`` naming the category (a limit with a room left unsearched stays a limit).
Whole episodes through litellm answered by its ``mock_response`` (no network)."""

from __future__ import annotations

import re

import pytest


import procthor10k_synth as synth  # noqa: E402
from test_llm_baselines import answers  # noqa: E402,F401  (the fixture)

from epog_cli.bench.episode import run_episode  # noqa: E402
from epog_cli.config import load_config, to_container  # noqa: E402
from epog_cli.scene.io import save_scene  # noqa: E402
from epog_cli.scene.procthor import checked_scene  # noqa: E402

ROOM = re.compile(r"^- ([A-Za-z0-9_|.\-]+): (?:Kitchen|LivingRoom|Bedroom|Bathroom)\b", re.M)


def _without(house: dict, prefix: str) -> dict:
    """Return ``house`` with every object (and child) whose id starts with ``prefix`` removed."""
    house["objects"] = [o for o in house["objects"] if not o["id"].startswith(prefix)]
    for o in house["objects"]:
        o["children"] = [c for c in o.get("children", []) if not c["id"].startswith(prefix)]
    return house


@pytest.fixture(scope="module")
def houses(tmp_path_factory):
    """Scene files: ``no_bread`` (the 4-room house without its Bread), ``no_sofa`` (without its
    Sofa and the RemoteControl on it)."""
    folder = tmp_path_factory.mktemp("llm_infeasible")
    out = {}
    for name, raw in (("no_bread", _without(synth.four_rooms(), "Bread|")),
                      ("no_sofa", _without(_without(synth.four_rooms(), "Sofa|"), "RemoteControl|"))):
        out[name] = save_scene(checked_scene(raw, f"synth/{name}", name), folder / f"{name}.json")
    return out


def _episode(tmp_path, scene, task, method, *extra):
    cfg = load_config("run", [f"scene.id={scene}", f"task={task}", f"method={method}", "llm=litellm",
                              "llm.model=openai/gpt-4o-mini", f"llm.cache={tmp_path / 'cache.sqlite'}",
                              "executor.inject_exceptions=false", *extra])
    return run_episode(to_container(cfg))


@pytest.mark.parametrize("method", ["llm", "explore_llm"])
def test_absent_furniture_fails_before_any_step_or_call(tmp_path, answers, houses, method):  # noqa: F811
    answers.policy = staticmethod(lambda text: "[]")
    rec = _episode(tmp_path, houses["no_sofa"], "movie_snack", method)
    assert (rec["success"], rec["failure_reason"]) == (False, "object_not_found")
    assert rec["missing_categories"] == ["Sofa"]
    assert rec["actions"] == [] and rec["travel_distance_m"] == 0 and rec["llm_calls"] == 0
    assert answers.prompts == []


def test_explore_llm_fails_on_an_object_its_tour_did_not_find_before_asking(tmp_path, answers, houses):  # noqa: F811
    answers.policy = staticmethod(lambda text: "[]")
    rec = _episode(tmp_path, houses["no_bread"], "breakfast", "explore_llm")
    assert (rec["success"], rec["failure_reason"], rec["missing_categories"]) == (False, "object_not_found", ["Bread"])
    assert rec["llm_calls"] == 0 and answers.prompts == []
    assert rec["actions"] and all(a.startswith(("Walk(", "Open(")) for a in rec["actions"])


def _walker(rooms_to_visit):
    """A model that walks to the first ``rooms_to_visit`` rooms of the prompt, over and over."""
    def policy(text):
        rooms = ROOM.findall(text)
        assert len(rooms) >= 4, text
        return "[" + ", ".join(f"Walk({r})" for r in rooms[:rooms_to_visit]) + "]"
    return staticmethod(policy)


def test_llm_limit_after_searching_every_room_is_object_not_found(tmp_path, answers, houses):  # noqa: F811
    answers.policy = _walker(4)
    rec = _episode(tmp_path, houses["no_bread"], "breakfast", "llm", "method.max_steps=12")
    assert (rec["success"], rec["failure_reason"], rec["missing_categories"]) == (False, "object_not_found", ["Bread"])
    assert len({a for a in rec["actions"] if a.startswith("Walk(room|")}) == 4  # it walked every room


def test_llm_limit_with_a_room_left_unsearched_stays_a_limit(tmp_path, answers, houses):  # noqa: F811
    answers.policy = _walker(2)
    rec = _episode(tmp_path, houses["no_bread"], "breakfast", "llm", "method.max_steps=8")
    assert (rec["success"], rec["failure_reason"], rec["missing_categories"]) == (False, "step_limit", [])


def test_explore_llm_on_a_goal_object_out_of_reach_ends_naming_it(tmp_path, answers):  # noqa: F811
    """house_13's only AlarmClock lies beyond the arm's reach on a Bed: after the tour covered the
    house, the model's attempts at it end ``object_not_found`` naming it, not ``attempt_limit``."""
    import json
    from pathlib import Path

    from epog_cli.scene.procthor import house_to_scene

    src = Path(__file__).resolve().parents[2] / "shared" / "data" / "procthor-houses" / "house_13.json"
    scene = save_scene(house_to_scene(json.loads(src.read_text()), "t/house_13", str(src)), tmp_path / "h13.json")
    answers.policy = staticmethod(lambda text: "[Pick(AlarmClock|4|3, Bed|4|0)]")
    rec = _episode(tmp_path, scene, "bedroom_work", "explore_llm", "method.max_failed_attempts=2",
                   'task.goals=[{child: AlarmClock, relation: "on", parent: Desk}]')
    assert (rec["success"], rec["failure_reason"], rec["missing_categories"]) == (False, "object_not_found",
                                                                                   ["AlarmClock"])
    assert rec["invalid_actions"][-1].endswith("AlarmClock|4|3 is out of reach from every side of Bed|4|0")
