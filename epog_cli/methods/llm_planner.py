"""The LLM-only baselines (paper §V): the model alone plans the next actions from the scene as text
and the feedback of earlier attempts, with at most ``max_failed_attempts`` (20 in the paper) failed
attempts. ``explore_llm`` first explores the whole house (room tour, every container opened).

Only grammar-valid actions over node ids the robot knows are ever executed (the LLM layer's strict
parser); everything else counts as a failed attempt with the reason fed back.

Infeasible tasks end with the true reason, as for EPoG (``planning.loop``): a furniture category
the initial graph lacks fails ``object_not_found`` before any step (both baselines); for
``explore_llm`` a goal category the tour covered the house without finding fails before the model
is asked (``explore_pog.explore_checked``); for ``llm`` an episode that ends on a limit after the
robot searched every room without seeing a usable instance of a goal category fails
``object_not_found`` naming it (the model decides where to look; a limit is only its fault while
some room is left unsearched). An instance the executor found out of the arm's reach from every
side (``primitives.is_out_of_reach``) is not usable.
"""

from __future__ import annotations

import time
from collections.abc import Collection
from dataclasses import dataclass, field

from epog_cli.methods.base import EpisodeContext
from epog_cli.methods.common import epog_config
from epog_cli.methods.explore_pog import explore_checked, tour_covered, unfound_categories, with_prefix
from epog_cli.planning.belief import (Belief, absent_furniture, house_searched, initial_belief, known_nodes,
                                      update_belief)
from epog_cli.planning.loop import EpisodeOutcome, EpisodeState, infeasible_outcome
from epog_cli.planning.primitives import Action, StepResult, is_out_of_reach
from epog_cli.scene.assets import furniture_types
from epog_cli.scene.tasks import goal_satisfied

FEEDBACK_LINES = 6


@dataclass
class _Attempts:
    """The LLM planner's own bookkeeping beside the episode's tally (``planning.loop.EpisodeState``,
    shared with EPoG): the feedback for the next prompt, the failed attempts, the model's time."""

    feedback: list[str] = field(default_factory=list)
    failed: int = 0
    llm_time: float = 0.0
    out_of_reach: set[str] = field(default_factory=set)

    def record(self, st: EpisodeState, action: Action, res: StepResult) -> bool:
        """Fold the planner's view of one executed step in (``st`` has already counted it: steps,
        travel, actions, belief); return whether it succeeded."""
        if res.ok:
            for i, e in enumerate(st.exceptions):
                if e["action"] == str(action):
                    st.mark_resolved(i)
            return True
        self.failed += 1
        if res.exception is not None:
            st.record_exception(res.exception)
            self.feedback.append(f"{action} failed: {res.exception.sentence()}.")
        else:
            self.feedback.append(f"{action} is not possible: {res.error}")
            if is_out_of_reach(res.error):
                self.out_of_reach.add(action.obj if action.kind == "Pick" else str(action.target))
        return False


def goal_triples(ctx: EpisodeContext) -> tuple[tuple[str, str, str], ...]:
    """Return the task's goal relations as (child category, relation, parent category)."""
    return tuple((g.child, g.relation, g.parent) for g in ctx.task.goals)


def believed_done(belief: Belief, task) -> bool:
    """Return whether the goal holds in what the robot believes (its observations and its own
    successful actions): the LLM planners stop here, without asking the true world."""
    return goal_satisfied(belief.scene, task)


def play_llm(ctx: EpisodeContext, knowledge, covered: bool = False) -> EpisodeOutcome:
    """Let the model plan from ``knowledge`` until the goal holds or the budgets run out; return
    the outcome (``covered``: an exploration tour already searched the whole house). A call that
    gets no answer raises LLMCallError (the episode's ``llm_error``); the usage of the calls made
    so far still counts."""
    from epog_cli.llm.predictor import make_action_planner

    planner = make_action_planner(ctx.llm_settings)
    try:
        return _plan_with(ctx, knowledge, planner, covered)
    finally:
        _merge_usage(ctx, planner.usage)


def _plan_with(ctx: EpisodeContext, knowledge, planner, covered: bool = False) -> EpisodeOutcome:
    """Return the outcome of asking ``planner`` for actions until the robot believes the goal
    holds or a budget runs out."""
    from epog_cli.llm.prompts import NextActionContext

    cfg = epog_config(ctx.method_cfg)
    max_failed = int(ctx.method_cfg["max_failed_attempts"])
    b = initial_belief(knowledge, ctx.task, ctx.env.robot_place)
    st = EpisodeState(ctx.env, ctx.task, cfg, update_belief(b, ctx.env.observe(), ctx.task).belief)
    at = _Attempts()
    reason = None
    while not believed_done(st.belief, ctx.task):
        if at.failed >= max_failed:
            reason = "attempt_limit"
            break
        if st.steps >= cfg.max_steps:
            reason = "step_limit"
            break
        t0 = time.perf_counter()
        prop = planner.next_actions(NextActionContext(
            goal=goal_triples(ctx), known=known_nodes(st.belief), robot_place=ctx.env.robot_place,
            holding=ctx.env.holding, feedback=tuple(at.feedback[-FEEDBACK_LINES:])))
        at.llm_time += time.perf_counter() - t0
        if not prop.actions:
            at.failed += 1
            at.feedback.append(f"Your last answer could not be used ({prop.failure or 'no actions'}); "
                               "answer with one list of actions over the given ids.")
            continue
        for a in prop.actions:
            if not at.record(st, a, st.execute(a)) or st.steps >= cfg.max_steps:
                break
            if believed_done(st.belief, ctx.task):
                break
    reason, missing = _limit_or_not_found(st.belief, ctx.task, reason, at.out_of_reach, covered)
    return EpisodeOutcome(failure_reason=reason, actions=tuple(st.actions), exceptions=tuple(st.exceptions),
                          replans=0, predictions=(), planner_time_s=at.llm_time, travel_m=st.travel,
                          explored_nodes=len(st.belief.observed), steps=st.steps, repairs=0, invalid=tuple(st.errors),
                          missing_categories=missing)


def _limit_or_not_found(belief: Belief, task, reason: str | None, out_of_reach: Collection[str] = (),
                        covered: bool = False) -> tuple[str | None, tuple[str, ...]]:
    """Return (the episode's failure reason, the missing categories): a limit reached after every
    room was searched (in the episode, or by the tour before it: ``covered``) while a goal
    category has no usable node (nodes ``out_of_reach`` are not) is ``object_not_found`` naming
    those categories; any other ending stays as it is."""
    if reason not in ("attempt_limit", "step_limit") or not (covered or house_searched(belief)):
        return reason, ()
    missing = unfound_categories(belief.scene, task, out_of_reach)
    return ("object_not_found", missing) if missing else (reason, ())


def _merge_usage(ctx: EpisodeContext, usage) -> None:
    if usage is ctx.usage:
        return
    ctx.usage.calls += usage.calls
    ctx.usage.tokens_in += usage.tokens_in
    ctx.usage.tokens_out += usage.tokens_out
    ctx.usage.cost_usd += usage.cost_usd
    ctx.usage.failures.extend(usage.failures)
    ctx.usage.cached_calls += usage.cached_calls
    ctx.usage.cached_cost_usd += usage.cached_cost_usd
    ctx.usage.rejected.extend(usage.rejected)


class LLMPlannerMethod:
    """``method=llm``: the LLM alone, from rooms and receptacles only."""

    needs_generative_model = True
    needs_true_scene = False

    def run(self, ctx: EpisodeContext) -> EpisodeOutcome:
        """Return the outcome of an LLM-planned episode (``object_not_found`` before any step
        when the initial graph lacks a furniture category the task needs)."""
        absent = absent_furniture(ctx.knowledge, ctx.task, furniture_types())
        if absent:
            return infeasible_outcome(absent)
        return play_llm(ctx, ctx.knowledge)


class ExploreLLMPlannerMethod:
    """``method=explore_llm``: full exploration, then the LLM plans on the observed house."""

    needs_generative_model = True
    needs_true_scene = False

    def run(self, ctx: EpisodeContext) -> EpisodeOutcome:
        """Return the outcome: the exploration steps followed by the LLM-planned episode (or
        the infeasibility the initial graph or the tour showed, before the model is asked)."""
        absent = absent_furniture(ctx.knowledge, ctx.task, furniture_types())
        if absent:
            return infeasible_outcome(absent)
        knowledge, steps, infeasible = explore_checked(ctx)
        if infeasible is not None:
            return infeasible
        return with_prefix(play_llm(ctx, knowledge, tour_covered(steps)), steps)
