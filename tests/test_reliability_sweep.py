"""Issue 10, sweeps: cells that are not results re-run, the circuit breaker, identity checks on
resume, the ablation in the fingerprint, transport settings outside the identity, set-up errors
crossing a process pool, and Ctrl-C / SIGTERM on a 2-worker sweep (repeated, no hang, no half
record, no lock, no process left)."""

from __future__ import annotations

import fcntl
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

TESTS = Path(__file__).resolve().parent
sys.path.insert(0, str(TESTS))

from test_sweep_doubles import fake_run_cell, grid_cells  # noqa: E402

from epog_cli.bench.cells import cell_id, fingerprint  # noqa: E402
from epog_cli.bench.records import read_record  # noqa: E402
from epog_cli.bench.sweep import run_sweep  # noqa: E402
from epog_cli.bench.sweep_dir import record_path  # noqa: E402
from epog_cli.bench.sweep_dir import SweepError  # noqa: E402
from epog_cli.errors import UserError  # noqa: E402


def outage_run_cell(cell) -> dict:
    """Every episode could not reach the model (llm_error), except for method ``oracle``."""
    rec = fake_run_cell(cell)
    if cell.method != "oracle":
        rec.update(success=False, failure_reason="llm_error", error="llm call for room failed: connection refused")
    return rec


def setup_error_run_cell(cell) -> dict:
    """Raise the UserError a rejected key gives (must reach the coordinator intact)."""
    raise UserError("llm.model=openai/x", "the provider rejected the credentials", "check the key")


def _write_reason(out: Path, cid: str, reason: str | None) -> None:
    p = record_path(out, cid)
    rec = json.loads(p.read_text())
    rec.update(failure_reason=reason, success=reason is None)
    p.write_text(json.dumps(rec))


# ---------------------------------------------------------------- not results are re-run
def test_cells_without_a_result_rerun_and_are_counted(tmp_path):
    cells = grid_cells(scenes=1, methods=("epog", "oracle"))
    out = tmp_path / "s"
    first = run_sweep(cells, outage_run_cell, out, progress=False)
    assert first.succeeded + first.failed == 3 and len(first.not_results) == 3 and not first.complete
    assert {r for _, r in first.not_results} == {"llm_error"}
    again = run_sweep(cells, fake_run_cell, out, progress=False)
    assert again.rerun_not_results == 3 and again.ran == 3 and again.complete and not again.not_results
    for reason in ("timeout", "interrupted"):
        cid = cell_id(cells[0])
        _write_reason(out, cid, reason)
        assert run_sweep(cells, fake_run_cell, out, progress=False).rerun_not_results == 1


def test_breaker_stops_after_consecutive_transport_failures(tmp_path):
    cells = grid_cells(scenes=3, methods=("epog", "llm"))  # 18 cells, none can reach the model
    summary = run_sweep(cells, outage_run_cell, tmp_path / "s", progress=False, breaker_after=3)
    assert summary.stopped and "3 cells in a row" in summary.stopped and "connection refused" in summary.stopped
    assert len(summary.not_results) == 3 and summary.not_run == len(cells) - 3


def test_breaker_counts_only_consecutive_failures(tmp_path):
    cells = grid_cells(scenes=3, methods=("epog", "oracle"))  # oracle cells succeed in between
    summary = run_sweep(cells, outage_run_cell, tmp_path / "s", progress=False, breaker_after=2)
    assert summary.stopped is None and summary.not_run == 0


# ---------------------------------------------------------------- identities and fingerprints
def test_record_of_another_cell_is_rerun(tmp_path):
    cells = grid_cells(scenes=1, methods=("epog",))
    out = tmp_path / "s"
    run_sweep(cells, fake_run_cell, out, progress=False)
    p = record_path(out, cell_id(cells[0]))
    rec = json.loads(p.read_text())
    rec["scene"] = "test/somewhere_else"
    p.write_text(json.dumps(rec))
    summary = run_sweep(cells, fake_run_cell, out, progress=False)
    assert summary.rerun_mismatched == (cell_id(cells[0]),)
    assert read_record(p, cell_id(cells[0])).scene == cells[0].scene


def test_ablation_name_is_in_the_fingerprint(tmp_path):
    cells = grid_cells(scenes=1, methods=("epog",))
    run_sweep(cells, fake_run_cell, tmp_path / "s", progress=False, sweep_config={"ablation": {"name": "procthor"}})
    with pytest.raises(SweepError, match="ablation=procthor"):
        run_sweep(cells, fake_run_cell, tmp_path / "s", progress=False, sweep_config={"ablation": {"name": "paper"}})


def test_transport_settings_are_not_identity():
    base = {"executor": {"reach_m": 1.5}, "llm": {"backend": "litellm", "model": "openai/m", "timeout_s": 60,
                                                  "max_retries": 3, "cache": "a.sqlite", "episode_timeout_s": 10}}
    moved = {**base, "llm": {**base["llm"], "timeout_s": 600, "max_retries": 0, "cache": "elsewhere/b.sqlite",
                             "episode_timeout_s": 0, "breaker_after": 9}}
    other_model = {**base, "llm": {**base["llm"], "model": "openai/other"}}
    [a], [b], [c] = (grid_cells(scenes=1, tasks=("bath",), methods=("epog",), settings=s)
                     for s in (base, moved, other_model))
    assert cell_id(a) == cell_id(b) != cell_id(c)
    assert fingerprint(a.settings()) == fingerprint(b.settings()) != fingerprint(c.settings())


def test_sweep_manifest_lists_its_cells(tmp_path):
    cells = grid_cells(scenes=1, methods=("epog",))
    run_sweep(cells, fake_run_cell, tmp_path / "s", progress=False)
    manifest = json.loads((tmp_path / "s" / "sweep.json").read_text())
    assert manifest["cells"][cell_id(cells[0])] == {"scene": cells[0].scene, "task": cells[0].task,
                                                    "method": "epog", "llm": "offline", "seed": 0}


@pytest.mark.parametrize("workers", [1, 2])
def test_setup_error_in_a_cell_stops_the_sweep_with_its_message(tmp_path, workers):
    cells = grid_cells(scenes=2, methods=("epog",))
    with pytest.raises(UserError, match="rejected the credentials") as err:
        run_sweep(cells, setup_error_run_cell, tmp_path / "s", workers=workers, progress=False)
    assert err.value.fix == "check the key"
    assert not list((tmp_path / "s" / "records").glob("*.json"))


# ---------------------------------------------------------------- interruption
_SWEEP = """
import sys
sys.path.insert(0, {tests!r})
from test_sweep_doubles import fake_run_cell, grid_cells
from epog_cli.bench.sweep import SweepInterrupted, run_sweep
try:
    run_sweep(grid_cells(scenes=4), fake_run_cell, {out!r}, workers=2, progress=False)
except SweepInterrupted as e:
    print("interrupted", e.signame, flush=True)
    sys.exit(143 if e.signame == "SIGTERM" else 130)
print("done", flush=True)
"""


def _group_alive(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    return True


def _interrupt_once(out: Path, how: str, env: dict) -> tuple[int, str]:
    proc = subprocess.Popen([sys.executable, "-c", _SWEEP.format(tests=str(TESTS), out=str(out))], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    before = len(list((out / "records").glob("*.json"))) if (out / "records").exists() else 0
    deadline = time.monotonic() + 60
    while (not (out / "records").exists() or len(list((out / "records").glob("*.json"))) <= before) \
            and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    time.sleep(0.1)  # workers are in the middle of their next cells
    if how == "SIGINT-group":   # Ctrl-C in a terminal
        os.killpg(proc.pid, signal.SIGINT)
    elif how == "SIGINT-coordinator":
        os.kill(proc.pid, signal.SIGINT)
    else:                       # `kill PID`
        os.kill(proc.pid, signal.SIGTERM)
    try:
        stdout, _ = proc.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        pytest.fail(f"the sweep hung after {how}")
    gone = time.monotonic() + 30
    while _group_alive(proc.pid) and time.monotonic() < gone:
        time.sleep(0.05)
    assert not _group_alive(proc.pid), f"processes left behind after {how}"
    return proc.returncode, stdout


KINDS = ("SIGINT-group", "SIGTERM", "SIGINT-coordinator")
INTERRUPTS = 6  # two of each kind (each kind alone, more times: the slow-marked variants)


@pytest.mark.parametrize("kinds", [KINDS, pytest.param(KINDS[:1], marks=pytest.mark.slow),
                                   pytest.param(KINDS[1:2], marks=pytest.mark.slow),
                                   pytest.param(KINDS[2:], marks=pytest.mark.slow)])
def test_interrupting_a_two_worker_sweep_again_and_again(tmp_path, kinds):
    out = tmp_path / "s"
    env = {**os.environ, "EPOG_TEST_SLEEP_S": "0.3"}
    total = len(grid_cells(scenes=4))
    for i in range(INTERRUPTS if len(kinds) > 1 else 10):
        how = kinds[i % len(kinds)]
        code, stdout = _interrupt_once(out, how, env)
        if stdout.strip() == "done":
            break
        assert code == (143 if how == "SIGTERM" else 130), stdout
        assert not list((out / "records").glob(".*.tmp")), "a half-written record was left"
        for p in (out / "records").glob("*.json"):
            assert read_record(p, p.stem) is not None, p
        fd = os.open(out / ".sweep.lock", os.O_RDWR)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)  # the lock was released
        finally:
            os.close(fd)
    done = len(list((out / "records").glob("*.json")))
    assert 0 < done <= total
    final = run_sweep(grid_cells(scenes=4), fake_run_cell, out, progress=False)
    assert final.complete and final.skipped == done


# ---------------------------------------------------------------- report
def test_report_warns_about_missing_mismatched_and_unfinished_cells(tmp_path, capsys):
    from epog_cli.commands.report import render_report

    cells = grid_cells(scenes=2, methods=("epog", "oracle"))  # 12 cells
    out = tmp_path / "s"
    run_sweep(cells, fake_run_cell, out, progress=False)
    full = render_report(out, "csv")
    capsys.readouterr()
    ids = [cell_id(c) for c in cells]
    record_path(out, ids[0]).unlink()                                    # missing
    _write_reason(out, ids[1], "llm_error")                              # not a result
    p = record_path(out, ids[2])
    rec = json.loads(p.read_text())
    rec["method"] = "oracle" if rec["method"] == "epog" else "epog"      # edited to another method
    p.write_text(json.dumps(rec))
    partial = render_report(out, "csv")
    err = capsys.readouterr().err
    assert "1 of 12 cells of this sweep have no record yet" in err
    assert "left out 1 cell(s) without a result (llm_error 1)" in err
    assert "left out 1 record(s) that are not their cell's" in err and "method:" in err
    assert partial != full
