"""The range of every numeric setting of the config schema, checked once at composition.

A number Hydra accepts is not always a setting that works: ``llm.timeout_s=nan``, ``inf``, ``-1``
or ``method.max_steps=-5`` compose fine and then break an episode (a traceback, every call a
"Connection error", a ``step_limit`` "result"). :func:`check_ranges` walks the schema's dataclass
fields (``RunConf`` / ``AblateConf`` of :mod:`epog_cli.config`, whatever their exact types) and
checks each numeric value — a plain number, an optional one, or each item of a list/tuple of
numbers — against :data:`RANGES`: finite and within its declared bounds. Another numeric field
gets :data:`DEFAULT`; ``tests/test_config_ranges.py`` makes sure every schema field has its own
entry. Pure: the standard library only, no Hydra.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from epog_cli.errors import UserError
from epog_cli.executor.config import MAX_EXCEPTIONS

DAY_S = 86_400.0
SHOWN = 40  # characters of a refused value quoted in the message


@dataclass(frozen=True)
class Range:
    """Bounds of one numeric setting: ``lo <= v <= hi``, or ``lo < v`` when ``lo_open``;
    ``unit`` is said in the message."""

    lo: float
    hi: float
    lo_open: bool = False
    unit: str = ""

    def holds(self, v: float) -> bool:
        """Return whether ``v`` (finite) is within the bounds."""
        return (v > self.lo if self.lo_open else v >= self.lo) and v <= self.hi

    def describe(self) -> str:
        """Return the bounds in words, e.g. ``in (0, 86400] s``."""
        text = f"in {'(' if self.lo_open else '['}{_num(self.lo)}, {_num(self.hi)}]"
        return f"{text} {self.unit}" if self.unit else text


def _num(v: float) -> str:
    return str(int(v)) if float(v).is_integer() else f"{v:g}"


def _count(lo: int, hi: int) -> Range:
    return Range(lo, hi)


def _metres(hi: float, positive: bool = True) -> Range:
    return Range(0.0, hi, lo_open=positive, unit="m")


SEED = _count(0, 2**32 - 1)  # numpy's seeds
#: The bounds of each numeric setting by dotted path (``ablation.seeds`` and
#: ``executor.parking_sizes_m``: of each item).
RANGES: dict[str, Range] = {
    "seed": SEED,
    "workers": _count(1, 4096),
    "task.scene_count": _count(1, 100_000),
    "ablation.seeds": SEED,
    # method: step and call budgets of one episode
    "method.max_expansions": _count(1, 10**9),
    "method.repair_depth": _count(0, 100),
    "method.max_steps": _count(1, 1_000_000),
    "method.max_repairs": _count(0, 1_000_000),
    "method.max_replans": _count(0, 1_000_000),
    "method.max_invalid": _count(0, 1_000_000),
    "method.max_failed_attempts": _count(0, 1_000_000),
    "method.repair_asks": _count(1, 100),
    # llm: sampling, time bounds, retries, the local model
    "llm.temperature": Range(0.0, 2.0),
    "llm.max_tokens": _count(1, 1_000_000),
    "llm.timeout_s": Range(0.0, DAY_S, lo_open=True, unit="s"),
    "llm.episode_timeout_s": Range(0.0, 7 * DAY_S, unit="s (0: unbounded)"),
    "llm.max_retries": _count(0, 100),
    "llm.breaker_after": _count(0, 1_000_000),
    "llm.n_ctx": _count(1, 10_000_000),
    "llm.n_threads": _count(1, 1024),
    # executor: geometry in metres, simulation steps
    "executor.reach_m": _metres(10.0),
    "executor.robot_radius_m": _metres(5.0),
    "executor.robot_height_m": _metres(10.0),
    "executor.carry_height_m": _metres(10.0, positive=False),
    "executor.arm_height_min_m": _metres(10.0, positive=False),
    "executor.arm_rise_m": _metres(10.0, positive=False),
    "executor.arm_height_max_m": _metres(10.0),
    "executor.penetration_tol_m": _metres(1.0, positive=False),
    "executor.place_grid": _count(1, 1000),
    "executor.secure_margin_m": _metres(1.0, positive=False),
    "executor.lift_height_m": _metres(5.0),
    "executor.lift_steps": _count(1, 100_000),
    "executor.settle_steps": _count(0, 100_000),
    "executor.fall_threshold_m": _metres(5.0),
    "executor.fall_tilt_deg": Range(0.0, 180.0, lo_open=True, unit="degrees"),
    "executor.density_kg_m3": Range(0.0, 100_000.0, lo_open=True, unit="kg/m^3"),
    "executor.wall_m": _metres(1.0),
    "executor.parking_sizes_m": _metres(10.0),
    "executor.ray_majority": _count(1, 1000),
    "executor.exceptions_per_episode": _count(0, MAX_EXCEPTIONS),
}
#: The bounds of a numeric setting :data:`RANGES` does not name.
DEFAULT = Range(0.0, 1e9)
#: ``slurm:`` keys (a free-form mapping) that are numbers when set.
SLURM_RANGES: dict[str, Range] = {"timeout_min": _count(1, 10**6), "mem_gb": Range(0.0, 1e6, lo_open=True),
                                  "cpus_per_task": _count(1, 4096), "nodes": _count(1, 100_000),
                                  "tasks_per_node": _count(1, 4096), "gpus_per_node": _count(0, 1024)}


def numeric_kind(tp: Any) -> str | None:
    """Return ``"one"`` for a number type (int/float, optional or not), ``"items"`` for a
    list/tuple of numbers, else ``None``."""
    args = [a for a in typing.get_args(tp) if a is not type(None)]
    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        return numeric_kind(args[0]) if len(args) == 1 else None
    if tp in (int, float):
        return "one"
    if typing.get_origin(tp) in (list, tuple) and args and all(a in (int, float) or a is Ellipsis for a in args):
        return "items"
    return None


def numeric_fields(schema: type, prefix: str = "") -> list[tuple[str, str, Any]]:
    """Return (dotted path, kind, default) of every numeric field of the dataclass ``schema``,
    nested dataclasses included."""
    out: list[tuple[str, str, Any]] = []
    hints = typing.get_type_hints(schema)
    for f in dataclasses.fields(schema):
        tp = hints[f.name]
        path = f"{prefix}{f.name}"
        if dataclasses.is_dataclass(tp):
            out += numeric_fields(tp, f"{path}.")  # type: ignore[arg-type]
        elif (kind := numeric_kind(tp)) is not None:
            default = f.default_factory() if f.default_factory is not dataclasses.MISSING else f.default
            out.append((path, kind, default))
    return out


def _shown(value: Any) -> str:
    text = str(list(value)) if isinstance(value, (list, tuple)) else repr(value)
    return text if len(text) <= SHOWN else f"{text[:SHOWN]}... ({len(text)} characters)"


def range_problem(value: Any, rng: Range) -> str | None:
    """Return why ``value`` is not a setting within ``rng`` (one phrase), or ``None``."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return f"is not a number, it must be {rng.describe()}"
    try:
        finite = math.isfinite(value)
    except OverflowError:  # an int beyond any float
        finite = False
    if not finite:
        return f"must be a finite number {rng.describe()}"
    if not rng.holds(value):
        return f"must be {rng.describe()}"
    return None


def _get(cfg: Any, path: str) -> Any:
    node = cfg
    for key in path.split("."):
        if not isinstance(node, Mapping) or key not in node:
            return None
        node = node[key]
    return node


def check_ranges(cfg: Mapping[str, Any], schema: type) -> None:
    """Raise UserError naming the first numeric setting of ``cfg`` (composed with ``schema``)
    that is not finite or not within its range: one line, with the bounds and the default."""
    checks = [(path, kind, RANGES.get(path, DEFAULT), default) for path, kind, default in numeric_fields(schema)]
    if isinstance(_get(cfg, "slurm"), Mapping):
        checks += [(f"slurm.{k}", "one", r, None) for k, r in SLURM_RANGES.items()]
    for path, kind, rng, default in checks:
        value = _get(cfg, path)
        if value is None:
            continue
        many = kind == "items" and isinstance(value, typing.Sequence) and not isinstance(value, (str, bytes))
        for v in (list(value) if many else [value]):
            problem = range_problem(v, rng)
            if problem:
                what = f"{path}={_shown(value)}"
                if many:
                    problem = f"item {_shown(v)} {problem}"
                fix = f"the default is {path}={_shown(default)}" if default not in (None, dataclasses.MISSING) else ""
                raise UserError(what, problem, fix)
