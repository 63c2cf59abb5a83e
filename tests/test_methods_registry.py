"""Every method of the registry plays a whole episode on a real scene, and its plan replays: every
step it took (failed ones included: an injected exception fires on the action that meets it), run
again in a fresh world of the same cell, gives the same result and leaves the world as judged
(success, travel distance, the record's actions). A method added to ``METHODS`` is checked here too."""

from __future__ import annotations

import math

import pytest

from epog_cli.bench.episode import build_episode, run_episode
from epog_cli.config import load_config, to_container
from epog_cli.methods import METHODS


@pytest.fixture()
def mock_model(monkeypatch):
    """litellm answers every call with its own ``mock_response`` (no network)."""
    from epog_cli.llm import backends

    original = backends.LiteLLMBackend.completion_kwargs

    def with_mock(self, request):
        return {**original(self, request), "mock_response": "I would rather not say."}

    monkeypatch.setattr(backends.LiteLLMBackend, "completion_kwargs", with_mock)
    monkeypatch.setenv("OPENAI_API_KEY", "sk-test-not-a-key")


@pytest.mark.parametrize("method", METHODS.builtin_names())
def test_every_method_plays_an_episode_whose_plan_replays(method, tmp_path, mock_model):
    llm = ["llm=litellm", "llm.model=openai/gpt-4o-mini", f"llm.cache={tmp_path / 'c.sqlite'}",
           "method.max_failed_attempts=2"] if METHODS.trait(method, "needs_generative_model") else []
    cfg = to_container(load_config("run", ["scene.id=paper/breakfast_00", "task=breakfast", f"method={method}", *llm]))
    steps = []
    rec = run_episode(cfg, on_step=steps.append)
    assert rec["method"] == method and rec["failure_reason"] not in ("llm_error", "timeout", "interrupted")
    if not llm:
        assert rec["success"], rec["failure_reason"]  # the offline methods solve this house
    ep = build_episode(cfg)
    try:
        done = []
        for was in steps:
            res = ep.world.step(was.action)
            assert (res.ok, res.error, res.exception) == (was.ok, was.error, was.exception), str(was.action)
            done += [str(was.action)] if res.ok else []
        assert done == rec["actions"]
        assert ep.world.goal_reached(ep.task) == rec["success"]
        assert math.isclose(ep.world.travel_distance_m, rec["travel_distance_m"], abs_tol=1e-5)
    finally:
        ep.world.close()
