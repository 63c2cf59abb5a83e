"""The stress ablation's table and figure (``ablation=stress``, DESIGN.md §7): %SR, EN and TD per
method and per exception setting — exceptions per episode K, single or compound — each with a 95%
bootstrap interval over scenes (resampled within tasks, a scene's seeds kept together:
:mod:`epog_cli.bench.intervals`).

EN and TD are absolute means over the successful episodes (a relative column, as Table II's, would
divide by a reference that itself changes with K). A record's setting is read from its own config
(``executor.exceptions_per_episode``, ``executor.compound``).
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

from epog_cli.bench.intervals import RESAMPLES, bootstrap_interval, pooled_mean
from epog_cli.bench.metrics import method_rank

Interval = tuple[float, float] | None


def variant_of(record: Any) -> tuple[int, bool]:
    """Return (exceptions per episode, compound) a record ran with."""
    ex = (record.config or {}).get("executor") or {}
    return int(ex.get("exceptions_per_episode", 2)), bool(ex.get("compound", False))


def has_variants(records: Sequence[Any]) -> bool:
    """Return whether ``records`` ran with more than one exception setting."""
    return len({variant_of(r) for r in records}) > 1


@dataclass(frozen=True)
class StressRow:
    """One method under one exception setting."""

    method: str
    k: int
    compound: bool
    episodes: int
    sr: float
    sr_ci: Interval
    en: float | None
    en_ci: Interval
    td: float | None
    td_ci: Interval
    exceptions: float  # exceptions the episodes met, on average (injected ones and those repairs raised)


def _strata(records: Sequence[Any], value) -> list[list[list[float]]]:
    """Return the values ``value(record)`` (None: left out) as strata (tasks) of clusters (scenes)."""
    by: dict[str, dict[str, list[float]]] = defaultdict(lambda: defaultdict(list))
    for r in records:
        v = value(r)
        by[r.task][r.scene]  # a scene with no value still counts as drawn (an empty cluster)
        if v is not None:
            by[r.task][r.scene].append(float(v))
    return [list(scenes.values()) for _, scenes in sorted(by.items())]


def stress_rows(records: Sequence[Any], level: float = 0.95, resamples: int = RESAMPLES, seed: int = 0
                ) -> list[StressRow]:
    """Return one row per (method, K, compound) of ``records``, methods in the table's order."""
    groups: dict[tuple[str, int, bool], list[Any]] = defaultdict(list)
    for r in records:
        groups[(r.method, *variant_of(r))].append(r)
    rows = []
    for (m, k, comp), recs in sorted(groups.items(), key=lambda kv: (method_rank(kv[0][0]), kv[0][1:])):
        def ci(value) -> tuple[float | None, Interval]:
            strata = _strata(recs, value)
            return pooled_mean(strata), bootstrap_interval(strata, level, resamples, seed)
        sr, sr_ci = ci(lambda r: 100.0 if r.success else 0.0)
        en, en_ci = ci(lambda r: r.explored_nodes if r.success else None)
        td, td_ci = ci(lambda r: r.travel_distance_m if r.success else None)
        rows.append(StressRow(m, k, comp, len(recs), sr or 0.0, sr_ci, en, en_ci, td, td_ci,
                              sum(len(r.exceptions) for r in recs) / len(recs)))
    return rows


def _num(v: float | None, ci: Interval) -> str:
    if v is None:
        return "–"
    return f"{v:.1f} [{ci[0]:.1f}, {ci[1]:.1f}]" if ci else f"{v:.1f}"


HEAD = ["Method", "K", "Compound", "Episodes", "%SR [95% CI]", "EN [95% CI]", "TD m [95% CI]", "Exceptions met"]


def row_texts(row: StressRow) -> list[str]:
    """Return a row's cells as text."""
    from epog_cli.bench.report import method_title

    return [method_title(row.method), str(row.k), "yes" if row.compound else "no", str(row.episodes),
            _num(row.sr, row.sr_ci), _num(row.en, row.en_ci), _num(row.td, row.td_ci), f"{row.exceptions:.2f}"]


def render_stress(rows: Sequence[StressRow], fmt: str = "markdown") -> str:
    """Return the stress table as ``markdown``, ``latex`` or ``csv`` text."""
    if fmt == "csv":
        out = ["method,k,compound,episodes,sr,sr_lo,sr_hi,en,en_lo,en_hi,td,td_lo,td_hi,exceptions"]
        for r in rows:
            cells = [r.method, r.k, int(r.compound), r.episodes, r.sr, *(r.sr_ci or ("", "")), r.en,
                     *(r.en_ci or ("", "")), r.td, *(r.td_ci or ("", "")), round(r.exceptions, 4)]
            out.append(",".join("" if c is None else (f"{c:.4f}" if isinstance(c, float) else str(c)) for c in cells))
        return "\n".join(out) + "\n"
    body = [row_texts(r) for r in rows]
    if fmt == "latex":
        lines = [r"\begin{table}[t]", r"\centering", r"\begin{tabular}{lrlrlll r}", r"\toprule",
                 " & ".join(HEAD).replace("%", r"\%") + r" \\", r"\midrule"]
        lines += [" & ".join(c.replace("%", r"\%") for c in cells) + r" \\" for cells in body]
        lines += [r"\bottomrule", r"\end{tabular}",
                  r"\caption{Stress ablation: K exceptions injected per episode, single or compound (two on one "
                  r"action); EN and TD over successful episodes; 95\% bootstrap intervals over scenes.}",
                  r"\end{table}"]
        return "\n".join(lines) + "\n"
    lines = ["| " + " | ".join(HEAD) + " |", "|" + "---|" * len(HEAD)]
    lines += ["| " + " | ".join(cells) + " |" for cells in body]
    lines.append("\nK: exceptions injected per episode (fewer where a scene offers fewer); compound: in pairs on one "
                 "action. EN and TD: means over successful episodes. Brackets: 95% bootstrap intervals over scenes.")
    return "\n".join(lines) + "\n"


def stress_figures(rows: Sequence[StressRow], out_dir: str | Path) -> list[Path]:
    """Write ``stress_sr.png`` and ``stress_td.png`` (SR and TD against K, one line per method, solid
    single and dashed compound, the intervals as error bars) into ``out_dir``; return their paths."""
    from epog_cli.bench.figures import _pyplot, _save
    from epog_cli.bench.report import method_title

    plt = _pyplot()
    out = []
    for attr, label, name in (("sr", "%SR", "stress_sr.png"), ("td", "TD of successful episodes (m)",
                                                                     "stress_td.png")):
        fig, ax = plt.subplots(figsize=(6.4, 4.2))
        methods = list(dict.fromkeys(r.method for r in rows))
        for i, m in enumerate(methods):
            for comp, style in ((False, "-"), (True, "--")):
                pts = sorted((r.k, getattr(r, attr), getattr(r, attr + "_ci")) for r in rows
                             if r.method == m and r.compound == comp and getattr(r, attr) is not None)
                if comp:  # a compound line starts from the single setting at K < 2 (the same episodes)
                    pts = sorted([(r.k, getattr(r, attr), getattr(r, attr + "_ci")) for r in rows
                                  if r.method == m and not r.compound and r.k < 2
                                  and getattr(r, attr) is not None] + pts)
                if not pts:
                    continue
                xs = [p[0] + (0.04 * (i - len(methods) / 2)) for p in pts]
                ys = [p[1] for p in pts]
                err = [[max(0.0, p[1] - p[2][0]) if p[2] else 0.0 for p in pts],
                       [max(0.0, p[2][1] - p[1]) if p[2] else 0.0 for p in pts]]
                ax.errorbar(xs, ys, yerr=err, linestyle=style, marker="o", markersize=4, capsize=3,
                            color=f"C{i}", label=f"{method_title(m)}{' (compound)' if comp else ''}")
        ax.set_xlabel("exceptions injected per episode (K)")
        ax.set_ylabel(label)
        ax.set_xticks(sorted({r.k for r in rows}))
        if attr == "sr":
            ax.set_ylim(0, 105)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="best")
        ax.set_title(f"Stress ablation: {label} against K (95% intervals over scenes)", fontsize=9)
        out.append(_save(fig, Path(out_dir) / name))
    return out
