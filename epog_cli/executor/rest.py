"""The rest test (DESIGN.md §7 "At rest"): a world is built at rest — left under gravity with no action
for a while, no body moves more than ``fall_threshold_m`` or tilts more than ``fall_tilt_deg``.

The executor never steps its world between actions (bodies are at rest by construction), so this is
the check that the construction is honest: :func:`settle` steps the world's own PyBullet client with
every object body free (furniture is static), measures how far each body went and how much it
turned, and puts every body back where it was. It is the benchmark's machinery (it reads the true
world), used by the executor's tests over every shipped and shared house and by the injection's
acceptance of an unstable obstacle (it must rest, and fall only when its support is lifted).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import pybullet as p

from epog_cli.executor import bodies as B

SIM_HZ = 240  # PyBullet's default time step (1/240 s), as the lift test steps it


@dataclass(frozen=True)
class Moved:
    """A body that did not stay at rest: its node, how far its centre went (m), how far it turned (°)."""

    node: str
    distance_m: float
    tilt_deg: float


def settle(world, seconds: float = 2.0, nodes=None) -> list[Moved]:
    """Return the object bodies of ``world`` that moved more than the world's ``fall_threshold_m``
    or turned more than its ``fall_tilt_deg`` in ``seconds`` of gravity with no action, worst first;
    every body is put back at its pose, at rest, afterwards. With ``nodes``, only their bodies are
    free and watched (the others are held still, as the lift test holds them: a new obstacle is
    tested against a world that was tested before)."""
    cid, cfg = world.cid, world.cfg
    poses = B.all_poses(cid)
    dynamic = {nid: b for nid, b in world.bodies.items() if world.masses.get(b, 0.0) > 0}
    watched = {nid: b for nid, b in dynamic.items() if nodes is None or nid in nodes}
    held = [b for nid, b in dynamic.items() if nid not in watched]
    try:
        for b in held:
            p.changeDynamics(b, -1, mass=0.0, physicsClientId=cid)
        for _ in range(int(round(seconds * SIM_HZ))):
            p.stepSimulation(physicsClientId=cid)
        out = []
        for nid, b in sorted(watched.items()):
            (x0, q0), (x1, q1) = poses[b], B.pose(cid, b)
            d = math.dist(x0, x1)
            turn = _turn_deg(q0, q1)
            if d > cfg.fall_threshold_m or turn > cfg.fall_tilt_deg:
                out.append(Moved(nid, round(d, 4), round(turn, 2)))
        return sorted(out, key=lambda m: (-m.distance_m, -m.tilt_deg, m.node))
    finally:
        for b in held:
            p.changeDynamics(b, -1, mass=world.masses[b], physicsClientId=cid)
        for b, (x, q) in poses.items():
            B.set_pose(cid, b, x, q)


def _turn_deg(q0, q1) -> float:
    """Return the angle in degrees of the rotation taking orientation ``q0`` to ``q1``."""
    dot = abs(sum(a * b for a, b in zip(q0, q1)))
    return math.degrees(2 * math.acos(max(-1.0, min(1.0, dot))))
