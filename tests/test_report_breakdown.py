"""The failure breakdown below the report table (reasons per method, missing categories), the
record field ``missing_categories``, and `epog run`'s summary naming them."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_sweep_doubles import make_record  # noqa: E402

from epog_cli.bench.records import Record, RecordError, validate_record, write_record  # noqa: E402
from epog_cli.bench.report import failure_breakdown, render_breakdown_markdown  # noqa: E402
from epog_cli.commands.report import render_report  # noqa: E402

FAILED = [  # (scene, method, reason, missing)
    ("A", "epog", "object_not_found", ["Fork"]), ("B", "epog", "object_not_found", ["Fork", "Desk"]),
    ("C", "epog", "unresolved_exception", []), ("A", "oracle", "object_not_found", ["Fork", "Bread"]),
    ("B", "oracle", "object_not_found", ["Fork", "Desk"]),
]


def records() -> list[Record]:
    out = []
    for i, (s, m, why, miss) in enumerate(FAILED):
        out.append(validate_record(make_record(f"{i:016x}", scene=s, method=m, success=False, failure_reason=why,
                                               missing_categories=miss)))
    out.append(validate_record(make_record(f"{99:016x}", scene="C", method="oracle")))
    return out


def test_breakdown_counts_reasons_and_missing_categories_per_method():
    fb = failure_breakdown(records(), ["epog", "oracle"])
    assert fb.failed == {"epog": 3, "oracle": 2}
    assert fb.reasons == {("epog", "object_not_found"): 2, ("epog", "unresolved_exception"): 1,
                          ("oracle", "object_not_found"): 2}
    assert fb.missing_text("epog") == "Fork 2, Desk 1"
    assert fb.missing_text("oracle") == "Fork 2, Bread 1, Desk 1"
    md = render_breakdown_markdown(fb)
    assert "| Method | Failed | object_not_found | unresolved_exception | Missing categories |" in md
    assert "| EPoG (ours) | 3 | 2 | 1 | Fork 2, Desk 1 |" in md
    assert "| Oracle | 2 | 2 | 0 | Fork 2, Bread 1, Desk 1 |" in md


def test_report_prints_the_breakdown_below_the_table(tmp_path):
    for r in records():
        write_record(tmp_path / "records" / f"{r.cell_id}.json", r)
    text = render_report(tmp_path, "markdown")
    table_end = text.index("EN/TD:")
    assert text.index("Failures by reason") > table_end
    assert "Fork 2, Desk 1" in text
    assert "Failures by reason" not in render_report(tmp_path, "csv")


def test_missing_categories_only_with_object_not_found():
    with pytest.raises(RecordError, match="missing_categories"):
        validate_record(make_record(success=False, failure_reason="unresolved_exception", missing_categories=["Fork"]))
    assert validate_record(make_record()).missing_categories == []  # older records read as empty


def test_run_summary_names_the_missing_categories(capsys):
    from epog_cli.commands.run import print_summary

    rec = make_record(success=False, failure_reason="object_not_found", missing_categories=["Desk", "CD"], actions=[],
                      exceptions=[])
    print_summary(rec, Path("x.json"))
    out = capsys.readouterr().out
    assert "object_not_found" in out and "Desk, CD" in out


def test_run_summary_says_why_an_instance_was_rejected(capsys):
    """A failed episode's summary prints the executor's sentence for its rejected actions (which
    node is out of reach, from which place), so the user can act on it."""
    from epog_cli.commands.run import print_summary

    why = "Pick(AlarmClock|4|3, Bed|4|0): AlarmClock|4|3 is out of reach from every side of Bed|4|0"
    rec = make_record(success=False, failure_reason="object_not_found", missing_categories=["AlarmClock"],
                      actions=[], exceptions=[], invalid_actions=[why])
    print_summary(rec, Path("x.json"))
    out = " ".join(capsys.readouterr().out.split())
    assert "no usable AlarmClock" in out and f"rejected {why}" in out
