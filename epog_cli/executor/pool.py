"""A world's PyBullet bodies and their reuse across worlds (most of a world's cost is making bodies).

A body's *spec* is what it is made of — its kind first (``open_box``, ``parts``, ``solid``, ``lid``,
``shelf``...), then shape, mass, collision group, everything but the pose: two bodies of one spec are the
same body once posed, so a body a closed world left in its client can stand in for a new one
(:meth:`BodyPool.make`). :func:`node_specs` says what a scene node is made of, :func:`build` makes a new
body of a spec. Pure bookkeeping over ``executor.bodies``; a :class:`~epog_cli.executor.world.World`
owns one pool.
"""

from __future__ import annotations

from typing import Callable

import pybullet as p

from epog_cli.executor import bodies as B
from epog_cli.executor.config import ExecutorConfig
from epog_cli.scene.model import Node


def mass_group(n: Node, cfg: ExecutorConfig) -> tuple[float, int]:
    """Return (mass, collision group) of node ``n``'s body: an object's mass from its box, at the
    configured density (0.02-10 kg); furniture is static (mass 0)."""
    if n.kind != "object":
        return 0.0, B.RECEPTACLE
    box = n.box
    return max(0.02, min(10.0, cfg.density_kg_m3 * box.size[0] * box.size[1] * max(box.size[2], 0.004))), B.OBJECT


def node_specs(n: Node, cfg: ExecutorConfig) -> list[tuple]:
    """Return what node ``n``'s body (and its lid, for an openable container) is made of (the module
    doc): its body's spec first, then its lid's."""
    box = n.box
    mass, group = mass_group(n, cfg)
    if n.container:
        out: list[tuple] = [("open_box", n.id, tuple(box.size), cfg.wall_m, mass, group)]
        if n.open is not None:
            out.append(("lid", n.id, tuple(box.size), cfg.wall_m))
        return out
    if n.parts and n.kind != "object":
        return [("parts", n.id, tuple(box.center), tuple(n.parts), group)]
    return [("solid", n.id, tuple(box.size), mass, group)]


def build(cid: int, spec: tuple, center) -> int:
    """Return a new body made as ``spec`` (:func:`node_specs`) says, by its kind (``spec[0]``), for a
    node whose box is centred at ``center``."""
    kind = spec[0]
    if kind == "open_box":
        _, _, size, wall, mass, group = spec
        return B.open_box(cid, center, size, wall, mass, group)
    if kind == "lid":
        _, _, size, wall = spec
        return B.lid(cid, center, size, wall)
    if kind == "parts":
        _, _, _, parts, group = spec
        return B.parts_body(cid, center, parts, group)
    _, _, size, mass, group = spec
    return B.solid_box(cid, center, size, mass, group)


class BodyPool:
    """The bodies of one world's physics client, each with its spec (the module doc).

    Made with the client :func:`~epog_cli.executor.bodies.connect` hands out and the stock of bodies a
    closed world left in it; :meth:`take_stock` keeps of them what the new world makes too, :meth:`make`
    reuses or builds a body, :meth:`release` gives the client back with every body for the next world.
    """

    def __init__(self, gui: bool) -> None:
        self.gui = gui
        self.cid, self._stock = B.connect(gui)
        self.spec_at: dict[int, tuple] = {}  # body -> what it was made as

    def take_stock(self, wanted: list[tuple]) -> None:
        """Keep, of the bodies a closed world left in this client, those this world makes too (by
        spec) and remove the others; when fewer are kept than removed (another house), or the client
        holds bodies the stock does not name, start from an empty world."""
        stock, want = self._stock, set(wanted)
        if not stock:
            return
        keep = {s: b for s, b in stock.items() if s in want}
        drop = [b for s, b in stock.items() if s not in keep]
        if len(keep) < len(drop) or B.body_count(self.cid) != len(stock):
            B.empty(self.cid)
            self._stock = {}
            return
        B.remove(self.cid, sorted(drop))
        self._stock = keep

    def make(self, spec: tuple, center, group: int, make: Callable[[], int]) -> int:
        """Return the body of ``spec`` at ``center`` (unturned, at rest): the kept one when the stock
        has it (``bodies.renew``), else ``make()``'s new one."""
        body = self._stock.pop(spec, None)
        if body is None:
            body = make()
        else:
            B.renew(self.cid, body, center, group, group in (B.OBJECT, B.HELD))
        self.spec_at[body] = spec
        return body

    def done_building(self) -> None:
        """Forget the stock bodies the world did not take (they were removed by :meth:`take_stock`)."""
        self._stock = {}

    def remove(self, body: int) -> None:
        """Remove ``body`` from the client (an obstacle taken away again)."""
        self.spec_at.pop(body, None)
        p.removeBody(body, physicsClientId=self.cid)

    def kept(self) -> dict | None:
        """Return {spec: body} of every body of the world, or None when that would not name each body
        of the client exactly once (then the client is emptied)."""
        stock = {spec: b for b, spec in self.spec_at.items()}
        if len(stock) != len(self.spec_at) or B.body_count(self.cid) != len(stock):
            return None
        return stock

    def release(self) -> None:
        """Give the client back with its bodies, for the next world (``bodies.release``); idempotent."""
        if self.cid is not None and self.cid >= 0:
            try:
                B.release(self.cid, self.gui, self.kept())
            finally:
                self.cid = -1
