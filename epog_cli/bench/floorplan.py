"""Floor-plan pictures of a scene (matplotlib, Agg): rooms, doors, receptacles, objects, and an
optional robot path with numbered marks (used for the paper's Fig. 6 path plots)."""

from __future__ import annotations

import io
from pathlib import Path
from typing import Sequence

from epog_cli.atomic import write_bytes_atomic
from epog_cli.scene.model import Scene

ROOM_COLOURS = {"Kitchen": "#fde9c9", "LivingRoom": "#dcefd8", "Bedroom": "#dfe4f5", "Bathroom": "#e3f3f6"}


def _draw_rooms(ax, scene: Scene) -> None:
    from matplotlib.patches import Polygon

    for room in scene.rooms():
        if room.polygon is None:
            continue
        ax.add_patch(Polygon(room.polygon, closed=True, facecolor=ROOM_COLOURS.get(room.category, "#eeeeee"),
                             edgecolor="none", zorder=0))
        xs, ys = zip(*room.polygon)
        ax.text(sum(xs) / len(xs), sum(ys) / len(ys), f"{room.category}\n{room.id}", ha="center",
                va="center", fontsize=9, color="#555555", alpha=0.8, zorder=1)
    for w in scene.walls:
        ax.plot([w.p0[0], w.p1[0]], [w.p0[1], w.p1[1]], color="#333333", lw=2.2, zorder=2,
                solid_capstyle="butt")
    for d in scene.doors:
        ax.plot([d.p0[0], d.p1[0]], [d.p0[1], d.p1[1]], color="white", lw=3.5, zorder=3,
                solid_capstyle="butt")
        ax.plot([d.p0[0], d.p1[0]], [d.p0[1], d.p1[1]], color="#c0392b", lw=1.0, ls=":", zorder=4)


def _draw_receptacles(ax, scene: Scene) -> None:
    from matplotlib.patches import Rectangle

    for r in scene.receptacles():
        if r.box is None:
            continue
        x0, y0, x1, y1 = r.box.footprint()
        closed = r.open is False and r.container
        ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, facecolor="#b08d6e" if not closed else "#8e6e53",
                               edgecolor="#4a3b2e", lw=0.8, alpha=0.75, hatch="///" if closed else None, zorder=5))
        ax.text((x0 + x1) / 2, (y0 + y1) / 2, r.category, ha="center", va="center", fontsize=6, zorder=6)


def _draw_objects(ax, scene: Scene) -> None:
    objs = [o for o in scene.objects() if o.box is not None]
    if objs:
        ax.scatter([o.box.center[0] for o in objs], [o.box.center[1] for o in objs], s=6, c="#1f4e79", zorder=7)


def _draw_path(ax, path: Sequence[tuple[float, float]] | None,
               marks: Sequence[tuple[float, float, str]] | None) -> None:
    if path:
        xs, ys = zip(*path)
        ax.plot(xs, ys, color="#d35400", lw=1.6, zorder=8)
        ax.plot(xs[0], ys[0], marker="o", color="#d35400", ms=6, zorder=9)
    for k, (x, y, label) in enumerate(marks or (), start=1):
        ax.plot(x, y, marker="o", ms=11, color="#d35400", mec="white", zorder=10)
        ax.text(x, y, str(k), ha="center", va="center", fontsize=6, color="white", zorder=11)
        ax.annotate(label, (x, y), xytext=(6, 6), textcoords="offset points", fontsize=6, zorder=11,
                    bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "#d35400", "lw": 0.5})


def plot_floorplan(scene: Scene, out: Path, path: Sequence[tuple[float, float]] | None = None,
                   marks: Sequence[tuple[float, float, str]] | None = None, title: str | None = None) -> Path:
    """Draw ``scene``'s floor plan (and an optional robot ``path`` and numbered ``marks``) to the
    PNG ``out`` atomically; return ``out``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    xs = [p[0] for r in scene.rooms() for p in (r.polygon or ())]
    ys = [p[1] for r in scene.rooms() for p in (r.polygon or ())]
    width, height = (max(xs) - min(xs), max(ys) - min(ys)) if xs else (5.0, 5.0)
    scale = 9.0 / max(width, height, 1.0)
    fig, ax = plt.subplots(figsize=(max(width * scale, 3.0) + 0.5, max(height * scale, 3.0) + 0.7), dpi=130)
    try:
        _draw_rooms(ax, scene)
        _draw_receptacles(ax, scene)
        _draw_objects(ax, scene)
        _draw_path(ax, path, marks)
        ax.set_aspect("equal")
        if xs:
            ax.set_xlim(min(xs) - 0.3, max(xs) + 0.3)
            ax.set_ylim(min(ys) - 0.3, max(ys) + 0.3)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_title(title or scene.id, fontsize=10)
        buf = io.BytesIO()
        fig.savefig(buf, format="png", bbox_inches="tight")
    finally:
        plt.close(fig)
    return write_bytes_atomic(out, buf.getvalue())
