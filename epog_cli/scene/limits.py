"""Sane size limits of a house, checked before any grid is built (DESIGN.md §3).

A house whose coordinates are centimetres read as metres is 100× too large: its navigation grid
would need 10,000× the cells (a 12 m house at 1000× grows past 20 GB). The limits sit far above
any ProcTHOR house (ProcTHOR-10k houses span at most a few tens of metres, a few hundred
objects, about a hundred wall segments) and far below what exhausts memory.

:func:`house_size_problem` checks a ProcTHOR house dict (its room polygons must already be
finite numbers); :func:`scene_size_problem` checks a scene. Both return one sentence naming the
figure and the limit, or ``None``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import Any

from epog_cli.scene.model import Scene

NAV_CELL_M = 0.25  # the navigation grid's cell (DESIGN.md §4)
MAX_EXTENT_M = 60.0  # longest side of the floor plan's bounding box
MAX_CELLS = 40_000  # navigation cells of that bounding box (50 m x 50 m at 0.25 m)
MAX_NODES = 5_000  # house + rooms + every object, nested ones included
MAX_SEGMENTS = 600  # walls + doors (every grid move is tested against each of them)
# |x|, |y|, |z| of any point: beyond any unit mix-up (those are the extent check's to name), far
# below what breaks arithmetic (1e308 * 2 is inf)
MAX_COORDINATE_M = 1e6
MAX_SIZE_M = MAX_EXTENT_M  # a box's side: nothing in a house is longer than the house
MAX_ANGLE = 3_600.0  # |angle|: ten turns in degrees (ProcTHOR's rotations), far more in radians (yaw)
MAX_NESTING = 50  # objects on objects (ProcTHOR nests two or three)
MAX_HOUSE_BYTES = 8 << 20  # one house's JSON: a ProcTHOR-10k line or house file is well under 1 MB
SCALE_FIX = "coordinates must be metres (a cm/m mix-up scales a house 100x); split or shrink the house"


def number_problem(v: Any, bound: float) -> str | None:
    """Return why ``v`` is not a JSON number a house may hold — a number (not a bool), finite,
    within ``±bound`` — in a few words, or ``None``. Integers beyond any float (``10**400``)
    are refused, not converted."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return f"expected a number, got {type(v).__name__}"
    try:
        f = float(v)
    except OverflowError:
        return f"expected a finite number, got an integer of {len(str(abs(v)))} digits"
    if not math.isfinite(f):
        return f"expected a finite number, got {f!r}"
    if abs(f) > bound:
        return f"{f:.6g} is beyond the {bound:g} a house may hold"
    return None


def plan_size(polygons: Iterable[Sequence[tuple[float, float]]]) -> tuple[float, float, int]:
    """Return (width m, depth m, navigation cells) of the bounding box of ``polygons``' vertices."""
    xs, ys = [], []
    for poly in polygons:
        for x, y in poly:
            xs.append(x)
            ys.append(y)
    if not xs:
        return 0.0, 0.0, 0
    w, d = max(xs) - min(xs), max(ys) - min(ys)
    cells = max(1, math.ceil(w / NAV_CELL_M - 1e-9)) * max(1, math.ceil(d / NAV_CELL_M - 1e-9))
    return w, d, cells


def size_problem(width: float, depth: float, cells: int, nodes: int, segments: int) -> str | None:
    """Return which limit a plan of these figures breaks (one sentence), or ``None``."""
    if max(width, depth) > MAX_EXTENT_M:
        return (f"floor plan spans {width:.1f} m x {depth:.1f} m, beyond the {MAX_EXTENT_M:.0f} m limit "
                f"of a house")
    if cells > MAX_CELLS:
        return f"floor plan needs {cells} navigation cells, beyond the limit of {MAX_CELLS}"
    if nodes > MAX_NODES:
        return f"house has {nodes} rooms and objects, beyond the limit of {MAX_NODES}"
    if segments > MAX_SEGMENTS:
        return f"house has {segments} walls and doors, beyond the limit of {MAX_SEGMENTS}"
    return None


def count_objects(objects: Any) -> int:
    """Return how many objects a ProcTHOR ``objects[]`` list holds, nested ``children[]``
    included (tolerates malformed entries: they count as one object each)."""
    n, todo = 0, [objects]
    while todo:
        items = todo.pop()
        if not isinstance(items, list):
            continue
        for o in items:
            n += 1
            if isinstance(o, dict):
                todo.append(o.get("children"))
    return n


def house_size_problem(house: dict) -> str | None:
    """Return the limit a ProcTHOR house breaks, or ``None``. Its ``rooms[].floorPolygon`` must
    hold finite x/z numbers (checked by the house validator first)."""
    polys = [[(float(p["x"]), float(p["z"])) for p in r["floorPolygon"]] for r in house["rooms"]]
    w, d, cells = plan_size(polys)
    nodes = 1 + len(house["rooms"]) + count_objects(house.get("objects"))
    segments = len(house.get("walls") or []) + len(house.get("doors") or [])
    return size_problem(w, d, cells, nodes, segments)


def scene_size_problem(scene: Scene) -> str | None:
    """Return the limit a scene breaks, or ``None``."""
    w, d, cells = plan_size(r.polygon for r in scene.rooms() if r.polygon)
    return size_problem(w, d, cells, len(scene.graph), len(scene.walls) + len(scene.doors))
