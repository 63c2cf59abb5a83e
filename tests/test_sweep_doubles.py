"""Test doubles for the sweep tests: a deterministic fake episode (``fake_run_cell``).

It derives a record from the cell alone (sha256 of scene, task, method, seed), so the same cell
always gives the same record, and leaves a marker file per run when ``EPOG_TEST_MARKERS`` names a
folder (to count runs), sleeping ``EPOG_TEST_SLEEP_S`` seconds first. Collected by pytest but
holds no tests; the sweep tests import it as a top-level module so worker processes can unpickle it.
"""

from __future__ import annotations

import hashlib
import json
import os
import time
import uuid
from pathlib import Path

TIMES = ("wall_time_s", "planner_time_s")  # fields that differ between identical runs
FAIL_EVERY = 4  # about one episode in four fails


def _h(*parts: object) -> int:
    return int(hashlib.sha256("|".join(map(str, parts)).encode()).hexdigest()[:12], 16)


def fake_run_cell(cell) -> dict:
    """Return a deterministic fake record for ``cell`` (a test double of the episode runner)."""
    t0 = time.perf_counter()
    markers = os.environ.get("EPOG_TEST_MARKERS")
    if markers:
        Path(markers).mkdir(parents=True, exist_ok=True)
        (Path(markers) / f"{cell.scene.replace('/', '%')}~{cell.task}~{cell.method}~{cell.seed}~{uuid.uuid4().hex}").touch()
    time.sleep(float(os.environ.get("EPOG_TEST_SLEEP_S", "0")))
    h = _h(cell.scene, cell.task, cell.method, cell.seed)
    success = cell.method == "oracle" or h % FAIL_EVERY != 0
    return {
        "success": success,
        "failure_reason": None if success else "unresolved_exception",
        "explored_nodes": 20 + h % 40,
        "travel_distance_m": round(10.0 + (h >> 8) % 400 / 10.0, 2),
        "actions": [f"Walk({cell.scene}|room)", f"Pick(Apple|{h % 7}|0, CounterTop|1|0)"],
        "exceptions": [{"type": "blocked", "action": "Pick(Apple|1|0, CounterTop|1|0)", "resolved": success}],
        "replans": h % 3, "llm_calls": h % 5, "tokens_in": 10 * (h % 5), "tokens_out": 3 * (h % 5),
        "cost_usd": 0.0, "planner_time_s": time.perf_counter() - t0,
        "path": [[0.0, 0.0], [float(h % 5), 1.5]],
    }


def crashing_run_cell(cell) -> dict:
    """Raise for method ``crash``, else behave like :func:`fake_run_cell` (tests crash handling)."""
    if cell.method == "crash":
        raise RuntimeError("episode exploded")
    return fake_run_cell(cell)


def make_record(cell_id: str = "0123456789abcdef", **fields) -> dict:
    """Return a complete, valid record dict with fixed provenance; ``fields`` override any key."""
    rec = {
        "schema": "epog-record/2", "cell_id": cell_id, "scene": "paper/breakfast_00", "task": "breakfast",
        "method": "epog", "llm": "offline", "seed": 0, "success": True, "failure_reason": None,
        "explored_nodes": 10, "travel_distance_m": 20.0, "actions": ["Pick(Apple|1|0, CounterTop|1|0)"],
        "exceptions": [{"type": "blocked", "action": "Pick(Apple|1|0, CounterTop|1|0)", "resolved": True}],
        "replans": 0, "llm_calls": 0, "tokens_in": 0, "tokens_out": 0, "cost_usd": 0.0,
        "planner_time_s": 0.01, "wall_time_s": 0.5,
        "config": {"llm": {"backend": "offline"}, "executor": {"reach_m": 1.5}, "method": {"name": "epog"}},
        "versions": {"epog": "0.1.0", "numpy": "2.4.6", "python": "3.11.7"}, "git_commit": "unknown",
        "path": [[0.0, 0.0], [1.0, 2.0]],
    }
    rec.update(fields)
    if "method" in fields and "config" not in fields:
        rec["config"] = {**rec["config"], "method": {"name": fields["method"]}}
    return rec


def grid_cells(scenes: int = 3, tasks=("breakfast", "tea_relax", "bath"), methods=("llm", "epog", "oracle"),
               settings: dict | None = None) -> list:
    """Return a small sweep: ``scenes`` scenes per task × methods, each cell carrying ``settings``."""
    from epog_cli.bench.cells import Cell

    base = settings if settings is not None else {"executor": {"reach_m": 1.5}, "llm": {"backend": "offline"}}
    return [Cell(scene=f"test/{t}_{i:02d}", task=t, method=m).with_settings({**base, "method": {"name": m}})
            for t in tasks for i in range(scenes) for m in methods]


def broken_run_cell(cell) -> dict:
    """Return a record missing its required fields (tests that invalid records are refused)."""
    return {"success": True}


def records_without_times(out: Path) -> dict[str, dict]:
    """Return {cell id: record without its timings} for the sweep directory ``out``."""
    recs = {}
    for p in sorted((out / "records").glob("*.json")):
        rec = json.loads(p.read_text())
        recs[p.stem] = {k: v for k, v in rec.items() if k not in TIMES}
    return recs
