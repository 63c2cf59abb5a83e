"""``dfs``: the paper's depth-first branch and bound (Algorithm 2).

A stack of partial orders; a node whose travel cost is already ≥ the best complete plan is
pruned; successors are pushed so the cheapest next step is popped first (the first dive is
greedy). With ``max_expansions`` the search stops after that many expansions once it holds a
complete plan (the result is then marked not proven optimal).
"""

from __future__ import annotations

from epog_cli.planning.search.problem import OrderingProblem, with_walks
from epog_cli.planning.search.result import SearchResult


def dfs_search(problem: OrderingProblem, max_expansions: int | None = None) -> SearchResult | None:
    """Return the best plan found by depth-first branch and bound, or ``None`` if none exists."""
    n, full = len(problem.actions), problem.full
    stack: list[tuple[tuple[int, ...], int, str, str | None, float]] = [((), 0, problem.start, problem.holding, 0.0)]
    best_cost, best_order, expanded, capped = float("inf"), None, 0, False
    while stack:
        seq, mask, here, hand, cost = stack.pop()
        if cost >= best_cost:
            continue
        if mask == full:
            best_cost, best_order = cost, seq
            continue
        if max_expansions is not None and expanded >= max_expansions and best_order is not None:
            capped = True
            break
        expanded += 1
        succ = []
        for i in range(n):
            if mask >> i & 1 or not problem.applicable(i, mask, hand):
                continue
            there = problem.place(i, mask, here)
            succ.append((cost + problem.step_cost(here, there), i, there))
        succ.sort(key=lambda s: (-s[0], -s[1]))
        for c2, i, there in succ:
            stack.append((seq + (i,), mask | 1 << i, there, problem.next_hand(i, hand), c2))
    if best_order is None:
        return None
    return SearchResult(with_walks(problem, best_order)[0], best_cost, expanded, optimal=not capped)
