"""The local planner (paper §IV-B, Alg. 1 ``LocalPlanner``): on a motion exception ask the repair
planner for corrective actions, execute them in the true world, recurse on new exceptions up to a
depth limit.

Per exception the repair planner is asked at most ``asks`` times (``method.repair_asks``), each ask
counted against the episode's repair budget (``Driver.count_repair``):

* an answer is **executed as given** (the paper's LLMPlanner: a robot cannot try an action and take it
  back). A new exception raised by one of its actions is resolved recursively (the paper's
  recursion), one level deeper; the same exception again, or an invalid action, makes the attempt a
  failure, whose sentence is the next ask's feedback (``RepairContext.findings``);
* a planner that says ``check_first`` (``method.repair=llm_checked``) has each answer tried in the
  robot's *model world* first (``Driver.trial``: built from its belief, never the true world); an
  answer the model rejects is not executed, and the finding is the next ask's feedback;
* an answer that cannot be used (unparseable, ungroundable, empty) is asked again with that feedback
  when the planner ``takes_feedback`` (a model answers differently when told); a planner that does
  not (the search, the rules) would give the same answer, so the exception stays unresolved.

Each exception's record counts ``asks``, ``attempts`` (answers executed), ``failed_attempts`` and
``model_rejections``, and keeps the ``feedback`` sentences. ``resolve`` returns ``None`` when the
exception was resolved, else a failure reason from the record vocabulary (``unresolved_exception``,
``llm_error``; the repair budget ends the episode with ``repair_budget`` through
``Driver.count_repair``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Protocol, Sequence

from epog_cli.planning.belief import Belief, known_nodes
from epog_cli.planning.interfaces import RepairContext, RepairPlanner, RepairProposal, TrialResult
from epog_cli.planning.primitives import Action, MotionException, StepResult

MAX_FEEDBACK = 500  # characters of one feedback sentence kept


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

    def record_exception(self, exc: MotionException, during: int | None = None) -> int:
        """Record an exception (unresolved; ``during``: the exception whose repair raised it); return
        its index."""
        ...

    def mark_resolved(self, index: int, repaired_by: str | None = None) -> None:
        """Mark recorded exception ``index`` resolved by the planner named ``repaired_by``."""
        ...

    def note_repair(self, index: int, planner: str, proposal: RepairProposal) -> None:
        """Note one ask of ``planner`` about exception ``index`` and its answer."""
        ...

    def note_attempt(self, index: int, failed: str | None = None, rejected: bool = False) -> None:
        """Note an answer about exception ``index``: executed (``failed``: why it did not clear it),
        or rejected by the model world before execution (``rejected``, ``failed`` the finding)."""
        ...

    def model_checker(self) -> Callable[[Sequence[Action]], TrialResult] | None:
        """Return a function trying a sequence in the model world of the current belief (None: no
        model world)."""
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


def repair_context(driver: Driver, depth: int, findings: Sequence[str] = ()) -> RepairContext:
    """Return what the repair planner is told: hand, parking place, robot place, known nodes, the
    feedback of earlier asks about this exception, and the model world of the current belief."""
    b = driver.belief
    return RepairContext(holding=b.holding, parking=driver.parking(), robot_place=b.robot_place,
                         known=known_nodes(b), depth=depth, history=tuple(driver.actions[-12:]),
                         findings=tuple(findings), belief=b, dist=getattr(driver, "dist", None),
                         checker=driver.model_checker())


def planner_name(repairer: RepairPlanner) -> str:
    """Return the name a record gives the planner that made a repair (``llm``, ``search``, ``rules``)."""
    return str(getattr(repairer, "name", type(repairer).__name__))


def _text(actions: Sequence[Action]) -> str:
    return f"[{', '.join(map(str, actions))}]"


@dataclass(frozen=True)
class _Failed:
    """An executed answer that did not clear the exception: why (a sentence for the next ask), or
    the failure reason that ends the repair (a nested exception no planner resolved)."""

    finding: str = ""
    reason: str | None = None


def resolve(driver: Driver, exc: MotionException, repairer: RepairPlanner, max_depth: int,
            depth: int = 0, asks: int = 1, during: int | None = None) -> str | None:
    """Resolve ``exc`` by corrective actions (see the module doc); return ``None`` if resolved, else
    the failure reason. ``during``: the recorded exception whose repair raised ``exc``."""
    index = driver.record_exception(exc, during)
    driver.check_room(exc, index)
    if depth >= max_depth:
        return "unresolved_exception"
    name = planner_name(repairer)
    feedback: list[str] = []
    for _ in range(max(1, asks)):
        driver.count_repair()
        proposal = repairer.repair(exc, repair_context(driver, depth, feedback))
        driver.note_repair(index, name, proposal)
        if proposal.failure is not None or not proposal.actions:
            why = classify_failure(proposal)
            if why == "llm_error" or not getattr(repairer, "takes_feedback", False):
                return why
            feedback.append(f"your answer could not be used ({proposal.failure or 'no actions'})"[:MAX_FEEDBACK])
            continue
        if getattr(repairer, "check_first", False):
            check = driver.model_checker()
            trial = check(proposal.actions) if check is not None else None
            if trial is not None and not trial.ok:
                finding = f"{_text(proposal.actions)} was tried in your model of the world: {trial.finding}"
                driver.note_attempt(index, finding[:MAX_FEEDBACK], rejected=True)
                feedback.append(finding[:MAX_FEEDBACK])
                continue
        failed = _execute(driver, exc, index, proposal.actions, repairer, max_depth, depth, asks)
        driver.note_attempt(index, None if failed is None else (failed.finding or failed.reason))
        if failed is None:
            driver.mark_resolved(index, name)
            return None
        if failed.reason is not None:
            return failed.reason
        feedback.append(failed.finding[:MAX_FEEDBACK])
    return "unresolved_exception"


def _execute(driver: Driver, exc: MotionException, index: int, actions: Sequence[Action],
             repairer: RepairPlanner, max_depth: int, depth: int, asks: int) -> _Failed | None:
    """Execute ``actions`` in turn in the true world; return None when every one ran (its new
    exceptions resolved one level deeper), else how the attempt failed."""
    for k, action in enumerate(actions):
        result = driver.execute(action)
        if result.exception is not None:
            new = result.exception
            if (new.type, new.action, new.objects) == (exc.type, exc.action, exc.objects):
                return _Failed(f"{_text(actions)} was executed: step {k + 1}, {action}, raised the same "
                               f"exception again: {new.sentence()}")
            why = resolve(driver, new, repairer, max_depth, depth + 1, asks, during=index)
            if why is not None:
                return _Failed(reason=why)
        elif result.error is not None:
            return _Failed(f"{_text(actions)} was executed: step {k + 1}, {action}, is not possible: {result.error}")
    return None
