"""Atomic writes with the renames' directory fsync deferred: every file's contents are still
fsynced before its rename (so a reader never sees half a file), the folder once at the end."""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_sweep_doubles import fake_run_cell, grid_cells  # noqa: E402

from epog_cli import atomic  # noqa: E402
from epog_cli.bench.records import read_record  # noqa: E402


@pytest.fixture
def syncs(monkeypatch):
    """Return {"dirs": [folders fsynced], "files": number of file fsyncs} as they happen."""
    seen: dict = {"dirs": [], "files": 0}
    real_dir, real_fsync = atomic.fsync_dir, os.fsync

    def fsync_dir(folder):
        seen["dirs"].append(os.path.abspath(folder))
        real_dir(folder)

    def fsync(fd):
        if not os.path.isdir(os.readlink(f"/proc/self/fd/{fd}")):
            seen["files"] += 1
        real_fsync(fd)

    monkeypatch.setattr(atomic, "fsync_dir", fsync_dir)
    monkeypatch.setattr(atomic.os, "fsync", fsync)
    return seen


def test_each_write_syncs_its_folder_unless_deferred(tmp_path, syncs):
    a, b = tmp_path / "a", tmp_path / "b"
    atomic.write_text_atomic(a / "x.json", "1")
    assert syncs["dirs"] == [str(a)] and syncs["files"] == 1
    syncs["dirs"].clear()
    with atomic.deferred_dir_sync(a):
        for i in range(5):
            atomic.write_text_atomic(a / f"{i}.json", str(i))
            assert (a / f"{i}.json").read_text() == str(i)  # visible at once, whole
        atomic.write_text_atomic(b / "y.json", "2")  # another folder: synced as before
        assert syncs["dirs"] == [str(b)]
    assert syncs["dirs"] == [str(b), str(a)] and syncs["files"] == 7  # contents: every file, every time
    syncs["dirs"].clear()
    atomic.write_text_atomic(a / "after.json", "3")  # the deferral ended with the block
    assert syncs["dirs"] == [str(a)]


def test_the_folder_is_synced_on_an_error_and_nested_blocks_keep_it_deferred(tmp_path, syncs):
    a = tmp_path / "a"
    with pytest.raises(RuntimeError):
        with atomic.deferred_dir_sync(a):
            with atomic.deferred_dir_sync(a):
                atomic.write_text_atomic(a / "0.json", "0")
            atomic.write_text_atomic(a / "1.json", "1")  # still inside the outer block
            assert syncs["dirs"] == [str(a)]  # the inner block's own sync on leaving
            raise RuntimeError("stop")
    assert syncs["dirs"] == [str(a), str(a)] and not list(a.glob(".*.tmp"))


def test_a_serial_sweep_syncs_its_records_folder_once(tmp_path, syncs):
    from epog_cli.bench.sweep import run_sweep

    cells = grid_cells(scenes=2)
    out = tmp_path / "s"
    summary = run_sweep(cells, fake_run_cell, out, progress=False)
    assert summary.ran == len(cells) == 18
    records = str(out / "records")
    assert syncs["dirs"].count(records) == 1 and syncs["files"] == len(cells) + 1  # + sweep.json
    assert all(read_record(p, p.stem) is not None for p in (out / "records").glob("*.json"))
    assert len(json.loads((out / "sweep.json").read_text())["cells"]) == len(cells)


def test_a_worker_process_leaves_the_sync_to_the_coordinator(tmp_path, syncs):
    a = tmp_path / "a"
    with atomic.deferred_dir_sync(a):  # the coordinator
        atomic.defer_dir_sync(a)  # what run_ablation_cell does in a pool process (here: the same one)
        atomic.write_text_atomic(a / "0.json", "0")
        assert syncs["dirs"] == []
    assert syncs["dirs"] == [str(a)]
