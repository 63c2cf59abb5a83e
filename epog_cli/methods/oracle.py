"""Oracle: the true scene is known from the start (every object and its place), the order is
optimal, exceptions are handled by the rule set. Closed containers still have to be opened to act
inside them. Its travel distance is the lower bound the other methods are measured against."""

from __future__ import annotations

from epog_cli.methods.base import EpisodeContext
from epog_cli.methods.common import epog_config
from epog_cli.planning.loop import EpisodeOutcome, run_epog
from epog_cli.planning.rules import RuleRepairer


class OracleMethod:
    """``method=oracle``."""

    needs_generative_model = False

    def run(self, ctx: EpisodeContext) -> EpisodeOutcome:
        """Return the outcome of an episode planned on the true scene graph."""
        return run_epog(ctx.env, ctx.true_scene.copy(), ctx.task, ctx.predictor, RuleRepairer(), ctx.dist,
                        epog_config(ctx.method_cfg))
