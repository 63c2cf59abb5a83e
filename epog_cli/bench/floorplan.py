"""Floor-plan pictures of a scene (matplotlib, Agg): rooms, doors, receptacles, objects, and an
optional robot path with numbered marks (used for the paper's Fig. 6 path plots)."""

from __future__ import annotations

import io
import math
from pathlib import Path
from typing import Sequence

from epog_cli.atomic import write_bytes_atomic
from epog_cli.scene.model import Part, Point, Scene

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
    from matplotlib.collections import LineCollection
    from matplotlib.patches import PathPatch
    from matplotlib.path import Path as MplPath

    for r in scene.receptacles():
        parts = r.solid_parts()
        if not parts:
            continue
        closed = r.open is False and r.container
        verts, codes = [], []
        for part in parts:  # every part counter-clockwise: the nonzero fill paints their union once
            corners = part.corners()
            verts += [*corners, corners[0]]
            codes += [MplPath.MOVETO, MplPath.LINETO, MplPath.LINETO, MplPath.LINETO, MplPath.CLOSEPOLY]
        ax.add_patch(PathPatch(MplPath(verts, codes), facecolor="#b08d6e" if not closed else "#8e6e53",
                               edgecolor="none", alpha=0.75, hatch="///" if closed else None, zorder=5))
        ax.add_collection(LineCollection(union_outline(parts), colors="#4a3b2e", linewidths=0.8, alpha=0.75,
                                         zorder=5))
        label = max(parts, key=lambda q: q.size[0] * q.size[1]).center  # on the largest arm, not the notch
        ax.text(label[0], label[1], r.category, ha="center", va="center", fontsize=6, zorder=6)


def union_outline(parts: Sequence[Part], eps: float = 1e-4) -> list[tuple[Point, Point]]:
    """Return the outline of the union of ``parts``' footprints as segments: each part's edges,
    split where they enter or leave another part, keeping the pieces whose outer side (``eps``
    metres out) lies in no part. Arms that abut (an L-shaped counter's) lose their shared edge."""
    out: list[tuple[Point, Point]] = []
    for i, part in enumerate(parts):
        corners = part.corners()
        others = [q for j, q in enumerate(parts) if j != i]
        for a, b in zip(corners, corners[1:] + corners[:1]):
            dx, dy = b[0] - a[0], b[1] - a[1]
            length = math.hypot(dx, dy)
            if length == 0.0:
                continue
            nx, ny = dy / length, -dx / length  # outward: the corners run counter-clockwise
            cuts = sorted({0.0, 1.0, *(t for q in others for t in _clip(q, a, b))})
            for t0, t1 in zip(cuts, cuts[1:]):
                if t1 - t0 <= 1e-12:
                    continue
                tm = (t0 + t1) / 2
                probe = (a[0] + tm * dx + eps * nx, a[1] + tm * dy + eps * ny)
                if not any(q.contains_xy(probe) for q in parts):
                    out.append(((a[0] + t0 * dx, a[1] + t0 * dy), (a[0] + t1 * dx, a[1] + t1 * dy)))
    return out


def _clip(part: Part, a: Point, b: Point) -> tuple[float, ...]:
    """Return the parameters (0..1) where segment ``a``-``b`` enters and leaves ``part``'s
    footprint, boundary included, or nothing when it misses it."""
    (ua, va), (ub, vb) = part.local(a), part.local(b)
    lo, hi = 0.0, 1.0
    for p0, d, half in ((ua, ub - ua, part.size[0] / 2), (va, vb - va, part.size[1] / 2)):
        if abs(d) < 1e-12:
            if abs(p0) > half + 1e-9:
                return ()
            continue
        t0, t1 = sorted(((-half - p0) / d, (half - p0) / d))
        lo, hi = max(lo, t0), min(hi, t1)
    return (lo, hi) if lo <= hi else ()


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


def floorplan_figure(scene: Scene, path: Sequence[tuple[float, float]] | None = None,
                     marks: Sequence[tuple[float, float, str]] | None = None, title: str | None = None):
    """Return ``(figure, axes)`` with ``scene``'s floor plan drawn (and an optional robot ``path``
    and numbered ``marks``), axes in metres; the caller closes the figure."""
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
    except BaseException:
        plt.close(fig)
        raise
    return fig, ax


def plot_floorplan(scene: Scene, out: Path, path: Sequence[tuple[float, float]] | None = None,
                   marks: Sequence[tuple[float, float, str]] | None = None, title: str | None = None) -> Path:
    """Draw ``scene``'s floor plan (and an optional robot ``path`` and numbered ``marks``) to the
    PNG ``out`` atomically; return ``out``."""
    import matplotlib.pyplot as plt

    fig, _ = floorplan_figure(scene, path, marks, title)
    try:
        buf = io.BytesIO()
        fig.savefig(buf, format="png", bbox_inches="tight")
    finally:
        plt.close(fig)
    return write_bytes_atomic(out, buf.getvalue())
