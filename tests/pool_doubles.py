"""Test doubles for the pool tests, behaving like ``fake_run_cell`` (given their folder as an
argument — pool workers fork from a server started earlier, with its environment). Holds no
tests; imported as a top-level module so pool workers can unpickle it."""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path

from test_sweep_doubles import fake_run_cell


def pid_run_cell(cell, folder: str) -> dict:
    """Return ``fake_run_cell(cell)``, leaving the marker ``<ns>~<pid>~<scene>~<task>~<method>`` in
    ``folder``."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / f"{time.monotonic_ns():020d}~{os.getpid()}~{cell.scene.replace('/', '%')}~{cell.task}~{cell.method}").touch()
    return fake_run_cell(cell)


def gated_run_cell(cell, gate: str) -> dict:
    """Return ``fake_run_cell(cell)``; an ``oracle`` cell first waits (at most 10 s) for the file
    ``gate/go`` and then leaves ``gate/oracle-done``."""
    gate = Path(gate)
    if cell.method == "oracle":
        deadline = time.monotonic() + 10.0
        while not (gate / "go").exists() and time.monotonic() < deadline:
            time.sleep(0.01)
        (gate / "oracle-done").touch()
    return fake_run_cell(cell)


def dying_run_cell(cell, folder: str) -> dict:
    """Return ``fake_run_cell(cell)``; an ``oracle`` cell first kills its worker process (as the
    kernel's OOM killer would), without a word to the pool, after ``folder/oracle-started``."""
    if cell.method == "oracle":
        Path(folder, "oracle-started").touch()
        os._exit(9)
    return fake_run_cell(cell)


def dying_once_run_cell(cell, folder: str) -> dict:
    """Return ``fake_run_cell(cell)`` (leaving ``folder/ran~<scene>~<method>~<ns>``); the ``epog`` cell of
    ``test/breakfast_00`` kills its worker (as the OOM killer would) mid-episode, every time it runs."""
    Path(folder, f"ran~{cell.scene.replace('/', '%')}~{cell.method}~{time.monotonic_ns()}").touch()
    if cell.method == "epog" and cell.scene == "test/breakfast_00":
        time.sleep(0.2)
        os.kill(os.getpid(), signal.SIGKILL)
    time.sleep(0.1)
    return fake_run_cell(cell)
