"""Oracle: the true scene is known from the start (every object and its place), the order is
optimal, exceptions are handled by the rule set. Closed containers (object-level ones too: a Box
on a counter) still have to be opened to act inside them.

The oracle knows whether the task can succeed: when a task category has no usable instance in the
true scene (none at all; for a goal child, none that can be picked up; none whose place can be
walked to, or that the arm reaches from no side of it: the executor's reach test, ``ctx.reach``;
for a goal parent, none with room for its goal children together: ``scene.feasibility.has_room``)
it fails ``object_not_found`` naming them, before any step.

With several instances of a goal category (two Plates, three CounterTops) the oracle also
chooses *which* ones to use: every combination of usable goal-object instances (up to
:data:`MAX_BINDINGS`, nearest first) is planned and the cheapest is executed.

What its travel distance is: the least walk of an exception-free plan over those bindings, plus
the walks its rule-based repairs add when an exception fires. Repairs are reactive (it does not
foresee where an obstacle blocks), so its TD is a full-knowledge reference, not a strict lower
bound: on the offline paper set (seed 0) it walked more than EPoG in 4 of 46 paired scenes, by at
most 3.5 m, each time because its order met an exception EPoG's did not, or the repair's walk to a
parking place was longer.
"""

from __future__ import annotations

import itertools
import math
from typing import Callable, Optional

from epog_cli.methods.base import EpisodeContext
from epog_cli.methods.common import epog_config
from epog_cli.planning.belief import goal_object_categories, goal_parent_category, initial_belief
from epog_cli.planning.edits import UnboundGoal, bind_goal
from epog_cli.planning.loop import EpisodeOutcome, infeasible_outcome, run_epog
from epog_cli.planning.rules import RuleRepairer
from epog_cli.planning.search import plan_order
from epog_cli.scene.feasibility import has_room
from epog_cli.scene.model import Node, Scene
from epog_cli.scene.navigation import place_of
from epog_cli.scene.tasks import Task

MAX_BINDINGS = 64
Reach = Optional[Callable[[str], bool]]  # the executor's reach test on a node id (None: not judged)


def usable(scene: Scene, node: Node, task: Task, here: str, dist, reach: Reach = None) -> bool:
    """Return whether ``node`` can serve its goal category for a robot at ``here``: when the
    category must be moved, pickupable or already on a node of its goal parent category; when it
    is a goal parent, with room for its goal children together; within the arm's reach from its
    place (``reach(node_id)``, when given); and at a place a finite walk away."""
    if node.category in task.movable() and not node.pickupable:
        p = scene.parent(node.id)
        if p is None or scene.node(p).category != goal_parent_category(task, node.category):
            return False
    if not has_room(scene, task, node):
        return False
    if reach is not None and node.box is not None and not reach(node.id):
        return False
    there = place_of(scene, node.id)
    return there == here or math.isfinite(float(dist(here, there)))


def missing_categories(scene: Scene, task: Task, here: str, dist, reach: Reach = None) -> tuple[str, ...]:
    """Return the task categories with no usable instance in the true ``scene`` (task order)."""
    return tuple(c for c in task.categories()
                 if not any(usable(scene, n, task, here, dist, reach) for n in scene.by_category(c)))


def candidate_bindings(scene: Scene, task: Task, here: str, dist, reach: Reach = None) -> list[dict[str, str]]:
    """Return up to MAX_BINDINGS {category: node id} assignments of distinct usable goal-object
    nodes, candidates of each category taken nearest to ``here`` first."""
    cats = goal_object_categories(scene, task)
    pools = []
    for c in cats:
        ids = [n.id for n in scene.by_category(c)
               if n.kind == "object" and usable(scene, n, task, here, dist, reach)]
        pools.append(sorted(ids, key=lambda i: (dist(here, place_of(scene, i)), i)))
    out = []
    for combo in itertools.product(*pools):
        if len(set(combo)) == len(combo):
            out.append(dict(zip(cats, combo)))
            if len(out) >= MAX_BINDINGS:
                break
    return out


def cheapest_binding(scene: Scene, task: Task, here: str, dist, cfg, reach: Reach = None) -> dict[str, str] | None:
    """Return the candidate binding whose optimal plan walks least (``None`` if none plans)."""
    best, best_cost = None, math.inf
    for binding in candidate_bindings(scene, task, here, dist, reach):
        b = initial_belief(scene, task, here, binding)
        try:
            goal = bind_goal(b, task, dist)
        except UnboundGoal:
            continue
        res = plan_order(b, goal, dist, cfg.search, cfg.close_after, cfg.max_expansions)
        if res is not None and res.cost < best_cost:
            best, best_cost = binding, res.cost
    return best


class OracleMethod:
    """``method=oracle``."""

    needs_generative_model = False
    needs_true_scene = True

    def run(self, ctx: EpisodeContext) -> EpisodeOutcome:
        """Return the outcome of an episode planned on the true scene graph (or, for a task the
        true scene cannot satisfy, ``object_not_found`` before any step)."""
        cfg = epog_config(ctx.method_cfg)
        knowledge = ctx.true_scene.copy()
        here = ctx.env.robot_place
        missing = missing_categories(knowledge, ctx.task, here, ctx.dist, ctx.reach)
        if missing:
            return infeasible_outcome(missing)
        binding = cheapest_binding(knowledge, ctx.task, here, ctx.dist, cfg, ctx.reach)
        return run_epog(ctx.env, knowledge, ctx.task, ctx.predictor, RuleRepairer(), ctx.dist, cfg, binding)
