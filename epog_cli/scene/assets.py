"""ProcTHOR's databases, read as data from the installed ``procthor`` distribution.

The package is never imported (its ``__init__`` pulls in ai2thor); the JSON files are located
through ``importlib.metadata`` and parsed once per process.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from functools import lru_cache
from importlib import metadata
from pathlib import Path

from epog_cli.errors import UserError


def database_path(name: str) -> Path:
    """Return the path of ``procthor/databases/<name>`` in the installed distribution."""
    try:
        dist = metadata.distribution("procthor")
    except metadata.PackageNotFoundError:
        raise UserError("procthor", "package not installed", "run `make install`") from None
    path = Path(str(dist.locate_file(f"procthor/databases/{name}")))
    if not path.is_file():
        raise UserError(str(path), "ProcTHOR database file missing", "reinstall with `make install`")
    return path


@lru_cache(maxsize=None)
def load_database(name: str) -> dict:
    """Return the parsed JSON of ``procthor/databases/<name>`` (cached)."""
    return read_database(name)


def read_database(name: str) -> dict:
    """Return the parsed JSON of ``procthor/databases/<name>``, read now (not cached)."""
    return json.loads(database_path(name).read_text(encoding="utf-8"))


#: Object types the benchmark's tasks put things on although ProcTHOR's database does not mark
#: them ``Receptacle``: the bath task (paper Table I) sets soap and cloth on the Faucet.
EXTRA_SUPPORT_TYPES = frozenset({"Faucet"})
#: Asset ids of the RoboTHOR assets, which the database marks Static or Moveable whatever they are.
ROBOTHOR_PREFIX = "RoboTHOR_"


@dataclass(frozen=True)
class Asset:
    """One ProcTHOR asset: id, object type, bounding-box size (x, y-up, z as ProcTHOR gives it)
    and the properties that matter here."""

    asset_id: str
    object_type: str
    size_xyz: tuple[float, float, float]
    primary: str
    secondary: tuple[str, ...]

    @property
    def ithor(self) -> bool:
        """Return whether the asset is an iTHOR one (not a ``RoboTHOR_*`` asset)."""
        return not self.asset_id.startswith(ROBOTHOR_PREFIX)

    @property
    def marked_pickup(self) -> bool:
        """Return the database's own mark (``primaryProperty == "CanPickup"``); every
        ``RoboTHOR_*`` asset lacks it, forks and laptops included."""
        return self.primary == "CanPickup"

    @property
    def pickupable(self) -> bool:
        """Return whether an object of this asset can be picked up: its object type is
        pickupable among the iTHOR assets (:func:`pickupable_types`), whatever the asset's mark."""
        return self.object_type in pickupable_types()

    @property
    def receptacle(self) -> bool:
        """Return whether other objects can be put on or in it (``Receptacle``)."""
        return "Receptacle" in self.secondary

    @property
    def supports(self) -> bool:
        """Return whether things can be set on it: a receptacle, or one of EXTRA_SUPPORT_TYPES."""
        return self.receptacle or self.object_type in EXTRA_SUPPORT_TYPES

    @property
    def openable(self) -> bool:
        """Return whether it opens (``CanOpen``)."""
        return "CanOpen" in self.secondary


@lru_cache(maxsize=None)
def assets() -> dict[str, Asset]:
    """Return every asset of ``asset-database.json`` keyed by asset id (the file's parsed JSON, ~3
    MiB of Python objects, is not kept: only these records are)."""
    out: dict[str, Asset] = {}
    for otype, entries in read_database("asset-database.json").items():
        for e in entries:
            bb = e["boundingBox"]
            out[e["assetId"]] = Asset(
                asset_id=e["assetId"], object_type=e.get("objectType", otype),
                size_xyz=(float(bb["x"]), float(bb["y"]), float(bb["z"])),
                primary=e.get("primaryProperty", ""), secondary=tuple(e.get("secondaryProperties", ())),
            )
    return out


def assets_of_type(object_type: str) -> list[Asset]:
    """Return the assets of one object type, sorted by asset id."""
    return sorted((a for a in assets().values() if a.object_type == object_type), key=lambda a: a.asset_id)


@lru_cache(maxsize=None)
def pickupable_types() -> frozenset[str]:
    """Return the object types that can be picked up: those with an iTHOR asset marked
    ``CanPickup`` (Fork, RemoteControl, Laptop, Pencil, Plate, ...). ``RoboTHOR_*`` assets do not
    count: the database marks all of them Static or Moveable, a fork as much as a sofa."""
    return frozenset(a.object_type for a in assets().values() if a.ithor and a.marked_pickup)


@lru_cache(maxsize=1)
def furniture_types() -> frozenset[str]:
    """Return the object types that are furniture: ProcTHOR stands them on the floor (``onFloor``
    in ``placement-annotations.json``) and they cannot be picked up (``isPickupable`` false) —
    DiningTable, Sofa, Desk, CounterTop... A house's initial graph (rooms and receptacles) shows
    whether it has one; a Faucet or a Box may sit on other things, so they are not furniture."""
    table = load_database("placement-annotations.json")
    floor, pick = table.get("onFloor") or {}, table.get("isPickupable") or {}
    return frozenset(t for t, v in floor.items() if v is True and pick.get(t) is False)


def category_pickupable(category: str) -> bool | None:
    """Return whether things of ``category`` can be picked up (:func:`pickupable_types`), or None
    for a category the asset database does not know."""
    known = _object_types()
    return None if category not in known else category in pickupable_types()


@lru_cache(maxsize=None)
def _object_types() -> frozenset[str]:
    return frozenset(a.object_type for a in assets().values())


#: L- and U-shaped counters: ``Countertop_L_<W>x<D>`` / ``Countertop_C_<W>x<D>``, W × D in feet.
COUNTER_NAME = re.compile(r"^Countertop_([LC])_(\d+)x(\d+)$")
ARM_UNITS = 2  # every arm of a kitchen counter is 2 ft deep, as the straight Countertop_I_<W>x2


def counter_arms(asset: Asset) -> tuple[tuple[float, float, float, float], ...] | None:
    """Return the arms of an L- or U-shaped counter as rectangles (x0, z0, x1, z1) in the asset's
    own ProcTHOR frame (x, z horizontal, origin at the bounding box centre), or None for any other
    asset. Each arm is :data:`ARM_UNITS` of the name's W × D grid deep. An ``L`` runs along its
    back (-z) edge and its +x edge; a ``C`` (a U) runs along its back and both x edges, open
    towards +z, the floor in the middle free. (Where ProcTHOR's houses put things on these
    counters shows the layout: every object on one of the 10 counters of the shared houses stands
    on these arms.)"""
    m = COUNTER_NAME.match(asset.asset_id)
    if m is None:
        return None
    shape, w, d = m.group(1), int(m.group(2)), int(m.group(3))
    sx, _, sz = asset.size_xyz
    ax, az = sx * ARM_UNITS / w, sz * ARM_UNITS / d
    x0, x1, z0, z1 = -sx / 2, sx / 2, -sz / 2, sz / 2
    back = (x0, z0, x1, z0 + az)
    if shape == "L":
        return (back, (x1 - ax, z0 + az, x1, z1))
    return (back, (x0, z0 + az, x0 + ax, z1), (x1 - ax, z0 + az, x1, z1))
