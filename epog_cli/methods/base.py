"""What every method receives and returns.

A method gets an :class:`EpisodeContext` — the executor's world (the only thing that changes the
true scene), what the robot starts knowing, the task, travel distances, and the agents that answer
the decision points — and returns the planning loop's ``EpisodeOutcome``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Protocol

from epog_cli.planning.interfaces import Environment, GoalCheck, LocationPredictor, RepairPlanner, Usage
from epog_cli.scene.model import Scene
from epog_cli.scene.tasks import Task


@dataclass
class EpisodeContext:
    """Everything a method may use in one episode.

    ``true_scene`` is handed only to a method that declares ``needs_true_scene`` (the oracle);
    for the others it is ``None`` and they start from ``knowledge``: house, rooms and receptacles. ``dist(a, b)`` is the travel distance in
    metres between two places; ``predictor`` and ``repairer`` answer the decision points, and
    ``llm_settings`` lets the LLM-only planners make their next-action client; all count into
    ``usage``.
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


class Method(Protocol):
    """A planning method: ``run`` plays one episode and returns its outcome."""

    needs_generative_model: bool
    needs_true_scene: bool

    def run(self, ctx: EpisodeContext) -> Any:
        """Return the episode outcome (``planning.loop.EpisodeOutcome``)."""
        ...


def judge(outcome: Any, world: GoalCheck, task: Task) -> tuple[bool, str | None]:
    """Return ``(success, failure_reason)`` of a played episode: success is the true world's goal
    check (asked here only, once per episode), never the method's belief. A failed episode keeps
    the reason the method stopped for, or ``goal_not_reached`` when it stopped believing it was
    done; a method that stopped on a budget after the goal came to hold still succeeded."""
    if world.goal_reached(task):
        return True, None
    return False, outcome.failure_reason or "goal_not_reached"
