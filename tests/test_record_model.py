"""The typed record (bench/records.py): every field declared and documented, literal statuses and
reasons, unknown keys refused, and records of the older format (real ones, in tests/golden/)
migrated on read."""

from __future__ import annotations

import json
from pathlib import Path
from typing import get_args

import pytest
from pydantic import BaseModel, ValidationError

from epog_cli.bench.records import (MIGRATIONS, SCHEMA, ExceptionRecord, Record, RecordError, read_record,
                                    validate_record)
from epog_cli.vocabulary import FAILURE_REASONS, FailureReason

V1 = Path(__file__).resolve().parent / "golden" / "records-epog-record-1"
V1_FILES = sorted(V1.glob("*.json"))


def _models(model: type[BaseModel], seen: set | None = None) -> set[type[BaseModel]]:
    """Return ``model`` and every model its fields hold, at any depth."""
    seen = set() if seen is None else seen
    seen.add(model)
    for f in model.model_fields.values():
        for t in (f.annotation, *_deep_args(f.annotation)):
            if isinstance(t, type) and issubclass(t, BaseModel) and t not in seen:
                _models(t, seen)
    return seen


def _deep_args(t):
    for a in get_args(t):
        yield a
        yield from _deep_args(a)


def test_every_field_of_every_record_model_is_documented_and_unknown_keys_are_refused():
    models = _models(Record)
    assert ExceptionRecord in models and len(models) >= 6
    for m in models:
        assert m.model_config.get("extra") == "forbid", m
        undocumented = [n for n, f in m.model_fields.items() if not (f.description or "").strip()]
        assert not undocumented, f"{m.__name__}: {undocumented}"


def test_failure_reasons_are_one_vocabulary():
    assert list(get_args(FailureReason)) == list(FAILURE_REASONS)


@pytest.mark.parametrize("path", V1_FILES, ids=lambda p: p.stem)
def test_a_record_of_the_first_format_is_migrated_on_read_and_keeps_its_content(path):
    raw = json.loads(path.read_text())
    assert raw["schema"] == "epog-record/1" and "epog-record/1" in MIGRATIONS
    rec = read_record(path, expected_id=raw["cell_id"])
    assert rec is not None and rec.schema_ == SCHEMA == "epog-record/2"
    out = rec.to_dict()
    del raw["schema"]
    assert _holds(out, raw)  # every key of the old record survives with its value (new ones are added)
    assert rec.results_versions.code_version == raw["versions"]["epog"]  # grouped as before: by code version
    assert validate_record(out) == rec  # the migrated record is a valid record of today's format
    assert all(isinstance(e, ExceptionRecord) for e in rec.exceptions)


def test_the_migrated_golden_records_hold_what_their_episodes_did():
    ok = read_record(V1 / "epog_breakfast_offline.json")
    assert ok.success and [e.repaired_by for e in ok.exceptions] == ["search", "search"]
    assert {e.type for e in ok.exceptions} == set(ok.injected) == {"unstable", "inaccessible"}
    bath = read_record(V1 / "epog_bath_infeasible_offline.json")
    assert (bath.failure_reason, bath.missing_categories) == ("object_not_found", ["Cloth"])
    mock = read_record(V1 / "epog_breakfast_litellm_mock.json")
    assert mock.llm_calls > mock.llm_calls_cached > 0 and mock.cost_usd_billed < mock.cost_usd
    assert {r.purpose for r in mock.llm_rejected} == {"repair"} and "room:not_json" in mock.llm_failures
    assert all(e.planner == "llm" and e.repaired_by is None and e.repair_failure for e in mock.exceptions)


def _holds(new, old) -> bool:
    """Return whether ``new`` holds everything ``old`` does (dicts may gain keys)."""
    if isinstance(old, dict):
        return isinstance(new, dict) and all(k in new and _holds(new[k], v) for k, v in old.items())
    if isinstance(old, list):
        return isinstance(new, list) and len(new) == len(old) and all(map(_holds, new, old))
    return new == old


def _today() -> dict:
    return read_record(V1 / "epog_breakfast_offline.json").to_dict()


@pytest.mark.parametrize("change, where", [
    ({"llm_call": 3}, "llm_call"),                                      # a misspelt key
    ({"failure_reason": "tired", "success": False}, "failure_reason"),  # a reason not in the vocabulary
    ({"injected": ["gravity"]}, "injected"),
    ({"exceptions": [{"type": "blocked", "action": "Pick(a, b)", "resolved": True, "repaired_by": "wizard"}]},
     "repaired_by"),
    ({"exceptions": [{"type": "blocked", "action": "Pick(a, b)", "resolved": True, "repaird_by": "search"}]},
     "repaird_by"),
    ({"exceptions": [{"type": "falling", "action": "Pick(a, b)", "resolved": True}]}, "type"),
    ({"predictions": [{"category": "Apple", "level": "house", "answer": None, "chosen": "room|1"}]}, "level"),
    ({"schema": "epog-record/9"}, "schema"),
])
def test_a_wrong_or_unknown_key_is_refused_and_named(change, where):
    with pytest.raises(RecordError, match=where):
        validate_record({**_today(), **change})


def test_a_record_is_built_typed_and_validates_as_read(tmp_path):
    rec = Record.model_validate(_today())
    with pytest.raises(ValidationError, match="frozen"):
        rec.success = False  # type: ignore[misc]
    assert Record.model_fields["exceptions"].description.startswith("Every motion exception")
    assert read_record(tmp_path / "absent.json") is None
