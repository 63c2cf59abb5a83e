"""The LLM client: retries, cache and its key, replay, secrets, and end to end through litellm."""

from __future__ import annotations

import dataclasses
import json
import logging
import multiprocessing as mp
from pathlib import Path

import pytest
from llm_doubles import ScriptedBackend

from epog_cli.errors import UserError
from epog_cli.llm.backends import LiteLLMBackend, RawResponse, import_litellm, make_backend
from epog_cli.llm.cache import CachedAnswer, CacheKeyFields, ResponseCache, cache_key
from epog_cli.llm.client import LLMCallError, LLMClient
from epog_cli.llm.predictor import LLMLocationPredictor, LLMRepairPlanner, make_action_planner, make_agents
from epog_cli.llm.settings import LLMSettings
from epog_cli.planning.interfaces import KnownNode, PlaceOption, RepairContext
from epog_cli.planning.primitives import Action, MotionException

litellm = import_litellm()
ROOMS = (PlaceOption("room|4", "Bedroom"), PlaceOption("room|6", "Kitchen"), PlaceOption("room|7", "LivingRoom"))
MSGS = [{"role": "system", "content": "s"}, {"role": "user", "content": "u"}]
SETTINGS = LLMSettings(backend="litellm", model="openai/gpt-4o-mini", max_retries=3, backoff_s=0.5, timeout_s=7.0)


def _client(script, settings=SETTINGS, **kw):
    sleeps: list[float] = []
    backend = ScriptedBackend(list(script))
    return LLMClient(settings, backend=backend, sleep=sleeps.append, check=False, **kw), backend, sleeps


def _err(cls, **kw):
    return cls(message="boom", llm_provider="openai", model="gpt-4o-mini", **kw)


# ---------------------------------------------------------------- retries

@pytest.mark.parametrize("exc", [
    _err(litellm.RateLimitError), _err(litellm.InternalServerError), _err(litellm.ServiceUnavailableError),
    _err(litellm.APIConnectionError), litellm.Timeout(message="slow", model="gpt-4o-mini", llm_provider="openai"),
    _err(litellm.BadGatewayError),
])
def test_retryable_errors_are_retried_with_backoff(exc):
    client, backend, sleeps = _client([exc, exc, '{"room": "room|6"}'])
    done = client.complete(MSGS, purpose="room")
    assert done.text == '{"room": "room|6"}' and done.attempts == 3 and not done.cached
    assert sleeps == [0.5, 1.0]
    assert all(r.timeout_s == 7.0 for r in backend.requests)   # per-attempt timeout passed each time


def test_retries_stop_at_budget():
    client, backend, sleeps = _client([_err(litellm.RateLimitError)])
    with pytest.raises(LLMCallError) as info:
        client.complete(MSGS, purpose="room")
    assert len(backend.requests) == 4 and info.value.attempts == 4 and info.value.retryable
    assert sleeps == [0.5, 1.0, 2.0]
    assert client.records[-1].error and client.usage.calls == 0


@pytest.mark.parametrize("exc", [_err(litellm.BadRequestError), _err(litellm.NotFoundError),
                                 _err(litellm.ContextWindowExceededError), ValueError("bad")])
def test_non_retryable_errors_fail_at_once(exc):
    client, backend, sleeps = _client([exc, "never"])
    with pytest.raises(LLMCallError) as info:
        client.complete(MSGS, purpose="repair")
    assert len(backend.requests) == 1 and sleeps == [] and not info.value.retryable


def test_auth_error_is_a_user_error_without_retry():
    client, backend, sleeps = _client([_err(litellm.AuthenticationError), "never"])
    with pytest.raises(UserError, match="rejected the credentials"):
        client.complete(MSGS, purpose="room")
    assert len(backend.requests) == 1 and sleeps == []


def test_zero_retries_means_one_attempt():
    client, backend, _ = _client([_err(litellm.RateLimitError)], dataclasses.replace(SETTINGS, max_retries=0))
    with pytest.raises(LLMCallError):
        client.complete(MSGS, purpose="room")
    assert len(backend.requests) == 1


def test_failed_call_is_not_replaced_by_a_guess_in_adapters():
    # issue 10: a location call that got no answer ends the episode (llm_error); it is never
    # turned into a default guess under the model's name
    client, _, _ = _client([_err(litellm.ServiceUnavailableError)], dataclasses.replace(SETTINGS, max_retries=1))
    with pytest.raises(LLMCallError) as err:
        LLMLocationPredictor(client).predict_room("Apple", ROOMS, frozenset())
    assert err.value.reason == "llm_error" and "ServiceUnavailableError" in str(err.value)
    assert client.usage.calls == 0 and client.records[-1].error


def test_usage_sums_calls():
    client, _, _ = _client([RawResponse('{"room": "room|6"}', 100, 5, 0.25, "stop")])
    for _ in range(3):
        client.complete(MSGS, purpose="room")
    assert (client.usage.calls, client.usage.tokens_in, client.usage.tokens_out) == (3, 300, 15)
    assert client.usage.cost_usd == pytest.approx(0.75)


# ---------------------------------------------------------------- cache key and cache

BASE = CacheKeyFields(provider="openai", model="gpt-4o-mini", api_base=None, messages=(("user", "hi"),),
                      temperature=0.0, max_tokens=256, schema={"type": "object"}, prompt_version="room_v1")


@pytest.mark.parametrize("field, value", [
    ("provider", "anthropic"), ("model", "gpt-4o"), ("api_base", "http://localhost:8000"),
    ("messages", (("user", "hi!"),)), ("messages", (("system", "hi"),)), ("temperature", 0.7),
    ("max_tokens", 257), ("schema", None), ("schema", {"type": "array"}), ("prompt_version", "room_v2"),
])
def test_cache_key_changes_with_each_field(field, value):
    assert cache_key(dataclasses.replace(BASE, **{field: value})) != cache_key(BASE)


def test_cache_key_stable_otherwise():
    same = dataclasses.replace(BASE, schema=json.loads('{"type": "object"}'), temperature=0, api_base="")
    assert cache_key(same) == cache_key(BASE)
    assert len(cache_key(BASE)) == 64


def test_client_key_ignores_timeouts_retries_and_key_variable():
    def key(s):
        c, _, _ = _client(["x"], s)
        return cache_key(c.key_fields(MSGS, None, "v1"))
    k = key(SETTINGS)
    assert key(dataclasses.replace(SETTINGS, timeout_s=1.0, max_retries=9, backoff_s=3.0, api_key_env="X_KEY")) == k
    assert key(dataclasses.replace(SETTINGS, temperature=0.5)) != k
    assert key(dataclasses.replace(SETTINGS, max_tokens=17)) != k


def test_cache_hit_skips_backend(tmp_path):
    s = dataclasses.replace(SETTINGS, cache_path=str(tmp_path / "c.sqlite"))
    client, backend, _ = _client([RawResponse("answer", 10, 2, 0.01, "stop")], s)
    first = client.complete(MSGS, purpose="room", prompt_version="room_v1")
    again = client.complete(MSGS, purpose="room", prompt_version="room_v1")
    other = client.complete(MSGS, purpose="room", prompt_version="room_v2")
    assert (first.cached, again.cached, other.cached) == (False, True, False)
    assert again.text == "answer" and again.tokens_in == 10 and len(backend.requests) == 2
    assert [r.cached for r in client.records] == [False, True, False]


def test_cache_shared_between_processes(tmp_path):
    path = str(tmp_path / "shared.sqlite")
    ResponseCache(path).put("k0", CachedAnswer("first", 1, 1, 0.0), provider="p", model="m", purpose="room",
                            prompt_version="v")
    ctx = mp.get_context("spawn")  # not fork: earlier tests leave threads (litellm) a fork could deadlock on
    from cache_writer import write_answers  # children import the cache only, not this module (litellm)

    procs = [ctx.Process(target=write_answers, args=(path, s)) for s in (0, 20, 40)]
    for p in procs:
        p.start()
    for p in procs:
        p.join(120)
    assert [p.exitcode for p in procs] == [0, 0, 0]
    cache = ResponseCache(path)
    assert len(cache) == 80      # overlapping key ranges 0-39, 20-59, 40-79
    assert cache.get("k0").text == "first"     # first writer wins
    assert cache.get("k79").text == "t79" and cache.get("k80") is None


# ---------------------------------------------------------------- end to end through litellm

def _litellm_client(tmp_path, mock, **settings):
    s = dataclasses.replace(SETTINGS, cache_path=str(tmp_path / "c.sqlite"), **settings)
    backend = LiteLLMBackend(s, extra={"mock_response": mock})
    sleeps: list[float] = []
    return LLMClient(s, backend=backend, sleep=sleeps.append, check=False), sleeps


def test_litellm_mock_response_end_to_end(tmp_path):
    client, _ = _litellm_client(tmp_path, '{"room": "Kitchen"}')
    pred = LLMLocationPredictor(client).predict_room("Apple", ROOMS, frozenset())
    assert pred.node == "room|6" and pred.failure is None
    assert client.usage.calls == 1 and client.usage.tokens_in > 0 and client.usage.cost_usd > 0


def test_litellm_kwargs_are_deterministic_and_bounded(tmp_path):
    client, _ = _litellm_client(tmp_path, "x")
    from epog_cli.llm.backends import Request
    kw = client.backend.completion_kwargs(Request(tuple(MSGS), 0.0, 256, 7.0, {"type": "object"}))
    assert kw["temperature"] == 0.0 and kw["timeout"] == 7.0 and kw["max_retries"] == 0
    assert kw["response_format"]["json_schema"]["schema"] == {"type": "object"}
    assert "api_key" not in kw


def test_litellm_rate_limit_retried_through_litellm(tmp_path):
    client, sleeps = _litellm_client(tmp_path, "litellm.RateLimitError", max_retries=2)
    with pytest.raises(LLMCallError, match="RateLimitError"):
        client.complete(MSGS, purpose="room")
    assert sleeps == [0.5, 1.0]


def test_repair_through_litellm(tmp_path):
    answer = ("Analysis: ... I summarize the action sequence: [Place(Apple|6|4, Parking|6), "
              "Pick(Mug|6|5, Plate|6|6), Place(Mug|6|5, Parking|6), Pick(Apple|6|4, Parking|6), "
              "Place(Apple|6|4, Plate|6|6)]")
    client, _ = _litellm_client(tmp_path, answer)
    exc = MotionException("collision", Action("Place", "Apple|6|4", "Plate|6|6"), ("Mug|6|5",))
    ctx = RepairContext(holding="Apple|6|4", parking="Parking|6", robot_place="room|6",
                        known=(KnownNode("Mug|6|5", "Mug", "Plate|6|6"), KnownNode("Plate|6|6", "Plate", "room|6")))
    prop = LLMRepairPlanner(client).repair(exc, ctx)
    assert prop.failure is None and len(prop.actions) == 5 and prop.actions[-1] == exc.action


# ---------------------------------------------------------------- replay

def test_replay_answers_recorded_calls_and_errors_on_miss(tmp_path):
    rec, _ = _litellm_client(tmp_path, '{"room": "room|7"}')
    LLMLocationPredictor(rec).predict_room("Laptop", ROOMS, frozenset())
    replay_settings = dataclasses.replace(SETTINGS, backend="replay", cache_path=str(tmp_path / "c.sqlite"))
    predictor, _, usage = make_agents(replay_settings)
    assert predictor.predict_room("Laptop", ROOMS, frozenset()).node == "room|7"
    assert usage.calls == 1
    with pytest.raises(UserError, match="no recorded answer .*record it with llm=litellm"):
        predictor.predict_room("Sofa", ROOMS, frozenset())


def test_replay_needs_a_cache_file(tmp_path):
    with pytest.raises(UserError, match="needs an existing response cache"):
        make_agents(dataclasses.replace(SETTINGS, backend="replay", cache_path=str(tmp_path / "none.sqlite")))


# ---------------------------------------------------------------- configuration errors

def test_missing_key_is_named_before_any_call(monkeypatch):
    monkeypatch.delenv("OPENAI_API_KEY", raising=False)
    with pytest.raises(UserError, match="OPENAI_API_KEY is not set.*export OPENAI_API_KEY"):
        make_agents(SETTINGS)
    monkeypatch.delenv("EPOG_TEST_KEY_VAR", raising=False)
    with pytest.raises(UserError, match="EPOG_TEST_KEY_VAR"):
        make_agents(dataclasses.replace(SETTINGS, api_key_env="EPOG_TEST_KEY_VAR"))


def test_keyless_local_server_needs_no_key(monkeypatch):
    monkeypatch.delenv("OPENAI_API_KEY", raising=False)
    make_agents(LLMSettings(backend="litellm", model="hosted_vllm/qwen", api_base="http://127.0.0.1:9"))
    make_agents(LLMSettings(backend="litellm", model="ollama/llama3"))


def test_unknown_backend_and_missing_model():
    with pytest.raises(UserError, match="unknown llm backend.*did you mean 'litellm'"):
        make_backend(LLMSettings(backend="litelm"))
    with pytest.raises(UserError, match="no model given"):
        make_backend(LLMSettings(backend="litellm", model=""))


def test_offline_cannot_plan_next_actions():
    with pytest.raises(UserError, match="method llm needs a generative model.*llm=local or llm=litellm"):
        make_action_planner(LLMSettings(backend="offline"))


# ---------------------------------------------------------------- secrets

PLANTED = "sk-test-PLANTED-7f3a9c1e5b2d4068aa11"


def _everything_written(tmp_path: Path, caplog, capsys, client, extra: list[str]) -> str:
    files = "".join(p.read_bytes().decode("utf-8", "replace") for p in tmp_path.rglob("*") if p.is_file())
    out = capsys.readouterr()
    records = json.dumps([r.to_dict() for r in client.records])
    return "\n".join([files, caplog.text, out.out, out.err, records, *extra])


def test_planted_key_never_written(tmp_path, monkeypatch, caplog, capsys):
    monkeypatch.setenv("OPENAI_API_KEY", PLANTED)
    caplog.set_level(logging.DEBUG)
    seen: list[str] = []
    # 1. a successful call through litellm (the key travels to litellm from the environment)
    client, _ = _litellm_client(tmp_path, '{"room": "room|6"}')
    client.backend.check()
    seen.append(repr(client.complete(MSGS, purpose="room")))
    # 2. a model that echoes the key back
    echo, _ = _litellm_client(tmp_path, f'{{"room": "room|6"}} my key is {PLANTED}')
    seen.append(repr(echo.complete(MSGS, purpose="room", prompt_version="echo")))
    # 3. provider errors whose messages carry the key (retryable, then fatal, then auth)
    for i, exc in enumerate((litellm.InternalServerError(message=f"upstream said {PLANTED}",
                                                         llm_provider="openai", model="m"),
                litellm.BadRequestError(message=f"bad key {PLANTED}", llm_provider="openai", model="m"),
                litellm.AuthenticationError(message=f"Incorrect API key provided: {PLANTED}",
                                            llm_provider="openai", model="m"))):
        bad, _, _ = _client([exc], dataclasses.replace(SETTINGS, max_retries=1, cache_path=str(tmp_path / "c.sqlite")))
        with pytest.raises((LLMCallError, UserError)) as info:
            bad.complete(MSGS, purpose="repair", prompt_version=f"err{i}")
        seen += [str(info.value), repr(info.value), str(info.value.__cause__), str(info.value.__context__)]
        seen.append(json.dumps([r.to_dict() for r in bad.records]))
        if not isinstance(info.value, UserError):
            with pytest.raises(LLMCallError) as again:
                LLMLocationPredictor(bad).predict_room("Apple", ROOMS, frozenset())
            seen += [str(again.value), repr(again.value)]
    # 4. a key named through api_key_env: passed to litellm, echoed by a model, in an error
    other = PLANTED.replace("sk-", "xk-")
    monkeypatch.setenv("EPOG_PLANTED_CRED", other)
    named, _ = _litellm_client(tmp_path, "named ok", api_key_env="EPOG_PLANTED_CRED")
    seen.append(repr(named.complete(MSGS, purpose="room", prompt_version="named")))
    s4 = dataclasses.replace(SETTINGS, api_key_env="EPOG_PLANTED_CRED", cache_path=str(tmp_path / "c.sqlite"))
    echo4, _, _ = _client([f"echo {other}"], s4)
    seen.append(repr(echo4.complete(MSGS, purpose="room", prompt_version="echo4")))
    fail4, _, _ = _client([litellm.BadRequestError(message=f"key {other} refused", llm_provider="x", model="m")], s4)
    with pytest.raises(LLMCallError) as info4:
        fail4.complete(MSGS, purpose="room", prompt_version="fail4")
    assert info4.value.__context__ is None and info4.value.__cause__ is None
    seen.append(str(info4.value))
    written = _everything_written(tmp_path, caplog, capsys, client, seen)
    assert "[redacted]" in written
    assert PLANTED not in written and PLANTED[3:] not in written
    assert PLANTED.replace("sk-", "xk-") not in written


def test_settings_from_conf_maps_cache_and_ignores_unknown():
    from types import SimpleNamespace

    from epog_cli.llm.settings import settings_from
    s = settings_from(SimpleNamespace(backend="litellm", model="openai/gpt-4o-mini", cache="r/c.sqlite",
                                      api_base=None, timeout_s=5.0, other=1))
    assert (s.backend, s.cache_path, s.timeout_s, s.api_base, s.max_retries) == (
        "litellm", "r/c.sqlite", 5.0, None, 3)
    assert settings_from({"backend": "local", "max_tokens": 256}).max_tokens == 256
