"""``llm=local llm.model_path=FILE.gguf``: any instruct GGUF, known by its content.

The GGUF files are written by the tests (``gguf_files.py``: metadata only). Where an answer is
needed, the llama.cpp call itself (``local.load_model``/``local.generate``) is replaced by a test
double; everything around it — the GGUF reader, the litellm custom provider, the client, the
cache, replay and the cell identity — is the real code.
"""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import struct
import subprocess
import sys

import pytest
from gguf_files import write_gguf

from epog_cli.bench.cells import cell_key, llm_label
from epog_cli.errors import UserError
from epog_cli.llm import local
from epog_cli.llm.replay import ReplayBackend
from epog_cli.llm.client import LLMClient
from epog_cli.llm.gguf import GGUFError, model_slug, read_info
from epog_cli.llm.settings import LLMSettings


@pytest.fixture
def gguf(tmp_path):
    return write_gguf(tmp_path / "tiny-instruct-q4.gguf", name="Tiny Instruct", arch="qwen2", context=4096)


# ---------------------------------------------------------------- the reader

def test_reader_finds_name_architecture_context_and_template_past_the_vocabulary(gguf):
    info = read_info(gguf)
    assert (info.version, info.name, info.architecture, info.context_length) == (3, "Tiny Instruct", "qwen2", 4096)
    assert info.chat_template.startswith("{% for m in messages %}")
    assert model_slug(info, gguf) == "tiny-instruct"
    assert model_slug(dataclasses.replace(info, name=None), gguf) == "tiny-instruct-q4"


def test_reader_reads_version_2_and_a_file_without_a_template(tmp_path):
    info = read_info(write_gguf(tmp_path / "base.gguf", chat_template=None, version=2, name=None))
    assert info.version == 2 and info.chat_template is None and info.name is None


@pytest.mark.parametrize("damage, message", [
    (lambda b: b"GGML" + b[4:], "not a GGUF file"),
    (lambda b: b[:4] + struct.pack("<I", 9) + b[8:], "GGUF version 9 is not supported"),
    (lambda b: b[: len(b) // 2], "truncated"),
    (lambda b: b[:24] + struct.pack("<Q", 1 << 40) + b[32:], "exceeds the"),   # a 1 TiB key length
    (lambda b: b[:16] + struct.pack("<Q", 1 << 30) + b[24:], "metadata keys exceed"),
])
def test_reader_refuses_damaged_files_without_allocating(tmp_path, gguf, damage, message):
    bad = tmp_path / "bad.gguf"
    bad.write_bytes(damage(gguf.read_bytes()))
    with pytest.raises(GGUFError, match=message):
        read_info(bad)


# ---------------------------------------------------------------- the backend

def test_a_file_without_a_chat_template_is_refused_naming_the_file(tmp_path):
    base = write_gguf(tmp_path / "base.gguf", chat_template=None)
    with pytest.raises(UserError, match=r"llm.model_path=.*base\.gguf.*no chat template"):
        local.LocalBackend(LLMSettings(backend="local", model_path=str(base)))
    with pytest.raises(UserError, match="no such model file"):
        local.LocalBackend(LLMSettings(backend="local", model_path=str(tmp_path / "absent.gguf")))
    notgguf = tmp_path / "weights.bin"
    notgguf.write_bytes(b"\0" * 64)
    with pytest.raises(UserError, match="not a usable GGUF"):
        local.LocalBackend(LLMSettings(backend="local", model_path=str(notgguf)))


def test_the_model_is_known_by_name_and_digest_not_by_path(tmp_path, gguf):
    b = local.LocalBackend(LLMSettings(backend="local", model_path=str(gguf)))
    digest = local.resolve_model(str(gguf)).sha256
    assert (b.provider, b.model) == ("epog-local", f"tiny-instruct@{digest[:16]}")
    moved = shutil.copy(gguf, tmp_path / "elsewhere.gguf")
    assert local.LocalBackend(LLMSettings(backend="local", model_path=str(moved))).model == b.model
    changed = write_gguf(tmp_path / "changed.gguf", name="Tiny Instruct", arch="qwen2", context=8192)
    assert local.LocalBackend(LLMSettings(backend="local", model_path=str(changed))).model != b.model
    with pytest.raises(UserError, match="runs a model file, not a model name"):
        local.LocalBackend(LLMSettings(backend="local", model="openai/gpt-4o", model_path=str(gguf)))


def test_context_size_and_threads_reach_the_model(gguf):
    b = local.LocalBackend(LLMSettings(backend="local", model_path=str(gguf), n_ctx=1024, n_threads=2))
    from epog_cli.llm.backends import Request

    kwargs = b.completion_kwargs(Request(messages=({"role": "user", "content": "hi"},), temperature=0.0,
                                         max_tokens=8, timeout_s=5.0))
    assert (kwargs["epog_model_path"], kwargs["epog_n_ctx"], kwargs["epog_n_threads"]) == (str(gguf), 1024, 2)


def test_overrides_compose(gguf):
    from epog_cli.config import load_config

    cfg = load_config("run", ["llm=local", f"llm.model_path={gguf}", "llm.n_ctx=2048", "llm.n_threads=2"])
    assert (cfg.llm.model_path, cfg.llm.n_ctx, cfg.llm.n_threads) == (str(gguf), 2048, 2)
    assert load_config("run", ["llm=local"]).llm.n_ctx == 8192


class FakeLlama:
    """Stands in for ``llama_cpp.Llama`` (the only part replaced): records what it was loaded with."""

    loads: list = []

    def __init__(self, path, n_ctx, n_threads):
        FakeLlama.loads.append((path, n_ctx, n_threads))


@pytest.fixture
def fake_llama(monkeypatch):
    FakeLlama.loads = []
    monkeypatch.setattr(local, "load_model", FakeLlama)
    monkeypatch.setattr(local.importlib.util, "find_spec", lambda name, *a: object())
    answers = []

    def generate(llm, messages, *, temperature, max_tokens, schema, deadline):
        answers.append(messages)
        return '{"room": "room|4"}', 40, 5, "stop"

    monkeypatch.setattr(local, "generate", generate)
    return answers


def test_a_moved_copy_replays_from_the_cache_and_a_changed_file_never_does(tmp_path, gguf, fake_llama):
    cache = str(tmp_path / "cache.sqlite")
    msgs = [{"role": "user", "content": "Where is the Apple?"}]
    settings = LLMSettings(backend="local", model_path=str(gguf), cache_path=cache, n_ctx=2048)
    first = LLMClient(settings).complete(msgs, purpose="room", prompt_version="room_v1")
    assert first.text == '{"room": "room|4"}' and not first.cached and FakeLlama.loads == [(str(gguf), 2048, 1)]
    assert first.cost_usd == 0.0

    moved = tmp_path / "moved" / "renamed.gguf"
    moved.parent.mkdir()
    shutil.move(gguf, moved)
    again = LLMClient(dataclasses.replace(settings, backend="replay", model_path=str(moved))).complete(
        msgs, purpose="room", prompt_version="room_v1")
    assert again.cached and again.text == first.text and len(fake_llama) == 1

    write_gguf(moved, name="Tiny Instruct", arch="qwen2", context=4096, vocab=301)   # same name, new content
    with pytest.raises(UserError, match="no recorded answer"):
        LLMClient(dataclasses.replace(settings, backend="replay", model_path=str(moved))).complete(
            msgs, purpose="room", prompt_version="room_v1")


def test_cell_identity_and_label_follow_the_file_content(tmp_path, gguf):
    from epog_cli.bench.cells import Cell

    def key(path):
        conf = {"llm": {"backend": "local", "model": None, "model_path": str(path)}, "method": {"name": "epog"}}
        cell = Cell(scene="paper/bath_00", task="bath", method="epog", llm=llm_label(conf["llm"]), seed=0)
        return cell_key(cell, conf)

    moved = shutil.copy(gguf, tmp_path / "copy.gguf")
    assert key(gguf) == key(moved) and key(gguf)["llm"] == "local:local/tiny-instruct"
    assert "model_path" not in json.dumps(key(gguf)["config"])
    write_gguf(moved, vocab=299, name="Tiny Instruct", arch="qwen2", context=4096)
    assert key(moved)["config"]["llm"]["model_sha256"] != key(gguf)["config"]["llm"]["model_sha256"]


def test_replay_of_a_local_model_needs_its_file(tmp_path):
    with pytest.raises(UserError, match="no such model file"):
        ReplayBackend(LLMSettings(backend="replay", model_path=str(tmp_path / "gone.gguf")))


def test_cli_refuses_a_file_without_template_in_one_line_and_writes_nothing(tmp_path):
    base = write_gguf(tmp_path / "base.gguf", chat_template=None)
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    p = subprocess.run([sys.executable, "-m", "epog_cli.cli", "run", "--out", str(out), "llm=local",
                        f"llm.model_path={base}", f"llm.cache={tmp_path / 'c.sqlite'}"],
                       capture_output=True, text=True, env=env, timeout=120)
    assert p.returncode == 2, p.stderr
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "base.gguf" in lines[0] and "no chat template" in lines[0]
    assert not out.exists()


@pytest.mark.slow
def test_the_shipped_file_given_by_path_gives_the_same_records_as_llm_local(tmp_path):
    """With the real model (``make install-local``): llm=local and llm.model_path=<the shipped file>."""
    try:
        shipped = local.check_installed()
    except UserError as e:
        pytest.skip(f"local model not installed: {e}")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    common = ["run", "--json", "scene.id=paper/bath_00", "task=bath", "method=epog", "llm=local",
              f"llm.cache={tmp_path / 'c.sqlite'}"]

    def run(*extra):
        p = subprocess.run([sys.executable, "-m", "epog_cli.cli", *common, *extra], capture_output=True, text=True,
                           env=env, timeout=1800)
        assert p.returncode == 0, p.stderr
        return json.loads(p.stdout)

    a, b = run(), run(f"llm.model_path={shipped}")
    same = ("cell_id", "llm", "success", "failure_reason", "actions", "explored_nodes", "travel_distance_m",
            "tokens_in", "tokens_out")
    assert {k: a[k] for k in same} == {k: b[k] for k in same}


def test_replay_composes_the_cache_key_settings_of_a_local_recording():
    """``llm=replay llm.model_path=FILE`` must key its lookups as ``llm=local`` recorded them."""
    from epog_cli.config import load_config

    keyed = ("temperature", "max_tokens", "api_base")
    rec, rep = load_config("run", ["llm=local"]).llm, load_config("run", ["llm=replay"]).llm
    assert {k: rec[k] for k in keyed} == {k: rep[k] for k in keyed}
