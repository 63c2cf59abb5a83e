"""Issue 10, whole episodes against the stand-in server on 127.0.0.1: a model that cannot be
reached ends EPoG and the LLM-only baselines alike with ``llm_error`` (never ``attempt_limit``,
never a success on default guesses), a hung one with ``timeout``; the raw text of unusable repair
and next-action answers is kept in the record."""

from __future__ import annotations

import pytest
from openai_standin import MODEL, StandIn, refused

from epog_cli.bench.episode import run_episode
from epog_cli.config import load_config, to_container

SCENE = "paper/breakfast_00"


@pytest.fixture
def key(monkeypatch):
    monkeypatch.setenv("OPENAI_API_KEY", "sk-standin-0000000000")


def episode(base: str, method: str, tmp_path, *extra: str) -> dict:
    cfg = to_container(load_config("run", [f"scene.id={SCENE}", "task=breakfast", f"method={method}", "llm=litellm",
                                           f"llm.model=openai/{MODEL}", f"llm.api_base={base}", "llm.max_retries=0",
                                           "llm.timeout_s=5", f"llm.cache={tmp_path / 'c.sqlite'}", *extra]))
    return run_episode(cfg)


@pytest.mark.parametrize("method", ["epog", "llm"])
@pytest.mark.parametrize("mode", ["500", "refused"])
def test_unreachable_model_is_llm_error_for_every_method(mode, method, key, tmp_path):
    if mode == "refused":
        rec = episode(refused(), method, tmp_path)
    else:
        with StandIn(mode) as server:
            rec = episode(server.base, method, tmp_path)
    assert rec["success"] is False and rec["failure_reason"] == "llm_error"
    assert rec["llm_calls"] == 0 and "failed after 1 attempt" in rec["error"]


def test_hung_model_ends_the_episode_with_timeout(key, tmp_path):
    with StandIn("hang") as server:
        rec = episode(server.base, "epog", tmp_path, "llm.timeout_s=30", "llm.episode_timeout_s=1")
    assert rec["failure_reason"] == "timeout" and rec["success"] is False


def test_unusable_next_actions_are_kept_raw_in_the_record(key, tmp_path):
    with StandIn("ok", answer="I would walk to the kitchen") as server:
        rec = episode(server.base, "llm", tmp_path, "method.max_failed_attempts=2")
    assert rec["failure_reason"] == "attempt_limit"
    assert rec["llm_rejected"] and rec["llm_rejected"][0]["raw"] == "I would walk to the kitchen"
    assert rec["llm_rejected"][0]["purpose"] == "next_action" and rec["llm_rejected"][0]["failure"]
    assert rec["llm_calls_cached"] == 0 and rec["llm_calls"] == 2
