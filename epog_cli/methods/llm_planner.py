"""The LLM-only baselines (paper §V): the model alone plans the next actions from the scene as text
and the feedback of earlier attempts, with at most ``max_failed_attempts`` (20 in the paper) failed
attempts. ``explore_llm`` first explores the whole house (room tour, every container opened).

Only grammar-valid actions over node ids the robot knows are ever executed (the LLM layer's strict
parser); everything else counts as a failed attempt with the reason fed back.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

from epog_cli.methods.base import EpisodeContext
from epog_cli.methods.explore_pog import explored_knowledge, with_prefix
from epog_cli.planning.belief import Belief, apply_action, initial_belief, known_nodes, update_belief
from epog_cli.planning.loop import EpisodeOutcome
from epog_cli.planning.primitives import Action, StepResult
from epog_cli.scene.tasks import goal_satisfied

FEEDBACK_LINES = 6


@dataclass
class _Attempts:
    """The running tally of one LLM-planned episode."""

    belief: Belief
    actions: list[str] = field(default_factory=list)
    exceptions: list[dict] = field(default_factory=list)
    feedback: list[str] = field(default_factory=list)
    failed: int = 0
    steps: int = 0
    travel: float = 0.0
    llm_time: float = 0.0

    def record(self, action: Action, res: StepResult, ctx: EpisodeContext) -> bool:
        """Fold one executed step in; return whether it succeeded."""
        self.steps += 1
        self.travel += float(res.travel_m)
        if res.ok:
            self.actions.append(str(action))
            self.belief = apply_action(self.belief, action)
            for e in self.exceptions:
                if e["action"] == str(action):
                    e["resolved"] = True
        else:
            self.failed += 1
            if res.exception is not None:
                self.exceptions.append({**res.exception.to_dict(), "resolved": False})
                self.feedback.append(f"{action} failed: {res.exception.sentence()}.")
            else:
                self.feedback.append(f"{action} is not possible: {res.error}")
        self.belief = update_belief(self.belief, res.observation, ctx.task).belief
        return res.ok


def goal_triples(ctx: EpisodeContext) -> tuple[tuple[str, str, str], ...]:
    """Return the task's goal relations as (child category, relation, parent category)."""
    return tuple((g.child, g.relation, g.parent) for g in ctx.task.goals)


def believed_done(belief: Belief, task) -> bool:
    """Return whether the goal holds in what the robot believes (its observations and its own
    successful actions): the LLM planners stop here, without asking the true world."""
    return goal_satisfied(belief.scene, task)


def play_llm(ctx: EpisodeContext, knowledge) -> EpisodeOutcome:
    """Let the model plan from ``knowledge`` until the goal holds or the budgets run out; return
    the outcome."""
    from epog_cli.llm.predictor import make_action_planner
    from epog_cli.llm.prompts import NextActionContext

    planner = make_action_planner(ctx.llm_settings)
    cfg = ctx.method_cfg
    max_failed, max_steps = int(cfg["max_failed_attempts"]), int(cfg["max_steps"])
    b = initial_belief(knowledge, ctx.task, ctx.env.robot_place)
    st = _Attempts(update_belief(b, ctx.env.observe(), ctx.task).belief)
    reason = None
    while not believed_done(st.belief, ctx.task):
        if st.failed >= max_failed:
            reason = "attempt_limit"
            break
        if st.steps >= max_steps:
            reason = "step_limit"
            break
        t0 = time.perf_counter()
        prop = planner.next_actions(NextActionContext(
            goal=goal_triples(ctx), known=known_nodes(st.belief), robot_place=ctx.env.robot_place,
            holding=ctx.env.holding, feedback=tuple(st.feedback[-FEEDBACK_LINES:])))
        st.llm_time += time.perf_counter() - t0
        if not prop.actions:
            st.failed += 1
            st.feedback.append(f"Your last answer could not be used ({prop.failure or 'no actions'}); "
                               "answer with one list of actions over the given ids.")
            continue
        for a in prop.actions:
            if not st.record(a, ctx.env.step(a), ctx) or st.steps >= max_steps:
                break
            if believed_done(st.belief, ctx.task):
                break
    _merge_usage(ctx, planner.usage)
    return EpisodeOutcome(reason, tuple(st.actions),
                          tuple(st.exceptions), 0, (), st.llm_time, st.travel,
                          len(st.belief.observed), st.steps, 0)


def _merge_usage(ctx: EpisodeContext, usage) -> None:
    if usage is ctx.usage:
        return
    ctx.usage.calls += usage.calls
    ctx.usage.tokens_in += usage.tokens_in
    ctx.usage.tokens_out += usage.tokens_out
    ctx.usage.cost_usd += usage.cost_usd
    ctx.usage.failures.extend(usage.failures)


class LLMPlannerMethod:
    """``method=llm``: the LLM alone, from rooms and receptacles only."""

    needs_generative_model = True
    needs_true_scene = False

    def run(self, ctx: EpisodeContext) -> EpisodeOutcome:
        """Return the outcome of an LLM-planned episode."""
        return play_llm(ctx, ctx.knowledge)


class ExploreLLMPlannerMethod:
    """``method=explore_llm``: full exploration, then the LLM plans on the observed house."""

    needs_generative_model = True
    needs_true_scene = False

    def run(self, ctx: EpisodeContext) -> EpisodeOutcome:
        """Return the outcome: the exploration steps followed by the LLM-planned episode."""
        knowledge, steps = explored_knowledge(ctx)
        return with_prefix(play_llm(ctx, knowledge), steps)
