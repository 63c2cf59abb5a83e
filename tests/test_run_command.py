"""`epog run` end to end: the default episode offline, --json on stdout, errors exit 2 writing
nothing, and the LLM path through litellm (mock_response) recorded and replayed exactly."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from epog_cli.bench.episode import run_episode
from epog_cli.config import load_config, to_container

REPO = Path(__file__).resolve().parents[1]


def epog(*args: str, cwd: Path, env: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "epog_cli.cli", *args], cwd=cwd, capture_output=True,
                          text=True, env={**os.environ, **(env or {})}, timeout=300)


def test_default_run_succeeds_offline_and_json_is_one_object(tmp_path):
    p = epog("run", "--json", cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    record = json.loads(p.stdout)  # exactly one JSON document on stdout, nothing else
    assert p.stdout.count("\n") == 1
    assert record["success"] is True and record["failure_reason"] is None
    assert record["scene"] == "paper/breakfast_00" and record["method"] == "epog" and record["llm"] == "offline"
    assert record["explored_nodes"] > 0 and record["travel_distance_m"] > 0
    assert record["exceptions"] and all(e["resolved"] for e in record["exceptions"])
    stored = list((tmp_path / "results" / "runs").rglob("*.json"))
    assert [json.loads(f.read_text())["cell_id"] for f in stored] == [record["cell_id"]]
    assert record["config"]["seed"] == 0 and record["versions"]["pybullet"] == "3.2.7"


@pytest.mark.parametrize("args, needle", [
    (["scene.id=paper/no_such_scene"], "scene"),
    (["method=epgo"], "did you mean method=epog"),
    (["seed=abc"], "seed"),
    (["method=llm"], "needs a generative model"),
])
def test_bad_input_exits_2_with_one_line_and_writes_nothing(tmp_path, args, needle):
    p = epog("run", "--out", str(tmp_path / "out"), *args, cwd=tmp_path)
    assert p.returncode == 2
    lines = [ln for ln in p.stderr.splitlines() if ln.startswith("epog: error:")]
    assert len(lines) == 1 and needle in lines[0], p.stderr
    assert not (tmp_path / "out").exists()


def test_malformed_scene_file_names_file_and_exits_2(tmp_path):
    bad = tmp_path / "bad.json"
    good = json.loads((REPO / "scenes" / "paper" / "breakfast_00.json").read_text())
    good["nodes"][3].pop("category")
    bad.write_text(json.dumps(good))
    p = epog("run", f"scene.id={bad}", "task=breakfast", "--out", str(tmp_path / "out"), cwd=tmp_path)
    assert p.returncode == 2
    assert str(bad) in p.stderr and "category" in p.stderr
    assert not (tmp_path / "out").exists()


def _answer(messages) -> str:
    """A deterministic stand-in for a model: first offered option, or the rule repair as text."""
    text = messages[-1]["content"]
    if '"room"' in text or "room" in messages[0]["content"].lower() and "receptacle" not in text.lower():
        key = "room"
    else:
        key = "receptacle"
    import re

    if "motion exception" in text.lower() or "failed due to" in text:
        return "I cannot help."
    ids = re.findall(r"^- ([A-Za-z0-9_|.\-]+)", text, flags=re.M) or re.findall(r"([A-Za-z]+\|[0-9|]+)", text)
    return json.dumps({key: ids[0] if ids else ""})


@pytest.fixture()
def mocked_litellm(monkeypatch):
    """litellm's own mock_response, computed per request, at the transport boundary."""
    from epog_cli.llm import backends

    original = backends.LiteLLMBackend.completion_kwargs

    def with_mock(self, request):
        kw = original(self, request)
        kw["mock_response"] = _answer(kw["messages"])
        return kw

    monkeypatch.setattr(backends.LiteLLMBackend, "completion_kwargs", with_mock)


PLANTED = "sk-test-PLANTED-0123456789abcdef"


def test_llm_path_records_then_replays_exactly(tmp_path, monkeypatch, mocked_litellm, capsys):
    monkeypatch.setenv("OPENAI_API_KEY", PLANTED)
    cache = tmp_path / "cache.sqlite"
    base = ["scene.id=paper/breakfast_00", "task=breakfast", "method=epog", f"llm.cache={cache}"]
    rec = run_episode(to_container(load_config("run", base + ["llm=litellm", "llm.model=openai/gpt-4o-mini"])))
    assert rec["llm_calls"] > 0 and rec["tokens_in"] > 0
    monkeypatch.delenv("OPENAI_API_KEY")
    rep = run_episode(to_container(load_config("run", base + ["llm=replay", "llm.model=openai/gpt-4o-mini"])))
    volatile = {"wall_time_s", "planner_time_s", "llm", "config", "cell_id", "llm_calls_cached", "cost_usd_billed"}
    # usage tells the replayed (cached) calls from the billed ones
    # (a recording run may serve a prompt it already asked in the same episode from the cache)
    assert rec["llm_calls_cached"] < rec["llm_calls"] and rep["llm_calls_cached"] == rep["llm_calls"]
    assert 0 < rec["cost_usd_billed"] <= rec["cost_usd"] and rep["cost_usd_billed"] == 0.0
    assert {k: v for k, v in rec.items() if k not in volatile} == {k: v for k, v in rep.items() if k not in volatile}
    blob = json.dumps(rec) + json.dumps(rep) + cache.read_bytes().decode("latin-1") + str(capsys.readouterr())
    assert PLANTED not in blob


def test_replay_without_a_recording_is_a_clear_error(tmp_path):
    p = epog("run", "llm=replay", "llm.model=openai/gpt-4o-mini", f"llm.cache={tmp_path / 'none.sqlite'}",
             "--out", str(tmp_path / "out"), cwd=tmp_path)
    assert p.returncode == 2 and "llm=replay" in p.stderr
    assert not (tmp_path / "out").exists()


def test_snapshot_writes_a_png_of_the_final_world(tmp_path):
    png = tmp_path / "world.png"
    rec = run_episode(to_container(load_config("run", ["scene.id=paper/bath_00", "task=bath", "method=oracle"])),
                      snapshot=str(png))
    assert rec["success"]
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 1000
