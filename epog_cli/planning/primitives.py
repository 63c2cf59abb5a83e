"""The vocabulary shared by planners, executor and LLM parsing: actions, motion exceptions,
observations. Pure data, no I/O.

Actions print the paper's way: ``Walk(Kitchen|1)``, ``Pick(Apple|2|3, CounterTop|2|0)``,
``Place(Apple|2|3, Plate|2|4)``, ``Open(Fridge|2|1)``, ``Close(Fridge|2|1)``.
For Pick, ``target`` is the node picked *from*; for Place, the node placed *on or in*; for Walk,
the place walked to (a room or receptacle id).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Literal

from epog_cli.scene.model import Box
from epog_cli.vocabulary import ExceptionType

ActionKind = Literal["Walk", "Pick", "Place", "Open", "Close"]
ACTION_KINDS: tuple[str, ...] = ("Walk", "Pick", "Place", "Open", "Close")

_ID = r"[A-Za-z0-9][A-Za-z0-9_|.\-]{0,79}"
_ACTION_RE = re.compile(rf"^(Walk|Pick|Place|Open|Close)\(\s*({_ID})\s*(?:,\s*({_ID})\s*)?\)$")


@dataclass(frozen=True, order=True)
class Action:
    """One robot action. ``obj`` is the acted-on node; ``target`` as the module doc says."""

    kind: ActionKind
    obj: str
    target: str | None = None

    def __post_init__(self) -> None:
        if self.kind not in ACTION_KINDS:
            raise ValueError(f"unknown action kind {self.kind!r}")
        two = self.kind in ("Pick", "Place")
        if two != (self.target is not None):
            raise ValueError(f"{self.kind} takes {'two arguments' if two else 'one argument'}")

    def __str__(self) -> str:
        return f"{self.kind}({self.obj}, {self.target})" if self.target else f"{self.kind}({self.obj})"


def parse_action(text: str) -> Action:
    """Return the Action written in ``text`` (``Pick(a, b)`` etc.); ValueError if it is not one."""
    m = _ACTION_RE.match(text.strip())
    if not m:
        raise ValueError(f"not an action: {text[:80]!r}")
    kind, a, b = m.groups()
    return Action(kind, a, b)  # type: ignore[arg-type]


@dataclass(frozen=True)
class MotionException:
    """A motion-planning exception raised by the executor before an action runs (paper Fig. 4).

    ``objects`` are the nodes involved: for ``collision``/``blocked``/``unstable`` the first is the
    offending obstacle; for ``inaccessible`` it is the closed container.
    """

    type: ExceptionType
    action: Action
    objects: tuple[str, ...] = ()

    def sentence(self) -> str:
        """Return the paper's sentence form, e.g. "Placing a on b fails because a collides with c"."""
        a = self.action
        verb = {"Pick": f"Picking {a.obj} from {a.target}", "Place": f"Placing {a.obj} on {a.target}",
                "Open": f"Opening {a.obj}", "Close": f"Closing {a.obj}", "Walk": f"Walking to {a.obj}"}[a.kind]
        o = self.objects[0] if self.objects else "an unknown object"
        why = {
            "inaccessible": f"{o} is closed",
            "blocked": f"{o} blocks the way to {a.obj if a.kind != 'Place' else a.target}",
            "collision": f"{a.obj} collides with {o}",
            "unstable": f"lifting {a.obj} would make {o} fall",
        }[self.type]
        return f"{verb} fails because {why}"

    def to_dict(self) -> dict:
        """Return a JSON-ready dict: type, action (string), objects, message."""
        return {"type": self.type, "action": str(self.action), "objects": list(self.objects),
                "message": self.sentence()}


@dataclass(frozen=True)
class SeenNode:
    """What the robot saw of one node: its parent, the relation and (for containers) open state;
    ``pickupable`` and ``container`` say what the object is (``None``: not reported); ``box`` its
    pose and size as seen (``None``: not reported) — what the robot's model world is built from."""

    id: str
    category: str
    parent: str
    relation: Literal["on", "in"]
    open: bool | None = None
    pickupable: bool | None = None
    container: bool | None = None
    box: "Box | None" = None


@dataclass(frozen=True)
class Observation:
    """What the robot perceives after an action: the robot's place and the nodes it sees now.

    ``seen`` lists every node visible from the current place (room contents outside closed
    containers, plus contents of containers just opened). ``searched`` lists places that are now
    fully known (a room entered; a container opened), so a predicted object absent from them is
    known not to be there.
    """

    place: str
    room: str
    seen: tuple[SeenNode, ...] = ()
    searched: tuple[str, ...] = ()
    holding: str | None = None


@dataclass
class StepResult:
    """The outcome of one executor step.

    ``exception`` is a motion exception raised from geometry (the action did not run);
    ``error`` is a reason the action is not valid at all (precondition failed: hand full, wrong
    parent, unknown node, a node out of the arm's reach: :func:`out_of_reach_error`...), as a
    short sentence; both ``None`` when the action ran.
    ``travel_m`` is the distance walked by this step (including an implicit walk to the action's
    place).
    """

    action: Action
    exception: MotionException | None
    observation: Observation
    travel_m: float = 0.0
    error: str | None = None
    info: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        """Return whether the action was executed (no motion exception and no invalid action)."""
        return self.exception is None and self.error is None


#: The executor's words for a Pick's object or a Place's target that the arm reaches from no
#: approach pose of its place (node ids never hold a space, so the phrase cannot come from an id).
_OUT_OF_REACH = " is out of reach from every side of "


def out_of_reach_error(node: str, place: str) -> str:
    """Return the executor's invalid-action sentence for ``node`` out of the arm's reach from
    every approach pose of ``place``."""
    return f"{node}{_OUT_OF_REACH}{place}"


def is_out_of_reach(error: str | None) -> bool:
    """Return whether an invalid action's ``error`` is :func:`out_of_reach_error`'s: its node
    can never be acted on from where the robot can stand (not a planner's mistake)."""
    return error is not None and _OUT_OF_REACH in error
