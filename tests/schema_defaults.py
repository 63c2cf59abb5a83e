"""The production settings, as the Hydra schema composes them, for tests that build planners
directly (no defaults of their own: a test runs what ``epog run`` runs unless it says otherwise)."""

from __future__ import annotations

import functools
from dataclasses import replace

from epog_cli.config import load_config, to_container
from epog_cli.methods.common import epog_config
from epog_cli.planning.loop import EpogConfig


@functools.lru_cache(maxsize=None)
def method_settings(method: str = "epog") -> dict:
    """Return the composed ``method`` group of ``epog run method=<method>`` (plain containers)."""
    return to_container(load_config("run", [f"method={method}"]))["method"]


def planner_config(method: str = "epog", **changes) -> EpogConfig:
    """Return the planner settings ``method`` runs with in production, with ``changes`` applied."""
    return replace(epog_config(method_settings(method)), **changes)
