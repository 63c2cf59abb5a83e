"""Vectorised screens of the obstacle search (:mod:`~epog_cli.executor.inject`): which candidate
boxes overlap the scene, as arrays, with the float arithmetic of the per-box tests they replace
(so the same answers, bit for bit).

:class:`Occupied` holds the boxes of a scene's receptacles and objects; its
:meth:`Occupied.free_arrays` tests many candidate boxes at once against only the nodes that can
meet any of them (those overlapping the candidates' common bounding box: a node apart from that
box is apart from each candidate, exactly, since ``min``/``max`` are monotone and exact).
"""

from __future__ import annotations

from typing import Iterable, Sequence

import numpy as np

from epog_cli.scene.model import Box, Scene

TOL = 0.004  # m of interpenetration on every axis before two boxes overlap


def box_arrays(boxes: Sequence[Box]) -> tuple[np.ndarray, np.ndarray]:
    """Return (centres, sizes) of ``boxes`` as float arrays of shape (len(boxes), 3)."""
    c = np.array([b.center for b in boxes], dtype=float).reshape(-1, 3)
    s = np.array([b.size for b in boxes], dtype=float).reshape(-1, 3)
    return c, s


class Occupied:
    """The boxes of a scene's receptacles and objects as arrays (corners ``lo``, ``hi``)."""

    TOL = TOL

    def __init__(self, scene: Scene) -> None:
        nodes = [n for n in scene.nodes() if n.box is not None and n.kind in ("receptacle", "object")]
        self.index = {n.id: i for i, n in enumerate(nodes)}
        centre = np.array([n.box.center for n in nodes], dtype=float).reshape(-1, 3)
        half = np.array([n.box.size for n in nodes], dtype=float).reshape(-1, 3) / 2
        self.lo, self.hi = centre - half, centre + half

    def _skip(self, allowed: Iterable[str]) -> list[int]:
        return [self.index[i] for i in allowed if i in self.index]

    def free_arrays(self, centres: np.ndarray, sizes: np.ndarray, allowed: Iterable[str]) -> np.ndarray:
        """Return, per box (``centres``, ``sizes``: shape (N, 3)), whether it overlaps (by more
        than ``TOL`` on every axis) no node box outside ``allowed``: shape (N,)."""
        n = len(centres)
        if n == 0:
            return np.ones(0, dtype=bool)
        half = sizes / 2
        lo, hi = centres - half, centres + half
        near = (np.minimum(self.hi, hi.max(axis=0)) - np.maximum(self.lo, lo.min(axis=0)) > self.TOL).all(axis=1)
        near[self._skip(allowed)] = False
        idx = np.flatnonzero(near)
        if not len(idx):
            return np.ones(n, dtype=bool)
        gap = np.minimum(self.hi[idx][None], hi[:, None]) - np.maximum(self.lo[idx][None], lo[:, None])
        return np.logical_not(np.any(np.all(gap > self.TOL, axis=2), axis=1))

    def free_many(self, boxes: Sequence[Box], allowed: Iterable[str]) -> np.ndarray:
        """Return, per box of ``boxes``, whether it overlaps no node box outside ``allowed``."""
        return self.free_arrays(*box_arrays(boxes), allowed)

    def free(self, box: Box, allowed: Iterable[str]) -> bool:
        """Return whether ``box`` overlaps no node box outside ``allowed``."""
        return bool(self.free_arrays(*box_arrays([box]), allowed)[0])
