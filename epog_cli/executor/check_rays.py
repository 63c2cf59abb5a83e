"""The ``blocked`` check (paper Fig. 4; :mod:`~epog_cli.executor.checks` has the order of the checks).

From the approach pose (``arm_rise_m`` above the
aim, clamped to the arm's range) five rays go to the target (centre, ±35 % of its half-width
across the line of sight, ±35 % of its half-height); the rays see only movable objects
(receptacles, robot and the hand's load are ignored), and the target's ancestors are hidden.
A ray that hits the target's subtree first (for Place: the placed subtree at its pose, or
nothing) is clear; when at least ``ray_majority`` rays hit another object first, the target
(pose) is blocked by the object hit most.
"""

from __future__ import annotations

import math
from collections import Counter

import pybullet as p

from epog_cli.executor import bodies as B
from epog_cli.executor.worldview import WorldView, poses_in_reach
from epog_cli.planning.primitives import Action, MotionException
from epog_cli.scene.navigation import place_of
from epog_cli.scene.reach import approach_point


def _aim_points(origin, box) -> list[tuple[float, float, float]]:
    cx, cy, cz = box.center
    dx, dy = cx - origin[0], cy - origin[1]
    n = math.hypot(dx, dy) or 1.0
    lx, ly = -dy / n, dx / n
    half_w = (abs(lx) * box.size[0] + abs(ly) * box.size[1]) / 2
    off, up = 0.35 * half_w, 0.35 * box.size[2] / 2
    return [(cx, cy, cz), (cx + lx * off, cy + ly * off, cz), (cx - lx * off, cy - ly * off, cz),
            (cx, cy, cz + up), (cx, cy, cz - up)]


def pick_blocked(world: WorldView, action: Action) -> MotionException | None:
    """Return a ``blocked`` exception if ``action.obj`` is blocked from every approach pose in reach
    (tried nearest first), naming the blocker seen from the nearest; None once one pose is clear."""
    s = world.scene
    box, goal = s.node(action.obj).box, set(s.subtree(action.obj))
    first = None
    for ap in poses_in_reach(world, action.obj) or [approach_point(world.nav, place_of(s, action.obj), box.center[:2])]:
        exc = blocked(world, action, box, goal, action.obj, ap)
        if exc is None:
            return None
        first = first or exc
    return first


def blocked(world: WorldView, action: Action, aim_box, goal: set[str], anchor: str, origin=None) -> MotionException | None:
    """Return a ``blocked`` exception if objects stand between the robot and ``aim_box``.

    ``goal``: node ids whose hit means the ray arrived; ``anchor``: the node whose ancestors are
    hidden (and whose place gives the approach point when ``origin``, the base position, is None).
    """
    s, cfg = world.scene, world.cfg
    ox, oy = origin if origin is not None else approach_point(world.nav, place_of(s, anchor), aim_box.center[:2])
    oz = min(max(aim_box.center[2] + cfg.arm_rise_m, cfg.arm_height_min_m), cfg.arm_height_max_m)
    ends = _aim_points((ox, oy), aim_box)
    hidden = [world.bodies[i] for i in [anchor, *s.ancestors(anchor)]
              if i in world.bodies and s.node(i).kind == "object" and i not in goal and i != world.holding]
    for b in hidden:
        B.set_group(world.cid, b, B.HIDDEN)
    try:
        hits = p.rayTestBatch([(ox, oy, oz)] * len(ends), ends, collisionFilterMask=B.OBJECT,
                              physicsClientId=world.cid)
    finally:
        for b in hidden:
            B.set_group(world.cid, b, B.OBJECT)
    blockers = []
    for h in hits:
        nid = world.node_at.get(h[0])
        if h[0] >= 0 and nid is not None and nid not in goal:
            blockers.append(nid)
    if len(blockers) >= cfg.ray_majority:
        worst = sorted(Counter(blockers).items(), key=lambda kv: (-kv[1], kv[0]))[0][0]
        return MotionException("blocked", action, (worst,))
    return None
