"""The README's recipes for self-hosted servers, each against a stand-in server on 127.0.0.1
(``openai_standin.py``; never the network): Ollama (``ollama/NAME``), vLLM (``hosted_vllm/NAME``)
and llama.cpp's server (``openai/NAME`` with ``api_base``) — the right route is called, no key is
needed, and the cost is 0 rather than a price guessed from the model's name."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys

import pytest
from openai_standin import StandIn

from epog_cli.llm.backends import is_self_hosted
from epog_cli.llm.client import LLMClient
from epog_cli.llm.settings import LLMSettings

ROOM_PROMPT = ("The rooms of the house (id: category):\n- room|2: Kitchen\n- room|3: Bedroom\n"
               "Already searched without finding it (do not choose these): room|2\n"
               "Which room is a Apple most likely to be in?")

_OPTION = re.compile(r"^- (\S+): \S+$", re.M)
_EXCLUDED = re.compile(r"do not choose these\): (.+)$", re.M)


def answer(prompt: str) -> str:
    """Return the answer to one of EPoG's location prompts: the first listed option not excluded."""
    excluded = set(x.strip() for m in _EXCLUDED.findall(prompt) for x in m.split(","))
    options = [o for o in _OPTION.findall(prompt) if o not in excluded]
    key = "room" if "Which room" in prompt else "receptacle" if "which receptacle" in prompt else None
    if key and options:
        return json.dumps({key: options[0]})
    return json.dumps({"analysis": "no idea", "actions": []})


def standin_server() -> StandIn:
    """Return the stand-in, answering EPoG's prompts, with the token counts the tests expect."""
    return StandIn(answer=lambda messages: answer(str(messages[-1].get("content", ""))), usage=(120, 9),
                   models=("Qwen/Qwen2.5-7B-Instruct",))


RECIPES = [  # (llm.model, api_base suffix, the route the server must see)
    ("ollama/qwen2.5:7b-instruct", "", "/api/generate"),
    ("ollama_chat/qwen2.5:7b-instruct", "", "/api/chat"),
    ("hosted_vllm/Qwen/Qwen2.5-7B-Instruct", "/v1", "/v1/chat/completions"),
    ("openai/qwen2.5-7b-instruct-q4_k_m", "/v1", "/v1/chat/completions"),   # llama.cpp's llama-server
    ("openai/gpt-4o-mini", "/v1", "/v1/chat/completions"),                 # a priced name, served locally
]


def test_the_stand_in_answers_the_first_option_not_searched():
    assert json.loads(answer(ROOM_PROMPT)) == {"room": "room|3"}


@pytest.mark.parametrize("model, suffix, route", RECIPES)
def test_recipe_reaches_the_server_without_a_key_and_costs_nothing(monkeypatch, tmp_path, model, suffix, route):
    monkeypatch.delenv("OPENAI_API_KEY", raising=False)
    with standin_server() as srv:
        settings = LLMSettings(backend="litellm", model=model, api_base=srv.root + suffix, timeout_s=10,
                               max_retries=0, cache_path=str(tmp_path / "c.sqlite"))
        client = LLMClient(settings)
        done = client.complete([{"role": "user", "content": ROOM_PROMPT}], purpose="room", prompt_version="room_v1")
    assert json.loads(done.text) == {"room": "room|3"}
    assert route in [path for path, _ in srv.requests]
    assert (done.tokens_in, done.tokens_out, done.cost_usd) == (120, 9, 0.0)
    assert client.usage.cost_usd == 0.0


def test_only_servers_you_run_count_as_self_hosted():
    assert is_self_hosted("ollama", None) and is_self_hosted("hosted_vllm", "http://gpu-node-3:8000/v1")
    assert is_self_hosted("openai", "http://127.0.0.1:8080/v1") and is_self_hosted("openai", "http://localhost:8080")
    assert is_self_hosted("openai", "http://10.1.2.3:8000/v1")
    assert not is_self_hosted("openai", None) and not is_self_hosted("openai", "https://api.example.com/v1")
    assert not is_self_hosted("anthropic", None)


def test_a_hosted_api_still_needs_its_key(monkeypatch):
    from epog_cli.errors import UserError

    monkeypatch.delenv("OPENAI_API_KEY", raising=False)
    with pytest.raises(UserError, match="OPENAI_API_KEY is not set"):
        LLMClient(LLMSettings(backend="litellm", model="openai/gpt-4o-mini"))


def test_epog_run_against_a_vllm_server_end_to_end(tmp_path, monkeypatch):
    """The README's vLLM recipe as a user types it: one EPoG episode, its location calls answered
    by the server, recorded with 0 cost; the model line printed before the episode."""
    env = {k: v for k, v in os.environ.items() if k != "OPENAI_API_KEY"}
    env["PYTHONPATH"] = os.pathsep.join(sys.path)
    with standin_server() as srv:
        p = subprocess.run([sys.executable, "-m", "epog_cli.cli", "run", "--json", "--out", str(tmp_path / "out"),
                            "scene.id=paper/breakfast_00", "task=breakfast", "method=epog", "llm=litellm",
                            "llm.model=hosted_vllm/Qwen/Qwen2.5-7B-Instruct", f"llm.api_base={srv.root}/v1",
                            f"llm.cache={tmp_path / 'c.sqlite'}"],
                           capture_output=True, text=True, env=env, timeout=600)
    assert p.returncode == 0, p.stderr
    rec = json.loads(p.stdout)
    assert rec["llm_calls"] >= 1 and rec["cost_usd"] == 0.0 and rec["tokens_in"] == 120 * rec["llm_calls"]
    # a question asked again with the same options (the room of a category after one of its Boxes was
    # searched) is answered from the response cache: no second request
    assert 1 <= sum(path.endswith("/chat/completions") for path, _ in srv.requests) <= rec["llm_calls"]
    assert f"model: litellm hosted_vllm/Qwen/Qwen2.5-7B-Instruct at {srv.root}/v1 (self-hosted" in p.stderr


def test_ablate_names_the_model_before_any_cell_runs(tmp_path, capsys):
    from epog_cli.commands.ablate import ablate_command

    ran = []

    def fake_run_cell(cell):
        ran.append(capsys.readouterr().err)   # what was printed before the first cell
        raise SystemExit(0)

    with pytest.raises(SystemExit):
        ablate_command(["ablation=paper_small", "llm=offline"], out=tmp_path / "s", run_cell=fake_run_cell,
                       progress=False, show_table=False)
    assert ran and "epog: model: offline: no generative model" in ran[0]
