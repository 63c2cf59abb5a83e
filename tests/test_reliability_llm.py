"""Issue 10, the LLM layer against an OpenAI-compatible stand-in server on 127.0.0.1: outages end
the episode as ``llm_error`` (never a result, never a default guess), hung servers are bounded
(``timeout``), only answers that parsed are replayed, answers are capped, lone surrogates are
stored, errors pickle across processes."""

from __future__ import annotations

import json
import pickle
import sqlite3

import pytest
from openai_standin import MODEL, StandIn, refused

from epog_cli.errors import SceneFormatError, UserError
from epog_cli.llm.cache import ResponseCache
from epog_cli.llm.client import EpisodeTimeout, LLMCallError, LLMClient
from epog_cli.llm.parsing import MAX_ANSWER_CHARS, parse_choice
from epog_cli.llm.predictor import LLMLocationPredictor
from epog_cli.llm.settings import LLMSettings
from epog_cli.planning.interfaces import PlaceOption

ROOMS = (PlaceOption("room|4", "Bedroom"), PlaceOption("room|6", "Kitchen"))
GOOD = '{"room": "room|6"}'


@pytest.fixture
def key(monkeypatch):
    monkeypatch.setenv("OPENAI_API_KEY", "sk-standin-0000000000")


def settings(base: str, tmp_path, **kw) -> LLMSettings:
    values = dict(backend="litellm", model=f"openai/{MODEL}", api_base=base, max_retries=0, timeout_s=5.0,
                  backoff_s=0.01, cache_path=str(tmp_path / "cache.sqlite"))
    values.update(kw)
    return LLMSettings(**values)


def predict(s: LLMSettings):
    client = LLMClient(s, sleep=lambda _s: None)
    return client, LLMLocationPredictor(client).predict_room("Apple", ROOMS, frozenset())


def rows(tmp_path) -> list[tuple]:
    with sqlite3.connect(tmp_path / "cache.sqlite") as c:
        return c.execute("SELECT length(text), parsed FROM responses").fetchall()


# ---------------------------------------------------------------- outages are errors, not answers
@pytest.mark.parametrize("mode", ["500", "404", "refused", "garbage", "truncated"])
def test_outage_raises_instead_of_guessing(mode, key, tmp_path):
    if mode == "refused":
        with pytest.raises(LLMCallError) as err:
            predict(settings(refused(), tmp_path, max_retries=1))
    else:
        with StandIn(mode) as server, pytest.raises(LLMCallError) as err:
            predict(settings(server.base, tmp_path))
    assert err.value.reason == "llm_error"
    assert not (tmp_path / "cache.sqlite").exists() or rows(tmp_path) == []


def test_hung_server_is_bounded_per_attempt_and_per_episode(key, tmp_path):
    with StandIn("hang") as server:
        with pytest.raises(LLMCallError) as per_call:
            predict(settings(server.base, tmp_path, timeout_s=0.5))
        assert per_call.value.reason == "llm_error"
        with pytest.raises(EpisodeTimeout) as per_episode:
            predict(settings(server.base, tmp_path, timeout_s=30.0, episode_timeout_s=1.0, max_retries=3))
        assert per_episode.value.reason == "timeout"


def test_episode_bound_stops_before_an_attempt(key, tmp_path):
    with StandIn("ok", answer=GOOD) as server:
        client = LLMClient(settings(server.base, tmp_path, episode_timeout_s=1e-9), sleep=lambda _s: None)
        with pytest.raises(EpisodeTimeout):
            LLMLocationPredictor(client).predict_room("Apple", ROOMS, frozenset())
        assert server.calls == 0


# ---------------------------------------------------------------- only parsed answers are replayed
@pytest.mark.parametrize("mode", ["ok-garbage", "empty", "big"])
def test_unparsed_answers_are_kept_capped_and_asked_again(mode, key, tmp_path):
    bad = "not an answer" if mode == "ok-garbage" else GOOD
    with StandIn("ok" if mode == "ok-garbage" else mode, answer=bad) as server:
        _, first = predict(settings(server.base, tmp_path))
        assert first.node is None and first.failure
        [(length, parsed)] = rows(tmp_path)
        assert parsed == 0 and length <= MAX_ANSWER_CHARS + 1
        server.mode, server.answer = "ok", GOOD
        client, second = predict(settings(server.base, tmp_path))
        assert server.calls == 2 and second.node == "room|6" and client.usage.cached_calls == 0
        assert rows(tmp_path) == [(len(GOOD), 1)]
        client, third = predict(settings(server.base, tmp_path))  # now served from the cache
        assert server.calls == 2 and third.node == "room|6" and client.usage.cached_calls == 1


@pytest.mark.parametrize("answer", [GOOD, "not an answer"])
def test_each_answer_is_parsed_once_whether_fresh_or_cached(answer, key, tmp_path, monkeypatch):
    """The parse that marks a fresh answer in the cache is the one the predictor uses; a cached
    answer is parsed once when served."""
    import epog_cli.llm.predictor as predictor

    parses: list[str] = []

    def counted(text, *args, **kw):
        parses.append(text)
        return parse_choice(text, *args, **kw)

    monkeypatch.setattr(predictor, "parse_choice", counted)
    with StandIn("ok", answer=answer) as server:
        _, fresh = predict(settings(server.base, tmp_path))
        assert parses == [answer] and rows(tmp_path)[0][1] == (answer == GOOD)
        client, again = predict(settings(server.base, tmp_path))
    assert server.calls == (1 if answer == GOOD else 2) and client.usage.cached_calls == (answer == GOOD)
    assert parses == [answer, answer] and (fresh.node, fresh.failure) == (again.node, again.failure)


def test_replay_serves_recorded_parse_failures_too(key, tmp_path):
    with StandIn("ok", answer="no idea") as server:
        _, live = predict(settings(server.base, tmp_path))
    _, replayed = predict(settings(server.base, tmp_path, backend="replay"))
    assert live.failure == replayed.failure and live.raw == replayed.raw


def test_replay_miss_names_overrides_hydra_accepts(key, tmp_path):
    ResponseCache(tmp_path / "cache.sqlite").close()
    (tmp_path / "cache.sqlite").touch()
    with pytest.raises(UserError) as err:
        predict(settings("http://127.0.0.1:9/v1", tmp_path, backend="replay"))
    text = str(err.value)
    assert "llm.cache=" in text and "llm.cache_path" not in text and "llm.api_base=http://127.0.0.1:9/v1" in text


def test_surrogate_answer_is_stored_without_crashing(key, tmp_path):
    with StandIn("ok", answer='{"room": "room|6"} \ud800') as server:
        _, pred = predict(settings(server.base, tmp_path))
    assert pred.node == "room|6"
    with sqlite3.connect(tmp_path / "cache.sqlite") as c:
        [(text,)] = c.execute("SELECT text FROM responses").fetchall()
    assert "\ufffd" in text


def test_old_cache_without_parsed_mark_still_serves(tmp_path):
    path = tmp_path / "cache.sqlite"
    with sqlite3.connect(path) as c:
        c.execute("CREATE TABLE responses (key TEXT PRIMARY KEY, text TEXT NOT NULL, tokens_in INTEGER NOT NULL, "
                  "tokens_out INTEGER NOT NULL, cost_usd REAL NOT NULL, finish_reason TEXT, provider TEXT NOT NULL, "
                  "model TEXT NOT NULL, purpose TEXT NOT NULL, prompt_version TEXT NOT NULL, "
                  "created_unix REAL NOT NULL)")
        c.execute("INSERT INTO responses VALUES ('k', 'old', 1, 2, 0.5, 'stop', 'p', 'm', 'room', 'v', 0)")
    got = ResponseCache(path).get("k", parsed_only=True)
    assert got is not None and got.text == "old" and got.parsed


# ---------------------------------------------------------------- errors cross process boundaries
def test_errors_pickle_with_their_message():
    from epog_cli.bench.records import RecordError
    from epog_cli.llm.gguf import GGUFError
    from epog_cli.scene.generator import GenerationError

    for err in (UserError("llm.model=x", "rejected", "fix it"), SceneFormatError("f.json", "n", "id", "bad"),
                LLMCallError("room", 2, "boom", True), EpisodeTimeout("repair", 1, "ran out", False),
                RecordError("bad record"), GGUFError("no template"), GenerationError("did not fit")):
        back = pickle.loads(pickle.dumps(err))
        assert type(back) is type(err) and str(back) == str(err)
        assert getattr(back, "reason", None) == getattr(err, "reason", None)


def test_cached_and_billed_calls_are_told_apart(key, tmp_path):
    with StandIn("ok", answer=GOOD) as server:
        first, _ = predict(settings(server.base, tmp_path))
        second, _ = predict(settings(server.base, tmp_path))
    assert (first.usage.calls, first.usage.cached_calls) == (1, 0)
    assert (second.usage.calls, second.usage.cached_calls) == (1, 1)
    assert second.usage.cached_cost_usd == second.usage.cost_usd
    assert json.dumps([r.to_dict() for r in second.records])  # records stay JSON-ready


def test_within_one_episode_a_repeated_prompt_is_not_billed_twice(key, tmp_path):
    with StandIn("ok", answer="not an answer") as server:
        client = LLMClient(settings(server.base, tmp_path), sleep=lambda _s: None)
        predictor = LLMLocationPredictor(client)
        first = predictor.predict_room("Apple", ROOMS, frozenset())
        again = predictor.predict_room("Apple", ROOMS, frozenset())
    assert server.calls == 1 and first.failure == again.failure and first.raw == again.raw
    assert (client.usage.calls, client.usage.cached_calls) == (2, 1)
    assert rows(tmp_path)[0][1] == 0  # still unparsed in the cache: the next episode asks again
