"""Scene files: JSON in node-link layout, with a strict reader.

Format ``epog-scene/1``::

    {"format": "epog-scene/1", "id": ..., "source": {...},
     "nodes": [{"id", "category", "kind", "level", "room", "box": {"center", "size", "yaw"},
                "pickupable", "supports", "container", "open", "asset_id", "polygon",
                "parts" (optional: [{"center", "size", "yaw"}], oriented boxes of the true shape)}],
     "links": [{"source": parent, "target": child, "relation": "on" | "in"}],
     "doors": [{"id", "room0", "room1", "p0", "p1"}],
     "walls": [{"id", "room", "p0", "p1"}]}

Writing is canonical (sorted keys and lists, floats rounded to 6 places), so the same scene gives
byte-identical files. Reading validates every field and raises
:class:`~epog_cli.errors.SceneFormatError` naming the file, the node and the field.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import networkx as nx

from epog_cli.atomic import dumps_canonical, write_text_atomic
from epog_cli.errors import SceneFormatError, quoted
from epog_cli.scene.labels import is_safe_category, is_safe_id
from epog_cli.scene.limits import (MAX_ANGLE, MAX_COORDINATE_M, MAX_HOUSE_BYTES, MAX_SIZE_M, SCALE_FIX, number_problem,
                                   scene_size_problem)
from epog_cli.scene.model import LEVEL, Box, Door, Node, Part, Scene, Wall

FORMAT = "epog-scene/1"


def _r(x: float) -> float:
    v = round(float(x), 6)
    return 0.0 if v == 0 else v


def _pt(p) -> list[float]:
    return [_r(p[0]), _r(p[1])]


def scene_to_dict(scene: Scene) -> dict[str, Any]:
    """Return the canonical JSON-ready dict of ``scene``."""
    nodes = []
    for n in scene.nodes():
        d: dict[str, Any] = {
            "id": n.id, "category": n.category, "kind": n.kind, "level": n.level, "room": n.room,
            "pickupable": n.pickupable, "supports": n.supports, "container": n.container,
            "open": n.open, "asset_id": n.asset_id,
            "box": None if n.box is None else {
                "center": [_r(c) for c in n.box.center], "size": [_r(s) for s in n.box.size],
                "yaw": _r(n.box.yaw)},
            "polygon": None if n.polygon is None else [_pt(p) for p in n.polygon],
        }
        if n.parts:  # written only when set, so scenes without parts keep their bytes
            d["parts"] = [{"center": [_r(c) for c in q.center], "size": [_r(v) for v in q.size], "yaw": _r(q.yaw)}
                          for q in n.parts]
        nodes.append(d)
    links = [{"source": u, "target": v, "relation": r} for u, v, r in scene.iter_edges()]
    return {
        "format": FORMAT,
        "id": scene.id,
        "source": scene.source,
        "nodes": nodes,
        "links": links,
        "doors": [{"id": d.id, "room0": d.room0, "room1": d.room1, "p0": _pt(d.p0), "p1": _pt(d.p1)}
                  for d in sorted(scene.doors, key=lambda d: d.id)],
        "walls": [{"id": w.id, "room": w.room, "p0": _pt(w.p0), "p1": _pt(w.p1)}
                  for w in sorted(scene.walls, key=lambda w: w.id)],
    }


def dumps_scene(scene: Scene) -> str:
    """Return the canonical JSON text of ``scene``."""
    return dumps_canonical(scene_to_dict(scene))


def content_digest(scene: Scene) -> str:
    """Return the sha256 of ``scene``'s content: its canonical JSON without the id and the source
    (which name the set folder and the file it came from), so one house imported under two set names
    has one digest. What an episode draws at random (the injected obstacles) is seeded from it."""
    import hashlib

    body = {k: v for k, v in scene_to_dict(scene).items() if k not in ("id", "source")}
    return hashlib.sha256(dumps_canonical(body).encode()).hexdigest()


def save_scene(scene: Scene, path: str | Path) -> Path:
    """Write ``scene`` atomically to ``path``; return the path."""
    return write_text_atomic(path, dumps_scene(scene))


# ---------------------------------------------------------------------------------- reading
class _Reader:
    """Field access that raises SceneFormatError naming file, node and field."""

    def __init__(self, file: str) -> None:
        self.file = file

    def fail(self, node: str | None, fld: str | None, problem: str, fix: str = "") -> None:
        raise SceneFormatError(self.file, node, fld, problem, fix)

    def get(self, d: Any, key: str, typ: type | tuple, node: str | None, optional: bool = False) -> Any:
        if not isinstance(d, dict):
            self.fail(node, key, "expected an object")
        if key not in d:
            if optional:
                return None
            self.fail(node, key, "missing field", "add it; see docs of format epog-scene/1")
        v = d[key]
        if v is None and optional:
            return None
        if typ is float:
            problem = number_problem(v, MAX_ANGLE)  # the only float field read so is a yaw
            if problem:
                self.fail(node, key, problem)
            return float(v)
        if not isinstance(v, typ) or (typ is int and isinstance(v, bool)):
            name = typ.__name__ if isinstance(typ, type) else "/".join(t.__name__ for t in typ)
            self.fail(node, key, f"expected {name}, got {type(v).__name__}")
        return v

    def vec(self, v: Any, n: int, node: str | None, fld: str, bound: float = MAX_COORDINATE_M) -> tuple[float, ...]:
        if not isinstance(v, list) or len(v) != n:
            self.fail(node, fld, f"expected a list of {n} numbers")
        out = []
        for x in v:
            problem = number_problem(x, bound)
            if problem:
                self.fail(node, fld, problem)
            out.append(float(x))
        return tuple(out)


def _read_box(rd: _Reader, nd: dict, nid: str, kind: str) -> Box | None:
    bd = rd.get(nd, "box", dict, nid, optional=True)
    if bd is None:
        if kind in ("receptacle", "object"):
            rd.fail(nid, "box", "receptacles and objects need a box")
        return None
    size = rd.vec(bd.get("size"), 3, nid, "box.size", MAX_SIZE_M)
    if min(size) <= 0:
        rd.fail(nid, "box.size", "sizes must be positive")
    return Box(rd.vec(bd.get("center"), 3, nid, "box.center"), size,  # type: ignore[arg-type]
               float(rd.get(bd, "yaw", float, nid, optional=True) or 0.0))


def _read_parts(rd: _Reader, nd: dict, nid: str) -> tuple[Part, ...] | None:
    raw = rd.get(nd, "parts", list, nid, optional=True)
    if raw is None:
        return None
    if not raw:
        rd.fail(nid, "parts", "an empty list of parts", "leave the field out")
    out = []
    for i, pd in enumerate(raw):
        fld = f"parts[{i}]"
        if not isinstance(pd, dict):
            rd.fail(nid, fld, "expected an object")
        size = rd.vec(pd.get("size"), 3, nid, f"{fld}.size", MAX_SIZE_M)
        if min(size) <= 0:
            rd.fail(nid, f"{fld}.size", "sizes must be positive")
        out.append(Part(rd.vec(pd.get("center"), 3, nid, f"{fld}.center"), size,  # type: ignore[arg-type]
                        float(rd.get(pd, "yaw", float, nid, optional=True) or 0.0)))
    return tuple(out)


def _read_polygon(rd: _Reader, nd: dict, nid: str, kind: str):
    poly = rd.get(nd, "polygon", list, nid, optional=True)
    if poly is None:
        if kind == "room":
            rd.fail(nid, "polygon", "rooms need a floor polygon")
        return None
    polygon = tuple(rd.vec(p, 2, nid, "polygon") for p in poly)
    if len(polygon) < 3:
        rd.fail(nid, "polygon", "a floor polygon needs at least 3 vertices")
    return polygon


def _read_node(rd: _Reader, nd: Any, i: int) -> Node:
    """Return one node of the ``nodes`` list, every field checked."""
    nid = rd.get(nd, "id", str, f"#{i}")
    if not is_safe_id(nid):
        rd.fail(nid, "id", "label outside the safe character set [A-Za-z0-9_|.-]")
    cat = rd.get(nd, "category", str, nid)
    if not is_safe_category(cat):
        rd.fail(nid, "category", f"label {quoted(cat)} outside the safe character set [A-Za-z0-9]")
    kind = rd.get(nd, "kind", str, nid)
    if kind not in LEVEL:
        rd.fail(nid, "kind", f"unknown kind {quoted(kind)}", f"one of {sorted(LEVEL)}")
    level = rd.get(nd, "level", int, nid)
    if level < 0 or (kind != "object" and level != LEVEL[kind]) or (kind == "object" and level < 3):
        rd.fail(nid, "level", f"level {level} does not fit kind {quoted(kind)}")
    asset = rd.get(nd, "asset_id", str, nid, optional=True)
    if asset is not None and not is_safe_id(asset):
        rd.fail(nid, "asset_id", "label outside the safe character set")
    flag = lambda name: bool(rd.get(nd, name, bool, nid, optional=True))  # noqa: E731
    return Node(id=nid, category=cat, kind=kind, level=level, room=rd.get(nd, "room", str, nid, optional=True),
                box=_read_box(rd, nd, nid, kind), pickupable=flag("pickupable"), supports=flag("supports"),
                container=flag("container"), open=rd.get(nd, "open", bool, nid, optional=True), asset_id=asset,
                polygon=_read_polygon(rd, nd, nid, kind), parts=_read_parts(rd, nd, nid))  # type: ignore[arg-type]


def _read_links(rd: _Reader, data: dict, g: nx.DiGraph) -> None:
    """Add the ``links`` to ``g``, checking ends, relation and the single-parent rule."""
    for i, ld in enumerate(rd.get(data, "links", list, None)):
        src = rd.get(ld, "source", str, f"link #{i}")
        dst = rd.get(ld, "target", str, f"link #{i}")
        rel = rd.get(ld, "relation", str, dst)
        for end, fld in ((src, "source"), (dst, "target")):
            if end not in g:
                rd.fail(dst, fld, f"link refers to unknown node {quoted(end)}")
        if rel not in ("on", "in"):
            rd.fail(dst, "relation", f"unknown relation {quoted(rel)}", "use 'on' or 'in'")
        if g.in_degree(dst) > 0:
            rd.fail(dst, "links", "node has two parents; a scene graph is a tree")
        g.add_edge(src, dst, relation=rel)


def _check_tree(rd: _Reader, g: nx.DiGraph) -> set[str]:
    """Check ``g`` is a tree rooted at the house with consistent levels and rooms; return room ids."""
    roots = [n for n, d in g.in_degree() if d == 0]
    if len(roots) != 1 or g.nodes[roots[0]]["node"].kind != "house":
        rd.fail(roots[0] if roots else None, "links", "the graph must be a tree rooted at one house node")
    if not nx.is_arborescence(g):
        rd.fail(None, "links", "the graph has a cycle")
    for u, v in g.edges:
        pu, pv = g.nodes[u]["node"], g.nodes[v]["node"]
        if pv.level <= pu.level:
            rd.fail(v, "level", f"child level {pv.level} is not below its parent {quoted(u)} (level {pu.level})")
        if pv.kind == "object" and pv.level != pu.level + 1:
            rd.fail(v, "level", f"object level must be parent level + 1 = {pu.level + 1}")
    room_ids = {n for n in g if g.nodes[n]["node"].kind == "room"}
    for n in g:
        node = g.nodes[n]["node"]
        if node.kind in ("receptacle", "object") and node.room not in room_ids:
            rd.fail(n, "room", f"names no room of this scene: {quoted(node.room)}")
    return room_ids


def _read_doors(rd: _Reader, data: dict, room_ids: set[str]) -> tuple[Door, ...]:
    doors = []
    for i, dd in enumerate(rd.get(data, "doors", list, None, optional=True) or []):
        did = rd.get(dd, "id", str, f"door #{i}")
        r0, r1 = rd.get(dd, "room0", str, did), rd.get(dd, "room1", str, did)
        for r, fld in ((r0, "room0"), (r1, "room1")):
            if r not in room_ids:
                rd.fail(did, fld, f"names no room of this scene: {quoted(r)}")
        doors.append(Door(did, r0, r1, rd.vec(dd.get("p0"), 2, did, "p0"), rd.vec(dd.get("p1"), 2, did, "p1")))  # type: ignore[arg-type]
    return tuple(doors)


def _read_walls(rd: _Reader, data: dict) -> tuple[Wall, ...]:
    walls = []
    for i, wd in enumerate(rd.get(data, "walls", list, None, optional=True) or []):
        wid = rd.get(wd, "id", str, f"wall #{i}")
        walls.append(Wall(wid, rd.get(wd, "room", str, wid), rd.vec(wd.get("p0"), 2, wid, "p0"), rd.vec(wd.get("p1"), 2, wid, "p1")))  # type: ignore[arg-type]
    return tuple(walls)


def scene_from_dict(data: Any, file: str = "<scene>") -> Scene:
    """Return the scene described by ``data``; raise SceneFormatError on any invalid field or when
    the scene breaks a size limit (:mod:`epog_cli.scene.limits`)."""
    rd = _Reader(file)
    if not isinstance(data, dict):
        rd.fail(None, None, "expected a JSON object at top level")
    if data.get("format") != FORMAT:
        rd.fail(None, "format", f"expected {quoted(FORMAT)}, got {quoted(data.get('format'))}",
                "ProcTHOR house files are imported with `epog scenes import`")
    scene_id = rd.get(data, "id", str, None)
    if not is_safe_id(scene_id.replace("/", "-")):
        rd.fail(None, "id", f"unsafe scene id {quoted(scene_id)}")
    g = nx.DiGraph()
    for i, nd in enumerate(rd.get(data, "nodes", list, None)):
        node = _read_node(rd, nd, i)
        if node.id in g:
            rd.fail(node.id, "id", "duplicate node id")
        g.add_node(node.id, node=node)
    _read_links(rd, data, g)
    room_ids = _check_tree(rd, g)
    source = rd.get(data, "source", dict, None, optional=True) or {}
    scene = Scene(id=scene_id, graph=g, doors=_read_doors(rd, data, room_ids), walls=_read_walls(rd, data),
                  source=source)
    too_big = scene_size_problem(scene)
    if too_big:  # before anyone builds a grid on it
        rd.fail(None, None, too_big, SCALE_FIX)
    return scene


def loads_scene(text: str, file: str = "<scene>") -> Scene:
    """Return the scene in JSON ``text``; raise SceneFormatError if it does not parse."""
    try:
        data = json.loads(text)
    except json.JSONDecodeError as e:
        raise SceneFormatError(file, None, None, f"not valid JSON: {e.msg} at line {e.lineno}") from None
    except RecursionError:
        raise SceneFormatError(file, None, None, "JSON nested too deeply to be a scene") from None
    except ValueError as e:  # an integer of more digits than Python converts
        raise SceneFormatError(file, None, None, f"not valid JSON: {e}") from None
    return scene_from_dict(data, file)


def read_scene_bytes(path: str | Path) -> bytes:
    """Return the bytes of the scene file at ``path`` (SceneFormatError "cannot read" if unreadable)."""
    p = Path(path)
    try:
        with open(p, "rb") as f:
            data = f.read(MAX_HOUSE_BYTES + 1)
            size = os.fstat(f.fileno()).st_size
    except OSError as e:
        raise SceneFormatError(str(p), None, None, f"cannot read: {e}") from None
    if len(data) > MAX_HOUSE_BYTES:
        raise SceneFormatError(str(p), None, None, f"file holds {size} bytes, more than the {MAX_HOUSE_BYTES} a scene may have",
                               "a scene file of a house is well under 1 MB: check the file")
    return data


def decode_scene(data: bytes, file: str = "<scene>") -> str:
    """Return a scene file's bytes ``data`` as text, with newlines as a text-mode read gives them
    (``\r\n`` and a lone ``\r`` become ``\n``, so a JSON error's line number counts every line
    end; JSON's own whitespace, so a valid file parses the same); SceneFormatError "cannot read"
    unless UTF-8."""
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise SceneFormatError(file, None, None, f"cannot read: {e}") from None
    return text.replace("\r\n", "\n").replace("\r", "\n") if "\r" in text else text


def loads_scene_bytes(data: bytes, file: str = "<scene>") -> Scene:
    """Return the scene in a scene file's bytes ``data`` (SceneFormatError if not UTF-8, not JSON
    or invalid; ``file`` names it)."""
    return loads_scene(decode_scene(data, file), file)


def load_scene(path: str | Path) -> Scene:
    """Return the scene stored at ``path`` (SceneFormatError if unreadable or invalid)."""
    return loads_scene_bytes(read_scene_bytes(path), str(Path(path)))
