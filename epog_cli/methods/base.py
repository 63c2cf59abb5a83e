"""What every method receives and returns.

A method gets an :class:`EpisodeContext` — the executor's world (the only thing that changes the
true scene), what the robot starts knowing, the task, travel distances, and the agents that answer
the decision points — and returns the planning loop's ``EpisodeOutcome``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Protocol

from epog_cli.planning.interfaces import Environment, LocationPredictor, RepairPlanner, Usage
from epog_cli.scene.model import Scene
from epog_cli.scene.tasks import Task


@dataclass
class EpisodeContext:
    """Everything a method may use in one episode.

    ``true_scene`` is given to every method but only the oracle may read it (the others start
    from ``knowledge``: house, rooms and receptacles). ``dist(a, b)`` is the travel distance in
    metres between two places; ``predictor`` and ``repairer`` answer the decision points, and
    ``llm_settings`` lets the LLM-only planners make their next-action client; all count into
    ``usage``.
    """

    env: Environment
    knowledge: Scene
    true_scene: Scene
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

    def run(self, ctx: EpisodeContext) -> Any:
        """Return the episode outcome (``planning.loop.EpisodeOutcome``)."""
        ...
