"""Records → the paper's Table II layout, rendered as rich, Markdown, LaTeX (booktabs) or CSV
(a records DataFrame for pandas users: :func:`records_frame`). Text output is deterministic (fixed float formats, fixed row and column order),
so a serial and a parallel sweep give byte-identical CSV.

Records written by another code version or config are never mixed: they are grouped by their
compatibility fingerprint (:func:`epog_cli.bench.cells.fingerprint` of the record's own config and
version) and each group is its own table. Below the table: the failure breakdown; the
motion-exception table (``--exceptions``) is :mod:`epog_cli.bench.report_exceptions`.
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Iterable, Mapping, Sequence

from epog_cli.bench.cells import fingerprint, method_fingerprint
from epog_cli.bench.metrics import (METHOD_TITLES, TASK_TITLES, Episode, Spread, Stat, Table, compute_spreads,
                                    compute_table, duplicates)
from epog_cli.bench.paper import PAPER_TABLE_II, paper_values
from epog_cli.bench.records import Record, read_record
from epog_cli.errors import UserError

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

FORMATS = ("rich", "markdown", "latex", "csv")
DASH = "—"
CSV_COLUMNS = ("fingerprint", "method", "method_title", "column", "column_title", "sr", "en", "td",
               "en_td", "episodes", "successes", "pairs", "paper_sr", "paper_en", "paper_td")


@dataclass(frozen=True)
class LoadedRecords:
    """The valid records of a directory, sorted by cell id, and the paths of unreadable ones."""

    records: tuple[Record, ...]
    corrupt: tuple[Path, ...]


@dataclass(frozen=True)
class RecordGroup:
    """Records sharing one compatibility fingerprint (code version + record schema + config)."""

    fingerprint: str
    version: str
    records: tuple[Record, ...]


def record_files(directory: Path) -> list[Path]:
    """Return the record files of a sweep directory (``records/*.json``), else every ``*.json``
    below ``directory`` except ``sweep.json`` and hidden temporaries, sorted."""
    recs = directory / "records"
    files = recs.glob("*.json") if recs.is_dir() else directory.rglob("*.json")
    return sorted(p for p in files if p.name != "sweep.json" and not p.name.startswith("."))


def load_records(directory: str | Path) -> LoadedRecords:
    """Return the records under ``directory`` (one per cell id); UserError if it is missing or holds none."""
    directory = Path(directory)
    if not directory.is_dir():
        raise UserError(str(directory), "is not a directory", "give the folder `epog ablate` wrote (results/ablate/NAME)")
    in_sweep = (directory / "records").is_dir()
    good: dict[str, Record] = {}
    bad = []
    for p in record_files(directory):
        rec = read_record(p, expected_id=p.stem if in_sweep else None)
        if rec is None:
            bad.append(p)
        else:  # one cell id is one episode, wherever its copies sit (a sweep and `epog run` share ids)
            good.setdefault(rec.cell_id, rec)
    if not good:
        raise UserError(str(directory), "holds no valid episode records", "run `epog ablate --out DIR` first")
    return LoadedRecords(tuple(good[k] for k in sorted(good)), tuple(bad))


def record_fingerprint(rec: Record) -> str:
    """Return the compatibility fingerprint of a record (from its own config and results versions)."""
    return fingerprint(rec.config, rec.results_versions.plain())


def group_records(records: Iterable[Record]) -> list[RecordGroup]:
    """Return the records grouped by fingerprint (largest group first, then by fingerprint).

    UserError when one group ran a method with more than one method config.
    """
    groups: dict[str, list[Record]] = {}
    for r in records:
        groups.setdefault(record_fingerprint(r), []).append(r)
    out = []
    for fp, recs in groups.items():
        for m in sorted({r.method for r in recs}):
            configs = {method_fingerprint(r.config, r.results_versions.plain()) for r in recs if r.method == m}
            if len(configs) > 1:
                raise UserError(f"method {m!r}", f"has records from {len(configs)} different method configs",
                                "keep one sweep per directory (move the others out)")
        out.append(RecordGroup(fp, recs[0].versions.get("epog", "unknown"), tuple(recs)))
    return sorted(out, key=lambda g: (-len(g.records), g.fingerprint))


def records_frame(records: Sequence[Record]) -> "pd.DataFrame":
    """Return one DataFrame row per record (scalar fields, counts of actions/exceptions, fingerprint)."""
    import pandas as pd

    rows = [{"cell_id": r.cell_id, "scene": r.scene, "task": r.task, "method": r.method, "llm": r.llm,
             "seed": r.seed, "success": r.success, "failure_reason": r.failure_reason,
             "explored_nodes": r.explored_nodes, "travel_distance_m": r.travel_distance_m,
             "actions": len(r.actions), "exceptions": len(r.exceptions),
             "exceptions_resolved": sum(e.resolved for e in r.exceptions), "replans": r.replans,
             "llm_calls": r.llm_calls, "tokens_in": r.tokens_in, "tokens_out": r.tokens_out,
             "cost_usd": r.cost_usd, "planner_time_s": r.planner_time_s, "wall_time_s": r.wall_time_s,
             "version": r.versions.get("epog", "unknown"), "fingerprint": record_fingerprint(r)}
            for r in records]
    columns = ["cell_id", "scene", "task", "method", "llm", "seed", "success", "failure_reason", "explored_nodes",
               "travel_distance_m", "actions", "exceptions", "exceptions_resolved", "replans", "llm_calls",
               "tokens_in", "tokens_out", "cost_usd", "planner_time_s", "wall_time_s", "version", "fingerprint"]
    return pd.DataFrame(rows, columns=columns).sort_values("cell_id", kind="stable").reset_index(drop=True)


def episodes_from_frame(frame: "pd.DataFrame") -> list[Episode]:
    """Return the table's input rows from a records DataFrame."""
    cols = ["scene", "task", "method", "seed", "success", "explored_nodes", "travel_distance_m"]
    return [Episode(str(s), str(t), str(m), int(seed), bool(ok), int(en), float(td))
            for s, t, m, seed, ok, en, td in frame[cols].itertuples(index=False, name=None)]


def episodes_of(records: Sequence[Record]) -> list[Episode]:
    """Return the table's input rows from records in cell-id order: what
    ``episodes_from_frame(records_frame(records))`` returns, without pandas (its import alone
    costs more than a sweep's table)."""
    return [Episode(str(r.scene), str(r.task), str(r.method), int(r.seed), bool(r.success), int(r.explored_nodes),
                    float(r.travel_distance_m)) for r in sorted(records, key=lambda r: r.cell_id)]


def table_of(records: Sequence[Record], total: str = "scenes") -> Table:
    """Return the ablation table of one group of records; UserError on duplicate episodes."""
    eps = episodes_of(records)
    dup = duplicates(eps)
    if dup:
        m, t, s, seed = dup[0]
        raise UserError(f"scene {s} task {t} method {m} seed {seed}", f"has {len(dup)} duplicate records "
                        "(e.g. from two llm settings)", "report each sweep directory on its own")
    return compute_table(eps, total=total)


# ------------------------------------------------------------------------------------ formatting
def _fmt(v: float | None, signed: bool, dash: str = DASH, digits: int = 1) -> str:
    if v is None:
        return dash
    v = round(v, digits) + 0.0  # + 0.0 turns -0.0 into 0.0
    return f"{v:+.{digits}f}" if signed else f"{v:.{digits}f}"


def _paper_digits(v: float) -> int:
    return 1 if round(v, 1) == v else 2


def stat_texts(s: Stat | None, dash: str = DASH) -> tuple[str, str, str]:
    """Return the (%SR, EN, TD) cell texts of a stat: one decimal, relative values signed."""
    if s is None:
        return (dash, dash, dash)
    return (_fmt(s.sr, False, dash), _fmt(s.en, s.relative, dash), _fmt(s.td, s.relative, dash))


def paper_texts(method: str, column: str, reference: str, dash: str = DASH) -> tuple[str, str, str]:
    """Return the paper's (%SR, EN, TD) cell texts for a row/column (dashes where the paper has none)."""
    v = paper_values(method, column)
    if v is None:
        return (dash, dash, dash)
    rel = method != reference
    return tuple(_fmt(x, rel and k > 0, dash, _paper_digits(x)) for k, x in enumerate(v))  # type: ignore[return-value]


def method_title(m: str) -> str:
    """Return a method's row label (the paper's names, else the method name)."""
    return METHOD_TITLES.get(m, m)


def paper_title(m: str) -> str:
    """Return the label of a method's paper row (``"EPoG (paper)"``)."""
    return f"{method_title(m).replace(' (ours)', '')} (paper)"


def column_title(c: str) -> str:
    """Return a task column's label (the paper's names, else the task name)."""
    return TASK_TITLES.get(c, c)


def table_rows(table: Table, compare_paper: bool, dash: str = DASH,
               spreads: Mapping[tuple[str, str], Spread] | None = None) -> list[tuple[str, str, list[str]]]:
    """Return the rows as (method, label, cell texts); with ``compare_paper`` each method row is
    followed by its paper row if the paper has one (label ``"… (paper)"``, key ``"<method>/paper"``);
    with ``spreads`` each cell carries its interval and significance mark (:func:`ci_stat_texts`)."""
    rows = []
    for m in table.methods:
        cells = [x for c in table.columns for x in cell_texts(table, m, c, dash, spreads)]
        rows.append((m, method_title(m), cells))
        if compare_paper and m in PAPER_TABLE_II:
            cells = [x for c in table.columns for x in paper_texts(m, c, table.reference, dash)]
            rows.append((f"{m}/paper", paper_title(m), cells))
    return rows


def legend(table: Table) -> str:
    """Return the one-line explanation of the EN/TD columns."""
    ref = method_title(table.reference)
    total = "over all scenes" if table.total_mode == "scenes" else "mean of the task columns"
    return (f"EN/TD: {ref} absolute (nodes, metres) over its successful episodes; other methods % relative "
            f"to {ref}, per scene where both succeeded, averaged. Total: SR over all episodes, EN/TD {total}.")


def render_markdown(table: Table, compare_paper: bool = False,
                    spreads: Mapping[tuple[str, str], Spread] | None = None) -> str:
    """Return the table as GitHub Markdown (one header row, "Task %SR/%EN/%TD" columns)."""
    head = ["Method"] + [f"{column_title(c)} {k}" for c in table.columns for k in ("%SR", "%EN", "%TD")]
    lines = ["| " + " | ".join(head) + " |", "|---" + "|---:" * (len(head) - 1) + "|"]
    for _, label, cells in table_rows(table, compare_paper, spreads=spreads):
        lines.append("| " + " | ".join([label] + cells) + " |")
    return "\n".join(lines) + "\n\n" + legend(table) + ci_legend(spreads) + "\n"


def _tex(s: str) -> str:
    for a, b in (("\\", r"\textbackslash{}"), ("&", r"\&"), ("%", r"\%"), ("_", r"\_"), ("#", r"\#"),
                 ("$", r"\$"), ("{", r"\{"), ("}", r"\}")):
        s = s.replace(a, b)
    return s


def render_latex(table: Table, compare_paper: bool = False,
                 spreads: Mapping[tuple[str, str], Spread] | None = None) -> str:
    """Return the table as LaTeX in the paper's Table II layout (booktabs; needs multirow, graphicx)."""
    n = len(table.columns)
    groups = " & ".join(rf"\multicolumn{{3}}{{c}}{{\textbf{{{_tex(column_title(c))}}}}}" for c in table.columns)
    rules = "".join(rf"\cmidrule(lr){{{2 + 3 * i}-{4 + 3 * i}}}" for i in range(n))
    metric = r"\textbf{\%SR}$\uparrow$ & \textbf{\%EN}$\downarrow$ & \textbf{\%TD}$\downarrow$"
    out = ["% " + legend(table) + ci_legend(spreads), "% needs \\usepackage{booktabs,multirow,graphicx}",
           r"\begin{table*}[t]", r"\centering", r"\caption{Ablation study}", r"\label{tab:ablation}",
           r"\resizebox{\textwidth}{!}{%", rf"\begin{{tabular}}{{l{'ccc' * n}}}", r"\toprule",
           rf"\multirow{{2}}{{*}}{{\textbf{{Method}}}} & {groups} \\", rules,
           " & " + " & ".join([metric] * n) + r" \\", r"\midrule"]
    rules_before = _rules_before(table)
    for i, (m, label, cells) in enumerate(table_rows(table, compare_paper, dash="--", spreads=spreads)):
        if i > 0 and m in rules_before:
            out.append(r"\midrule")
        text = rf"\textbf{{{_tex(label)}}}" if m == table.reference else _tex(label)
        out.append(" & ".join([text] + [_tex(c) for c in cells]) + r" \\")
    out += [r"\bottomrule", r"\end{tabular}%", "}", r"\end{table*}"]
    return "\n".join(out) + "\n"


def _rules_before(table: Table) -> set[str]:
    """Return the method rows preceded by a rule: the reference's and the one after it (as in the paper)."""
    ms = list(table.methods)
    if table.reference not in ms:
        return set()
    i = ms.index(table.reference)
    return set(ms[i:i + 2])


def _num(v: float | None) -> str:
    return "" if v is None else f"{v:.4f}"


def render_csv(table: Table, fp: str = "", compare_paper: bool = False, header: bool = True,
               spreads: Mapping[tuple[str, str], Spread] | None = None) -> str:
    """Return the table in long CSV form, one line per (method, column); floats with 4 decimals,
    empty where there is no value; ``paper_*`` filled only with ``compare_paper``; with ``spreads``
    the interval and p-value columns (:data:`CI_COLUMNS`) follow."""
    import csv

    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    if header:
        w.writerow(CSV_COLUMNS + (CI_COLUMNS if spreads is not None else ()))
    for m in table.methods:
        for c in table.columns:
            s = table.stats[(m, c)]
            p = paper_values(m, c) if compare_paper else None
            w.writerow([fp, m, method_title(m), c, column_title(c), _num(s.sr), _num(s.en), _num(s.td),
                        "relative" if s.relative else "absolute", s.episodes, s.successes, s.pairs,
                        *(("", "", "") if p is None else (_num(p[0]), _num(p[1]), _num(p[2]))),
                        *(ci_values(spreads[(m, c)]) if spreads is not None else ())])
    return buf.getvalue()


def rich_table(table: Table, compare_paper: bool = False, title: str = "Ablation study",
               spreads: Mapping[tuple[str, str], Spread] | None = None):
    """Return a ``rich.table.Table`` of the ablation table, transposed to fit a terminal: one row
    per task and metric, one column per method; with ``compare_paper`` a dim "paper" row follows each."""
    from rich.table import Table as RichTable

    rt = RichTable(title=title, caption=legend(table) + ci_legend(spreads), caption_justify="left")
    rt.add_column("Task", no_wrap=True)
    rt.add_column("", no_wrap=True)
    for m in table.methods:
        rt.add_column(method_title(m), justify="right", no_wrap=True,
                      style="bold" if m == table.reference else None)
    for c in table.columns:
        rt.add_section()
        for k, metric in enumerate(("%SR", "%EN", "%TD")):
            ours = [cell_texts(table, m, c, DASH, spreads)[k] for m in table.methods]
            rt.add_row(column_title(c) if k == 0 else "", metric, *ours)
            if compare_paper and any(m in PAPER_TABLE_II for m in table.methods):
                paper = [paper_texts(m, c, table.reference)[k] for m in table.methods]
                rt.add_row("", "paper", *paper, style="dim")
    return rt


def render_text(table: Table, fmt: str, compare_paper: bool = False, fp: str = "", header: bool = True,
                spreads: Mapping[tuple[str, str], Spread] | None = None) -> str:
    """Return the table as ``markdown``, ``latex`` or ``csv`` text (with ``spreads``: intervals)."""
    if fmt == "markdown":
        return render_markdown(table, compare_paper, spreads)
    if fmt == "latex":
        return render_latex(table, compare_paper, spreads)
    if fmt == "csv":
        return render_csv(table, fp, compare_paper, header, spreads)
    raise ValueError(f"no text rendering for format {fmt!r}")


def group_heading(group: RecordGroup) -> str:
    """Return the one-line heading of a record group (version, fingerprint, size)."""
    return f"records of epog {group.version}, config fingerprint {group.fingerprint} ({len(group.records)} episodes)"


# ------------------------------------------------------------------------ intervals (--ci)
CI_COLUMNS = ("sr_lo", "sr_hi", "en_lo", "en_hi", "td_lo", "td_hi", "p_sr", "p_en", "p_td")


def spreads_of(records: Sequence[Record], table: Table, level: float = 0.95,
               resamples: int = 2000) -> dict[tuple[str, str], Spread]:
    """Return the bootstrap intervals and paired tests of ``table``'s cells from its ``records``."""
    return compute_spreads(episodes_of(records), table, level, resamples)


def _mark(p: float | None) -> str:
    from epog_cli.bench.intervals import significant

    return "*" if significant(p) else ""


def ci_stat_texts(s: Stat | None, sp: Spread | None, dash: str = DASH) -> tuple[str, str, str]:
    """Return the (%SR, EN, TD) texts with intervals, ``"95.7 [91.3, 100.0]"``, and a ``*`` after
    a non-reference value whose paired test against the reference says the difference is significant."""
    base = stat_texts(s, dash)
    if s is None or sp is None:
        return base
    out = []
    for text, iv, p, signed in ((base[0], sp.sr, sp.p_sr, False), (base[1], sp.en, sp.p_en, s.relative),
                                (base[2], sp.td, sp.p_td, s.relative)):
        if text != dash and iv is not None:
            text = f"{text}{_mark(p)} [{_fmt(iv[0], signed)}, {_fmt(iv[1], signed)}]"
        out.append(text)
    return tuple(out)  # type: ignore[return-value]


def cell_texts(table: Table, m: str, c: str, dash: str = DASH,
               spreads: Mapping[tuple[str, str], Spread] | None = None) -> tuple[str, str, str]:
    """Return a cell group's texts: plain (:func:`stat_texts`) or with intervals when ``spreads``."""
    s = table.stats.get((m, c))
    return stat_texts(s, dash) if spreads is None else ci_stat_texts(s, spreads.get((m, c)), dash)


def ci_legend(spreads: Mapping[tuple[str, str], Spread] | None) -> str:
    """Return the sentence explaining intervals and marks, with the level and resample count the
    spreads were computed with (empty without ``spreads``)."""
    from epog_cli.bench.intervals import ALPHA

    if not spreads:
        return ""
    sp = next(iter(spreads.values()))
    return (f" [lo, hi]: {sp.level:.0%} bootstrap interval over scenes ({sp.resamples} resamples within tasks; a "
            "scene's seeds stay together). *: differs from the reference by a paired sign-flip test over the same "
            f"scenes, p < {ALPHA}.")


def ci_values(sp: Spread) -> list[str]:
    """Return a spread's CSV cells: the three intervals' bounds, then the three p-values."""
    vals = [x for iv in (sp.sr, sp.en, sp.td) for x in (iv if iv is not None else (None, None))]
    return [_num(v) for v in (*vals, sp.p_sr, sp.p_en, sp.p_td)]


# ------------------------------------------------------------------------------ failure breakdown
@dataclass(frozen=True)
class FailureBreakdown:
    """Why episodes failed, per method: ``reasons[(method, reason)]`` episodes and
    ``missing[(method, category)]`` episodes naming that category in ``missing_categories``."""

    methods: tuple[str, ...]
    reasons: dict[tuple[str, str], int]
    missing: dict[tuple[str, str], int]
    failed: dict[str, int]

    def reason_columns(self) -> list[str]:
        """Return the failure reasons that occur, in the vocabulary's order."""
        from epog_cli.vocabulary import FAILURE_REASONS

        seen = {r for _, r in self.reasons}
        return [r for r in FAILURE_REASONS if r in seen] + sorted(seen - set(FAILURE_REASONS))

    def missing_text(self, method: str) -> str:
        """Return the missing categories of ``method`` as ``"Fork 12, Desk 3"`` (most often first)."""
        cats = sorted(((n, c) for (m, c), n in self.missing.items() if m == method), key=lambda x: (-x[0], x[1]))
        return ", ".join(f"{c} {n}" for n, c in cats)


def failure_breakdown(records: Sequence[Record], methods: Sequence[str] | None = None) -> FailureBreakdown:
    """Return the failure breakdown of ``records`` (methods in ``methods`` order, else sorted)."""
    reasons: dict[tuple[str, str], int] = {}
    missing: dict[tuple[str, str], int] = {}
    failed: dict[str, int] = {}
    for r in records:
        if r.success:
            continue
        failed[r.method] = failed.get(r.method, 0) + 1
        key = (r.method, str(r.failure_reason))
        reasons[key] = reasons.get(key, 0) + 1
        for c in r.missing_categories:
            missing[(r.method, c)] = missing.get((r.method, c), 0) + 1
    order = list(methods) if methods is not None else sorted({r.method for r in records})
    return FailureBreakdown(tuple(order), reasons, missing, failed)


def breakdown_rows(fb: FailureBreakdown) -> tuple[list[str], list[list[str]]]:
    """Return (header, rows) of the breakdown: method, failed episodes, one column per reason,
    the missing categories."""
    cols = fb.reason_columns()
    head = ["Method", "Failed", *cols, "Missing categories"]
    rows = [[method_title(m), str(fb.failed.get(m, 0)), *(str(fb.reasons.get((m, c), 0)) for c in cols),
             fb.missing_text(m) or DASH] for m in fb.methods]
    return head, rows


def render_breakdown_markdown(fb: FailureBreakdown) -> str:
    """Return the breakdown as a Markdown table with a heading line (empty when nothing failed)."""
    if not fb.failed:
        return ""
    head, rows = breakdown_rows(fb)
    lines = ["Failures by reason (episodes), and the categories infeasible episodes named missing:", "",
             "| " + " | ".join(head) + " |", "|---" + "|---:" * (len(head) - 2) + "|---|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def render_breakdown_latex(fb: FailureBreakdown) -> str:
    """Return the breakdown as LaTeX comment lines (the table stays the paper's)."""
    if not fb.failed:
        return ""
    head, rows = breakdown_rows(fb)
    return "\n".join(["% Failures by reason: " + " | ".join(head)] + ["% " + " | ".join(r) for r in rows]) + "\n"


def rich_breakdown(fb: FailureBreakdown):
    """Return the breakdown as a ``rich.table.Table`` (``None`` when nothing failed)."""
    from rich.table import Table as RichTable

    if not fb.failed:
        return None
    head, rows = breakdown_rows(fb)
    rt = RichTable(title="Failures by reason (episodes) and missing categories")
    for i, h in enumerate(head):
        rt.add_column(h, justify="right" if 0 < i < len(head) - 1 else "left")
    for r in rows:
        rt.add_row(*r)
    return rt


def breakdown_text(records: Sequence[Record], methods: Sequence[str], fmt: str) -> str:
    """Return the text the report prints below a ``markdown`` or ``latex`` table (nothing for
    ``csv``, whose rows stay the table's)."""
    fb = failure_breakdown(records, methods)
    if fmt == "markdown":
        md = render_breakdown_markdown(fb)
        return "\n" + md if md else ""
    if fmt == "latex":
        return render_breakdown_latex(fb)
    return ""
