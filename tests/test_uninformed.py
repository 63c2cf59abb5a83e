"""``llm=uninformed`` (nearest unexplored room, then receptacle) and the bound rows
``epog_prior`` / ``epog_uninformed`` of the paper ablation."""

from __future__ import annotations

import pytest

from epog_cli.llm.predictor import OfflineLocationPredictor, UninformedLocationPredictor, make_agents
from epog_cli.llm.settings import LLMSettings, is_generative
from epog_cli.planning.interfaces import PlaceOption

ROOMS = [PlaceOption("room|1", "Kitchen"), PlaceOption("room|2", "Bathroom"), PlaceOption("room|3", "Bedroom")]
DIST = {("here", "room|1"): 9.0, ("here", "room|2"): 2.0, ("here", "room|3"): 5.0}


def test_nearest_unexplored_room_whatever_the_category():
    p = UninformedLocationPredictor()
    p.situate(lambda: "here", lambda a, b: DIST[(a, b)])
    # an Apple belongs in the Kitchen, but the uninformed predictor only knows distances
    assert p.predict_room("Apple", ROOMS, frozenset()).node == "room|2"
    assert p.predict_room("Apple", ROOMS, frozenset({"room|2"})).node == "room|3"
    assert p.predict_room("Apple", ROOMS, frozenset({"room|2", "room|3"})).node == "room|1"
    assert p.predict_room("Apple", ROOMS, frozenset({"room|1", "room|2", "room|3"})).node is None
    assert OfflineLocationPredictor().predict_room("Apple", ROOMS, frozenset()).node == "room|1"


def test_nearest_receptacle_and_ties_keep_the_offered_order():
    recs = [PlaceOption("Sink|1|0", "Sink"), PlaceOption("CounterTop|1|1", "CounterTop"),
            PlaceOption("Fridge|1|2", "Fridge")]
    d = {"Sink|1|0": 3.0, "CounterTop|1|1": 1.0, "Fridge|1|2": 1.0}
    p = UninformedLocationPredictor()
    p.situate(lambda: "here", lambda a, b: d[b])
    got = p.predict_receptacle("Apple", ROOMS[0], recs, frozenset())
    assert got.node == "CounterTop|1|1" and got.raw.startswith("uninformed: nearest unexplored")
    assert UninformedLocationPredictor().predict_receptacle("Apple", ROOMS[0], recs, frozenset()).node == "Sink|1|0"


def test_uninformed_backend_has_no_model_and_no_calls():
    assert not is_generative("uninformed") and not is_generative("offline") and is_generative("litellm")
    predictor, _, usage = make_agents(LLMSettings(backend="uninformed"))
    assert isinstance(predictor, UninformedLocationPredictor) and usage.calls == 0


def test_an_uninformed_episode_walks_more_than_the_prior_and_says_why():
    from epog_cli.bench.episode import run_episode
    from epog_cli.config import load_config, to_container

    def run(*extra):
        cfg = to_container(load_config("run", ["scene.id=paper/breakfast_00", "task=breakfast",
                                               "executor.inject_exceptions=false", *extra]))
        return run_episode(cfg)

    prior, blind = run(), run("method=epog_uninformed")
    assert blind["method"] == "epog_uninformed" and blind["llm_calls"] == 0
    assert all(p["raw"].startswith("uninformed:") for p in blind["predictions"])
    assert all(p["raw"].startswith("offline prior:") for p in prior["predictions"])
    assert prior["success"] and blind["success"]
    assert blind["travel_distance_m"] > prior["travel_distance_m"]


def test_a_bound_row_refuses_a_generative_predictor():
    from epog_cli.bench.episode import run_episode
    from epog_cli.config import load_config, to_container
    from epog_cli.errors import UserError

    cfg = to_container(load_config("run", ["method=epog_prior", "method.predictor=litellm"]))
    with pytest.raises(UserError, match="not a fixed predictor"):
        run_episode(cfg)
