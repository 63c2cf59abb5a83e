"""Ordering searches over edit actions (paper Alg. 2): ``exact`` (default), ``dfs``, ``brute``.

``plan_order(belief, goal, dist, search=..., close_after=..., max_expansions=...)`` builds the
ordering problem and runs the named search.
"""

from __future__ import annotations

from epog_cli.planning.belief import Belief
from epog_cli.planning.edits import GoalEdge
from epog_cli.planning.search.brute import brute_search
from epog_cli.planning.search.dfs import dfs_search
from epog_cli.planning.search.exact import exact_search
from epog_cli.planning.search.problem import Dist, OrderingProblem, build_problem, with_walks
from epog_cli.planning.search.result import SearchResult
from epog_cli.registry import Registry

SEARCHES: Registry = Registry("search", "method.search")
SEARCHES.register("exact", exact_search)
SEARCHES.register("dfs", dfs_search)
SEARCHES.register("brute", brute_search)


def run_search(problem: OrderingProblem, search: str = "exact", max_expansions: int | None = None) -> SearchResult | None:
    """Return the named search's result on ``problem`` (``None``: no valid order); every search
    takes ``(problem, max_expansions)``, a cap only the capped ones honour. Unknown names raise
    UserError."""
    return SEARCHES.get(search)(problem, max_expansions)


def plan_order(b: Belief, goal: tuple[GoalEdge, ...], dist: Dist, search: str = "exact",
               close_after: bool = True, max_expansions: int | None = None) -> SearchResult | None:
    """Return the ordered plan (with Walks) turning belief ``b`` into ``goal``, or ``None``."""
    return run_search(build_problem(b, goal, dist, close_after), search, max_expansions)


__all__ = ["SEARCHES", "SearchResult", "OrderingProblem", "build_problem", "with_walks", "plan_order",
           "run_search", "exact_search", "dfs_search", "brute_search"]
