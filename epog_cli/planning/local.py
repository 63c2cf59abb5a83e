"""The local planner (paper §IV-B, Alg. 1 ``LocalPlanner``): on a motion exception ask the repair
planner for corrective actions, execute them, recurse on new exceptions up to a depth limit.

It drives the episode through a :class:`Driver` (the global loop's episode state), so it can be
tested with any environment. Returns ``None`` when the exception was resolved, else a failure
reason from the record vocabulary (``unresolved_exception``, ``llm_error``; the repair budget
ends the episode with ``repair_budget`` through ``Driver.count_repair``).
"""

from __future__ import annotations

from typing import Protocol

from epog_cli.planning.belief import Belief, known_nodes
from epog_cli.planning.interfaces import RepairContext, RepairPlanner, RepairProposal
from epog_cli.planning.primitives import Action, MotionException, StepResult


class Driver(Protocol):
    """What the local planner needs from the episode: the belief, a way to act, bookkeeping."""

    belief: Belief
    actions: list[str]

    def execute(self, action: Action) -> StepResult:
        """Run ``action`` in the environment, updating the belief; return the step result."""
        ...

    def parking(self) -> str:
        """Return the parking node of the robot's current room."""
        ...

    def record_exception(self, exc: MotionException) -> int:
        """Record an exception (unresolved); return its index."""
        ...

    def mark_resolved(self, index: int, repaired_by: str | None = None) -> None:
        """Mark recorded exception ``index`` resolved by the planner named ``repaired_by``."""
        ...

    def count_repair(self) -> None:
        """Count one repair request (raises when the episode's repair budget is spent)."""
        ...

    def check_room(self, exc: MotionException, index: int) -> None:
        """Raise (ending the repair) when ``exc`` (recorded as exception ``index``) could only be
        repaired by undoing a goal the robot achieved (a goal parent with no room left); return
        None otherwise."""
        ...


# proposal failures meaning the model call itself failed (the LLM layer's ``call_failed``)
CALL_FAILURES = ("call_failed", "llm_error")


def classify_failure(proposal: RepairProposal) -> str:
    """Return the episode failure reason for an unusable proposal: ``llm_error`` when the model
    call itself failed (a failure starting with one of :data:`CALL_FAILURES`), else
    ``unresolved_exception`` (unparseable, ungroundable or empty answers)."""
    f = proposal.failure or ""
    return "llm_error" if f.startswith(CALL_FAILURES) else "unresolved_exception"


def repair_context(driver: Driver, depth: int) -> RepairContext:
    """Return what the repair planner is told: hand, parking place, robot place, known nodes."""
    b = driver.belief
    return RepairContext(holding=b.holding, parking=driver.parking(), robot_place=b.robot_place,
                         known=known_nodes(b), depth=depth, history=tuple(driver.actions[-12:]),
                         belief=b, dist=getattr(driver, "dist", None), checker=getattr(driver, "trial", None))


def planner_name(repairer: RepairPlanner) -> str:
    """Return the name a record gives the planner that made a repair (``llm``, ``search``, ``rules``)."""
    return str(getattr(repairer, "name", type(repairer).__name__))


def resolve(driver: Driver, exc: MotionException, repairer: RepairPlanner, max_depth: int,
            depth: int = 0) -> str | None:
    """Resolve ``exc`` by corrective actions; return ``None`` if resolved, else the failure reason."""
    index = driver.record_exception(exc)
    driver.check_room(exc, index)
    if depth >= max_depth:
        return "unresolved_exception"
    driver.count_repair()
    proposal = repairer.repair(exc, repair_context(driver, depth))
    note = getattr(driver, "note_repair", None)
    if callable(note):
        note(index, planner_name(repairer), proposal)
    if proposal.failure is not None or not proposal.actions:
        return classify_failure(proposal)
    for action in proposal.actions:
        result = driver.execute(action)
        if result.exception is not None:
            why = resolve(driver, result.exception, repairer, max_depth, depth + 1)
            if why is not None:
                return why
        elif result.error is not None:
            return "unresolved_exception"
    driver.mark_resolved(index, planner_name(repairer))
    return None
