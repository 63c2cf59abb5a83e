"""What an ordering search returns."""

from __future__ import annotations

from dataclasses import dataclass

from epog_cli.planning.primitives import Action


@dataclass(frozen=True)
class SearchResult:
    """A plan with Walks inserted, its travel cost, the number of search nodes expanded, and
    whether the search proved it optimal (a capped dfs may not)."""

    plan: tuple[Action, ...]
    cost: float
    expanded: int
    optimal: bool = True

    @property
    def order(self) -> tuple[Action, ...]:
        """Return the plan without its Walk actions."""
        return tuple(a for a in self.plan if a.kind != "Walk")
