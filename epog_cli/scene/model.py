"""The scene graph (paper §III-A, DESIGN.md §3).

A tree rooted at the house: level 0 ``house``, 1 ``room``, 2 ``receptacle``, 3+ ``object``.
Nodes are frozen :class:`Node` values held in a :class:`networkx.DiGraph` under the attribute
``"node"``; an edge parent → child carries ``relation`` (``"on"`` or ``"in"``).

Frame: metres, x east, y north (ProcTHOR's z), z up (ProcTHOR's y). Floor plans live in (x, y).
``Box.center`` is the centre of the axis-aligned box; ``Box.size`` is its full extent after
``yaw`` (degrees about z, kept for information: boxes are axis-aligned in the world frame).
A node whose shape is not its box (furniture turned by an odd angle, an L- or U-shaped counter)
also carries ``parts``: oriented boxes (:class:`Part`) whose union is its shape.

The relative pose t_ij of an edge is the offset of the child's centre from the parent's centre,
derived by :meth:`Scene.relative_pose` rather than stored, so it can never go stale.

The queries the executor and planner call in their inner loops (parent, children, ancestors,
room, copy) read the DiGraph's adjacency dicts (``_node``, ``_adj``, ``_pred``, networkx 3.x)
directly instead of through its views: the same answers, in the same order, at a fraction of the
cost.

Copies share structure: :meth:`Scene.copy` copies only the graph's three outer dicts, so a copy
and its original share the per-node dicts (attributes, successors, predecessors) and the edge
dicts. A change through the scene's own methods (``add``, ``replace_node``, ``move``,
``remove``) never mutates a dict it may share: it puts a new dict in place of each one it
changes. So change a scene through these methods only, never through ``scene.graph``'s networkx
methods (which mutate in place, and would show in every copy).
"""

from __future__ import annotations

import copy as _copy
import math
from dataclasses import dataclass, field, replace
from typing import Any, Callable, Iterator, Literal

import networkx as nx

Kind = Literal["house", "room", "receptacle", "object"]
Relation = Literal["on", "in"]
LEVEL = {"house": 0, "room": 1, "receptacle": 2, "object": 3}

Vec3 = tuple[float, float, float]
Point = tuple[float, float]


@dataclass(frozen=True)
class Box:
    """An axis-aligned 3-D box: ``center`` (x, y, z) and full ``size`` (dx, dy, dz), metres."""

    center: Vec3
    size: Vec3
    yaw: float = 0.0

    @property
    def bottom(self) -> float:
        """Return the z of the box's underside."""
        return self.center[2] - self.size[2] / 2

    @property
    def top(self) -> float:
        """Return the z of the box's top face."""
        return self.center[2] + self.size[2] / 2

    def footprint(self) -> tuple[float, float, float, float]:
        """Return (xmin, ymin, xmax, ymax) of the box in the floor plan."""
        (x, y, _), (dx, dy, _) = self.center, self.size
        return (x - dx / 2, y - dy / 2, x + dx / 2, y + dy / 2)

    def moved_to(self, center: Vec3) -> "Box":
        """Return the same box with a new centre."""
        return replace(self, center=center)


@dataclass(frozen=True)
class Part:
    """One solid piece of a node's shape: an oriented box. ``center`` (x, y, z), ``size`` its full
    extents along its own axes (dx, dy, dz) and ``yaw`` its turn about z in degrees,
    counter-clockwise in the scene frame. A node's ``box`` is the axis-aligned hull of its parts."""

    center: Vec3
    size: Vec3
    yaw: float = 0.0

    @property
    def top(self) -> float:
        """Return the z of the part's top face."""
        return self.center[2] + self.size[2] / 2

    @property
    def bottom(self) -> float:
        """Return the z of the part's underside."""
        return self.center[2] - self.size[2] / 2

    def _axes(self) -> tuple[Point, Point]:
        a = math.radians(self.yaw)
        return (math.cos(a), math.sin(a)), (-math.sin(a), math.cos(a))

    def local(self, p: Point) -> Point:
        """Return floor-plan point ``p`` in the part's own (u, v) axes, origin at its centre."""
        (ux, uy), (vx, vy) = self._axes()
        dx, dy = p[0] - self.center[0], p[1] - self.center[1]
        return (dx * ux + dy * uy, dx * vx + dy * vy)

    def world(self, uv: Point) -> Point:
        """Return the floor-plan point at (u, v) in the part's own axes."""
        (ux, uy), (vx, vy) = self._axes()
        return (self.center[0] + uv[0] * ux + uv[1] * vx, self.center[1] + uv[0] * uy + uv[1] * vy)

    def corners(self) -> tuple[Point, Point, Point, Point]:
        """Return the four corners of the part's footprint, counter-clockwise."""
        hx, hy = self.size[0] / 2, self.size[1] / 2
        return tuple(self.world(uv) for uv in ((-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy)))  # type: ignore[return-value]

    def contains_xy(self, p: Point, inset: float = 0.0) -> bool:
        """Return whether ``p`` lies on the footprint shrunk by ``inset`` (never past its centre line)."""
        u, v = self.local(p)
        hx = max(self.size[0] / 2 - inset, 0.0) + 1e-9
        hy = max(self.size[1] / 2 - inset, 0.0) + 1e-9
        return abs(u) <= hx and abs(v) <= hy

    def nearest_xy(self, p: Point) -> Point:
        """Return the point of the footprint closest to ``p``."""
        u, v = self.local(p)
        hx, hy = self.size[0] / 2, self.size[1] / 2
        return self.world((min(max(u, -hx), hx), min(max(v, -hy), hy)))

    def hull(self) -> Box:
        """Return the axis-aligned box around the part."""
        xs = [c[0] for c in self.corners()]
        ys = [c[1] for c in self.corners()]
        return Box(((min(xs) + max(xs)) / 2, (min(ys) + max(ys)) / 2, self.center[2]),
                   (max(xs) - min(xs), max(ys) - min(ys), self.size[2]))


def box_part(box: Box) -> Part:
    """Return ``box`` as one axis-aligned part."""
    return Part(box.center, box.size, 0.0)


@dataclass(frozen=True)
class Node:
    """One entity of the scene graph.

    ``open`` is ``None`` for nodes that cannot be opened, else whether the container is open.
    ``polygon`` is the floor polygon of a room (x, y vertices), ``None`` for other kinds.
    ``parts`` is the node's true shape when its ``box`` (the axis-aligned hull) is not: furniture
    turned by an angle that is no quarter turn, or made of several arms; ``None`` otherwise.
    """

    id: str
    category: str
    kind: Kind
    level: int
    room: str | None = None
    box: Box | None = None
    pickupable: bool = False
    supports: bool = False
    container: bool = False
    open: bool | None = None
    asset_id: str | None = None
    polygon: tuple[Point, ...] | None = None
    parts: tuple[Part, ...] | None = None

    @property
    def openable(self) -> bool:
        """Return whether the node can be opened and closed."""
        return self.open is not None

    def solid_parts(self) -> tuple[Part, ...]:
        """Return the oriented boxes the node is made of: ``parts`` when set (an L-shaped counter's
        arms, a chair turned 30°), else its ``box`` as one part (none without a box)."""
        if self.parts:
            return self.parts
        return () if self.box is None else (box_part(self.box),)


@dataclass(frozen=True)
class Door:
    """A door hole between two rooms: a segment (``p0``, ``p1``) on their shared wall."""

    id: str
    room0: str
    room1: str
    p0: Point
    p1: Point


@dataclass(frozen=True)
class Wall:
    """A wall segment of one room (or the exterior), from ``p0`` to ``p1``."""

    id: str
    room: str
    p0: Point
    p1: Point


@dataclass
class Scene:
    """A house: the scene graph plus its doors and walls.

    ``graph`` holds one :class:`Node` per vertex (attribute ``"node"``) and ``relation`` per edge.
    ``source`` records where the scene came from (importer file, generator seed...).
    """

    id: str
    graph: nx.DiGraph
    doors: tuple[Door, ...] = ()
    walls: tuple[Wall, ...] = ()
    source: dict = field(default_factory=dict)
    # answers of pure queries of this graph (:meth:`memo`), dropped by every change
    _memo: dict = field(default_factory=dict, init=False, compare=False, repr=False)

    # ---- construction -------------------------------------------------------------------
    @classmethod
    def empty(cls, scene_id: str, house_id: str = "house", source: dict | None = None) -> "Scene":
        """Return a scene holding only its house node."""
        g = nx.DiGraph()
        g.add_node(house_id, node=Node(id=house_id, category="House", kind="house", level=0))
        return cls(id=scene_id, graph=g, source=dict(source or {}))

    def add(self, node: Node, parent: str | None = None, relation: Relation = "on") -> Node:
        """Add ``node`` under ``parent`` (the house when omitted); return the node."""
        if node.id in self.graph:
            raise ValueError(f"duplicate node id {node.id!r}")
        g = self.graph
        par = parent or self.house
        g._succ[node.id], g._pred[node.id], g._node[node.id] = {}, {}, {"node": node}
        _link(g, par, node.id, relation)
        self._memo = {}
        return node

    def copy(self) -> "Scene":
        """Return an independent copy: it shares the graph's inner dicts with this scene until
        either changes them (module doc), so copying costs three dict copies."""
        c = Scene(self.id, _share_graph(self.graph), self.doors, self.walls, _copy_data(self.source))
        c._memo = self._memo  # shared like the graph's dicts: a change gives the changed scene a new one
        return c

    def memo(self, key, compute: Callable[[], Any]) -> Any:
        """Return ``compute()``, computed once per ``key`` until the graph changes (through this
        scene's methods, as every change must: module doc); a copy shares its original's answers
        until either changes. ``compute`` must depend on the graph alone and return an immutable value."""
        try:
            return self._memo[key]
        except KeyError:
            v = self._memo[key] = compute()
            return v

    # ---- queries --------------------------------------------------------------------------
    @property
    def house(self) -> str:
        """Return the id of the root (level-0) node."""
        pred = self.graph._pred
        for n in self.graph._node:
            if not pred[n]:
                return n
        raise ValueError("scene has no root")

    def node(self, node_id: str) -> Node:
        """Return the node with ``node_id`` (KeyError if absent)."""
        return self.graph._node[node_id]["node"]

    def __contains__(self, node_id: object) -> bool:
        try:
            return node_id in self.graph._node
        except TypeError:  # an unhashable value is no node id (as networkx answers)
            return False

    def nodes(self, kind: Kind | None = None) -> list[Node]:
        """Return all nodes (of one ``kind`` when given), in id order."""
        return list(self.memo(("nodes", kind), lambda: tuple(sorted(
            (n for n in self.nodes_unordered() if kind is None or n.kind == kind), key=_node_id))))

    def nodes_unordered(self) -> Iterator[Node]:
        """Yield every node, in the graph's insertion order (cheaper than :meth:`nodes` where the
        order does not matter)."""
        return (d["node"] for d in self.graph._node.values())

    def rooms(self) -> list[Node]:
        """Return the room nodes in id order."""
        return self.nodes("room")

    def receptacles(self, room: str | None = None) -> list[Node]:
        """Return receptacle nodes (of one room when given) in id order."""
        if room is None:
            return self.nodes("receptacle")
        return list(self.memo(("receptacles", room), lambda: tuple(
            n for n in self.nodes("receptacle") if n.room == room)))

    def objects(self) -> list[Node]:
        """Return object nodes (level 3+) in id order."""
        return self.nodes("object")

    def by_category(self, category: str) -> list[Node]:
        """Return nodes whose category equals ``category``, in id order."""
        return list(self.memo(("category", category), lambda: tuple(
            n for n in self.nodes() if n.category == category)))

    def parent(self, node_id: str) -> str | None:
        """Return the parent's id, or ``None`` for the house."""
        try:
            ps = self.graph._pred[node_id]
        except KeyError:
            raise _not_in_graph(node_id) from None
        for p in ps:
            return p
        return None

    def _preds(self, node_id: str) -> dict:
        try:
            return self.graph._pred[node_id]
        except KeyError:
            raise _not_in_graph(node_id) from None

    def relation(self, node_id: str) -> Relation | None:
        """Return the relation (``on``/``in``) from the parent to ``node_id``."""
        try:
            ps = self.graph._pred[node_id]
        except KeyError:
            raise _not_in_graph(node_id) from None
        for d in ps.values():
            return d["relation"]
        return None

    def children(self, node_id: str) -> list[str]:
        """Return the ids of the direct children, sorted."""
        try:
            return sorted(self.graph._adj[node_id])
        except KeyError:
            raise _not_in_graph(node_id) from None

    def subtree(self, node_id: str) -> list[str]:
        """Return ``node_id`` and all its descendants (pre-order, children sorted)."""
        adj = self.graph._adj
        if node_id not in adj:
            raise _not_in_graph(node_id)
        out, stack = [], [node_id]
        while stack:
            n = stack.pop()
            out.append(n)
            stack.extend(sorted(adj[n], reverse=True))
        return out

    def ancestors(self, node_id: str) -> list[str]:
        """Return the chain of ancestors from the parent up to the house."""
        pred = self.graph._pred
        out = []
        ps = self._preds(node_id)
        while ps:
            p = next(iter(ps))
            out.append(p)
            ps = pred[p]
        return out

    def receptacle_of(self, node_id: str) -> str | None:
        """Return the receptacle that (transitively) holds ``node_id``, or itself if it is one."""
        for n in [node_id, *self.ancestors(node_id)]:
            if self.node(n).kind == "receptacle":
                return n
        return None

    def room_of(self, node_id: str) -> str | None:
        """Return the room that (transitively) holds ``node_id``, or itself if it is a room."""
        nodes, pred = self.graph._node, self.graph._pred
        n = node_id
        self._preds(node_id)  # an unknown id fails as ancestors() does
        while True:
            if nodes[n]["node"].kind == "room":
                return n
            ps = pred[n]
            if not ps:
                return None
            n = next(iter(ps))

    def room_walk(self, room: str, enclosed: bool = False) -> list[tuple[str, bool, str, Relation, Node]]:
        """Return (child id, whether a closed container encloses it, parent id, relation, child
        node) for every node under room ``room`` whose :meth:`room_of` is ``room``: a walk down its
        subtree that another room cuts off, each parent before its children (depth first,
        children in the graph's order). ``enclosed``: whether a closed container encloses ``room``."""
        nodes, adj = self.graph._node, self.graph._adj
        out: list = []
        stack = [(room, enclosed, "", "on", nodes[room]["node"])]
        while stack:  # one tuple per node: the answer's, stacked to walk the node's children
            par, hidden, _, _, pn = stack.pop()
            shut = pn.open is False
            for c, d in adj[par].items():
                n = nodes[c]["node"]
                if n.kind == "room":
                    continue
                rel = d["relation"]
                t = (c, hidden or (shut and rel == "in"), par, rel, n)
                out.append(t)
                stack.append(t)
        return out

    def enclosing_container(self, node_id: str) -> str | None:
        """Return the nearest ancestor that ``node_id`` is *inside* (via an ``in`` edge chain).

        An object on a plate inside a fridge is enclosed by the fridge. Returns ``None`` when no
        ancestor contains it.
        """
        child = node_id
        for p in self.ancestors(node_id):
            if self.graph.edges[p, child]["relation"] == "in":
                return p
            child = p
        return None

    def relative_pose(self, node_id: str) -> Vec3 | None:
        """Return t_ij: the offset of ``node_id``'s box centre from its parent's, if both have boxes."""
        p = self.parent(node_id)
        if p is None:
            return None
        a, b = self.node(p).box, self.node(node_id).box
        if a is None or b is None:
            return None
        return tuple(round(b.center[i] - a.center[i], 6) for i in range(3))  # type: ignore[return-value]

    def iter_edges(self) -> Iterator[tuple[str, str, Relation]]:
        """Yield (parent, child, relation) for every edge, sorted by child id."""
        for u, v, d in sorted(self.graph.edges(data=True), key=lambda e: e[1]):
            yield u, v, d["relation"]

    # ---- changes (used by the executor on the true world, and by belief updates) ----------
    def replace_node(self, node: Node) -> None:
        """Replace the stored node with the same id by ``node`` (KeyError if absent)."""
        nodes = self.graph._node
        nodes[node.id] = {**nodes[node.id], "node": node}
        _changed(self.graph)
        self._memo = {}

    def move(self, node_id: str, new_parent: str, relation: Relation) -> None:
        """Re-hang ``node_id`` (with its subtree) under ``new_parent`` with ``relation``."""
        old = self.parent(node_id)
        if old is not None:
            _unlink(self.graph, old, node_id)
        _link(self.graph, new_parent, node_id, relation)
        self._memo = {}

    def remove(self, node_id: str) -> None:
        """Remove ``node_id`` and its subtree."""
        g = self.graph
        for n in self.subtree(node_id):  # as DiGraph.remove_nodes_from, replacing shared dicts
            del g._node[n]
            for c in g._succ.pop(n):
                g._pred[c] = _without(g._pred[c], n)
            for u in g._pred.pop(n):
                g._succ[u] = _without(g._succ[u], n)
        _changed(g)
        self._memo = {}


def _not_in_graph(node_id: object) -> nx.NetworkXError:
    """Return the error a query about ``node_id`` raises when the scene lacks it: networkx's own
    (type and message), as its views would raise. Built only once a lookup has failed, so the
    queries' hot paths stay a bare dict lookup."""
    return nx.NetworkXError(f"The node {node_id} is not in the digraph.")


def _without(d: dict, key) -> dict:
    """Return a new dict: ``d`` without ``key``, in ``d``'s order."""
    return {k: v for k, v in d.items() if k != key}


def _link(g: nx.DiGraph, u: str, v: str, relation: Relation) -> None:
    """Add the edge u → v with ``relation`` as ``DiGraph.add_edge`` does (a missing ``u`` is
    added bare), putting new dicts in place of the ones it changes."""
    if u not in g._node:
        g._succ[u], g._pred[u], g._node[u] = {}, {}, {}
    d = {"relation": relation}
    g._succ[u] = {**g._succ[u], v: d}
    g._pred[v] = {**g._pred[v], u: d}
    _changed(g)


def _unlink(g: nx.DiGraph, u: str, v: str) -> None:
    """Remove the edge u → v, putting new dicts in place of the ones it changes."""
    if v not in g._succ.get(u, {}):
        raise nx.NetworkXError(f"The edge {u}-{v} is not in the graph.")
    g._succ[u] = _without(g._succ[u], v)
    g._pred[v] = _without(g._pred[v], u)


_CLEAR_CACHE = getattr(nx, "_clear_cache", None)  # networkx >= 3.3


def _changed(g: nx.DiGraph) -> None:
    """Drop what networkx caches about ``g`` (its backends' conversions), as its own changes do."""
    if _CLEAR_CACHE is not None:
        _CLEAR_CACHE(g)


def _share_graph(g: nx.DiGraph) -> nx.DiGraph:
    """Return a new DiGraph whose outer dicts (nodes, successors, predecessors) are copies of
    ``g``'s, sharing ``g``'s inner dicts (module doc: changes replace them, never mutate them)."""
    h = nx.DiGraph()
    h.graph.update(g.graph)
    h._node.update(g._node)
    h._succ.update(g._succ)
    h._pred.update(g._pred)
    return h


def _node_id(n: Node) -> str:
    return n.id


_ATOMS = (str, int, float, bool, type(None))


def _copy_data(v):
    """Return a deep copy of ``v``, JSON-like data (dicts, lists, tuples of plain values) copied
    directly and anything else by ``copy.deepcopy``."""
    if isinstance(v, _ATOMS):
        return v
    if type(v) is dict:
        return {k: _copy_data(x) for k, x in v.items()}
    if type(v) is list:
        return [_copy_data(x) for x in v]
    if type(v) is tuple:
        return tuple(_copy_data(x) for x in v)
    return _copy.deepcopy(v)
