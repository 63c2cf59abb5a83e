"""Exploration + PoG (paper §V): explore the whole house first (shortest room tour, every container
opened, object-level ones included; ``method.tour=until_found``: until every task category is
known, as the authors' release, docs/protocol-variants.md), then plan on what was observed by
edit operations and ordering search, handling exceptions by the rule set (DESIGN.md §8).

An infeasible task ends as early as the robot can know: a furniture category the house lacks
before any step (the initial graph shows it), a small object after the tour found none it could
pick up — ``object_not_found`` naming them either way.
"""

from __future__ import annotations

from collections.abc import Collection
from dataclasses import replace

from epog_cli.methods.base import EpisodeContext
from epog_cli.methods.common import epog_config
from epog_cli.methods.exploration import explore_house
from epog_cli.planning.belief import (Belief, absent_furniture, can_serve, goal_parent_category, initial_belief,
                                      update_belief)
from epog_cli.planning.loop import EpisodeOutcome, infeasible_outcome, run_epog
from epog_cli.planning.rules import RuleRepairer
from epog_cli.scene.assets import furniture_types
from epog_cli.scene.model import Scene
from epog_cli.scene.tasks import Task, start_room


def explored_knowledge(ctx: EpisodeContext, tour: str = "full"):
    """Explore the house through ``ctx.env``; return (what the robot now knows, the steps taken).

    ``tour`` (``method.tour``, docs/protocol-variants.md): ``full`` tours every room;
    ``until_found`` stops after the first room at which every task category has a usable node
    (:func:`unfound_categories`) and closes what it opened, as the authors' release's EFS.
    """
    b = initial_belief(ctx.knowledge, ctx.task, ctx.env.robot_place)
    b = update_belief(b, ctx.env.observe(), ctx.task).belief
    folded = 0

    def fold(steps) -> Belief:
        nonlocal b, folded
        for s in steps[folded:]:
            b = update_belief(b, s.observation, ctx.task).belief
        folded = len(steps)
        return b

    found = (lambda steps: not unfound_categories(fold(steps).scene, ctx.task)) if tour == "until_found" else None
    steps = explore_house(ctx.env, ctx.knowledge, start_room(ctx.knowledge, ctx.task), ctx.dist,
                          close=tour == "until_found", done=found)
    return fold(steps).scene, steps


def unfound_categories(known: Scene, task: Task, unusable: Collection[str] = ()) -> tuple[str, ...]:
    """Return the task categories with no usable node in ``known`` (task order): none at all, or,
    for a category that must be moved, none that can be picked up or already sits on its goal
    parent's category; nodes in ``unusable`` (found out of the arm's reach) never count."""
    b = Belief(scene=known, robot_place="")
    movable = set(task.movable())
    return tuple(c for c in task.categories()
                 if not any(n.id not in unusable and can_serve(b, n, c in movable, goal_parent_category(task, c))
                            for n in known.by_category(c)))


def explore_checked(ctx: EpisodeContext, tour: str = "full"):
    """Explore the house (:func:`explored_knowledge` with ``tour``); return (what the robot now
    knows, the steps taken, and — when the tour covered the house (every Open succeeded) and left
    a goal category with no usable node (:func:`unfound_categories`) — the ``object_not_found``
    outcome naming them, with the tour's steps; else None)."""
    knowledge, steps = explored_knowledge(ctx, tour)
    missing = unfound_categories(knowledge, ctx.task)
    if missing and tour_covered(steps):
        return knowledge, steps, with_prefix(infeasible_outcome(missing), steps)
    return knowledge, steps, None


def tour_covered(steps) -> bool:
    """Return whether an exploration tour's ``steps`` covered the house: every Open succeeded."""
    return all(s.ok for s in steps if s.action.kind == "Open")


def with_prefix(out: EpisodeOutcome, steps) -> EpisodeOutcome:
    """Return ``out`` with the exploration ``steps`` prepended to its actions and counters."""
    done = tuple(str(s.action) for s in steps if s.ok)
    return replace(out, actions=done + out.actions, steps=out.steps + len(steps),
                   travel_m=out.travel_m + sum(s.travel_m for s in steps))


class ExplorePogMethod:
    """``method=explore_pog``."""

    needs_generative_model = False
    needs_true_scene = False

    def run(self, ctx: EpisodeContext) -> EpisodeOutcome:
        """Return the outcome: the exploration steps followed by the PoG episode (or the
        infeasibility the initial graph or the tour showed)."""
        furniture = furniture_types()
        absent = absent_furniture(ctx.knowledge, ctx.task, furniture)
        if absent:
            return infeasible_outcome(absent)
        knowledge, steps, infeasible = explore_checked(ctx, str(ctx.method_cfg["tour"]))
        if infeasible is not None:
            return infeasible
        out = run_epog(ctx.env, knowledge, ctx.task, ctx.predictor, RuleRepairer(), ctx.dist,
                       epog_config(ctx.method_cfg), furniture=furniture)
        return with_prefix(out, steps)
