"""Blocking injection (DESIGN.md §7): a shield of real obstacles on every side a goal child is reached from.

The executor tries a Pick from every approach pose in reach, nearest first
(:func:`~epog_cli.executor.check_rays.pick_blocked`), so one body in front of the target blocks only the
poses behind it. A *shield* is up to three pickupable ProcTHOR assets at their real size, set down
on the target's receptacle ``GAP`` from its footprint, each on one side of it through which the line
from an approach pose in reach to the target enters its footprint, wide side across that line: the
first (``Obstacle.node``, the *lead*) on the side of the nearest pose, the others
``Obstacle.companions``. Removing the lead opens that side again, so one Pick/Place of the body the
exception names repairs it. A target standing too near the edge for a body in front of it is first
pushed back on its receptacle (``Obstacle.shifts``: where it and its subtree stand instead), as
things end up at the back of a counter.

Candidates are screened by a vectorised copy of the executor's ray test (:func:`ray_hits`: per
approach pose the five rays of ``check_rays.blocked``, where each enters the target's subtree, the
scene's other objects and each candidate body): every pose must see its target blocked by a
majority of rays, the nearest pose by the lead most, and with the lead gone some pose must see it.
:func:`works` then checks a shield in the probe world with the executor's own checks.
"""

from __future__ import annotations

from collections import Counter
from typing import Iterator, Sequence

import numpy as np

from epog_cli.executor.geometry import subtree_boxes, top_face
from epog_cli.executor.inject_screen import box_arrays
from epog_cli.planning.primitives import Action
from epog_cli.scene.model import Box, Scene, box_part
from epog_cli.scene.navigation import place_of
from epog_cli.scene.reach import approach_poses, footprint_gap

GAP = 0.02  # m between a shield body and its target
EDGE = 0.02  # m: a shield body's centre stays this far inside its receptacle's top face
MAX_SIDES = 3  # a target reached from all four sides (an island table) gets no shield
ALTERNATIVES = 2  # shields tried per target position (assets in two orders)


# ---- the executor's rays, vectorised --------------------------------------------------------------
def pose_rays(poses, aim: Box, cfg) -> tuple[np.ndarray, np.ndarray]:
    """Return (origins, ends), arrays of shape (poses, 5, 3): the rays ``check_rays.blocked`` casts
    from each approach pose (``arm_rise_m`` above the aim, clamped to the arm's range) to ``aim``."""
    from epog_cli.executor.check_rays import _aim_points

    oz = min(max(aim.center[2] + cfg.arm_rise_m, cfg.arm_height_min_m), cfg.arm_height_max_m)
    ends = np.array([_aim_points((x, y), aim) for x, y in poses], dtype=float).reshape(-1, 5, 3)
    origins = np.empty_like(ends)
    origins[..., 0] = np.asarray([x for x, _ in poses], dtype=float)[:, None]
    origins[..., 1] = np.asarray([y for _, y in poses], dtype=float)[:, None]
    origins[..., 2] = oz
    return origins, ends


def ray_hits(origins: np.ndarray, ends: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Return, per ray (segment ``origins`` → ``ends``, leading shape S) and box (corners ``lo``,
    ``hi`` of shape (B, 3)), the fraction of the segment at which the ray enters the box (0 when
    it starts inside), ``inf`` when it misses: shape S + (B,)."""
    o = origins.reshape(-1, 1, 3)
    d = (ends - origins).reshape(-1, 1, 3)
    with np.errstate(divide="ignore", invalid="ignore"):
        t1, t2 = (lo[None] - o) / d, (hi[None] - o) / d
        near, far = np.minimum(t1, t2), np.maximum(t1, t2)
    flat = d == 0  # parallel to a slab: inside it for every t, or never
    if flat.any():
        inside = (lo[None] <= o) & (o <= hi[None])
        near = np.where(flat, np.where(inside, -np.inf, np.inf), near)
        far = np.where(flat, np.where(inside, np.inf, -np.inf), far)
    enter, leave = np.maximum(near.max(axis=2), 0.0), far.min(axis=2)
    t = np.where((enter <= leave) & (enter <= 1.0), enter, np.inf)
    return t.reshape(*origins.shape[:-1], lo.shape[0])


def corners(boxes: Sequence[Box]) -> tuple[np.ndarray, np.ndarray]:
    """Return the (lo, hi) corner arrays, shape (len(boxes), 3), of axis-aligned boxes."""
    c = np.array([b.center for b in boxes], dtype=float).reshape(-1, 3)
    h = np.array([b.size for b in boxes], dtype=float).reshape(-1, 3) / 2
    return c - h, c + h


def named(counts: Counter) -> str | None:
    """Return the body ``check_rays.blocked`` names for one pose's first hits: the most hit (ties: lowest id)."""
    return sorted(counts.items(), key=lambda kv: (-kv[1], kv[0]))[0][0] if counts else None


class Sight:
    """The rays from a target's approach poses and what they meet first: the target's subtree
    (``goal``: the ray arrives) or one of the scene's other visible objects (the target's object
    ancestors are hidden, receptacles are never seen, as in ``check_rays.blocked``)."""

    def __init__(self, scene: Scene, t: str, boxes: dict[str, Box], poses, cfg) -> None:
        goal = set(boxes)
        hidden = set(scene.ancestors(t))
        room = scene.room_of(t)
        others = [n for n in scene.objects() if n.box is not None and n.id not in goal and n.id not in hidden
                  and scene.room_of(n.id) == room]
        self.poses = list(poses)
        self.goal_boxes = list(boxes.values())
        self.origins, self.ends = pose_rays(self.poses, boxes[t], cfg)
        self.majority = cfg.ray_majority
        self.t_goal = ray_hits(self.origins, self.ends, *corners(list(boxes.values()))).min(axis=-1)
        self.ids = [n.id for n in others]
        self.t_other = ray_hits(self.origins, self.ends, *corners([n.box for n in others]))

    def blocked_by(self, bodies: Sequence[Box]) -> np.ndarray:
        """Return per pose whether a majority of its rays meets another object (or one of ``bodies``)
        before the target: shape (poses,)."""
        t = self.t_other.min(axis=-1, initial=np.inf)
        if bodies:
            t = np.minimum(t, ray_hits(self.origins, self.ends, *corners(bodies)).min(axis=-1))
        return ((t < self.t_goal).sum(axis=-1) >= self.majority)

    def coverage(self, fixed: Sequence[Box], cands: Sequence[Box]) -> np.ndarray:
        """Return, per candidate body added to ``fixed``, per pose whether it is blocked: (cands, poses)."""
        return self.coverage_at(range(len(self.poses)), fixed, *corners(cands))

    def coverage_at(self, poses: Sequence[int], fixed: Sequence[Box], lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """Return, per candidate body (corners ``lo``, ``hi``: (C, 3)) added to ``fixed``, per pose
        of ``poses`` (indices) whether it is blocked: shape (C, len(poses))."""
        at = list(poses)
        o, e, t_goal = self.origins[at], self.ends[at], self.t_goal[at]
        t = self.t_other[at].min(axis=-1, initial=np.inf)
        if fixed:
            t = np.minimum(t, ray_hits(o, e, *corners(fixed)).min(axis=-1))
        tc = ray_hits(o, e, lo, hi)  # (poses, 5, C)
        first = np.minimum(t[..., None], tc)
        return ((first < t_goal[..., None]).sum(axis=1) >= self.majority).T

    def first_named(self, bodies: Sequence[tuple[str, Box]]) -> str | None:
        """Return the body the nearest pose's blocking rays meet most (ties: lowest id), ``bodies`` added."""
        ids = self.ids + [i for i, _ in bodies]
        t = self.t_other[0]
        if bodies:
            t = np.concatenate([t, ray_hits(self.origins[:1], self.ends[:1], *corners([b for _, b in bodies]))[0]],
                               axis=-1)
        counts: Counter = Counter()
        for r in range(t.shape[0]):
            k = int(np.argmin(t[r])) if t.shape[1] else -1
            if k >= 0 and t[r, k] < self.t_goal[0, r]:
                counts[ids[k]] += 1
        return named(counts)


# ---- where the shield bodies go ------------------------------------------------------------------------
def entry_side(pose, box: Box) -> str:
    """Return the side (``-x``, ``+x``, ``-y``, ``+y``) of ``box``'s footprint through which the
    line from ``pose`` to its centre enters."""
    dx, dy = box.center[0] - pose[0], box.center[1] - pose[1]
    hx, hy = box.size[0] / 2, box.size[1] / 2
    if abs(dx) * hy >= abs(dy) * hx:  # crosses an x face first
        return "-x" if dx > 0 else "+x"
    return "-y" if dy > 0 else "+y"


def dims(a) -> tuple[float, float, float]:
    """Return an asset's (x, y, z-up) extents (ProcTHOR gives x, y-up, z)."""
    x, up, z = a.size_xyz
    return (x, z, up)


def side_boxes(side: str, t: Box, sizes: np.ndarray, z0: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return (centres (N, 3), sizes (N, 3), asset index (N,)) of bodies of the assets whose (x, y,
    z) extents ``sizes`` holds, standing at ``z0`` on ``side`` of ``t``, ``GAP`` from it, long side
    along that side: per asset centred on ``t``, then flush with either end of it."""
    along = 0 if side in ("-y", "+y") else 1  # the axis the body's long side runs along
    across = 1 - along
    long, short = sizes[:, :2].max(axis=1), sizes[:, :2].min(axis=1)
    ext = np.empty((len(sizes), 3))
    ext[:, along], ext[:, across], ext[:, 2] = long, short, sizes[:, 2]
    sign = 1.0 if side[0] == "+" else -1.0
    slack = np.maximum(long - t.size[along], 0.0) / 2
    offsets = np.stack([np.zeros_like(slack), slack, -slack], axis=1)  # (A, 3 placements)
    keep = np.ones_like(offsets, dtype=bool)
    keep[:, 1:] = (slack > 0.005)[:, None]
    a_idx = np.repeat(np.arange(len(sizes)), 3).reshape(-1, 3)[keep]
    c = np.empty((len(a_idx), 3))
    c[:, along] = t.center[along] + offsets[keep]
    c[:, across] = t.center[across] + sign * (t.size[across] / 2 + GAP + short[a_idx] / 2)
    c[:, 2] = z0 + sizes[a_idx, 2] / 2 + 0.001
    return c, ext[a_idx], a_idx


def on_top(rn, xy: np.ndarray, face) -> np.ndarray:
    """Return, per floor-plan point of ``xy`` (N, 2), whether it lies in ``face`` and on one of
    ``rn``'s solid parts shrunk by ``EDGE`` (``Part.contains_xy``, vectorised)."""
    ok = (face[0] <= xy[:, 0]) & (xy[:, 0] <= face[2]) & (face[1] <= xy[:, 1]) & (xy[:, 1] <= face[3])
    on = np.zeros(len(xy), dtype=bool)
    for q in rn.solid_parts():
        a = np.radians(q.yaw)
        dx, dy = xy[:, 0] - q.center[0], xy[:, 1] - q.center[1]
        u, v = dx * np.cos(a) + dy * np.sin(a), -dx * np.sin(a) + dy * np.cos(a)
        hx, hy = max(q.size[0] / 2 - EDGE, 0.0) + 1e-9, max(q.size[1] / 2 - EDGE, 0.0) + 1e-9
        on |= (np.abs(u) <= hx) & (np.abs(v) <= hy)
    return ok & on


def apart(c: np.ndarray, e: np.ndarray, boxes: Sequence[Box]) -> np.ndarray:
    """Return, per box (centres ``c``, extents ``e``), whether it overlaps none of ``boxes``."""
    out = np.ones(len(c), dtype=bool)
    for b in boxes:
        out &= ~(np.abs(c - np.asarray(b.center)) < (e + np.asarray(b.size)) / 2).all(axis=1)
    return out


def reach_poses(nav, scene: Scene, t: str, box: Box, reach: float) -> list[tuple[float, float]]:
    """Return the approach poses from which the arm reaches ``t`` standing at ``box``, nearest
    first (``worldview.poses_in_reach`` for a target not yet moved there)."""
    return [ap for ap in approach_poses(nav, place_of(scene, t), box.center[:2])
            if footprint_gap((box_part(box),), ap) <= reach]


def shifted(scene: Scene, t: str, side: str, thinnest: float) -> dict[str, Box] | None:
    """Return ``t``'s subtree boxes pushed away from ``side`` just far enough for a body
    ``thinnest`` deep to stand between it and its receptacle's edge there; None when it stands
    far enough already or cannot go back that far on its receptacle's top."""
    tb = scene.node(t).box
    rb = scene.node(scene.receptacle_of(t)).box
    face = top_face(rb, EDGE)
    axis, sign = (0 if side[1] == "x" else 1), (1.0 if side[0] == "+" else -1.0)
    edge = face[2 + axis] if sign > 0 else face[axis]
    room = sign * (edge - tb.center[axis]) - tb.size[axis] / 2 - GAP - thinnest / 2
    if room >= 0:
        return None
    c = list(tb.center)
    c[axis] += sign * (room - 0.01)
    new = subtree_boxes(scene, t, tuple(c))
    f = top_face(rb, 0.0)
    lo, hi = new[t].center[axis] - tb.size[axis] / 2, new[t].center[axis] + tb.size[axis] / 2
    return new if f[axis] <= lo and hi <= f[2 + axis] else None


# ---- shields ----------------------------------------------------------------------------------
def shields(scene: Scene, nav, t: str, cfg, assets, free) -> Iterator[tuple[dict[str, Box], list]]:
    """Yield shields for target ``t`` (module doc): (the boxes of ``t``'s subtree — moved or
    not —, [(asset, box), ...] with the lead first). ``free(centres, sizes, allowed)`` says, per
    box (arrays of shape (N, 3)), whether it overlaps no node outside ``allowed``."""
    tb = scene.node(t).box
    rec = scene.receptacle_of(t)
    allowed = {rec, *scene.ancestors(rec)}
    here = {i: scene.node(i).box for i in scene.subtree(t) if scene.node(i).box is not None}
    tall = [a for a in assets if dims(a)[2] >= tb.size[2]]
    if not tall:
        return
    tried = [here]
    thinnest = min(min(dims(a)[:2]) for a in tall)
    for side in ("-x", "+x", "-y", "+y"):
        moved = shifted(scene, t, side, thinnest)
        if moved is not None and free(*box_arrays([moved[t]]), allowed | set(scene.subtree(t)))[0]:
            tried.append(moved)
    for boxes in tried:
        got = list(_shields_at(scene, nav, t, boxes, cfg, tall, free, allowed | set(boxes)))
        yield from ((boxes, members) for members in got)
        if got:
            return


def _shields_at(scene, nav, t, boxes, cfg, tall, free, allowed) -> Iterator[list]:
    poses = reach_poses(nav, scene, t, boxes[t], cfg.reach_m)
    if not poses:
        return
    sight = Sight(scene, t, boxes, poses, cfg)
    before = sight.blocked_by(())
    if before[0] or before.all():
        return  # blocked already from the nearest pose, or from all: not this injection's doing
    need: dict[str, list[int]] = {}
    for i, p in enumerate(poses):
        if not before[i]:
            need.setdefault(entry_side(p, boxes[t]), []).append(i)
    if len(need) > MAX_SIDES:
        return
    rn = scene.node(scene.receptacle_of(t))
    face = top_face(rn.box, EDGE)
    seen = set()
    extents = np.array([dims(a) for a in tall], dtype=float).reshape(-1, 3)
    for k in range(ALTERNATIVES):
        order, sizes = (tall, extents) if k == 0 else (tall[::-1], extents[::-1])
        chosen: list[tuple[object, Box]] = []
        for side, idx in need.items():  # the nearest pose's side first (dicts keep insertion order)
            got = _side_member(sight, side, idx, boxes[t], order, sizes, rn, face, allowed, free, chosen)
            if got is None:
                break
            chosen.append(got)
        else:
            key = tuple(b for _, b in chosen)
            if key not in seen and _screens(sight, chosen):
                seen.add(key)
                yield chosen


def _side_member(sight, side, idx, tb, assets, sizes, rn, face, allowed, free, chosen):
    """Return the (asset, box) on ``side`` standing on the receptacle, free, that with the bodies
    ``chosen`` blocks the most poses of ``idx`` (the first in ``assets`` order among equals); None
    if none blocks any. ``free(centres, sizes, allowed)`` says, per box, whether it overlaps nothing."""
    c, e, a_idx = side_boxes(side, tb, sizes, rn.box.top)
    keep = on_top(rn, c[:, :2], face) & apart(c, e, [b for _, b in chosen] + list(sight.goal_boxes))
    c, e, a_idx = c[keep], e[keep], a_idx[keep]
    if not len(c):
        return None
    ok = free(c, e, allowed)
    c, e, a_idx = c[ok], e[ok], a_idx[ok]
    if not len(c):
        return None
    half = e / 2
    cover = sight.coverage_at(idx, [b for _, b in chosen], c - half, c + half).sum(axis=1)
    best = int(np.argmax(cover))
    return (assets[a_idx[best]], Box(tuple(c[best].tolist()), tuple(e[best].tolist()))) if cover[best] > 0 else None


def _screens(sight: Sight, chosen) -> bool:
    """Return whether the shield blocks every pose, the nearest pose naming the lead, and with
    the lead gone some pose sees its target (the numpy rays)."""
    bodies = [b for _, b in chosen]
    if not sight.blocked_by(bodies).all():
        return False
    if sight.first_named([(f"~shield{j}", b) for j, b in enumerate(bodies)]) != "~shield0":
        return False
    return not sight.blocked_by(bodies[1:]).all()


def works(world, ob) -> bool:
    """Return whether shield ``ob`` (already in ``world``) does what it is for, by the executor's
    own checks: its Pick raises ``blocked`` naming the lead, and with the lead hidden from the
    rays (moved away) the Pick is not blocked any more."""
    from epog_cli.executor import bodies as B
    from epog_cli.executor import checks
    from epog_cli.executor import check_rays
    from epog_cli.planning.primitives import parse_action

    a = parse_action(ob.action)
    if ob.node.id not in world.scene or checks.invalid(world, a):
        return False
    exc = checks.motion(world, a)[0]
    if exc is None or exc.type != "blocked" or exc.objects[:1] != (ob.node.id,):
        return False
    body = world.bodies[ob.node.id]
    B.set_group(world.cid, body, B.HIDDEN)
    try:
        return check_rays.pick_blocked(world, a) is None
    finally:
        B.set_group(world.cid, body, B.OBJECT)


def pick_of(scene: Scene, t: str) -> str:
    """Return the action (text) a shield around ``t`` blocks."""
    return str(Action("Pick", t, scene.parent(t)))


__all__ = ["shields", "works", "ray_hits", "pose_rays", "entry_side", "side_boxes", "on_top", "shifted", "named",
           "pick_of", "Sight", "GAP"]
