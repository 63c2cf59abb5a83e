"""Issue 10, the command line: set-up mistakes found by the pre-flight check before `epog ablate`
or `epog run` writes anything (one line, exit 2), an outage makes `ablate` exit 1 saying how many
cells have no result, keys never echoed, `--version`, scene ids cannot write outside `--out`."""

from __future__ import annotations

import json
import socket

import pytest
from openai_standin import MODEL, StandIn, refused

from epog_cli.cli import main

SWEEP = ["ablation=paper", "ablation.scenes=[paper/breakfast_00]", "ablation.methods=[epog]", "ablation.seeds=[0]"]
KEY = "sk-standin-0000000000"


def cli(capsys, *argv: str) -> tuple[int, str, str]:
    with pytest.raises(SystemExit) as done:
        main(list(argv))
    out = capsys.readouterr()
    return int(done.value.code or 0), out.out, out.err


def litellm_at(base: str) -> list[str]:
    return ["llm=litellm", f"llm.model=openai/{MODEL}", f"llm.api_base={base}", "llm.max_retries=0",
            "llm.timeout_s=5"]


def closed_port() -> int:
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def assert_one_line_nothing_written(code, err, out, needle):
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert code == 2 and len(lines) == 1 and lines[0].startswith("epog: error: ") and needle in lines[0], err
    assert not out.exists(), "the pre-flight check must write nothing"


@pytest.mark.parametrize("case, needle", [
    ("missing key", "EPOG_TEST_KEY is not set"),
    ("empty key", "OPENAI_API_KEY is set but empty"),
    ("server 500", "is failing (GET"),
    ("refused", "does not answer"),
    ("unknown model", "is not served at"),
    ("replay without cache", "needs an existing response cache"),
    ("corrupt cache", "is not a readable response cache"),
    ("dask down", "does not answer"),
])
def test_ablate_setup_mistakes_are_one_line_exit_2_nothing_written(case, needle, tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("OPENAI_API_KEY", KEY)
    out = tmp_path / "sweep"
    mode = {"server 500": "500"}.get(case, "ok")
    with StandIn(mode, models=("another-model",) if case == "unknown model" else (MODEL,)) as server:
        args = litellm_at(server.base)
        if case == "missing key":  # a server on this machine needs a key only when one is named
            monkeypatch.delenv("EPOG_TEST_KEY", raising=False)
            args.append("llm.api_key_env=EPOG_TEST_KEY")
        elif case == "empty key":  # a hosted provider (no api_base): nothing is contacted
            monkeypatch.setenv("OPENAI_API_KEY", "")
            args = ["llm=litellm", "llm.model=openai/gpt-4o-mini"]
        elif case == "refused":
            args = litellm_at(refused())
        elif case == "replay without cache":
            args = ["llm=replay", f"llm.model=openai/{MODEL}", f"llm.cache={tmp_path / 'none.sqlite'}"]
        elif case == "corrupt cache":
            (tmp_path / "bad.sqlite").write_bytes(b"this is not sqlite" * 100)
            args.append(f"llm.cache={tmp_path / 'bad.sqlite'}")
        elif case == "dask down":
            args = ["launcher=dask", f"dask_address=tcp://127.0.0.1:{closed_port()}"]
        code, _, err = cli(capsys, "ablate", "--out", str(out), *SWEEP, *args)
    assert_one_line_nothing_written(code, err, out, needle)


@pytest.mark.parametrize("where", ["a file", "under a file"])
def test_unwritable_out_is_refused_before_any_work(where, tmp_path, capsys):
    (tmp_path / "f").write_text("x")
    out = tmp_path / "f" if where == "a file" else tmp_path / "f" / "sub"
    for command in (["ablate", *SWEEP], ["run", "scene.id=paper/breakfast_00", "task=breakfast"]):
        code, stdout, err = cli(capsys, command[0], "--out", str(out), *command[1:])
        assert code == 2 and "--out" in err and len(err.strip().splitlines()) == 1 and stdout == ""
        assert (tmp_path / "f").read_text() == "x"


def test_full_disk_is_refused_before_any_work(tmp_path, capsys, monkeypatch):
    import collections
    import shutil

    monkeypatch.setattr(shutil, "disk_usage", lambda _p: collections.namedtuple("u", "total used free")(1, 1, 0))
    code, _, err = cli(capsys, "ablate", "--out", str(tmp_path / "s"), *SWEEP)
    assert_one_line_nothing_written(code, err, tmp_path / "s", "bytes free")


@pytest.mark.parametrize("mode, models_ok", [("500", True), ("404", False)])
def test_outage_mid_sweep_exits_1_and_counts_cells_without_result(mode, models_ok, tmp_path, capsys, monkeypatch):
    # 500: the model list answers, completions fail (a server breaking mid-sweep); 404: a server
    # without a model list (pre-flight cannot check the model) whose completions 404
    monkeypatch.setenv("OPENAI_API_KEY", KEY)
    out = tmp_path / "sweep"
    with StandIn(mode, models_ok=models_ok) as server:
        code, _, err = cli(capsys, "ablate", "--out", str(out), *SWEEP, *litellm_at(server.base))
    assert code == 1 and "1 cells ended without a result (llm_error 1)" in err and "run the same" in err
    [rec] = [json.loads(p.read_text()) for p in (out / "records").glob("*.json")]
    assert rec["failure_reason"] == "llm_error" and rec["llm_calls"] == 0 and rec["success"] is False
    # the response cache defaults beside the records, and is made by the first answer: none came
    assert not (out / "llm-cache.sqlite").exists()


def test_api_key_override_is_refused_without_echo(capsys):
    secret = "sk-planted-abcdef123456"
    for command in ("run", "ablate"):
        code, out, err = cli(capsys, command, f"llm.api_key={secret}")
        assert code == 2 and "llm.api_key" in err and secret not in err + out and "abcdef123456" not in err


def test_written_files_are_readable_by_others(tmp_path, capsys):
    out = tmp_path / "runs"
    code, _, err = cli(capsys, "run", "--out", str(out), "scene.id=paper/breakfast_00", "task=breakfast",
                       "method=oracle")
    [rec] = list(out.rglob("*.json"))
    assert code == 0 and rec.stat().st_mode & 0o777 == 0o644, oct(rec.stat().st_mode)


def test_version(capsys):
    from epog_cli import __version__

    code, out, _ = cli(capsys, "--version")
    assert code == 0 and out.strip() == f"epog {__version__}"


def test_scene_id_cannot_write_outside_out(tmp_path, capsys):
    from epog_cli.scene.catalog import resolve_scene

    scene = json.loads(resolve_scene("paper/breakfast_00").read_text())
    scene["id"] = "a/../../../x"
    (tmp_path / "evil.json").write_text(json.dumps(scene))
    out = tmp_path / "deep" / "out"
    code, stdout, err = cli(capsys, "run", "--json", "--out", str(out), f"scene.id={tmp_path / 'evil.json'}",
                            "task=breakfast", "method=oracle")
    assert code == 0, err
    written = [p for p in tmp_path.rglob("*.json") if p.name != "evil.json"]
    assert written and all(p.resolve().is_relative_to(out.resolve()) for p in written), written
    assert json.loads(stdout)["scene"] == "a/../../../x"


def test_deeply_nested_json_is_refused_without_breaking_other_sets(tmp_path, capsys, monkeypatch):
    from epog_cli.scene.catalog import resolve_scene

    good = tmp_path / "scenes" / "good"
    good.mkdir(parents=True)
    (good / "one.json").write_text(resolve_scene("paper/breakfast_00").read_text())
    bad = tmp_path / "scenes" / "bad"
    bad.mkdir()
    (bad / "deep.json").write_text("[" * 100_000 + "]" * 100_000)
    monkeypatch.setenv("EPOG_SCENES", str(tmp_path / "scenes"))
    code, out, err = cli(capsys, "scenes", "list", "--json")
    assert code == 0 and [r["id"] for r in json.loads(out)] == ["good/one"]
    assert "nested too deeply" in err and "deep.json" in err and "Traceback" not in err
    code, out, err = cli(capsys, "scenes", "list", "--set", "bad")
    assert code == 2 and "nested too deeply" in err and len(err.strip().splitlines()) == 1
    code, _, err = cli(capsys, "run", "--out", str(tmp_path / "o"), f"scene.id={bad / 'deep.json'}", "task=breakfast")
    assert code == 2 and "nested too deeply" in err and not (tmp_path / "o").exists()


def test_workers_are_capped_to_the_cores_with_a_note(capsys):
    import os

    from epog_cli.commands.ablate import effective_workers

    cores = len(os.sched_getaffinity(0))
    assert effective_workers(1000, "local") == cores
    assert f"workers=1000 capped to {cores}" in capsys.readouterr().err
    assert effective_workers(1, "local") == 1 and effective_workers(1000, "slurm") == 1000
    assert capsys.readouterr().err == ""


def test_run_without_a_result_exits_1_and_says_why(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("OPENAI_API_KEY", KEY)
    with StandIn("500", models_ok=True) as server:
        code, out, err = cli(capsys, "run", "--json", "--out", str(tmp_path / "o"), "scene.id=paper/breakfast_00",
                             "task=breakfast", *litellm_at(server.base))
    assert code == 1 and json.loads(out)["failure_reason"] == "llm_error"
    assert "ended without a result (llm_error)" in err.strip().splitlines()[-1]
