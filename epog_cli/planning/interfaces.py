"""The seams between the planner and what it asks or drives: the location predictor and repair
planner (served by the LLM layer, or by the offline rule set), and the environment (the PyBullet
executor). Planning code depends on these protocols only, never on litellm or pybullet.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Callable, Protocol, Sequence

from epog_cli.planning.primitives import Action, MotionException, Observation, StepResult

if TYPE_CHECKING:
    from epog_cli.scene.tasks import Task


@dataclass(frozen=True)
class PlaceOption:
    """A candidate answer offered to a predictor: a node id and its category; ``place`` is where
    it is acted on when that is not the node itself (a Box: the receptacle it stands on)."""

    id: str
    category: str
    place: str | None = None


@dataclass(frozen=True)
class Prediction:
    """A predictor's answer: ``node`` is the grounded node id (``None`` when the answer could not
    be grounded), ``raw`` the model's text, ``failure`` a classified reason when ``node`` is None."""

    node: str | None
    raw: str = ""
    failure: str | None = None


@dataclass(frozen=True)
class KnownNode:
    """A node as the robot currently believes it: id, category, parent, relation, open state."""

    id: str
    category: str
    parent: str | None
    relation: str | None = None
    open: bool | None = None


@dataclass(frozen=True)
class TrialResult:
    """What running a sequence in a world showed (the world is then restored):
    ``ok`` when every action ran and the last one succeeded; else the index of the first action
    that did not run and the finding (the exception's sentence or why it was invalid)."""

    ok: bool
    failed_at: int | None = None
    finding: str = ""
    travel_m: float = 0.0
    objects: tuple[str, ...] = ()  # the nodes the motion exception it met names


@dataclass(frozen=True)
class RepairContext:
    """What a repair planner is told besides the exception: the hand, the parking place (a node
    id one can Place on), the robot's place, the nodes it knows (for grounding ids), the last
    executed actions (``history``) and what became of its earlier answers about this exception
    (``findings``: executed and failed, or rejected by the model world).

    ``belief``, ``dist`` and ``checker`` are for planners that search: the current belief, the
    travel distance between places, and a function running an action sequence in the robot's
    model world of that belief (``executor.model``; ``None`` when the episode has none) — never
    the true world."""

    holding: str | None
    parking: str
    robot_place: str
    known: tuple[KnownNode, ...] = ()
    depth: int = 0
    history: tuple[str, ...] = ()
    findings: tuple[str, ...] = ()
    belief: Any = None
    dist: Callable[[str, str], float] | None = None
    checker: Callable[[Sequence[Action]], TrialResult] | None = None


@dataclass(frozen=True)
class RepairProposal:
    """A corrective action list (only grammar-valid actions over existing ids), with the raw text
    and a classified ``failure`` when nothing usable came back."""

    actions: tuple[Action, ...]
    raw: str = ""
    failure: str | None = None


Checker = Callable[[Sequence[Action]], TrialResult]

#: builds the robot's model world of a belief and returns its trial function (``executor.model``):
#: the only world a planner may try actions in
ModelWorld = Callable[[Any], Checker]


class LocationPredictor(Protocol):
    """Answers the two belief-estimation prompts of paper §IV-A."""

    def predict_room(self, category: str, rooms: Sequence[PlaceOption],
                     excluded: frozenset[str]) -> Prediction:
        """Return the predicted room (one of ``rooms`` not in ``excluded``) for ``category``."""
        ...

    def predict_receptacle(self, category: str, room: PlaceOption, receptacles: Sequence[PlaceOption],
                           excluded: frozenset[str]) -> Prediction:
        """Return the predicted receptacle in ``room`` (not in ``excluded``) for ``category``."""
        ...


class RepairPlanner(Protocol):
    """The local planner's model: maps a motion exception to corrective actions (paper Fig. 5)."""

    def repair(self, exception: MotionException, context: RepairContext) -> RepairProposal:
        """Return the proposed corrective actions for ``exception``."""
        ...


class Environment(Protocol):
    """What a planner drives: the executor's true world."""

    @property
    def robot_place(self) -> str:
        """Return the robot's current place (room or receptacle id)."""
        ...

    @property
    def holding(self) -> str | None:
        """Return the id of the object in the hand, if any."""
        ...

    def observe(self) -> Observation:
        """Return what the robot sees from where it stands, without acting."""
        ...

    def step(self, action: Action) -> StepResult:
        """Check ``action`` against geometry; run it if feasible; return the outcome."""
        ...

    def parking_place(self, room: str) -> str:
        """Return the parking node id of ``room`` (a place anything can be set down)."""
        ...


class GoalCheck(Protocol):
    """The referee's capability: does the goal hold in the true world? The episode runner asks it
    once, to score an episode (``methods.base.judge``); planners are not given it and decide when
    they are done from their own belief."""

    def goal_reached(self, task: Task) -> bool:
        """Return whether every goal relation of ``task`` holds in the true world."""
        ...


@dataclass
class Usage:
    """Counters a predictor/repairer accumulates over an episode (LLM calls, tokens, cost).

    ``calls`` counts answered calls, ``cached_calls`` those of them the response cache served
    (not billed now; their tokens and cost are those of the call that produced them, kept in
    ``cached_cost_usd`` too); ``rejected`` keeps the raw text of repair and next-action answers
    that could not be used, as ``{"purpose", "failure", "raw"}``."""

    calls: int = 0
    tokens_in: int = 0
    tokens_out: int = 0
    cost_usd: float = 0.0
    failures: list[str] = field(default_factory=list)
    cached_calls: int = 0
    cached_cost_usd: float = 0.0
    rejected: list[dict] = field(default_factory=list)
