"""Executor settings (the ``executor`` config group): one frozen dataclass, built from a mapping."""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any, Mapping

from epog_cli.errors import UserError


@dataclass(frozen=True)
class ExecutorConfig:
    """Geometry and simulation parameters of the PyBullet world (metres, seconds, kilograms).

    ``reach_m``: arm reach, horizontal distance from the base's approach point to a target.
    ``secure_margin_m``: a thing resting on an object counts as securely held by it when its
    centre of mass lies inside the object's top face shrunk by this margin (see ``checks``).
    ``fall_threshold_m`` / ``fall_tilt_deg``: in the lift test, a resting body that moves this far
    relative to the lifted object, or tilts this much, has fallen.
    ``arm_rise_m``: the gripper comes down on its target from this far above it (ray origin).
    ``inject_exceptions`` is read by the episode runner (whether to call ``plan_obstacles``).
    """

    reach_m: float = 1.5
    gui: bool = False
    inject_exceptions: bool = True
    robot_radius_m: float = 0.25
    robot_height_m: float = 1.4
    carry_height_m: float = 0.9
    arm_height_min_m: float = 0.1
    arm_rise_m: float = 0.35
    arm_height_max_m: float = 1.8
    penetration_tol_m: float = 0.004
    place_grid: int = 9
    secure_margin_m: float = 0.01
    lift_height_m: float = 0.10
    lift_steps: int = 60
    settle_steps: int = 90
    fall_threshold_m: float = 0.03
    fall_tilt_deg: float = 20.0
    density_kg_m3: float = 300.0
    wall_m: float = 0.02
    parking_sizes_m: tuple[float, ...] = (1.0, 0.75, 0.5)
    ray_majority: int = 3

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any] | None, where: str = "executor") -> "ExecutorConfig":
        """Return the config given by ``data`` (unknown keys are a UserError naming them)."""
        data = dict(data or {})
        known = {f.name: f for f in fields(cls)}
        unknown = sorted(set(data) - set(known))
        if unknown:
            raise UserError(f"{where}.{unknown[0]}", "unknown executor setting",
                            f"use one of: {', '.join(sorted(known))}")
        out: dict[str, Any] = {}
        for k, v in data.items():
            default = getattr(cls, k)
            try:
                if isinstance(default, bool):
                    if not isinstance(v, bool):
                        raise TypeError
                    out[k] = v
                elif isinstance(default, tuple):
                    out[k] = tuple(float(x) for x in v)
                else:
                    out[k] = type(default)(v)
            except (TypeError, ValueError):
                raise UserError(f"{where}.{k}", f"bad value {v!r}",
                                f"give a {type(default).__name__}") from None
        return cls(**out)
