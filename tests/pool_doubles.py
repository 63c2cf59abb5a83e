"""Test double for the pool tests: :func:`pid_run_cell` behaves like ``fake_run_cell`` and leaves a
marker naming the process that ran the cell and when (``EPOG_TEST_PIDS``). Holds no tests;
imported as a top-level module so pool workers can unpickle it."""

from __future__ import annotations

import os
import time
from pathlib import Path

from test_sweep_doubles import fake_run_cell


def pid_run_cell(cell) -> dict:
    """Return ``fake_run_cell(cell)``, leaving the marker ``<ns>~<pid>~<scene>~<task>~<method>``."""
    folder = Path(os.environ["EPOG_TEST_PIDS"])
    folder.mkdir(parents=True, exist_ok=True)
    (folder / f"{time.monotonic_ns():020d}~{os.getpid()}~{cell.scene.replace('/', '%')}~{cell.task}~{cell.method}").touch()
    return fake_run_cell(cell)
