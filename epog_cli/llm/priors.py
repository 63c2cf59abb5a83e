"""ProcTHOR's published placement statistics as location priors (the ``offline`` backend).

* Room given category: ``placement-annotations.json``, whose ``in<RoomType>s`` tables give, per
  object type, 0 (never placed there), 1 (sometimes) or 2 (usually) — the weights ProcTHOR's
  generator spawns objects with.
* Receptacle given category: ``receptacles.json``, which gives per receptacle type and object
  type the observed ``count`` and the rate ``p`` of that object on a receptacle of that type.
  Ties (and object types with no statistics) fall back to how many objects the receptacle type
  holds in total, then to the order the options were offered in.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Callable, Sequence

from epog_cli.planning.interfaces import PlaceOption
from epog_cli.scene.assets import load_database


@dataclass(frozen=True)
class Ranked:
    """An option with the scores that ranked it (higher first), and a readable reason."""

    option: PlaceOption
    score: tuple[float, ...]
    reason: str


def room_table_name(room_category: str) -> str:
    """Return the placement-annotations table of a room type (``Kitchen`` → ``inKitchens``)."""
    return f"in{room_category}s"


def room_weight(category: str, room_category: str) -> int:
    """Return ProcTHOR's placement weight (0, 1 or 2) of ``category`` in a ``room_category``."""
    table = load_database("placement-annotations.json").get(room_table_name(room_category)) or {}
    value = table.get(category)
    return int(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else 0


@lru_cache(maxsize=None)
def _receptacle_totals() -> dict[str, int]:
    return {rtype: sum(int(v.get("count", 0)) for v in table.values())
            for rtype, table in load_database("receptacles.json").items()}


def receptacle_rate(category: str, receptacle_category: str) -> tuple[float, int]:
    """Return (p, count) of ``category`` found on a ``receptacle_category`` in ProcTHOR (0s if never)."""
    entry = (load_database("receptacles.json").get(receptacle_category) or {}).get(category) or {}
    return float(entry.get("p", 0.0)), int(entry.get("count", 0))


def rank_rooms(category: str, rooms: Sequence[PlaceOption], excluded: frozenset[str]) -> list[Ranked]:
    """Return the rooms not in ``excluded``, most likely first, for an object of ``category``."""
    out = []
    for i, r in enumerate(rooms):
        if r.id in excluded:
            continue
        w = room_weight(category, r.category)
        out.append(Ranked(r, (float(w), -float(i)), f"{room_table_name(r.category)}[{category}]={w}"))
    return sorted(out, key=lambda x: x.score, reverse=True)


def rank_receptacles(category: str, receptacles: Sequence[PlaceOption], excluded: frozenset[str]) -> list[Ranked]:
    """Return the receptacles not in ``excluded``, most likely first, for an object of ``category``."""
    totals = _receptacle_totals()
    out = []
    for i, r in enumerate(receptacles):
        if r.id in excluded:
            continue
        p, count = receptacle_rate(category, r.category)
        total = totals.get(r.category, 0)
        out.append(Ranked(r, (p, float(count), float(total), -float(i)),
                          f"receptacles[{r.category}][{category}]: p={p:.4f} count={count}; holds {total} objects"))
    return sorted(out, key=lambda x: x.score, reverse=True)


def rank_nearest(options: Sequence[PlaceOption], excluded: frozenset[str], here: str | None,
                 dist: Callable[[str, str], float] | None) -> list[Ranked]:
    """Return the options not in ``excluded``, nearest to ``here`` first (travel distance ``dist``;
    ties and no position: the order offered) — the uninformed predictor's ranking: it knows
    nothing of what is usually where, only where the robot stands."""
    out = []
    for i, o in enumerate(options):
        if o.id in excluded:
            continue
        there = o.place or o.id
        d = float(dist(here, there)) if here is not None and dist is not None and here != there else 0.0
        out.append(Ranked(o, (-d, -float(i)), f"nearest unexplored: {d:.2f} m from {here}"))
    return sorted(out, key=lambda x: x.score, reverse=True)
