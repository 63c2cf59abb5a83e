"""epog-greedy: an example epog plug-in (docs/plugins.md), ``method=greedy``.

The entry point names :class:`GreedyMethod`; this module stays light (the planner is imported
when an episode runs), so listing plug-ins never pays for it.
"""

from __future__ import annotations

__version__ = "0.1.0"


class GreedyMethod:
    """Greedy nearest-object planning: for each goal relation, take the nearest known object of
    the child category (searching the nearest unsearched room or closed container until one is
    seen) and put it on the nearest node of the parent category. No belief prediction, no
    ordering search; motion exceptions go to the configured repair planner."""

    epog_api = "1.0"
    needs_generative_model = False
    #: Defaults of the ``method`` group for ``method=greedy`` (override: method.params.retries=1).
    config = {"max_steps": 300, "max_repairs": 20, "params": {"retries": 2, "repair_depth": 3}}

    def run(self, ctx):
        """Return the episode's :class:`epog_cli.api.Result`."""
        from epog_greedy.planner import GreedyPlanner

        return GreedyPlanner(ctx).run()
