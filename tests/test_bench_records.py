"""Records: the DESIGN.md §9 schema, validation, atomic writing, corrupt-file detection, provenance."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_sweep_doubles import make_record  # noqa: E402

from epog_cli.bench.records import RecordError, provenance, read_record, validate_record, write_record  # noqa: E402
from epog_cli.vocabulary import FAILURE_REASONS  # noqa: E402

DESIGN_FIELDS = ["cell_id", "scene", "task", "method", "llm", "seed", "success", "failure_reason",
                 "explored_nodes", "travel_distance_m", "actions", "exceptions", "replans", "llm_calls",
                 "tokens_in", "tokens_out", "cost_usd", "planner_time_s", "wall_time_s", "config", "versions",
                 "git_commit"]


def test_record_round_trip_keeps_design_field_names(tmp_path):
    path = write_record(tmp_path / "r.json", make_record())
    data = json.loads(path.read_text())
    assert set(DESIGN_FIELDS) <= set(data) and data["schema"] == "epog-record/2" and data["path"] == [[0.0, 0.0], [1.0, 2.0]]
    assert {k: v for k, v in data["exceptions"][0].items() if v not in (None, "", [], 0)} == {
        "type": "blocked", "action": "Pick(Apple|1|0, CounterTop|1|0)", "resolved": True}
    rec = read_record(path)
    assert rec is not None and rec.to_dict() == data
    assert path.read_text() == json.dumps(data, sort_keys=True, indent=2) + "\n"  # canonical


def test_undeclared_fields_are_refused_and_nothing_is_written(tmp_path):
    with pytest.raises(RecordError, match="error_text"):
        write_record(tmp_path / "r.json", make_record(error_text="raw model text"))
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("damage", ["truncate", "garbage", "empty", "not_object"])
def test_damaged_files_read_as_none(tmp_path, damage):
    path = write_record(tmp_path / "r.json", make_record())
    text = path.read_text()
    path.write_text({"truncate": text[: len(text) // 2], "garbage": "\x00\x01{{", "empty": "",
                     "not_object": "[1, 2]"}[damage])
    assert read_record(path) is None


def test_mismatched_and_invalid_records_read_as_none(tmp_path):
    path = write_record(tmp_path / "r.json", make_record())
    assert read_record(path, expected_id="0123456789abcdef") is not None
    assert read_record(path, expected_id="fedcba9876543210") is None
    for bad in ({"schema": "epog-record/0"}, {"explored_nodes": -1}, {"travel_distance_m": float("nan")},
                {"success": True, "failure_reason": "object_not_found"}, {"success": False, "failure_reason": None},
                {"failure_reason": "made_up", "success": False}, {"exceptions": [{"type": "fire", "action": "x",
                                                                                  "resolved": True}]}):
        data = make_record(**bad)
        path.write_text(json.dumps(data))
        assert read_record(path) is None, bad
    missing = make_record()
    del missing["travel_distance_m"]
    path.write_text(json.dumps(missing))
    assert read_record(path) is None


def test_write_refuses_invalid_record_and_writes_nothing(tmp_path):
    with pytest.raises(RecordError, match="explored_nodes"):
        write_record(tmp_path / "r.json", make_record(explored_nodes=-3))
    assert list(tmp_path.iterdir()) == []


def test_failure_vocabulary_is_accepted():
    for reason in FAILURE_REASONS:
        assert validate_record(make_record(success=False, failure_reason=reason)).failure_reason == reason


def test_provenance_names_versions_and_commit():
    prov = provenance()
    assert {"epog", "pybullet", "litellm", "networkx", "numpy", "python"} <= set(prov["versions"])
    import numpy

    assert prov["versions"]["numpy"] == numpy.__version__
    commit = prov["git_commit"]
    assert commit == "unknown" or (len(commit) == 40 and int(commit, 16) >= 0)
