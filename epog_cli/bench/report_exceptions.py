"""The motion-exception table (``epog report --exceptions``): per method, how many exceptions of each
type were raised and resolved, in how many scenes, and which planner resolved them; rendered as
Markdown, LaTeX (booktabs), CSV or a rich table (the Table II side of the report is :mod:`.report`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

from epog_cli.bench.metrics import method_rank
from epog_cli.bench.records import Record
from epog_cli.bench.report import DASH, _tex, method_title

UNNAMED = "unnamed"  # resolved without a named planner (an LLM baseline's own next actions)


@dataclass(frozen=True)
class ExceptionCounts:
    """Motion exceptions per method and type (``epog report --exceptions``): ``raised[(method,
    type)]`` exceptions, ``resolved[(method, type)]`` of them resolved, ``scenes[(method, type)]``
    distinct scenes that raised the type, ``repaired_by[(method, type, planner)]`` resolved ones
    by the planner the record names (:data:`UNNAMED` when it names none), ``episodes[method]``."""

    methods: tuple[str, ...]
    episodes: dict[str, int]
    raised: dict[tuple[str, str], int]
    resolved: dict[tuple[str, str], int]
    scenes: dict[tuple[str, str], int]
    repaired_by: dict[tuple[str, str, str], int]

    def planners(self) -> list[str]:
        """Return the planners that resolved something, sorted (:data:`UNNAMED` last)."""
        seen = {p for _, _, p in self.repaired_by}
        return sorted(seen - {UNNAMED}) + ([UNNAMED] if UNNAMED in seen else [])


def exception_counts(records: Sequence[Record], methods: Sequence[str] | None = None) -> ExceptionCounts:
    """Return the exception counts of ``records`` (methods in ``methods`` order, else sorted)."""
    episodes: dict[str, int] = {}
    raised: dict[tuple[str, str], int] = {}
    resolved: dict[tuple[str, str], int] = {}
    scenes: dict[tuple[str, str], set[str]] = {}
    by: dict[tuple[str, str, str], int] = {}
    for r in records:
        episodes[r.method] = episodes.get(r.method, 0) + 1
        for e in r.exceptions:
            key = (r.method, e.type)
            raised[key] = raised.get(key, 0) + 1
            scenes.setdefault(key, set()).add(r.scene)
            if e.resolved:
                resolved[key] = resolved.get(key, 0) + 1
                who = e.repaired_by or UNNAMED
                by[(*key, str(who))] = by.get((*key, str(who)), 0) + 1
    order = list(methods) if methods is not None else sorted(episodes, key=method_rank)
    return ExceptionCounts(tuple(order), episodes, raised, resolved, {k: len(v) for k, v in scenes.items()}, by)


def exception_rows(ec: ExceptionCounts) -> tuple[list[str], list[list[str]]]:
    """Return (header, rows): per method its episodes, per exception type ``raised/resolved
    (scenes)``, and who resolved them (``search 229, rules 2``)."""
    from epog_cli.vocabulary import EXCEPTION_TYPES

    head = ["Method", "Episodes", *EXCEPTION_TYPES, "Resolved by"]
    rows = []
    for m in ec.methods:
        cells = [f"{ec.raised.get((m, t), 0)}/{ec.resolved.get((m, t), 0)} ({ec.scenes.get((m, t), 0)})"
                 for t in EXCEPTION_TYPES]
        who = [(p, sum(n for (mm, _, pp), n in ec.repaired_by.items() if mm == m and pp == p)) for p in ec.planners()]
        rows.append([method_title(m), str(ec.episodes.get(m, 0)), *cells,
                     ", ".join(f"{p} {n}" for p, n in who if n) or DASH])
    return head, rows


EXCEPTIONS_LEGEND = ("Per type: raised/resolved (scenes that raised it); Resolved by: the planner whose "
                     "actions resolved them (`repaired_by`).")


def render_exceptions(ec: ExceptionCounts, fmt: str) -> str:
    """Return the exception counts as ``markdown``, ``latex`` (booktabs) or ``csv`` (one row per
    method, type and resolving planner: ``method,type,raised,resolved,scenes,planner,repaired``)."""
    from epog_cli.vocabulary import EXCEPTION_TYPES

    if fmt == "csv":
        lines = ["method,type,raised,resolved,scenes,planner,repaired"]
        for m in ec.methods:
            for t in EXCEPTION_TYPES:
                base = f"{m},{t},{ec.raised.get((m, t), 0)},{ec.resolved.get((m, t), 0)},{ec.scenes.get((m, t), 0)}"
                who = [(p, ec.repaired_by[(m, t, p)]) for p in ec.planners() if (m, t, p) in ec.repaired_by]
                lines += [f"{base},{p},{n}" for p, n in who] or [f"{base},,0"]
        return "\n".join(lines) + "\n"
    head, rows = exception_rows(ec)
    if fmt == "latex":
        out = ["\\begin{tabular}{l" + "r" * (len(head) - 2) + "l}", "\\toprule",
               " & ".join(_tex(h) for h in head) + " \\\\", "\\midrule"]
        out += [" & ".join(_tex(c) for c in r) + " \\\\" for r in rows]
        return "\n".join([*out, "\\bottomrule", "\\end{tabular}", "% " + EXCEPTIONS_LEGEND]) + "\n"
    lines = ["| " + " | ".join(head) + " |", "|---" + "|---:" * (len(head) - 2) + "|---|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join([*lines, "", EXCEPTIONS_LEGEND]) + "\n"


def rich_exceptions(ec: ExceptionCounts, title: str = "Motion exceptions"):
    """Return the exception counts as a ``rich.table.Table``."""
    from rich.table import Table as RichTable

    head, rows = exception_rows(ec)
    rt = RichTable(title=title, caption=EXCEPTIONS_LEGEND.replace("`", ""))
    for i, h in enumerate(head):
        rt.add_column(h, justify="right" if 0 < i < len(head) - 1 else "left")
    for r in rows:
        rt.add_row(*r)
    return rt
