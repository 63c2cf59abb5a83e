"""What every method receives and returns.

A method gets an :class:`EpisodeContext` — the executor's world (the only thing that changes the
true scene), what the robot starts knowing, the task, travel distances, the agents that answer
the decision points, the LLM client and the episode's budget — and returns the planning loop's
``EpisodeOutcome`` (the built-ins) or a :class:`Result` (enough for a plug-in: what it did is
measured by the environment it was handed). Plug-in authors import these from
:mod:`epog_cli.api`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Mapping, Protocol

from epog_cli.methods.config import MethodConf
from epog_cli.planning.interfaces import Environment, GoalCheck, LocationPredictor, RepairPlanner, Usage
from epog_cli.scene.model import Scene
from epog_cli.scene.tasks import Task


@dataclass(frozen=True)
class Budget:
    """The episode's limits (from the ``method`` config group): executor steps, local-planner
    (repair) calls, global replans, and failed actions an LLM-only planner may make. The
    environment handed to a plug-in enforces ``max_steps``; the others are the method's to keep.
    The defaults are the schema's (:class:`epog_cli.methods.config.MethodConf`), never restated here."""

    max_steps: int = MethodConf.max_steps
    max_repairs: int = MethodConf.max_repairs
    max_replans: int = MethodConf.max_replans
    max_failed_attempts: int = MethodConf.max_failed_attempts

    @classmethod
    def from_method_cfg(cls, method_cfg: Mapping[str, Any] | None) -> "Budget":
        """Return the budget named in a composed ``method`` group (missing keys keep defaults)."""
        cfg = dict(method_cfg or {})
        kw = {k: int(cfg[k]) for k in cls.__dataclass_fields__ if cfg.get(k) is not None}
        return cls(**kw)


@dataclass
class EpisodeContext:
    """Everything a method may use in one episode.

    ``true_scene`` is handed only to a built-in method that declares ``needs_true_scene`` (the
    oracle); for the others, and for every plug-in, it is ``None`` and they start from
    ``knowledge``: house, rooms and receptacles. ``dist(a, b)`` is the travel distance in metres
    between two places; ``predictor`` and ``repairer`` answer the decision points, ``llm`` is the
    LLM client (``None`` with ``llm=offline``) and ``llm_settings`` lets the LLM-only planners
    make their next-action client; all count into ``usage``. ``method_cfg`` is the composed
    ``method`` group (a plug-in's own knobs are under ``method_cfg["params"]``), ``budget`` its
    limits. ``reach(node_id)``, handed along with ``true_scene`` only, is the executor's reach
    test: whether the arm gets to the node from an approach pose of its place. ``model(belief)``
    builds the robot's model world of a belief (``executor.model``) and returns its trial function:
    the only world a planner may try actions in.
    """

    env: Environment
    knowledge: Scene
    true_scene: Scene | None
    task: Task
    dist: Callable[[str, str], float]
    predictor: LocationPredictor
    repairer: RepairPlanner
    usage: Usage
    method_cfg: Any
    llm_settings: Any = None
    seed: int = 0
    llm: Any = None
    budget: Budget = Budget()
    reach: Callable[[str], bool] | None = None
    model: Callable[[Any], Callable] | None = None


@dataclass(frozen=True)
class Result:
    """What a plug-in method returns: why it stopped short of the goal (``None``: it believes
    it is done; otherwise a name from ``epog_cli.vocabulary.FAILURE_REASONS``), and its own
    counters. Actions, exceptions, travel and explored nodes are measured by the environment;
    success is read from the true world, never from this result."""

    failure_reason: str | None = None
    replans: int = 0
    repairs: int = 0
    predictions: tuple[Mapping[str, Any], ...] = ()


class Method(Protocol):
    """A planning method: ``run`` plays one episode and returns its outcome."""

    needs_generative_model: bool
    needs_true_scene: bool

    def run(self, ctx: EpisodeContext) -> Any:
        """Return the episode outcome (``planning.loop.EpisodeOutcome``, or a :class:`Result`)."""
        ...


def judge(outcome: Any, world: GoalCheck, task: Task) -> tuple[bool, str | None]:
    """Return ``(success, failure_reason)`` of a played episode: success is the true world's goal
    check (asked here only, once per episode), never the method's belief. A failed episode keeps
    the reason the method stopped for, or ``goal_not_reached`` when it stopped believing it was
    done; a method that stopped on a budget after the goal came to hold still succeeded."""
    if world.goal_reached(task):
        return True, None
    return False, outcome.failure_reason or "goal_not_reached"
