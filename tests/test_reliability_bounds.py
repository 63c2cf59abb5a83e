"""Issue 25, point 1: ``llm.timeout_s`` and ``llm.episode_timeout_s`` are wall-clock bounds that
hold whatever the server does. The server here is real HTTP on 127.0.0.1 (started by the test)
that answers well, but one byte every 0.5 s — after the headers (``drip``) or from the status
line on (``drip_head``): never idle long enough for an HTTP client's read timeout, which is all
litellm's ``timeout=`` means to its httpx transports (before: an attempt with ``timeout_s=3``
lasted the 129 s the drip takes). Its whole answer would take over 2 minutes; an attempt must end
within ``timeout_s`` + 1 s, an episode within ``episode_timeout_s`` + 2 s."""

from __future__ import annotations

import threading
import time

import pytest
from openai_standin import MODEL, StandIn
from test_reliability_llm import GOOD, ROOMS, settings

from epog_cli.llm.client import AttemptTimeout, EpisodeTimeout, LLMCallError, LLMClient, call_within
from epog_cli.llm.predictor import LLMLocationPredictor
from epog_cli.llm.settings import LLMSettings


@pytest.fixture
def key(monkeypatch):
    monkeypatch.setenv("OPENAI_API_KEY", "sk-standin-0000000000")


def timed_predict(s: LLMSettings) -> tuple[BaseException, float]:
    client = LLMClient(s, sleep=time.sleep)
    t0 = time.monotonic()
    with pytest.raises(LLMCallError) as err:
        LLMLocationPredictor(client).predict_room("Apple", ROOMS, frozenset())
    return err.value, time.monotonic() - t0


def test_before_litellms_own_timeout_does_not_stop_the_drip(key, tmp_path):
    """The premise (the behaviour before): one attempt straight through the backend, with
    litellm's ``timeout=1``, is still receiving 3 s later — the drip is never idle for 1 s."""
    from epog_cli.llm.backends import LiteLLMBackend, Request, import_litellm

    import_litellm()
    with StandIn("drip", answer=GOOD) as server:
        backend = LiteLLMBackend(settings(server.base, tmp_path, timeout_s=1.0))
        req = Request(messages=({"role": "user", "content": "where?"},), temperature=0.0, max_tokens=8, timeout_s=1.0)
        ended = threading.Event()
        threading.Thread(target=lambda: (_quiet(backend.call, req), ended.set()), daemon=True).start()
        assert not ended.wait(3.0), "litellm's timeout= bounded the drip after all"
    assert ended.wait(5.0)  # the server stopped: the connection broke


def _quiet(fn, *args):
    try:
        fn(*args)
    except Exception:
        pass


@pytest.mark.parametrize("mode", ["drip", "drip_head"])
def test_an_attempt_ends_within_timeout_s_plus_1_s(mode, key, tmp_path):
    import epog_cli.llm.backends as backends

    backends.import_litellm()  # its first import (2 s) is not the attempt's
    with StandIn(mode, answer=GOOD) as server:
        err, took = timed_predict(settings(server.base, tmp_path, timeout_s=2.0))
        assert server.calls == 1
    assert took <= 2.0 + 1.0, took
    assert err.reason == "llm_error" and "within 2 s (wall clock)" in err.message and err.retryable


def test_each_retry_is_bounded_too(key, tmp_path):
    with StandIn("drip", answer=GOOD) as server:
        err, took = timed_predict(settings(server.base, tmp_path, timeout_s=1.0, max_retries=2))
        assert server.calls == 3
    assert err.attempts == 3 and took <= 3 * (1.0 + 1.0) + 0.01 + 0.02, took


@pytest.mark.parametrize("mode", ["drip", "drip_head"])
def test_the_episode_bound_stops_a_call_in_progress(mode, key, tmp_path):
    with StandIn(mode, answer=GOOD) as server:
        err, took = timed_predict(settings(server.base, tmp_path, timeout_s=30.0, episode_timeout_s=3.0,
                                           max_retries=3))
    assert isinstance(err, EpisodeTimeout) and err.reason == "timeout"
    assert took <= 3.0 + 2.0, took


def test_a_whole_episode_against_the_drip_server_ends_within_its_bound(key, tmp_path):
    """`epog run` of the LLM-only planner: the record says ``timeout`` and the wall time the
    bound allows (before: 128.9 s with episode_timeout_s=20)."""
    from epog_cli.bench.episode import run_episode
    from epog_cli.config import load_config, to_container

    bound = 4.0
    with StandIn("drip", answer="[]") as server:
        cfg = to_container(load_config("run", [
            "scene.id=paper/breakfast_00", "task=breakfast", "method=llm", "llm=litellm", f"llm.model=openai/{MODEL}",
            f"llm.api_base={server.base}", "llm.timeout_s=60", "llm.max_retries=3",
            f"llm.episode_timeout_s={bound}", f"llm.cache={tmp_path / 'c.sqlite'}"]))
        t0 = time.monotonic()
        rec = run_episode(cfg)
        took = time.monotonic() - t0
    assert rec["failure_reason"] == "timeout" and rec["success"] is False
    assert rec["wall_time_s"] <= bound + 2.0 and took <= bound + 2.0 + 5.0, (rec["wall_time_s"], took)


def test_call_within_returns_raises_or_abandons():
    from epog_cli.llm.backends import RawResponse, Request

    req = Request(messages=(), temperature=0.0, max_tokens=1, timeout_s=1.0)
    assert call_within(lambda r: RawResponse("ok"), req, 1.0).text == "ok"
    with pytest.raises(KeyError):
        call_within(lambda r: {}["missing"], req, 1.0)
    release = threading.Event()
    t0 = time.monotonic()
    with pytest.raises(AttemptTimeout):
        call_within(lambda r: release.wait(30) and RawResponse("late"), req, 0.3)
    assert time.monotonic() - t0 < 1.3
    abandoned = [t for t in threading.enumerate() if t.name == "epog-llm-attempt"]
    assert abandoned and all(t.daemon for t in abandoned)  # never holds up the exit
    release.set()
