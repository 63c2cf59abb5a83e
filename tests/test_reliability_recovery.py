"""Issue 25, points 6 and 9: a full disk, a dead pool worker, SIGTERM during an import, a rejected
key and a junk sweep.json — each says what is wrong in one line, loses nothing and leaves nothing
behind.

The full disk is a real 1 MiB tmpfs where this machine lets the test mount one (as root; skipped
elsewhere) and, everywhere, ENOSPC raised at the atomic writer's write seam (``atomic._write``).
Before: ``OSError`` errno 28 from ``note_error`` → ``write_bytes_atomic`` crashed the coordinator
with a traceback; one dead worker aborted the whole sweep (``BrokenProcessPool``, exit 1); SIGTERM
left ``.X.importing-<pid>``; a 401 on the first call left a 12 KB ``llm-cache.sqlite``; with a junk
sweep.json `epog report` said nothing and `epog ablate` only "choose another --out"."""

from __future__ import annotations

import errno
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from functools import partial
from pathlib import Path

import pytest
from openai_standin import MODEL, StandIn
from pool_doubles import dying_once_run_cell
from test_sweep_doubles import fake_run_cell, grid_cells, records_without_times

import epog_cli.atomic as atomic
from epog_cli.bench.sweep import run_sweep
from epog_cli.cli import main
from epog_cli.errors import DiskFullError

SWEEP = ["ablation=paper", "ablation.scenes=[paper/breakfast_00]", "ablation.methods=[oracle]", "ablation.seeds=[0,1]"]


def cli(capsys, *argv: str) -> tuple[int, str]:
    with pytest.raises(SystemExit) as done:
        main(list(argv))
    return int(done.value.code or 0), capsys.readouterr().err


def fill_after(monkeypatch, writes: int) -> list[int]:
    """Make the atomic writer's write seam raise ENOSPC after ``writes`` writes (a full disk)."""
    count = [0]
    real = atomic._write

    def write(fd, data):
        count[0] += 1
        if count[0] > writes:
            raise OSError(errno.ENOSPC, "No space left on device")
        real(fd, data)

    monkeypatch.setattr(atomic, "_write", write)
    return count


# ---------------------------------------------------------------------------- point 6: disk full
def test_a_full_disk_mid_sweep_stops_it_whole_and_resumable(tmp_path, monkeypatch):
    cells = grid_cells(scenes=2, tasks=("breakfast",))
    fill_after(monkeypatch, 3)  # sweep.json and two records, then the disk is full
    with pytest.raises(DiskFullError) as err:
        run_sweep(cells, fake_run_cell, tmp_path / "s", progress=False)
    assert err.value.exit_code == 1 and str(tmp_path / "s") in str(err.value) and "bytes free" in str(err.value)
    kept = sorted(p.name for p in (tmp_path / "s" / "records").iterdir())
    assert len(kept) == 2 and not [n for n in kept if n.endswith(".tmp")]  # whole records, no temp left
    monkeypatch.undo()
    again = run_sweep(cells, fake_run_cell, tmp_path / "s", progress=False)
    assert again.skipped == 2 and again.ran == 4 and again.complete
    run_sweep(cells, fake_run_cell, tmp_path / "clean", progress=False)
    assert records_without_times(tmp_path / "s") == records_without_times(tmp_path / "clean")


def test_a_full_disk_is_one_line_exit_1_then_the_same_command_resumes(tmp_path, capsys, monkeypatch):
    out = tmp_path / "s"
    fill_after(monkeypatch, 3)  # sweep.json, the scene cache and the first record
    code, err = cli(capsys, "ablate", "--out", str(out), *SWEEP)
    lines = [ln for ln in err.splitlines() if ln.startswith("epog: error")]
    assert code == 1 and len(lines) == 1 and "Traceback" not in err, err
    assert lines[0].startswith(f"epog: error: {out}: the disk is full (") and "bytes free)" in lines[0]
    assert "run the same command again" in lines[0]
    assert len(list((out / "records").glob("*.json"))) == 1
    monkeypatch.undo()
    code, err = cli(capsys, "ablate", "--out", str(out), *SWEEP)
    assert code == 0 and "2 cells, 1 already recorded, 1 run now" in err


def _mount_tmpfs(where: Path, size: str) -> bool:
    if os.geteuid() != 0 or shutil.which("mount") is None:
        return False
    where.mkdir()
    return subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(where)],
                          capture_output=True).returncode == 0


def test_a_really_full_tmpfs_mid_sweep(tmp_path):
    """The same on a real 1 MiB tmpfs, filled but for a few records' room."""
    disk = tmp_path / "tiny"
    if not _mount_tmpfs(disk, "1m"):
        pytest.skip("cannot mount a tmpfs here (needs root)")
    try:
        cells = grid_cells(scenes=10, tasks=("breakfast",))
        run_sweep(cells[:1], fake_run_cell, disk / "probe", progress=False)
        record_size = max(p.stat().st_size for p in (disk / "probe" / "records").iterdir())
        shutil.rmtree(disk / "probe")
        free = shutil.disk_usage(disk).free
        filler = disk / "filler"
        filler.write_bytes(b"\0" * max(0, free - 12 * record_size - 4096 * 8))
        with pytest.raises(DiskFullError) as err:
            run_sweep(cells, fake_run_cell, disk / "s", progress=False)
        assert "bytes free" in str(err.value) and str(disk / "s") in str(err.value)
        written = list((disk / "s" / "records").glob("*.json"))
        assert 0 < len(written) < len(cells) and not list((disk / "s" / "records").glob(".*.tmp"))
        assert all(json.loads(p.read_text())["cell_id"] == p.stem for p in written)  # every one whole
        filler.unlink()
        again = run_sweep(cells, fake_run_cell, disk / "s", progress=False)
        assert again.skipped == len(written) and again.complete
    finally:
        subprocess.run(["umount", "-l", str(disk)], capture_output=True)


# ---------------------------------------------------------------------------- point 9
def test_a_dead_pool_worker_costs_only_its_own_cell(tmp_path):
    cells = grid_cells(scenes=2, tasks=("breakfast", "bath"))  # 4 groups x (llm, epog, oracle)
    marks = tmp_path / "marks"
    marks.mkdir()
    summary = run_sweep(cells, partial(dying_once_run_cell, folder=str(marks)), tmp_path / "s", workers=2,
                        progress=False)
    assert len(summary.errors) == 1 and summary.succeeded + summary.failed == len(cells) - 1
    cid, message = summary.errors[0]
    assert "the pool worker running this cell died (killed by signal 9" in message
    died = [m for m in marks.iterdir() if m.name.startswith("ran~test%breakfast_00~epog~")]
    assert len(died) == 1  # it was not run again in the new pool
    assert (tmp_path / "s" / "errors" / f"{cid}.txt").exists()


def test_sigterm_during_an_import_leaves_no_staging_folder(tmp_path):
    src = tmp_path / "train.jsonl"
    house = (Path(__file__).resolve().parents[2] / "shared" / "data" / "procthor10k-houses" /
             "ai2thor_train_4.json").read_text()
    with src.open("w") as f:
        for _ in range(300):
            f.write(json.dumps(json.loads(house)) + "\n")
    out = tmp_path / "sets" / "big"
    proc = subprocess.Popen([str(Path(sys.executable).with_name("epog")), "scenes", "import", str(src), "--out",
                             str(out)], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while not list((tmp_path / "sets").glob(".big.importing-*")) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert list((tmp_path / "sets").glob(".big.importing-*")), "the import did not start"
    time.sleep(0.5)
    proc.send_signal(signal.SIGTERM)
    err = proc.communicate(timeout=60)[1]
    assert proc.returncode == 130 and "Traceback" not in err, err  # as Ctrl-C: interrupted, cleaned up
    assert not (tmp_path / "sets").exists()  # no staging folder, no half set (nor the parent it made)


def test_a_rejected_key_on_the_first_call_leaves_no_cache_file(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("OPENAI_API_KEY", "sk-standin-0000000000")
    out = tmp_path / "runs"
    with StandIn("401", models_ok=True) as server:
        code, err = cli(capsys, "run", "--out", str(out), "scene.id=paper/breakfast_00", "task=breakfast",
                        "method=llm", "llm=litellm", f"llm.model=openai/{MODEL}", f"llm.api_base={server.base}",
                        "llm.max_retries=0")
        assert server.calls == 1
    assert code == 2 and "rejected the credentials" in err and len(err.strip().splitlines()) == 2  # model line + error
    assert not (out / "llm-cache.sqlite").exists() and not list(out.rglob("*.json"))


def test_a_junk_sweep_json_is_named_with_its_repair_and_the_repair_works(tmp_path, capsys):
    out = tmp_path / "s"
    assert cli(capsys, "ablate", "--out", str(out), *SWEEP)[0] == 0
    (out / "sweep.json").write_text("{not json")
    code, err = cli(capsys, "report", str(out))
    assert code == 0 and f"{out / 'sweep.json'} is not JSON" in err and f"rm {out / 'sweep.json'}" in err
    code, err = cli(capsys, "ablate", "--out", str(out), *SWEEP)
    assert code == 2 and f"{out / 'sweep.json'}: is not JSON" in err and "the 2 record(s) beside it are untouched" in err
    (out / "sweep.json").unlink()  # the repair the message gives
    code, err = cli(capsys, "ablate", "--out", str(out), *SWEEP)
    assert code == 0 and "2 cells, 2 already recorded, 0 run now" in err
    assert json.loads((out / "sweep.json").read_text())["fingerprint"]
