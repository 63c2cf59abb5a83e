"""Small pieces the methods share: turning the ``method`` config group into planner settings."""

from __future__ import annotations

from typing import Any, Mapping

from epog_cli.planning.loop import EpogConfig

_EPOG_KEYS = ("search", "max_expansions", "close_after", "repair_depth", "max_steps", "max_repairs", "max_replans")


def epog_config(method_cfg: Mapping[str, Any]) -> EpogConfig:
    """Return the planner settings named in the composed ``method`` group (others keep defaults)."""
    kw = {k: method_cfg[k] for k in _EPOG_KEYS if k in method_cfg and method_cfg[k] is not None}
    return EpogConfig(**kw)
