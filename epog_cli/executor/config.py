"""Executor settings: one frozen dataclass, the schema of the ``executor`` config group (registered
with Hydra by :mod:`epog_cli.config`), so ``executor.<field>=...`` sets any of its fields."""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any, Mapping

from epog_cli.errors import UserError
from epog_cli.scene.reach import ARM_REACH_M


@dataclass(frozen=True)
class ExecutorConfig:
    """Geometry and simulation parameters of the PyBullet world (metres, seconds, kilograms).

    ``reach_m``: arm reach, horizontal distance from the base's approach point to a target.
    ``secure_margin_m``: a thing resting on an object counts as securely held by it when its
    centre of mass lies inside the object's top face shrunk by this margin (see ``checks``).
    ``fall_threshold_m`` / ``fall_tilt_deg``: in the lift test, a resting body that moves this far
    relative to the lifted object, or tilts this much, has fallen.
    ``arm_rise_m``: the gripper comes down on its target from this far above it (ray origin).
    ``inject_exceptions``, ``exceptions_per_episode`` and ``compound`` are read by the episode runner:
    whether to inject obstacles (``plan_obstacles``), how many exceptions to aim for (at most
    :data:`MAX_EXCEPTIONS`; a scene offering fewer gets fewer), and whether they come in pairs on one
    action (the paper's compound exceptions: a second exception when the first is repaired).
    """

    reach_m: float = ARM_REACH_M
    gui: bool = False
    inject_exceptions: bool = True
    exceptions_per_episode: int = 2
    compound: bool = False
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
        """Return the config given by ``data`` (the composed ``executor`` group, or a part of it).

        Checked by the same OmegaConf schema that Hydra composes the group with: an unknown key
        or a value of the wrong type is a UserError naming it. A mapping seen before (same keys
        and values) returns the config made then (every episode of a sweep passes the same one).
        """
        import json

        try:
            memo = json.dumps([where, dict(data or {})], sort_keys=True)
        except (TypeError, ValueError):  # not plain data: check it afresh
            return cls._checked(data, where)
        if memo not in _CHECKED:
            _CHECKED[memo] = cls._checked(data, where)
        return _CHECKED[memo]

    @classmethod
    def _checked(cls, data: Mapping[str, Any] | None, where: str) -> "ExecutorConfig":
        from omegaconf import OmegaConf
        from omegaconf.errors import OmegaConfBaseException

        given = dict(data or {})
        known = {f.name: f for f in fields(cls)}
        try:
            node = OmegaConf.merge(OmegaConf.structured(cls), given)
        except OmegaConfBaseException as e:
            key = str(getattr(e, "key", None) or "?")
            if key not in known:
                raise UserError(f"{where}.{key}", "unknown executor setting",
                                f"use one of: {', '.join(sorted(known))}") from None
            raise UserError(f"{where}.{key}", f"bad value {given.get(key)!r}",
                            f"give a {type(getattr(cls, key)).__name__}") from None
        values: dict[str, Any] = OmegaConf.to_container(node)  # type: ignore[assignment]
        values["parking_sizes_m"] = tuple(values["parking_sizes_m"])
        k = values["exceptions_per_episode"]
        if not 0 <= k <= MAX_EXCEPTIONS:
            raise UserError(f"{where}.exceptions_per_episode={k}", f"must be between 0 and {MAX_EXCEPTIONS}",
                            "give the number of motion exceptions to inject per episode (0: none)")
        return cls(**values)


MAX_EXCEPTIONS = 8  # the injection draws at most this many exceptions per episode

_CHECKED: dict[str, ExecutorConfig] = {}  # from_mapping's answers, by their canonical JSON input
