"""Oracle: the true scene is known from the start (every object and its place), the order is
optimal, exceptions are handled by the rule set. Closed containers still have to be opened to act
inside them. Its travel distance is the lower bound the other methods are measured against.

With several instances of a goal category (two Plates, three CounterTops) the oracle also
chooses *which* ones to use: every combination of goal-object instances (up to
:data:`MAX_BINDINGS`, nearest first) is planned and the cheapest is executed.
"""

from __future__ import annotations

import itertools
import math

from epog_cli.methods.base import EpisodeContext
from epog_cli.methods.common import epog_config
from epog_cli.planning.belief import goal_object_categories, initial_belief
from epog_cli.planning.edits import UnboundGoal, bind_goal
from epog_cli.planning.loop import EpisodeOutcome, run_epog
from epog_cli.planning.rules import RuleRepairer
from epog_cli.planning.search import plan_order
from epog_cli.scene.model import Scene
from epog_cli.scene.navigation import place_of
from epog_cli.scene.tasks import Task

MAX_BINDINGS = 64


def candidate_bindings(scene: Scene, task: Task, here: str, dist) -> list[dict[str, str]]:
    """Return up to MAX_BINDINGS {category: node id} assignments of distinct goal-object nodes,
    candidates of each category taken nearest to ``here`` first."""
    cats = goal_object_categories(scene, task)
    pools = []
    for c in cats:
        ids = [n.id for n in scene.by_category(c) if n.kind == "object"]
        pools.append(sorted(ids, key=lambda i: (dist(here, place_of(scene, i)), i)))
    out = []
    for combo in itertools.product(*pools):
        if len(set(combo)) == len(combo):
            out.append(dict(zip(cats, combo)))
            if len(out) >= MAX_BINDINGS:
                break
    return out


def cheapest_binding(scene: Scene, task: Task, here: str, dist, cfg) -> dict[str, str] | None:
    """Return the candidate binding whose optimal plan walks least (``None`` if none plans)."""
    best, best_cost = None, math.inf
    for binding in candidate_bindings(scene, task, here, dist):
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
        """Return the outcome of an episode planned on the true scene graph."""
        cfg = epog_config(ctx.method_cfg)
        knowledge = ctx.true_scene.copy()
        binding = cheapest_binding(knowledge, ctx.task, ctx.env.robot_place, ctx.dist, cfg)
        return run_epog(ctx.env, knowledge, ctx.task, ctx.predictor, RuleRepairer(), ctx.dist, cfg, binding)
