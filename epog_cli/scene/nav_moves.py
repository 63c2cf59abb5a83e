"""Which one-step moves the navigation grid allows (DESIGN.md §4): walls block, door holes join rooms.

A move between cells of different rooms must cross a door hole joining those rooms; a move crossing
a wall segment away from every door hole is blocked; diagonals need both L-shaped routes around
them. :func:`adjacency` returns the move graph; :func:`wall_blocked` the segment-versus-wall test.
"""

from __future__ import annotations

import math

import numpy as np

_EPS = 1e-9
_DOOR_TOL = 0.02  # metres: a wall crossing this close to a door segment is inside the hole

Cell = tuple[int, int]


def centers(origin, shape: tuple[int, int], cell: float) -> tuple[np.ndarray, np.ndarray]:
    """Return the x and y of every cell centre, each of shape ``shape``."""
    rows, cols = shape
    xs = origin[0] + (np.arange(cols) + 0.5) * cell
    ys = origin[1] + (np.arange(rows) + 0.5) * cell
    return np.meshgrid(xs, ys)


def _cross_params(p, q, a, b) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return (t, u, ok): p + t(q-p) = a + u(b-a) for segment pairs (N×M); ok where not parallel."""
    d = (q - p)[:, None, :]
    e = (b - a)[None, :, :]
    w = a[None, :, :] - p[:, None, :]
    den = d[..., 0] * e[..., 1] - d[..., 1] * e[..., 0]
    ok = np.abs(den) > _EPS
    den = np.where(ok, den, 1.0)
    t = (w[..., 0] * e[..., 1] - w[..., 1] * e[..., 0]) / den
    u = (w[..., 0] * d[..., 1] - w[..., 1] * d[..., 0]) / den
    return t, u, ok


def _in_hole(pts: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Return which points (N×2) lie on some door segment a→b (M×2 each), N.

    On = projecting within the segment's ends, and at most ``_DOOR_TOL`` from its line (doors are
    placed on walls with rounding; their length is never stretched).
    """
    ab = (b - a)[None, :, :]
    ap = pts[:, None, :] - a[None, :, :]
    ll = np.maximum((ab**2).sum(-1), _EPS)
    s = (ap * ab).sum(-1) / ll
    off = np.abs(ap[..., 0] * ab[..., 1] - ap[..., 1] * ab[..., 0]) / np.sqrt(ll)
    return ((s >= -1e-9) & (s <= 1 + 1e-9) & (off <= _DOOR_TOL)).any(axis=1)


def _door_arrays(doors) -> tuple[np.ndarray, np.ndarray]:
    dp = np.array([d.p0 for d in doors], dtype=float).reshape(-1, 2)
    dq = np.array([d.p1 for d in doors], dtype=float).reshape(-1, 2)
    return dp, dq


def wall_blocked(p: np.ndarray, q: np.ndarray, walls, doors) -> np.ndarray:
    """Return which segments p→q (N×2 each) cross a wall segment away from every door hole.

    Touching a wall at either end of p→q does not count as crossing it.
    """
    hit_any = np.zeros(len(p), dtype=bool)
    if not walls or not len(p):
        return hit_any
    wa = np.array([w.p0 for w in walls], dtype=float)
    wb = np.array([w.p1 for w in walls], dtype=float)
    t, u, par = _cross_params(p, q, wa, wb)
    hit = par & (t > _EPS) & (t < 1 - _EPS) & (u >= -_EPS) & (u <= 1 + _EPS)
    if hit.any() and len(doors):
        dp, dq = _door_arrays(doors)
        ii, jj = np.nonzero(hit)
        x = p[ii] + t[ii, jj, None] * (q[ii] - p[ii])
        in_hole = _in_hole(x, dp, dq)
        hit[ii[in_hole], jj[in_hole]] = False
    return np.asarray(hit.any(axis=1))


def _allowed_moves(p, q, ra, rb, walls, doors, room_ids) -> np.ndarray:
    """Return which orthogonal moves p→q (N×2 each, rooms ra/rb) respect walls and doors."""
    n = len(p)
    ok = ~wall_blocked(p, q, walls, doors)
    dp, dq = _door_arrays(doors)
    diff = ra != rb
    if diff.any():
        through = np.zeros(n, dtype=bool)
        if len(doors):
            idx = {r: i for i, r in enumerate(room_ids)}
            d0 = np.array([idx.get(d.room0, -2) for d in doors])
            d1 = np.array([idx.get(d.room1, -2) for d in doors])
            sel = np.nonzero(diff)[0]
            t, u, par = _cross_params(p[sel], q[sel], dp, dq)
            lim = _DOOR_TOL / max(float(np.linalg.norm(q[0] - p[0])), _EPS)
            cross = par & (t >= -lim) & (t <= 1 + lim)
            cross &= (u >= -1e-9) & (u <= 1 + 1e-9)
            a, b = ra[sel][:, None], rb[sel][:, None]
            joins = ((a == d0) & (b == d1)) | ((a == d1) & (b == d0))
            through[sel] = (cross & joins).any(axis=1)
        ok &= ~diff | through
    return ok


def _orth_masks(free, room_grid, origin, cell, walls, doors, room_ids) -> dict[Cell, np.ndarray]:
    """Return the allowed-move masks for the east (0, 1) and north (1, 0) steps."""
    x, y = centers(origin, free.shape, cell)
    out = {}
    for dr, dc in ((0, 1), (1, 0)):
        rows, cols = free.shape[0] - dr, free.shape[1] - dc
        a = (slice(0, rows), slice(0, cols))
        b = (slice(dr, dr + rows), slice(dc, dc + cols))
        mask = free[a] & free[b]
        ii = np.nonzero(mask)
        p = np.stack([x[a][ii], y[a][ii]], axis=1)
        q = np.stack([x[b][ii], y[b][ii]], axis=1)
        mask[ii] = _allowed_moves(p, q, room_grid[a][ii], room_grid[b][ii], walls, doors, room_ids)
        out[(dr, dc)] = mask
    return out


def adjacency(free, room_grid, origin, cell, walls, doors, room_ids):
    """Return the move graph: a symmetric ``scipy.sparse`` CSR matrix over flat cell indices
    (``row * cols + col``) whose entry (i, j) is the step length in metres of an allowed move
    (``cell`` orthogonal, ``cell * sqrt 2`` diagonal); each row's columns are sorted."""
    from scipy.sparse import csr_matrix

    rows, cols = free.shape
    east, north = (m for m in _orth_masks(free, room_grid, origin, cell, walls, doors, room_ids).values())
    # A diagonal step needs both L-shaped routes around it, i.e. all four sides of its 2x2 square.
    square = east[:-1, :] & east[1:, :] & north[:, :-1] & north[:, 1:]
    r_e, c_e = np.nonzero(east)
    r_n, c_n = np.nonzero(north)
    r_s, c_s = np.nonzero(square)
    src = np.concatenate([r_e * cols + c_e, r_n * cols + c_n, r_s * cols + c_s, r_s * cols + c_s + 1])
    dst = np.concatenate([r_e * cols + c_e + 1, (r_n + 1) * cols + c_n,
                          (r_s + 1) * cols + c_s + 1, (r_s + 1) * cols + c_s])  # east, north, NE, NW
    step = np.concatenate([np.full(len(r_e) + len(r_n), float(cell)), np.full(2 * len(r_s), cell * math.sqrt(2))])
    graph = csr_matrix((np.concatenate([step, step]), (np.concatenate([src, dst]), np.concatenate([dst, src]))),
                       shape=(rows * cols, rows * cols))
    graph.sort_indices()
    return graph
