"""Per-scene work done once (DESIGN.md §10): the navigation map and the injected obstacles.

Both depend only on (scene file, task, seed, executor settings, the executor's results version,
:data:`epog_cli.versions.EXECUTOR_VERSION`) — never on the
method — so every cell of a sweep that shares them, and every later sweep in the same folder,
reuses one computation. :func:`scene_work` returns them from

1. this process's memory (the last few keys), else
2. the on-disk cache ``<folder>/<key>.npz`` (the folder sits beside a sweep's records), else
3. a fresh computation, then written to the cache atomically (temp file, fsync, rename).

A cache file holds its own key; a file whose key, format or contents do not match is never used
(it is recomputed and overwritten), so a changed scene file, seed, executor setting or executor
version can only miss. The values are the ones a fresh computation gives, so records are the same whether
the cache was cold, warm or off.
"""

from __future__ import annotations

import hashlib
import io
import json
import zipfile
import zlib
from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

FORMAT = "epog-scene-work/3"  # 2: obstacles carry companions and shifts (blocking shields); 3: companion_parent (bridges)
_MEMORY: "OrderedDict[str, SceneWork]" = OrderedDict()
_MEMORY_SIZE = 4


@dataclass(frozen=True)
class SceneWork:
    """What a (scene, task, seed) costs to prepare: its NavMap and its injected obstacles."""

    nav: Any
    obstacles: tuple


def work_key(scene_sha256: str, scene_id: str, task: Mapping[str, Any], seed: int,
             executor: Mapping[str, Any] | None, executor_version: int) -> str:
    """Return the cache key (64 hex digits): the sha256 of everything the work depends on
    (``executor_version``: the executor's results version)."""
    from epog_cli.bench.cells import canonical_json

    key = {"format": FORMAT, "scene_sha256": scene_sha256, "scene": scene_id, "task": dict(task), "seed": int(seed),
           "executor": dict(executor or {}), "executor_version": int(executor_version)}
    return hashlib.sha256(canonical_json(key).encode("ascii")).hexdigest()


def scene_work(key: str, build: Callable[[], SceneWork], folder: str | Path | None = None) -> SceneWork:
    """Return the work of ``key``: from memory, from ``folder``'s cache file, or ``build()`` (then
    stored). Without ``folder`` only the in-memory cache is used."""
    got = _MEMORY.get(key)
    if got is None and folder is not None:
        got = load(Path(folder), key)
    if got is None:
        got = build()
        if folder is not None:
            store(Path(folder), key, got)
    _MEMORY[key] = got
    _MEMORY.move_to_end(key)
    while len(_MEMORY) > _MEMORY_SIZE:
        _MEMORY.popitem(last=False)
    return got


def spread_by_scene(cells: list) -> list:
    """Return ``cells`` reordered so cells sharing a scene are far apart (each scene's first cell,
    then each scene's second, ...): parallel workers then compute different scenes' work instead
    of the same scene's twice. Within a rank the given order is kept."""
    rank: dict[tuple[str, str, int], int] = {}
    keyed = []
    for i, c in enumerate(cells):
        k = (c.scene, c.task, getattr(c, "seed", 0))
        keyed.append((rank.get(k, 0), i, c))
        rank[k] = rank.get(k, 0) + 1
    return [c for _, _, c in sorted(keyed, key=lambda t: (t[0], t[1]))]


def cache_path(folder: Path, key: str) -> Path:
    """Return the file holding ``key``'s work in ``folder``."""
    return folder / f"{key}.npz"


def store(folder: Path, key: str, work: SceneWork) -> Path:
    """Write ``work`` under ``key`` atomically; return the file."""
    from epog_cli.atomic import write_bytes_atomic

    arrays, nav_meta = work.nav.to_state()
    meta = {"format": FORMAT, "key": key, "nav": nav_meta, "obstacles": [obstacle_to_dict(o) for o in work.obstacles]}
    buf = io.BytesIO()
    np.savez_compressed(buf, meta=np.frombuffer(json.dumps(meta).encode("utf-8"), dtype=np.uint8), **arrays)
    return write_bytes_atomic(cache_path(folder, key), buf.getvalue())


def load(folder: Path, key: str) -> SceneWork | None:
    """Return the work stored under ``key`` in ``folder``, or None when there is no file or it
    is not a valid cache file for exactly this key."""
    from epog_cli.scene.navigation import NavMap

    path = cache_path(folder, key)
    try:
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(bytes(z["meta"]).decode("utf-8"))
            if meta.get("format") != FORMAT or meta.get("key") != key:
                return None
            nav = NavMap.from_state({k: z[k] for k in z.files if k != "meta"}, meta["nav"])
        return SceneWork(nav, tuple(obstacle_from_dict(d) for d in meta["obstacles"]))
    except FileNotFoundError:
        return None
    except (OSError, ValueError, KeyError, TypeError, EOFError, zipfile.BadZipFile, zlib.error):  # truncated, corrupt, foreign
        return None


def _box_to_dict(b) -> dict[str, Any]:
    return {"center": list(b.center), "size": list(b.size), "yaw": b.yaw}


def _box_from_dict(d: Mapping[str, Any]):
    from epog_cli.scene.model import Box

    return Box(tuple(d["center"]), tuple(d["size"]), d["yaw"])


def _node_to_dict(n) -> dict[str, Any]:
    return {"id": n.id, "category": n.category, "kind": n.kind, "level": n.level, "room": n.room,
            "box": _box_to_dict(n.box), "pickupable": n.pickupable, "supports": n.supports,
            "container": n.container, "open": n.open, "asset_id": n.asset_id}


def _node_from_dict(d: Mapping[str, Any]):
    from epog_cli.scene.model import Node

    nd = dict(d)
    return Node(**{**nd, "box": _box_from_dict(nd["box"])})


def obstacle_to_dict(ob) -> dict[str, Any]:
    """Return an injected obstacle as JSON-ready data (floats round-trip exactly)."""
    return {"node": _node_to_dict(ob.node), "parent": ob.parent, "relation": ob.relation, "purpose": ob.purpose,
            "action": ob.action, "moves": [{"id": m, "box": _box_to_dict(b)} for m, b in ob.moves],
            "companions": [_node_to_dict(c) for c in ob.companions],
            "shifts": [{"id": m, "box": _box_to_dict(b)} for m, b in ob.shifts],
            "companion_parent": ob.companion_parent}


def obstacle_from_dict(d: Mapping[str, Any]):
    """Return the obstacle :func:`obstacle_to_dict` described."""
    from epog_cli.executor.obstacle import Obstacle

    return Obstacle(_node_from_dict(d["node"]), d["parent"], d["relation"], d["purpose"], d["action"],
                    tuple((m["id"], _box_from_dict(m["box"])) for m in d.get("moves", ())),
                    tuple(_node_from_dict(c) for c in d.get("companions", ())),
                    tuple((m["id"], _box_from_dict(m["box"])) for m in d.get("shifts", ())),
                    d.get("companion_parent"))
