"""The LLM-only baselines (``method=llm``, ``method=explore_llm``) as whole episodes through
litellm, answered by litellm's own ``mock_response`` (no network): the failed-attempt limit and
the step limit end them with the record's reasons, and their stop is their belief's."""

from __future__ import annotations

import re

import pytest


from epog_cli.bench.episode import run_episode  # noqa: E402
from epog_cli.config import load_config, to_container  # noqa: E402

ROOM = re.compile(r"^- ([A-Za-z0-9_|.\-]+): (?:Kitchen|LivingRoom|Bedroom|Bathroom)\b", re.M)


@pytest.fixture()
def answers(monkeypatch):
    """Let the test say what the model answers: ``answers.policy(prompt text) -> answer``."""
    from epog_cli.llm import backends

    original = backends.LiteLLMBackend.completion_kwargs

    class Policy:
        policy = staticmethod(lambda text: "")
        prompts: list[str] = []

    def with_mock(self, request):
        kw = original(self, request)
        text = kw["messages"][-1]["content"]
        Policy.prompts.append(text)
        kw["mock_response"] = Policy.policy(text)
        return kw

    monkeypatch.setattr(backends.LiteLLMBackend, "completion_kwargs", with_mock)
    monkeypatch.setenv("OPENAI_API_KEY", "sk-test-not-a-key")
    return Policy


def _episode(tmp_path, method, *extra):
    cfg = load_config("run", ["scene.id=paper/breakfast_00", "task=breakfast", f"method={method}", "llm=litellm",
                              "llm.model=openai/gpt-4o-mini", f"llm.cache={tmp_path / 'cache.sqlite'}", *extra])
    return run_episode(to_container(cfg))


@pytest.mark.parametrize("method", ["llm", "explore_llm"])
def test_unusable_answers_end_on_the_attempt_limit(tmp_path, answers, method):
    answers.policy = staticmethod(lambda text: "I would rather not say.")
    rec = _episode(tmp_path, method, "method.max_failed_attempts=4")
    assert (rec["success"], rec["failure_reason"]) == (False, "attempt_limit")
    assert rec["llm_calls"] >= 1 and len(answers.prompts) >= 1
    if method == "llm":
        assert rec["actions"] == []
    else:  # the exploration ran first, then the model was asked
        assert rec["actions"] and all(a.startswith(("Walk(", "Open(")) for a in rec["actions"])


def test_pointless_walking_ends_on_the_step_limit(tmp_path, answers):
    def walk_about(text):
        rooms = ROOM.findall(text)
        assert len(rooms) >= 2, text
        return "[" + ", ".join(f"Walk({r})" for r in (rooms[:2] * 6)) + "]"

    answers.policy = staticmethod(walk_about)
    rec = _episode(tmp_path, "llm", "method.max_steps=5")
    assert (rec["success"], rec["failure_reason"]) == (False, "step_limit")
    assert rec["actions"] and len(rec["actions"]) <= 5 and all(a.startswith("Walk(") for a in rec["actions"])


def test_rejected_actions_are_failed_attempts_and_named_in_the_record(tmp_path, answers):
    """The LLM planners keep the episode's tally with EPoG (``planning.loop.EpisodeState``): an
    action the executor rejects counts as a failed attempt and is kept with its reason."""
    def pick_a_room(text):
        room = ROOM.findall(text)[0]
        return f"[Pick({room}, {room})]"

    answers.policy = staticmethod(pick_a_room)
    rec = _episode(tmp_path, "llm", "method.max_failed_attempts=3")
    assert (rec["success"], rec["failure_reason"], rec["actions"]) == (False, "attempt_limit", [])
    assert len(rec["invalid_actions"]) == 3 and all(a.startswith("Pick(") for a in rec["invalid_actions"])
