"""The paper's published ablation numbers (Table II of ``paper/epog-paper.tex``), transcribed.

Values are (%SR, %EN, %TD) per method and task column. For EPoG, EN and TD are absolute (nodes,
metres); for the other methods they are % relative to EPoG. The paper has no Oracle row.
Published figures, quoted as facts; ``tests/test_report_paper.py`` re-reads the .tex to check them.
"""

from __future__ import annotations

from epog_cli.vocabulary import TASKS

PAPER_COLUMNS = (*TASKS, "total")

PAPER_TABLE_II: dict[str, dict[str, tuple[float, float, float]]] = {
    "llm": dict(zip(PAPER_COLUMNS, (
        (10.0, 0.0, 110.0), (10.0, 0.0, 48.7), (10.0, 0.0, 179.0), (40.0, 10.3, 115.0),
        (16.7, 0.0, 16.7), (17.4, 2.05, 93.9)))),
    "explore_llm": dict(zip(PAPER_COLUMNS, (
        (40.0, 77.9, 80.6), (40.0, 75.9, 84.0), (40.0, 50.4, 248.0), (60.0, 75.0, 124.0),
        (16.7, 168.0, 63.2), (41.3, 89.4, 120.0)))),
    "explore_pog": dict(zip(PAPER_COLUMNS, (
        (100.0, 77.2, 59.0), (100.0, 50.4, 25.0), (100.0, 66.5, 112.0), (100.0, 67.9, 122.0),
        (100.0, 104.0, 60.5), (100.0, 73.2, 75.6)))),
    "epog": dict(zip(PAPER_COLUMNS, (
        (100.0, 52.1, 35.8), (100.0, 50.8, 52.1), (80.0, 52.9, 33.0), (90.0, 52.1, 23.5),
        (83.3, 46.4, 43.6), (91.3, 51.9, 37.8)))),
}


def paper_values(method: str, column: str) -> tuple[float, float, float] | None:
    """Return the paper's (%SR, EN, TD) for a method row and task column, or ``None`` if absent."""
    return PAPER_TABLE_II.get(method, {}).get(column)
