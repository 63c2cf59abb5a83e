"""``epog report DIR [--format rich|markdown|latex|csv] [--compare-paper] [--ci] [--figures DIR]
[--exceptions]``: a sweep's records as the paper's Table II (and figures), or with ``--exceptions``
the motion exceptions raised and resolved per method, type and repairing planner."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Sequence

from epog_cli.errors import UserError

FORMATS = ("rich", "markdown", "latex", "csv")


def _episode_ids(episodes: str | Sequence[str] | None) -> list[str] | None:
    if episodes is None:
        return None
    items = episodes.split(",") if isinstance(episodes, str) else list(episodes)
    ids = [e.strip() for e in items if e.strip()]
    return ids or None


def load_groups(directory: str | Path, allow_mixed: bool = False, warn: bool = True) -> list:
    """Return the record groups of ``directory`` (see :func:`epog_cli.bench.report.group_records`).

    More than one group (records of another code version or config) raises UserError unless
    ``allow_mixed``; unreadable records, records of another cell and cells without a result are
    left out, and cells of the sweep without a record counted, with a warning on stderr.
    """
    from epog_cli.bench.report import group_heading, group_records, load_records

    from epog_cli.bench.audit import audit_records

    loaded = load_records(directory)
    if loaded.corrupt and warn:
        print(f"epog: warning: skipped {len(loaded.corrupt)} unreadable record(s) in {directory} "
              f"(e.g. {loaded.corrupt[0].name}); `epog ablate` re-runs their cells", file=sys.stderr)
    records, notes = audit_records(directory, loaded.records)
    for note in notes if warn else ():
        print(f"epog: warning: {note}", file=sys.stderr)
    if not records:
        raise UserError(str(directory), "holds no episode results (only cells that could not reach the model, "
                        "timed out or were interrupted, or records of other cells)",
                        "fix the cause and run the same `epog ablate` again")
    groups = group_records(records)
    if len(groups) > 1 and not allow_mixed:
        listing = "; ".join(group_heading(g) for g in groups)
        raise UserError(str(directory), f"mixes records of {len(groups)} code versions or configs: {listing}",
                        "report each sweep directory on its own, or pass --allow-mixed for one table per group")
    return groups


def render_groups(groups: Sequence, fmt: str, compare_paper: bool = False, total: str = "scenes",
                  ci: bool = False) -> str:
    """Return ``markdown``, ``latex`` or ``csv`` text with one table per record group (``ci``:
    with bootstrap intervals and paired-test marks), each followed by its failure breakdown."""
    from epog_cli.bench.report import breakdown_text, group_heading, render_text, spreads_of, table_of

    from epog_cli.bench.stress import has_variants, render_stress, stress_rows

    parts = []
    for i, g in enumerate(groups):
        if has_variants(g.records):  # a stress sweep: one row per method and exception setting
            parts.append(render_stress(stress_rows(g.records), fmt))
            continue
        table = table_of(g.records, total)
        spreads = spreads_of(g.records, table) if ci else None
        text = render_text(table, fmt, compare_paper, fp=g.fingerprint, header=i == 0, spreads=spreads)
        text += breakdown_text(g.records, table.methods, fmt)
        if len(groups) > 1 and fmt != "csv":
            text = f"{'%' if fmt == 'latex' else '###'} {group_heading(g)}\n\n{text}"
        parts.append(text)
    return ("" if fmt == "csv" else "\n").join(parts)


def render_exception_groups(groups: Sequence, fmt: str) -> str:
    """Return ``markdown``, ``latex`` or ``csv`` text with one exception-count table per record group."""
    from epog_cli.bench.report import group_heading
    from epog_cli.bench.report_exceptions import exception_counts, render_exceptions

    parts = []
    for i, g in enumerate(groups):
        text = render_exceptions(exception_counts(g.records), fmt)
        if fmt == "csv" and i > 0:
            text = text.split("\n", 1)[1]
        if len(groups) > 1 and fmt != "csv":
            text = f"{'%' if fmt == 'latex' else '###'} {group_heading(g)}\n\n{text}"
        parts.append(text)
    return ("" if fmt == "csv" else "\n").join(parts)


def render_report(directory: str | Path, fmt: str = "markdown", compare_paper: bool = False,
                  allow_mixed: bool = False, total: str = "scenes", ci: bool = False,
                  exceptions: bool = False) -> str:
    """Return the report of a sweep directory as ``markdown``, ``latex`` or ``csv`` text (with
    ``exceptions``: the exception counts instead of the table)."""
    groups = load_groups(directory, allow_mixed)
    if exceptions:
        return render_exception_groups(groups, fmt)
    return render_groups(groups, fmt, compare_paper, total, ci)


def print_rich(groups: Sequence, compare_paper: bool = False, total: str = "scenes", ci: bool = False) -> None:
    """Print one rich table per record group on stdout."""
    from rich.console import Console

    from epog_cli.bench.report import (failure_breakdown, group_heading, rich_breakdown, rich_table, spreads_of,
                                       table_of)

    from epog_cli.bench.stress import HEAD, has_variants, row_texts, stress_rows

    console = Console()
    for g in groups:
        if has_variants(g.records):  # a stress sweep: one row per method and exception setting
            from rich.table import Table as RichTable

            t = RichTable(*HEAD, title="Stress ablation (95% intervals over scenes)")
            for row in stress_rows(g.records):
                t.add_row(*row_texts(row))
            console.print(t)
            continue
        title = "Ablation study" if len(groups) == 1 else f"Ablation study — {group_heading(g)}"
        table = table_of(g.records, total)
        spreads = spreads_of(g.records, table) if ci else None
        console.print(rich_table(table, compare_paper, title=title, spreads=spreads))
        below = rich_breakdown(failure_breakdown(g.records, table.methods))
        if below is not None:
            console.print(below)


def print_rich_exceptions(groups: Sequence) -> None:
    """Print one rich exception-count table per record group on stdout."""
    from rich.console import Console

    from epog_cli.bench.report import group_heading
    from epog_cli.bench.report_exceptions import exception_counts, rich_exceptions

    console = Console()
    for g in groups:
        title = "Motion exceptions" if len(groups) == 1 else f"Motion exceptions — {group_heading(g)}"
        console.print(rich_exceptions(exception_counts(g.records), title))


def report_command(directory: str | Path, fmt: str = "rich", compare_paper: bool = False,
                   figures: str | Path | None = None, episodes: str | Sequence[str] | None = None,
                   allow_mixed: bool = False, total: str = "scenes", ci: bool = False,
                   exceptions: bool = False) -> str | None:
    """Print the report of ``directory`` on stdout (and write figures into ``figures``); return
    the text printed (``None`` for the rich table). With ``exceptions`` the exception counts are
    printed instead of the table. UserError for a bad format, directory, mix of record groups or
    episode id."""
    if fmt not in FORMATS:
        raise UserError(f"--format {fmt}", "is not a report format", f"use one of: {', '.join(FORMATS)}")
    if total not in ("scenes", "tasks"):
        raise UserError(f"--total {total}", "is not a Total mode", "use scenes (DESIGN.md) or tasks (the paper's)")
    groups = load_groups(directory, allow_mixed)
    text = None
    if fmt == "rich":
        print_rich_exceptions(groups) if exceptions else print_rich(groups, compare_paper, total, ci)
    else:
        text = render_exception_groups(groups, fmt) if exceptions else render_groups(groups, fmt, compare_paper,
                                                                                      total, ci)
        sys.stdout.write(text)
        sys.stdout.flush()
    if figures is not None:
        from epog_cli.bench.figures import write_figures

        for f in write_figures(groups[0].records, Path(figures), _episode_ids(episodes)):
            print(f"wrote {f}", file=sys.stderr)
    return text
