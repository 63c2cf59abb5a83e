"""Sweeps: resume after SIGKILL, corrupt records, incompatible directories, and the same records
whether run serially, in a process pool, on Dask or through submitit."""

from __future__ import annotations

import fcntl
import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

TESTS = Path(__file__).resolve().parent
sys.path.insert(0, str(TESTS))
from test_sweep_doubles import (  # noqa: E402
    broken_run_cell,
    crashing_run_cell,
    fake_run_cell,
    grid_cells,
    records_without_times as _records,
)

from epog_cli.bench.cells import Cell, cell_id  # noqa: E402
from epog_cli.bench.records import read_record  # noqa: E402
from epog_cli.bench.launchers import slurm_parameters  # noqa: E402
from epog_cli.bench.sweep import run_sweep  # noqa: E402
from epog_cli.bench.sweep_dir import record_path  # noqa: E402
from epog_cli.commands.report import render_report  # noqa: E402
from epog_cli.bench.sweep_dir import SweepError  # noqa: E402
from epog_cli.errors import UserError  # noqa: E402

def _runs(markers: Path) -> dict[tuple, int]:
    counts: dict[tuple, int] = {}
    for p in markers.iterdir() if markers.exists() else ():
        key = tuple(p.name.split("~")[:4])
        counts[key] = counts.get(key, 0) + 1
    return counts


def _key(c: Cell) -> tuple:
    return (c.scene.replace("/", "%"), c.task, c.method, str(c.seed))


@pytest.fixture
def markers(tmp_path, monkeypatch):
    d = tmp_path / "markers"
    monkeypatch.setenv("EPOG_TEST_MARKERS", str(d))
    return d


def test_resume_skips_recorded_cells(tmp_path, markers):
    cells = grid_cells(scenes=2)
    first = run_sweep(cells, fake_run_cell, tmp_path / "s", progress=False)
    assert (first.total, first.ran, first.skipped) == (18, 18, 0) and first.complete
    again = run_sweep(cells, fake_run_cell, tmp_path / "s", progress=False)
    assert (again.ran, again.skipped) == (0, 18) and sum(_runs(markers).values()) == 18
    assert again.succeeded == first.succeeded and again.failed == first.failed > 0
    sweep = json.loads((tmp_path / "s" / "sweep.json").read_text())
    assert {"fingerprint", "methods", "config", "versions", "git_commit", "code_version"} <= set(sweep)


def test_corrupt_and_mismatched_records_rerun_only_their_cells(tmp_path, markers):
    cells = grid_cells(scenes=2)
    out = tmp_path / "s"
    run_sweep(cells, fake_run_cell, out, progress=False)
    ids = sorted(cell_id(c) for c in cells)
    truncated, swapped = record_path(out, ids[3]), record_path(out, ids[7])
    truncated.write_text(truncated.read_text()[:100])
    swapped.write_text(record_path(out, ids[8]).read_text())  # a valid record, but of another cell
    before = _runs(markers)
    summary = run_sweep(cells, fake_run_cell, out, progress=False)
    assert sorted(summary.rerun_corrupt) == sorted([ids[3], ids[7]]) and summary.ran == 2
    after = _runs(markers)
    rerun = {k for k in after if after[k] != before.get(k)}
    by_id = {cell_id(c): c for c in cells}
    assert rerun == {_key(by_id[ids[3]]), _key(by_id[ids[7]])}
    assert read_record(truncated, ids[3]) is not None and read_record(swapped, ids[7]) is not None


def test_incompatible_directory_is_refused(tmp_path):
    out = tmp_path / "s"
    run_sweep(grid_cells(scenes=1), fake_run_cell, out, progress=False)
    other = grid_cells(scenes=1, settings={"executor": {"reach_m": 2.0}, "llm": {"backend": "offline"}})
    with pytest.raises(SweepError, match="another config"):
        run_sweep(other, fake_run_cell, out, progress=False)
    tweaked = [c.with_settings({**c.settings(), "method": {"name": c.method, "search": "dfs"}}) if c.method == "epog"
               else c for c in grid_cells(scenes=1)]
    with pytest.raises(SweepError, match="method 'epog'"):
        run_sweep(tweaked, fake_run_cell, out, progress=False)
    # narrowing the sweep or adding a method is compatible
    run_sweep(grid_cells(scenes=1, methods=("epog",)), fake_run_cell, out, progress=False)
    run_sweep(grid_cells(scenes=1, methods=("explore_pog",)), fake_run_cell, out, progress=False)
    manifest = json.loads((out / "sweep.json").read_text())
    assert set(manifest["methods"]) == {"llm", "epog", "oracle", "explore_pog"}
    manifest["code_version"] = "0.0.1+src.0123456789ab"  # other source, same results versions: it resumes
    (out / "sweep.json").write_text(json.dumps(manifest))
    assert run_sweep(grid_cells(scenes=1), fake_run_cell, out, progress=False).ran == 0
    manifest = json.loads((out / "sweep.json").read_text())
    manifest["results"]["executor"] = 0
    (out / "sweep.json").write_text(json.dumps(manifest))
    with pytest.raises(SweepError, match="executor 0"):
        run_sweep(grid_cells(scenes=1), fake_run_cell, out, progress=False)


def test_a_bumped_method_version_is_refused_in_its_old_sweep(tmp_path, monkeypatch):
    from epog_cli import versions

    out = tmp_path / "s"
    run_sweep(grid_cells(scenes=1), fake_run_cell, out, progress=False)
    monkeypatch.setattr(versions, "METHOD_VERSIONS", {**versions.METHOD_VERSIONS, "oracle": 99})
    with pytest.raises(SweepError, match="method 'oracle' with another method config or results version"):
        run_sweep(grid_cells(scenes=1), fake_run_cell, out, progress=False)


def test_records_without_manifest_and_busy_directories_are_refused(tmp_path):
    out = tmp_path / "s"
    (out / "records").mkdir(parents=True)
    (out / "records" / "0123456789abcdef.json").write_text("{}")
    with pytest.raises(SweepError, match="no sweep.json"):
        run_sweep(grid_cells(scenes=1), fake_run_cell, out, progress=False)
    busy = tmp_path / "b"
    busy.mkdir()
    fd = os.open(busy / ".sweep.lock", os.O_CREAT | os.O_RDWR)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        with pytest.raises(SweepError, match="another sweep"):
            run_sweep(grid_cells(scenes=1), fake_run_cell, busy, progress=False)
    finally:
        os.close(fd)
    with pytest.raises(SweepError, match="launcher"):
        run_sweep(grid_cells(scenes=1), fake_run_cell, busy, launcher="ray", progress=False)


def test_crashing_and_invalid_episodes_are_reported_not_recorded(tmp_path, markers):
    cells = grid_cells(scenes=1, methods=("epog", "crash"))
    out = tmp_path / "s"
    summary = run_sweep(cells, crashing_run_cell, out, progress=False)
    crashed = {cell_id(c) for c in cells if c.method == "crash"}
    assert {cid for cid, _ in summary.errors} == crashed and not summary.complete
    assert all("episode exploded" in msg for _, msg in summary.errors)
    assert all((out / "errors" / f"{cid}.txt").exists() and not record_path(out, cid).exists() for cid in crashed)
    again = run_sweep(cells, crashing_run_cell, out, progress=False)
    assert again.skipped == 3 and len(again.errors) == 3  # only the crashed cells are retried
    bad = run_sweep(grid_cells(scenes=1, methods=("llm",)), broken_run_cell, tmp_path / "b", progress=False)
    assert len(bad.errors) == 3 and all("RecordError" in msg for _, msg in bad.errors)
    assert not list((tmp_path / "b" / "records").glob("*.json"))


def test_serial_and_two_workers_give_byte_identical_csv(tmp_path):
    cells = grid_cells(scenes=2, tasks=("breakfast", "bath"))
    run_sweep(cells, fake_run_cell, tmp_path / "serial", progress=False)
    run_sweep(cells, fake_run_cell, tmp_path / "pool", workers=2, progress=False)
    run_sweep(cells, fake_run_cell, tmp_path / "fresh", workers=2, progress=False, tasks_per_child=1)
    assert _records(tmp_path / "serial") == _records(tmp_path / "pool") == _records(tmp_path / "fresh")
    csv_serial = render_report(tmp_path / "serial", "csv")
    assert csv_serial == render_report(tmp_path / "pool", "csv") and csv_serial.count("\n") == 1 + 3 * 3


def test_on_tail_runs_once_when_fewer_cells_are_left_than_workers(tmp_path):
    cells = grid_cells(scenes=2, tasks=("breakfast", "bath", "tea_relax"))  # 6 scene groups of 3 cells
    calls: list[int] = []
    out = tmp_path / "pool"

    def on_tail():  # the coordinator's hook: one worker is idle, the other has at most its group left
        calls.append(len(list((out / "records").glob("*.json"))))

    run_sweep(cells, fake_run_cell, out, workers=2, progress=False, on_tail=on_tail)
    run_sweep(cells, fake_run_cell, tmp_path / "serial", progress=False)
    assert len(calls) == 1 and len(cells) - 3 <= calls[0] <= len(cells)
    assert _records(out) == _records(tmp_path / "serial")


def test_dask_local_cluster_gives_the_same_records(tmp_path):
    cells = grid_cells(scenes=2, tasks=("breakfast", "bath"))
    run_sweep(cells, fake_run_cell, tmp_path / "serial", progress=False)
    summary = run_sweep(cells, fake_run_cell, tmp_path / "dask", launcher="dask", workers=2, progress=False)
    assert summary.complete and summary.ran == len(cells)
    assert _records(tmp_path / "serial") == _records(tmp_path / "dask")


def test_submitit_submission_path_gives_the_same_records(tmp_path):
    cells = grid_cells(scenes=1)
    run_sweep(cells, fake_run_cell, tmp_path / "serial", progress=False)
    summary = run_sweep(cells, fake_run_cell, tmp_path / "slurm", launcher="slurm", cluster="debug", progress=False)
    assert summary.complete and _records(tmp_path / "serial") == _records(tmp_path / "slurm")
    params = slurm_parameters({"partition": "gpu", "timeout_min": 30, "mem_gb": 4}, workers=16)
    assert params == {"name": "epog-sweep", "cpus_per_task": 1, "timeout_min": 30, "mem_gb": 4,
                      "slurm_partition": "gpu", "slurm_array_parallelism": 16}
    assert "slurm_partition" not in slurm_parameters({"partition": "gpu"}, workers=2, cluster="debug")


_KILL_SCRIPT = """
import sys
sys.path.insert(0, {tests!r})
from test_sweep_doubles import fake_run_cell, grid_cells
from epog_cli.bench.sweep import run_sweep
cells = grid_cells(scenes=6)
print("started", flush=True)
run_sweep(cells, fake_run_cell, {out!r}, progress=False)
print("done", flush=True)
"""


def _count(records: Path) -> int:
    return len(list(records.glob("*.json"))) if records.exists() else 0


def _run_until_killed(script: str, records: Path, target: int, extra_s: float, env: dict) -> bool:
    """Run the sweep script and SIGKILL it once ``target`` records exist plus ``extra_s`` seconds
    (a random moment that follows the sweep's progress, not the machine's speed); return whether
    it finished before the kill."""
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True, env=env,
                            start_new_session=True)
    assert proc.stdout.readline().strip() == "started"
    deadline = time.monotonic() + 30
    while _count(records) < target and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.001)
    time.sleep(extra_s)
    finished = proc.poll() is not None
    if not finished:
        os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)
    return finished


def test_sweep_killed_twenty_times_resumes_to_the_uninterrupted_table(tmp_path, monkeypatch):
    cells = grid_cells(scenes=6)
    reference = tmp_path / "reference"
    run_sweep(cells, fake_run_cell, reference, progress=False)
    out, markers = tmp_path / "killed", tmp_path / "markers"
    env = {**os.environ, "EPOG_TEST_MARKERS": str(markers), "EPOG_TEST_SLEEP_S": "0.01"}
    script = _KILL_SCRIPT.format(tests=str(TESTS), out=str(out))
    rng = random.Random(20261212)
    by_key = {_key(c): cell_id(c) for c in cells}
    kills, progress = 0, []
    for _ in range(20):
        done_before = {p.stem for p in (out / "records").glob("*.json")} if out.exists() else set()
        runs_before = _runs(markers)
        target = len(done_before) + rng.randint(0, 3)
        finished = _run_until_killed(script, out / "records", target, rng.uniform(0.0, 0.012), env)
        kills += not finished
        progress.append(_count(out / "records"))
        for p in (out / "records").glob("*.json"):  # atomic writes: never a half record
            assert read_record(p, p.stem) is not None, p
        runs_after = _runs(markers)
        rerun_done = [k for k, n in runs_after.items() if n != runs_before.get(k, 0) and by_key[k] in done_before]
        assert rerun_done == [], "a finished cell ran again"
    monkeypatch.setenv("EPOG_TEST_MARKERS", str(markers))
    final = run_sweep(cells, fake_run_cell, out, progress=False)
    assert final.complete and kills == 20 and 0 < progress[-1] < len(cells), (kills, progress)
    assert sorted(p.stem for p in (out / "records").glob("*.json")) == sorted(by_key.values())
    assert _records(out) == _records(reference)
    assert render_report(out, "csv") == render_report(reference, "csv")
    assert render_report(out, "latex") == render_report(reference, "latex")
    runs = _runs(markers)
    assert set(runs) == set(by_key) and len(cells) < sum(runs.values()) <= len(cells) + kills


def test_slurm_executor_is_built_from_the_config(tmp_path, monkeypatch):
    from epog_cli.bench.launchers import submitit_executor

    monkeypatch.setenv("PATH", str(tmp_path / "empty"))
    with pytest.raises(SweepError, match="SLURM is not available"):
        run_sweep(grid_cells(scenes=1), fake_run_cell, tmp_path / "s", launcher="slurm", progress=False)
    assert not (tmp_path / "s").exists()
    fake_bin = tmp_path / "bin"  # a stand-in srun so submitit builds its SLURM executor offline
    fake_bin.mkdir()
    (fake_bin / "srun").write_text("#!/bin/sh\nexit 0\n")
    (fake_bin / "srun").chmod(0o755)
    monkeypatch.setenv("PATH", f"{fake_bin}:{os.environ.get('PATH', '')}")
    ex = submitit_executor(tmp_path / "s", 8, "slurm", {"partition": "gpu", "qos": "low", "timeout_min": 30,
                                                        "mem_gb": 4})
    script = ex._executor._make_submission_file_text("python -m job", "uid")
    for line in ("#SBATCH --partition=gpu", "#SBATCH --qos=low", "#SBATCH --cpus-per-task=1", "#SBATCH --time=30",
                 "#SBATCH --mem=4GB", "#SBATCH --job-name=epog-sweep"):
        assert line in script, line
    assert ex._executor.parameters["array_parallelism"] == 8


def test_unpicklable_episode_function_is_refused_before_anything_runs(tmp_path):
    with pytest.raises(TypeError, match="module-level function"):
        run_sweep(grid_cells(scenes=1), lambda cell: fake_run_cell(cell), tmp_path / "s", workers=2, progress=False)
    assert not (tmp_path / "s").exists()


def test_the_sweep_library_speaks_in_its_own_errors():
    """Library code raises a domain error; only the command layer makes it the CLI's one-line
    UserError (tests/test_bench_ablate.py checks that translation)."""
    import pickle

    err = SweepError("results/x", "another sweep is running in this directory", "wait for it")
    assert not isinstance(err, UserError) and str(err) == "results/x: another sweep is running in this directory (wait for it)"
    again = pickle.loads(pickle.dumps(err))
    assert (again.what, again.problem, again.fix) == (err.what, err.problem, err.fix)
