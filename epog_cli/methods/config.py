"""The ``method`` config group's schema: one dataclass, registered with Hydra by
:mod:`epog_cli.config` (``method.<field>=...`` sets any of its fields). Plain data: no Hydra here."""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum
from typing import Any, Optional


class Search(str, Enum):
    """``method.search``: the ordering search (``planning.search.SEARCHES``)."""

    exact = "exact"  # optimal, memoised (the default)
    dfs = "dfs"      # the paper's depth-first branch and bound (Algorithm 2)
    brute = "brute"  # every valid order (the tests' reference)


class Repair(str, Enum):
    """``method.repair``: the local planner that answers a motion exception (DESIGN.md §6.6)."""

    auto = "auto"                # llm with a generative model, else search
    llm = "llm"                  # the model, its answers executed as given (the paper's LLMPlanner)
    llm_checked = "llm_checked"  # the model, each answer tried in the robot's model world first
    search = "search"            # the bounded search, checked in the robot's model world (no hand rules)
    rules = "rules"              # the Exp.+PoG rule set


@dataclass
class MethodConf:
    """A planning method and its knobs (not every method reads every knob). These are the
    production defaults; ``conf/method/<name>.yaml`` sets only what a method changes."""

    name: str = "epog"
    search: Search = Search.exact      # exact | dfs (the paper's Algorithm 2) | brute (tests)
    max_expansions: Optional[int] = None  # dfs expansion cap
    close_after: bool = False          # Close(c) after taking things out of c
    repair_depth: int = 3              # local planner recursion limit
    max_steps: int = 300               # executor steps per episode
    max_repairs: int = 20              # local-planner calls per episode
    max_replans: int = 60              # global replans per episode
    max_invalid: int = 3               # invalid actions tolerated per episode (the next one ends it)
    max_failed_attempts: int = 20      # LLM-only planners: failed actions allowed
    predictor: Optional[str] = None    # fix the location predictor: offline | uninformed (None: the llm's)
    repair: Repair = Repair.auto       # local planner: llm | llm_checked | search | rules | auto (llm with a model, else search)
    repair_asks: int = 3               # asks of the local planner per exception (each counts against max_repairs)
    tour: str = "full"                 # explore_pog: full | until_found (stop once every task category is known)
    params: dict[str, Any] = field(default_factory=dict)  # a plug-in method's own knobs
    plugin: Optional[dict[str, str]] = None  # filled in: a plug-in method's identity (docs/plugins.md)
