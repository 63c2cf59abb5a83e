"""EPoG (paper Algorithms 1 and 2; DESIGN.md §6): the robot starts knowing rooms and receptacles,
estimates where the goal objects are, plans by edit operations and ordering search, explores while
it executes, and hands motion exceptions to the local planner (the LLM, or the rule set offline).
A furniture category the house lacks ends the episode at once (``object_not_found``)."""

from __future__ import annotations

from epog_cli.methods.base import EpisodeContext
from epog_cli.methods.common import epog_config
from epog_cli.planning.loop import EpisodeOutcome, run_epog
from epog_cli.scene.assets import furniture_types


class EpogMethod:
    """``method=epog`` (``search=exact``) and ``method=epog_dfs`` (the paper's DFS branch and bound)."""

    needs_generative_model = False
    model_checked_repairs = True  # the planning loop gives the local planner its belief and a model world
    needs_true_scene = False

    def run(self, ctx: EpisodeContext) -> EpisodeOutcome:
        """Return the outcome of one EPoG episode."""
        return run_epog(ctx.env, ctx.knowledge, ctx.task, ctx.predictor, ctx.repairer, ctx.dist,
                        epog_config(ctx.method_cfg), furniture=furniture_types(), model=ctx.model)
