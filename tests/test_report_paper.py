"""The paper's Table II as transcribed in ``epog_cli/bench/paper.py``, checked against the .tex."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from epog_cli.bench.paper import PAPER_COLUMNS, PAPER_TABLE_II

TEX = Path(__file__).resolve().parents[2] / "shared" / "paper" / "epog-paper.tex"
ROWS = {"llm": r"\ac{llm} &", "explore_llm": r"Exp. + \ac{llm} &", "explore_pog": "Exp. + PoG &",
        "epog": r"\textbf{\epog (ours)} &"}


def _tex_rows() -> dict[str, list[float]]:
    text = TEX.read_text(encoding="utf-8")
    table = text[text.index(r"\label{tab:ablation}"):]
    table = table[:table.index(r"\end{table*}")]
    out = {}
    for method, start in ROWS.items():
        i = table.index("\n" + start) + 1
        row = table[i + len(start):table.index(r"\\", i)]
        out[method] = [float(x) for x in re.findall(r"[+-]?\d+(?:\.\d+)?", row)]
    return out


@pytest.mark.skipif(not TEX.exists(), reason="the paper sits in ../shared beside the repo")
def test_transcription_matches_the_tex():
    rows = _tex_rows()
    assert set(rows) == set(PAPER_TABLE_II)
    for method, values in rows.items():
        ours = [v for c in PAPER_COLUMNS for v in PAPER_TABLE_II[method][c]]
        assert values == ours, method


def test_paper_total_en_td_is_the_mean_of_its_task_columns():
    """The paper's Total EN/TD of the relative rows equals the mean of the five task columns (to
    its rounding): the reason ``total="tasks"`` exists beside DESIGN.md's pooled default."""
    for method in ("llm", "explore_llm", "explore_pog"):
        row = PAPER_TABLE_II[method]
        for k in (1, 2):
            mean = sum(row[c][k] for c in PAPER_COLUMNS[:-1]) / 5
            assert abs(mean - row["total"][k]) < 0.15, (method, k)
