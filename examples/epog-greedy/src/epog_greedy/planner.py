"""The greedy nearest-object planner, written against the public plug-in API only
(``epog_cli.api``): what the robot knows is its own map, built from the initial knowledge and
the observations the environment returns."""

from __future__ import annotations

import math
from dataclasses import dataclass

from epog_cli.api import (Action, EpisodeContext, GoalRelation, KnownNode, MotionException, Observation,
                          RepairContext, Result)


@dataclass
class Known:
    """One node of the robot's map: category, kind, parent, relation, open state."""

    category: str
    kind: str
    parent: str | None
    relation: str | None = None
    open: bool | None = None


class Stop(Exception):
    """Ends the episode with a failure reason (a name of ``epog_cli.api.FAILURE_REASONS``)."""

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


class Invalid(Stop):
    """An action the executor rejects as invalid (``error`` says why, e.g. out of reach)."""

    def __init__(self, action: Action, error: str) -> None:
        super().__init__("invalid_action")
        self.action, self.error = action, error


def goal_order(goals: tuple[GoalRelation, ...]) -> list[GoalRelation]:
    """Return the goals with every goal whose child is another goal's parent first (the Plate
    goes on the table before the Apple goes on the Plate); otherwise the task's order."""
    parents = {g.parent for g in goals}
    return sorted(goals, key=lambda g: 0 if g.child in parents else 1)


class GreedyPlanner:
    """One episode of greedy nearest-object planning."""

    def __init__(self, ctx: EpisodeContext) -> None:
        self.ctx, self.env = ctx, ctx.env
        params = dict(ctx.method_cfg.get("params") or {})
        self.retries = int(params.get("retries", 2))
        self.repair_depth = int(params.get("repair_depth", 3))
        k = ctx.knowledge
        self.map: dict[str, Known] = {n.id: Known(n.category, n.kind, k.parent(n.id), k.relation(n.id), n.open)
                                      for n in k.nodes()}
        self.searched: set[str] = set()
        self.binding: dict[str, str] = {}
        self.unusable: set[str] = set()  # objects that proved impossible to pick up
        self.repairs = 0

    # ---- the robot's map ----------------------------------------------------------------
    def fold(self, obs: Observation) -> None:
        """Fold an observation into the map (what is seen where, open states, searched places)."""
        for s in obs.seen:
            kind = self.map[s.id].kind if s.id in self.map else "object"
            self.map[s.id] = Known(s.category, kind, s.parent, s.relation, s.open)
        self.searched.update(obs.searched)
        if obs.holding and obs.holding in self.map:
            self.map[obs.holding].parent = None

    def place_of(self, node: str) -> str:
        """Return where the robot stands to act on ``node``: its receptacle, or its room."""
        while node in self.map and self.map[node].kind == "object" and self.map[node].parent:
            node = self.map[node].parent  # type: ignore[assignment]
        return node

    def room_of(self, node: str) -> str:
        """Return the room holding ``node`` in the map."""
        while node in self.map and self.map[node].kind != "room" and self.map[node].parent:
            node = self.map[node].parent  # type: ignore[assignment]
        return node

    def distance(self, node: str) -> float:
        """Return the walk from the robot to the place of ``node`` (inf when unreachable)."""
        return float(self.ctx.dist(self.env.robot_place, self.place_of(node)))

    def nearest(self, ids: list[str]) -> str | None:
        """Return the reachable id nearest the robot (ties: id order), or None."""
        reach = [i for i in sorted(ids) if not math.isinf(self.distance(i))]
        return min(reach, key=self.distance) if reach else None

    # ---- acting -------------------------------------------------------------------------
    def act(self, action: Action, depth: int = 0) -> None:
        """Execute ``action``, repairing motion exceptions; Stop when it cannot be done."""
        for _ in range(self.retries + 1):
            res = self.env.step(action)
            self.fold(res.observation)
            if res.ok:
                self.after(action)
                return
            if res.exception is None:
                raise Invalid(action, str(res.error))
            if self.repair(res.exception, depth):
                return
        raise Stop("unresolved_exception")

    def after(self, action: Action) -> None:
        """Update the map for an action that ran."""
        if action.kind == "Pick":
            self.map[action.obj].parent = None
        elif action.kind == "Place":
            self.map[action.obj].parent = action.target
        elif action.kind in ("Open", "Close"):
            self.map[action.obj].open = action.kind == "Open"

    def repair(self, exc: MotionException, depth: int) -> bool:
        """Ask the repair planner for corrective actions and run them; return whether the failed
        action ran among them (else the caller retries it)."""
        if depth >= self.repair_depth:
            raise Stop("unresolved_exception")
        if self.repairs >= self.ctx.budget.max_repairs:
            raise Stop("repair_budget")
        self.repairs += 1
        here = self.env.robot_place
        known = tuple(KnownNode(i, n.category, n.parent, n.relation, n.open) for i, n in sorted(self.map.items()))
        proposal = self.ctx.repairer.repair(exc, RepairContext(
            holding=self.env.holding, parking=self.env.parking_place(self.room_of(here)), robot_place=here,
            known=known, depth=depth))
        if proposal.failure or not proposal.actions:
            raise Stop("unresolved_exception")
        try:
            for a in proposal.actions:
                self.act(a, depth + 1)
        except Invalid:  # the repair asked for something impossible: the exception stays unrepaired
            raise Stop("unresolved_exception") from None
        return exc.action in proposal.actions

    # ---- searching ----------------------------------------------------------------------
    def search_places(self) -> list[str]:
        """Return the unsearched rooms and the closed containers not opened yet."""
        rooms = [i for i, n in self.map.items() if n.kind == "room" and i not in self.searched]
        closed = [i for i, n in self.map.items()
                  if n.kind == "receptacle" and n.open is False and i not in self.searched]
        return rooms + closed

    def search(self) -> bool:
        """Search the nearest unsearched place; return False when none is left to search."""
        place = self.nearest(self.search_places())
        if place is None:
            return False
        kind = self.map[place].kind
        self.act(Action("Walk", place) if kind == "room" else Action("Open", place))
        self.searched.add(place)
        return True

    def locate(self, category: str) -> str:
        """Return the node serving ``category``: bound already, else the nearest known one of
        the category (searching until one is seen); Stop("object_not_found") if none is left."""
        if category in self.binding:
            return self.binding[category]
        taken = set(self.binding.values())
        while True:
            seen = [i for i, n in self.map.items()
                    if n.category == category and i not in taken and i not in self.unusable]
            best = self.nearest(seen)
            if best is not None:
                self.binding[category] = best
                return best
            if not self.search():
                raise Stop("object_not_found")

    # ---- the episode --------------------------------------------------------------------
    def achieve(self, goal: GoalRelation) -> None:
        """Make ``goal`` hold: Pick the child, open the parent if it is closed, Place it. A child
        that cannot be picked up (out of reach, not pickupable) is replaced by the next nearest."""
        while True:
            fresh = goal.child not in self.binding
            child = self.locate(goal.child)
            parent = self.locate(goal.parent)
            if self.map[child].parent == parent:
                return
            try:
                self.take(child)
                break
            except Invalid as bad:
                if not fresh or (bad.action.kind, bad.action.obj) != ("Pick", child):
                    raise
                self.unusable.add(child)
                del self.binding[goal.child]
        if self.map[parent].open is False:
            self.act(Action("Open", parent))
        self.act(Action("Place", child, parent))

    def take(self, child: str) -> None:
        """Get ``child`` into the hand (setting down whatever else is held)."""
        if self.env.holding != child:
            if self.env.holding is not None:
                self.act(Action("Place", self.env.holding, self.env.parking_place(self.room_of(self.env.robot_place))))
            self.act(Action("Pick", child, self.map[child].parent))

    def run(self) -> Result:
        """Play the episode; return why it stopped (``None``: every goal relation was made)."""
        self.fold(self.env.observe())
        reason = None
        try:
            for goal in goal_order(self.ctx.task.goals):
                self.achieve(goal)
        except Stop as s:
            reason = s.reason
        return Result(failure_reason=reason, repairs=self.repairs)
