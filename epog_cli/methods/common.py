"""Small pieces the methods share: turning the ``method`` config group into planner settings."""

from __future__ import annotations

from dataclasses import fields
from typing import Any, Mapping

from epog_cli.planning.loop import EpogConfig


def epog_config(method_cfg: Mapping[str, Any]) -> EpogConfig:
    """Return the planner settings of the composed ``method`` group (its schema,
    ``epog_cli.methods.config.MethodConf``, gives every key its default). A missing key is a KeyError."""
    return EpogConfig(**{f.name: method_cfg[f.name] for f in fields(EpogConfig)})
