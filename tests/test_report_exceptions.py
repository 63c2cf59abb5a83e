"""`epog report DIR --exceptions`: motion exceptions raised and resolved per method and type, and
which planner's actions resolved them (the records' `repaired_by`)."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_sweep_doubles import make_record  # noqa: E402

from epog_cli.bench.records import validate_record, write_record  # noqa: E402
from epog_cli.bench.report_exceptions import UNNAMED, exception_counts, render_exceptions  # noqa: E402
from epog_cli.commands.report import render_report  # noqa: E402


def _exc(kind: str, resolved: bool, by: str | None, planner: str = "search") -> dict:
    return {"type": kind, "action": "Pick(Apple|1|0, CounterTop|1|0)", "resolved": resolved, "planner": planner,
            "repaired_by": by}


EPISODES = [  # (scene, method, exceptions)
    ("A", "epog", [_exc("blocked", True, "search"), _exc("blocked", False, None), _exc("unstable", True, "search")]),
    ("B", "epog", [_exc("blocked", True, "search")]),
    ("B", "epog_uninformed", []),
    ("A", "explore_pog", [_exc("blocked", True, "rules", "rules"), _exc("collision", True, "rules", "rules")]),
    ("A", "llm", [{"type": "inaccessible", "action": "Pick(Apple|1|0, Fridge|1|1)", "resolved": True}]),
]


def records():
    return [validate_record(make_record(f"{i:016x}", scene=s, method=m, exceptions=ex))
            for i, (s, m, ex) in enumerate(EPISODES)]


def test_counts_per_method_and_type():
    ec = exception_counts(records())
    assert ec.methods == ("llm", "explore_pog", "epog", "epog_uninformed")  # the paper's order
    assert ec.episodes == {"epog": 2, "epog_uninformed": 1, "explore_pog": 1, "llm": 1}
    assert ec.raised == {("epog", "blocked"): 3, ("epog", "unstable"): 1, ("explore_pog", "blocked"): 1,
                         ("explore_pog", "collision"): 1, ("llm", "inaccessible"): 1}
    assert ec.resolved == {("epog", "blocked"): 2, ("epog", "unstable"): 1, ("explore_pog", "blocked"): 1,
                           ("explore_pog", "collision"): 1, ("llm", "inaccessible"): 1}
    assert ec.scenes[("epog", "blocked")] == 2 and ec.scenes[("epog", "unstable")] == 1
    assert ec.repaired_by == {("epog", "blocked", "search"): 2, ("epog", "unstable", "search"): 1,
                              ("explore_pog", "blocked", "rules"): 1, ("explore_pog", "collision", "rules"): 1,
                              ("llm", "inaccessible", UNNAMED): 1}
    assert ec.planners() == ["rules", "search", UNNAMED]


def test_markdown_and_csv():
    ec = exception_counts(records(), ["epog", "explore_pog"])
    md = render_exceptions(ec, "markdown")
    assert "| Method | Episodes | inaccessible | blocked | collision | unstable | Resolved by |" in md
    assert "| EPoG (ours) | 2 | 0/0 (0) | 3/2 (2) | 0/0 (0) | 1/1 (1) | search 3 |" in md
    assert "| Exp. + PoG | 1 | 0/0 (0) | 1/1 (1) | 1/1 (1) | 0/0 (0) | rules 2 |" in md
    csv = render_exceptions(ec, "csv").splitlines()
    assert csv[0] == "method,type,raised,resolved,scenes,planner,repaired"
    assert "epog,blocked,3,2,2,search,2" in csv and "epog,collision,0,0,0,,0" in csv
    assert len(csv) == 1 + 8  # one row per method and type (each resolved by one planner here)
    tex = render_exceptions(ec, "latex")
    assert "\\toprule" in tex and "EPoG (ours) & 2 & 0/0 (0) & 3/2 (2)" in tex


def test_report_command_prints_the_counts_instead_of_the_table(tmp_path):
    for r in records():
        write_record(tmp_path / "records" / f"{r.cell_id}.json", r)
    text = render_report(tmp_path, "markdown", exceptions=True)
    assert "| EPoG (ours) | 2 | 0/0 (0) | 3/2 (2) |" in text and "LLM | 1 | 1/1 (1)" in text
    assert "%SR" not in text  # not Table II
    assert "unnamed 1" in text  # the LLM baseline's own next actions resolved it, no planner named
    from typer.testing import CliRunner

    from epog_cli.cli import app

    out = CliRunner().invoke(app, ["report", str(tmp_path), "--exceptions", "--format", "csv"])
    assert out.exit_code == 0 and "epog,blocked,3,2,2,search,2" in out.stdout
