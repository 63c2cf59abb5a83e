"""What the robot perceives (paper §IV RollOut, DESIGN.md §5). Pure functions over the true scene.

Rule: standing in a room (after any Walk that ends there, an implicit walk before a manipulation,
or at the start), the robot sees the room, every receptacle of the room and every object
in the room except those inside a closed container (at any depth: an apple on a plate inside a
closed fridge is hidden). Opening a container makes its contents visible. The object in the hand
hangs under the house node (see ``world``), so it is in no room and is reported as ``holding``.
Rooms merely passed through on the way are not observed.
"""

from __future__ import annotations

from collections.abc import Iterable

from epog_cli.planning.primitives import Observation, SeenNode
from epog_cli.scene.model import Scene
from epog_cli.vocabulary import PARKING_CATEGORY as PARKING


def closed_enclosure(scene: Scene, node_id: str) -> str | None:
    """Return the nearest closed container that ``node_id`` is (transitively) inside, else None.

    Walking up from the node, an edge ``p --in--> child`` with ``p`` closed (``open is False``)
    encloses it.
    """
    child = node_id
    for p in scene.ancestors(node_id):
        if scene.graph.edges[p, child]["relation"] == "in" and scene.node(p).open is False:
            return p
        child = p
    return None


def _visible(scene: Scene, room: str) -> list[tuple[str, tuple[str, str] | None]]:
    """Return the ids visible in ``room`` — the room, its receptacles and its objects not hidden in
    a closed container, in id order (the room first) — each with (its parent, the relation) when
    the walk down the room found them (None for the room itself, or when ``room`` is no room)."""
    if room not in scene or scene.node(room).kind != "room":  # not a room: the rule, node by node
        return [(room, None), *[(n.id, None) for n in scene.nodes()
                                if n.kind in ("receptacle", "object") and n.id != room
                                and scene.room_of(n.id) == room
                                and (n.kind == "receptacle" or closed_enclosure(scene, n.id) is None)]]
    # one walk down the room (Scene.room_walk), which carries whether a closed container
    # encloses each node (closed_enclosure, computed top-down); ids are unique, so sorting the
    # pairs sorts by id
    walk = scene.room_walk(room, closed_enclosure(scene, room) is not None)
    found = [(c, (par, rel)) for c, inside, par, rel, n in walk
             if n.kind == "receptacle" or (n.kind == "object" and not inside)]
    return [(room, None), *sorted(found)]


def seen_node(scene: Scene, node_id: str, link: tuple[str, str] | None = None) -> SeenNode:
    """Return the :class:`SeenNode` of ``node_id`` as it stands in ``scene`` (``link``: its
    parent and relation when known). Equal values share one instance (they are frozen)."""
    n = scene.graph._node[node_id]["node"]
    if link is None:
        link = (scene.parent(node_id) or "", scene.relation(node_id) or "on")
    key = (n.id, n.category, link[0], link[1], n.open, n.pickupable, n.container, n.box)
    seen = _SEEN.get(key)
    if seen is None:
        if len(_SEEN) > 200_000:  # a bound for sweeps over many houses
            _SEEN.clear()
        seen = _SEEN[key] = SeenNode(n.id, n.category, link[0], "in" if link[1] == "in" else "on", n.open,
                                     n.pickupable, n.container, n.box)
    return seen


_SEEN: dict[tuple, SeenNode] = {}


def searched_places(scene: Scene, visible: list[str]) -> tuple[str, ...]:
    """Return the places among ``visible`` that are fully known: the room (first) and every
    visible receptacle or container that is not closed."""
    room, rest = visible[0], visible[1:]
    out = [room]
    nodes = scene.graph._node
    for i in rest:
        n = nodes[i]["node"]
        if (n.kind == "receptacle" or n.container or n.supports) and n.open is not False:
            out.append(i)
    return tuple(out)


def observation(scene: Scene, place: str, room: str, holding: str | None) -> Observation:
    """Return the robot's observation standing at ``place`` in ``room``."""
    seen, searched = scene.memo(("observation", room), lambda: _seen(scene, room))
    return Observation(place=place, room=room, seen=seen, searched=searched, holding=holding)


def _seen(scene: Scene, room: str) -> tuple[tuple[SeenNode, ...], tuple[str, ...]]:
    """Return (the seen nodes, the searched places) of an observation in ``room``: they depend on
    the scene graph alone, so a scene remembers them until it changes (``Scene.memo``)."""
    found = _visible(scene, room)
    return (tuple(seen_node(scene, i, link) for i, link in found),
            searched_places(scene, [i for i, _ in found]))


def counted(scene: Scene, node_id: str) -> bool:
    """Return whether a seen node counts towards explored nodes (EN): rooms, receptacles and
    objects do; the executor's ParkingArea floor mats do not (they are not part of the house)."""
    n = scene.graph._node[node_id]["node"]
    return n.kind in ("room", "receptacle", "object") and n.category != PARKING


def room_explored(scene: Scene, explored: Iterable[str], holding: str | None = None) -> frozenset[str]:
    """Return the nodes ``metrics.explored=room`` counts (the authors' release): every counted node
    of the true subtree of each room among ``explored`` — the robot observes a room only while it
    stands in it — hidden contents included, and the load in the hand (hung under the house, it
    was picked up in such a room)."""
    roots = [i for i in explored if i in scene and scene.node(i).kind == "room"]
    if holding is not None and holding in scene:
        roots.append(holding)
    return frozenset(i for r in roots for i in scene.subtree(r) if counted(scene, i))
