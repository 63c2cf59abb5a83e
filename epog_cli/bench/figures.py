"""Figures of a sweep (matplotlib, Agg): per-task bars of %SR, EN and TD per method, and floor
plans with the robot's path for chosen episodes (the paper's Fig. 6)."""

from __future__ import annotations

import io
from pathlib import Path
from typing import Sequence

from epog_cli.atomic import write_bytes_atomic
from epog_cli.bench.metrics import REFERENCE, TOTAL, method_rank, task_rank
from epog_cli.bench.records import Record
from epog_cli.bench.report import column_title, method_title
from epog_cli.errors import UserError

METRICS = (("sr", "%SR"), ("en", "EN (nodes, successful episodes)"), ("td", "TD (m, successful episodes)"))


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def absolute_means(records: Sequence[Record], task: str | None) -> dict[str, tuple[float, float | None, float | None]]:
    """Return {method: (%SR, mean EN, mean TD)} over ``records`` of ``task`` (all tasks if None);
    EN and TD over successful episodes (``None`` when there are none)."""
    out = {}
    for m in sorted({r.method for r in records}, key=method_rank):
        eps = [r for r in records if r.method == m and (task is None or r.task == task)]
        if not eps:
            continue
        ok = [r for r in eps if r.success]
        out[m] = (100.0 * len(ok) / len(eps),
                  sum(r.explored_nodes for r in ok) / len(ok) if ok else None,
                  sum(r.travel_distance_m for r in ok) / len(ok) if ok else None)
    return out


def _save(fig, out: Path) -> Path:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", bbox_inches="tight", metadata={"Software": None})
    return write_bytes_atomic(out, buf.getvalue())


def bar_figure(records: Sequence[Record], task: str | None, out: Path) -> Path:
    """Draw one task's (or, with ``task=None``, all tasks') bars: %SR, EN and TD per method; return ``out``."""
    plt = _pyplot()
    means = absolute_means(records, task)
    methods = list(means)
    fig, axes = plt.subplots(1, 3, figsize=(11, 3.4), dpi=120)
    try:
        for k, (ax, (_, label)) in enumerate(zip(axes, METRICS)):
            vals = [means[m][k] for m in methods]
            colours = ["#c0392b" if m == REFERENCE else "#7f8c8d" for m in methods]
            ax.bar(range(len(methods)), [v if v is not None else 0.0 for v in vals], color=colours)
            for i, v in enumerate(vals):
                ax.text(i, v or 0.0, "—" if v is None else f"{v:.1f}", ha="center", va="bottom", fontsize=7)
            ax.set_xticks(range(len(methods)), [method_title(m) for m in methods], rotation=30, ha="right", fontsize=8)
            ax.set_title(label, fontsize=9)
        fig.suptitle(column_title(task or TOTAL), fontsize=11)
        fig.tight_layout()
        return _save(fig, out)
    finally:
        plt.close(fig)


def default_episodes(records: Sequence[Record]) -> list[str]:
    """Return the cell ids to plot by default: the reference method's episode of the first scene
    (by id, lowest seed) of each task."""
    chosen = []
    for t in sorted({r.task for r in records}, key=task_rank):
        eps = sorted((r for r in records if r.task == t and r.method == REFERENCE), key=lambda r: (r.scene, r.seed))
        if eps:
            chosen.append(eps[0].cell_id)
    return chosen


def _stop_of(scene, node_id: str) -> str | None:
    """Return the receptacle (else room) where an action on ``node_id`` happens, if known."""
    if node_id not in scene:
        return None
    node = scene.node(node_id)
    if node.level <= 2:
        return node_id
    return scene.receptacle_of(node_id) or scene.room_of(node_id)


def path_marks(scene, actions: Sequence[str]) -> list[tuple[float, float, str]]:
    """Return numbered marks (x, y, label) for the places the robot acted at, in order; consecutive
    actions at one receptacle share a mark (as in the paper, moves within a receptacle are omitted)."""
    from epog_cli.planning.primitives import parse_action

    marks: list[tuple[float, float, str]] = []
    last = None
    for text in actions:
        try:
            a = parse_action(text)
        except ValueError:
            continue
        if a.kind == "Walk":
            continue
        stop = _stop_of(scene, a.target if a.kind == "Place" and a.target else a.obj)
        if stop is None or scene.node(stop).box is None:
            continue
        obj = scene.node(a.obj).category if a.obj in scene else a.obj
        if stop == last and marks:
            x, y, label = marks[-1]
            marks[-1] = (x, y, label if label.endswith("…") else label + " …")
            continue
        box = scene.node(stop).box
        marks.append((float(box.center[0]), float(box.center[1]), f"{a.kind} {obj}"))
        last = stop
    return marks


def path_figure(record: Record, out: Path) -> Path:
    """Draw the record's scene with its robot path and action marks; return ``out``.

    UserError when the record's scene cannot be found.
    """
    from epog_cli.bench.floorplan import plot_floorplan
    from epog_cli.scene.catalog import resolve_scene
    from epog_cli.scene.io import load_scene

    scene = load_scene(resolve_scene(record.scene))
    title = f"{record.scene} · {record.task} · {method_title(record.method)} · " \
            f"{'success' if record.success else record.failure_reason} · TD {record.travel_distance_m:.1f} m"
    return plot_floorplan(scene, out, path=list(record.path) or None,
                          marks=path_marks(scene, record.actions), title=title)


def write_figures(records: Sequence[Record], out_dir: str | Path, episodes: Sequence[str] | None = None) -> list[Path]:
    """Write the bar charts (one per task, plus ``bars_total.png``) and the path plots of
    ``episodes`` (cell ids; default :func:`default_episodes`) into ``out_dir``; return the files.

    UserError for a cell id that is not among the records.
    """
    out_dir = Path(out_dir)
    by_id = {r.cell_id: r for r in records}
    chosen = list(episodes) if episodes else default_episodes(records)
    unknown = [c for c in chosen if c not in by_id]
    if unknown:
        raise UserError(f"--episodes {unknown[0]}", "is not a cell id of these records",
                        "use ids from the records/ folder (file names without .json)")
    from epog_cli.bench.stress import has_variants, stress_figures, stress_rows

    if has_variants(records):  # a stress sweep: SR and TD against K, no Table II bars of mixed settings
        return stress_figures(stress_rows(records), out_dir)
    files = [bar_figure(records, t, out_dir / f"bars_{t}.png") for t in sorted({r.task for r in records}, key=task_rank)]
    files.append(bar_figure(records, None, out_dir / "bars_total.png"))
    for cid in chosen:
        r = by_id[cid]
        files.append(path_figure(r, out_dir / f"path_{r.method}_{r.scene.replace('/', '_')}_{r.seed}_{cid}.png"))
    return files
