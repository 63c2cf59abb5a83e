"""``epog scenes stats``: how hard a set of houses is, as shares a generator can be calibrated to.

Per set: houses; rooms, receptacles, objects, nodes and floor area per house; openable containers
per house; the shares of objects (fractions of all object nodes) that sit inside a container
(``in_container_share``), cannot be picked up (``not_pickupable_share``), are out of reach from every
side of their place (``out_of_reach_share``), are blocked from the default approach pose by another
object (``blocked_share``) and by one that cannot be picked up (``blocked_by_fixed_share``); and
L- or U-shaped counters per house (ProcTHOR's ``Countertop_L_*`` / ``Countertop_C_*`` assets).

The reach and blocking shares need the executor's geometry: :func:`set_stats` takes them from a
``probe(scene) -> Probe`` the caller supplies (``epog_cli.executor.probe.probe_scene``), so this
module stays free of PyBullet. Objects inside a closed container are counted as neither out of reach
nor blocked (picking them raises ``inaccessible``, not a reach or blocking problem), and blocking
is tested on the objects within reach.
:func:`load_set` reads a set by name, a folder of scene files, or ProcTHOR house JSON files.
"""

from __future__ import annotations

import json
import re
from dataclasses import asdict, dataclass
from pathlib import Path
from statistics import fmean
from typing import Callable, Iterable, Sequence

from epog_cli.errors import UserError
from epog_cli.scene.model import Scene
from epog_cli.scene.validate import polygon_area as signed_area

LU_COUNTER = re.compile(r"^Countertop_[LC]_", re.IGNORECASE)
SHARE_KEYS = ("in_container_share", "not_pickupable_share", "out_of_reach_share", "blocked_share",
              "blocked_by_fixed_share")


@dataclass(frozen=True)
class Probe:
    """One house's geometric counts (from the executor): objects probed, out of reach, blocked,
    blocked by a non-pickupable body."""

    objects: int = 0
    out_of_reach: int = 0
    blocked: int = 0
    blocked_by_fixed: int = 0


@dataclass(frozen=True)
class HouseStats:
    """One house's counts."""

    rooms: int
    receptacles: int
    objects: int
    nodes: int
    floor_area_m2: float
    containers: int
    in_container: int
    not_pickupable: int
    lu_counters: int
    probe: Probe


@dataclass(frozen=True)
class SetStats:
    """A set's per-house means and shares (the ``--json`` object of one set)."""

    houses: int
    rooms_per_house: float
    receptacles_per_house: float
    objects_per_house: float
    nodes_per_house: float
    floor_area_m2_per_house: float
    containers_per_house: float
    in_container_share: float
    not_pickupable_share: float
    out_of_reach_share: float
    blocked_share: float
    blocked_by_fixed_share: float
    lu_counters_per_house: float

    def to_dict(self) -> dict:
        """Return the stats as a JSON-ready dict (shares as fractions, rounded to 6 places)."""
        return {k: (round(v, 6) if isinstance(v, float) else v) for k, v in asdict(self).items()}


def polygon_area(poly: Sequence[tuple[float, float]] | None) -> float:
    """Return the area of a simple polygon (shoelace formula; 0 for none)."""
    if not poly or len(poly) < 3:
        return 0.0
    return abs(signed_area(poly))


def is_lu_counter(node) -> bool:
    """Return whether a node is an L- or U-shaped counter (by its ProcTHOR asset id)."""
    return bool(node.asset_id) and bool(LU_COUNTER.match(node.asset_id))


def house_stats(scene: Scene, probe: Probe = Probe()) -> HouseStats:
    """Return the graph counts of ``scene`` with its geometric ``probe``."""
    nodes = [n for n in scene.nodes() if n.kind != "house"]
    objs = [n for n in nodes if n.kind == "object"]
    return HouseStats(
        rooms=sum(n.kind == "room" for n in nodes), receptacles=sum(n.kind == "receptacle" for n in nodes),
        objects=len(objs), nodes=len(nodes), floor_area_m2=sum(polygon_area(r.polygon) for r in scene.rooms()),
        containers=sum(1 for n in nodes if n.container and n.openable),
        in_container=sum(1 for n in objs if scene.enclosing_container(n.id) is not None),
        not_pickupable=sum(1 for n in objs if not n.pickupable),
        lu_counters=sum(1 for n in nodes if is_lu_counter(n)), probe=probe)


def _share(num: int, den: int) -> float:
    return num / den if den else 0.0


def summarise(houses: Sequence[HouseStats]) -> SetStats:
    """Return the set's per-house means and its shares pooled over all objects of the set."""
    if not houses:
        raise ValueError("a set of no houses has no stats")
    objs = sum(h.objects for h in houses)

    def mean(f: Callable[[HouseStats], float]) -> float:
        return fmean(float(f(h)) for h in houses)

    return SetStats(
        houses=len(houses), rooms_per_house=mean(lambda h: h.rooms), receptacles_per_house=mean(lambda h: h.receptacles),
        objects_per_house=mean(lambda h: h.objects), nodes_per_house=mean(lambda h: h.nodes),
        floor_area_m2_per_house=mean(lambda h: h.floor_area_m2), containers_per_house=mean(lambda h: h.containers),
        in_container_share=_share(sum(h.in_container for h in houses), objs),
        not_pickupable_share=_share(sum(h.not_pickupable for h in houses), objs),
        out_of_reach_share=_share(sum(h.probe.out_of_reach for h in houses), objs),
        blocked_share=_share(sum(h.probe.blocked for h in houses), objs),
        blocked_by_fixed_share=_share(sum(h.probe.blocked_by_fixed for h in houses), objs),
        lu_counters_per_house=mean(lambda h: h.lu_counters))


def set_stats(scenes: Iterable[Scene], probe: Callable[[Scene], Probe] | None = None) -> SetStats:
    """Return the :class:`SetStats` of ``scenes`` (``probe`` gives each house's geometry)."""
    return summarise([house_stats(s, probe(s) if probe else Probe()) for s in scenes])


def within(ours: SetStats, ref: SetStats, tolerance: float = 0.25) -> dict[str, bool]:
    """Return per share (and containers / L-U counters per house) whether ``ours`` lies within
    ±``tolerance`` (relative) of ``ref``; a reference of 0 needs 0."""
    keys = ("containers_per_house",) + SHARE_KEYS + ("lu_counters_per_house",)
    out = {}
    for k in keys:
        a, b = getattr(ours, k), getattr(ref, k)
        out[k] = a == 0 if b == 0 else abs(a - b) <= tolerance * abs(b)
    return out


# ------------------------------------------------------------------------------------ reading sets
def _scene_of(path: Path) -> Scene:
    from epog_cli.scene.io import load_scene

    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as e:
        raise UserError(str(path), f"is not a readable JSON file ({e})", "give scene files or ProcTHOR houses") from None
    if isinstance(data, dict) and "rooms" in data and "objects" in data and "nodes" not in data:
        from epog_cli.scene.procthor import checked_scene

        return checked_scene(data, f"{path.parent.name}/{path.stem}", str(path))
    return load_scene(path)


def load_set(arg: str) -> tuple[str, list[Scene]]:
    """Return (set name, scenes) for ``arg``: a shipped set name (``paper``), a folder of scene files
    or ProcTHOR house JSON files (its name is the folder's), or one such file. UserError otherwise."""
    from epog_cli.scene.catalog import scene_sets, scenes_root

    p = Path(arg)
    if not p.exists() and arg in scene_sets():
        p = scenes_root() / arg
    if p.is_dir():
        files = sorted(f for f in p.glob("*.json") if f.name not in ("manifest.json",) and not f.name.startswith("."))
        if not files:
            raise UserError(arg, "holds no scene or house JSON files", "give a set name (epog scenes list) or a folder")
        return p.name, [_scene_of(f) for f in files]
    if p.is_file():
        return p.stem, [_scene_of(p)]
    raise UserError(arg, "is neither a scene set nor a folder or file",
                    f"use a set name ({', '.join(scene_sets())}) or a path")


__all__ = ["Probe", "HouseStats", "SetStats", "house_stats", "summarise", "set_stats", "within", "load_set",
           "polygon_area", "is_lu_counter", "SHARE_KEYS"]
