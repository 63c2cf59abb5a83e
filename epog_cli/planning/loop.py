"""The global loop (paper Algorithm 1, DESIGN.md §6): estimate the belief, plan, roll out actions
one by one, update the belief from each observation, replan when it changed, and hand motion
exceptions to the local planner.

Every episode terminates: steps, repair requests and replans are budgeted (:class:`EpogConfig`),
each exclusion shrinks a finite set of places, each instance given up on shrinks a finite set of
nodes, and the local planner recurses to a fixed depth. Failure reasons are the record's own
(``epog_cli.vocabulary.FAILURE_REASONS``): ``step_limit``, ``repair_budget``, ``replan_budget``,
``unresolved_exception``, ``invalid_action``, ``no_plan``, ``object_not_found`` and ``llm_error``;
none when the plan ran out because the belief holds the goal. The loop never asks the true world
whether it is done: the episode runner does (``epog_cli.methods.base.judge``: success, or
``goal_not_reached``).

Infeasible tasks end as soon as the robot can know (DESIGN.md §5): a furniture category the task
needs and the house lacks (the initial graph shows every receptacle) fails before any step; a
category the search covered the house without finding (or found only in instances that cannot be
picked up or walked to) fails ``object_not_found`` when no place is left to look. Either way the
outcome names them (``missing_categories``).

Instance choice: a goal instance that cannot serve is given up and its category re-bound to another
known instance, or searched for on; the episode fails only when none is left:

======================================================  ==========================  ==========================
a goal instance ...                                     given up                    with none left, the reason
======================================================  ==========================  ==========================
has an invalid action, or an exception no repair        it                          that instance's reason
clears
is out of the arm's reach from every side of its        it                          ``object_not_found``
place (``primitives.out_of_reach_error``), or cannot                                (``missing_categories``;
be walked to                                                                        the sentence in ``invalid``)
is a goal parent with no room for one more goal         it, and every known         ``object_not_found``, or
object (a Place onto it collides with, or is blocked    instance of its category    ``unresolved_exception``
by, a goal object already on it in its goal             no bigger (moving that      when what the robot knows
relation)                                               object would undo a goal)   shows room
                                                                                    (:func:`room_not_disproved`)
======================================================  ==========================  ==========================

A parent given up for room leaves ``repair_failure`` ``no_room`` on its exception's entry, with
``repair_note`` naming the parent and the goal object on it (``scene.feasibility.has_room`` is the
same judgement on the true scene).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Mapping

from epog_cli.planning import local
from epog_cli.planning.belief import (Belief, PredictionRecord, absent_furniture, apply_action,
                                      estimate_belief, evolve, exclude, goal_parent_category, initial_belief,
                                      is_placeholder, location, mark_unusable, needs_estimate, update_belief)
from epog_cli.planning.edits import UnboundGoal, bind_goal
from epog_cli.planning.interfaces import Environment, LocationPredictor, ModelWorld, RepairPlanner
from epog_cli.planning.primitives import Action, MotionException, StepResult, is_out_of_reach
from epog_cli.planning.search import Dist, SearchResult, plan_order
from epog_cli.scene.feasibility import has_room
from epog_cli.scene.model import Scene
from epog_cli.scene.tasks import Task


@dataclass(frozen=True)
class EpogConfig:
    """Planner settings: the ordering search (``exact``/``dfs``/``brute``), its expansion cap,
    whether to Close containers after use, the local planner's depth and asks per exception, and
    episode budgets.

    No defaults here: they live in the ``method`` group's schema (``epog_cli.methods.config.MethodConf``);
    ``epog_cli.methods.common.epog_config`` builds this from the composed group.
    """

    search: str
    max_expansions: int | None
    close_after: bool
    repair_depth: int
    repair_asks: int
    max_steps: int
    max_repairs: int
    max_replans: int
    max_invalid: int


@dataclass(frozen=True, kw_only=True)
class EpisodeOutcome:
    """What a method did in one episode (the fields the episode record is built from).

    ``failure_reason`` is why the method stopped short (a ``FAILURE_REASONS`` key), ``None`` when
    it believes the goal holds; whether it does is the true world's say (``methods.base.judge``).
    """

    failure_reason: str | None
    actions: tuple[str, ...]
    exceptions: tuple[dict, ...]
    replans: int
    predictions: tuple[dict, ...]
    planner_time_s: float
    travel_m: float
    explored_nodes: int
    steps: int
    repairs: int
    invalid: tuple[str, ...] = ()
    missing_categories: tuple[str, ...] = ()


def infeasible_outcome(missing: tuple[str, ...], explored_nodes: int = 0) -> EpisodeOutcome:
    """Return the outcome of an episode that ends before any step: ``object_not_found`` naming
    the ``missing`` categories."""
    return EpisodeOutcome(failure_reason="object_not_found", actions=(), exceptions=(), replans=0, predictions=(),
                          planner_time_s=0.0, travel_m=0.0, explored_nodes=explored_nodes, steps=0, repairs=0,
                          missing_categories=tuple(missing))


class Stop(Exception):
    """Ends an episode with a failure reason (and, for ``object_not_found``, the categories)."""

    def __init__(self, reason: str, missing: tuple[str, ...] = ()) -> None:
        super().__init__(reason)
        self.reason = reason
        self.missing = tuple(missing)


class Rebind(Exception):
    """Raised when a goal instance was given up in the middle of a repair: the loop replans."""


def full_parent(belief: Belief, task: Task, exc: MotionException) -> str | None:
    """Return the goal parent instance ``exc`` shows full, else None: ``exc`` is a collision or
    blocked Place of a bound goal object onto a node of its goal parent category, and the
    offending body is another bound goal object standing on that node in its goal relation."""
    a, s = exc.action, belief.scene
    if a.kind != "Place" or exc.type not in ("collision", "blocked") or not exc.objects:
        return None
    x, t, o = a.obj, a.target, exc.objects[0]
    if any(n is None or n not in s for n in (x, t, o)) or o == x:
        return None
    bound = {n for _, n in belief.bound}
    if x not in bound or o not in bound or s.parent(o) != t:
        return None
    cat = s.node(t).category
    goal_of_o = [g for g in task.goals if g.child == s.node(o).category and g.parent == cat]
    if goal_parent_category(task, s.node(x).category) != cat or not goal_of_o:
        return None
    return t if s.relation(o) == goal_of_o[0].relation else None


def no_bigger(belief: Belief, node: str) -> list[str]:
    """Return the other known, not given up instances of ``node``'s category whose top face fits
    within ``node``'s (either way round; plain boxes, no L/U parts, same open-top kind): what
    cannot stand side by side on ``node`` cannot on them either."""
    s = belief.scene
    p = s.node(node)
    if p.box is None or p.parts:
        return []
    pw, pd = p.box.size[0], p.box.size[1]
    out = []
    for q in s.by_category(p.category):
        if q.id == node or q.id in belief.unusable or q.box is None or q.parts or q.container != p.container:
            continue
        qw, qd = q.box.size[0], q.box.size[1]
        if (qw <= pw and qd <= pd) or (qd <= pw and qw <= pd):
            out.append(q.id)
    return out


def room_not_disproved(scene: Scene, task: Task, parent: str) -> bool:
    """Return whether ``scene`` knows the sizes of goal parent ``parent`` and of an instance of
    each goal child category of it, and ``scene.feasibility.has_room`` finds room for them
    together (a necessary condition only); False when it finds none or cannot judge (the
    robot's observations carry no object sizes: only the oracle's true scene has them)."""
    p = scene.node(parent)
    cats = {g.child for g in task.goals if g.parent == p.category}
    if p.box is None or not all(any(n.box is not None for n in scene.by_category(c)) for c in cats):
        return False
    return has_room(scene, task, p)


@dataclass
class EpisodeState:
    """The mutable state of one running episode: the belief and the counters. Implements the
    local planner's :class:`~epog_cli.planning.local.Driver`."""

    env: Environment
    task: Task
    config: EpogConfig
    belief: Belief
    actions: list[str] = field(default_factory=list)
    exceptions: list[dict] = field(default_factory=list)
    predictions: list[PredictionRecord] = field(default_factory=list)
    replans: int = 0
    planner_time: float = 0.0
    travel: float = 0.0
    steps: int = 0
    repairs: int = 0
    invalid: int = 0
    errors: list[str] = field(default_factory=list)
    pending: tuple[str, ...] = ()
    failed: dict[str, str] = field(default_factory=dict)
    dist: Dist | None = None
    model: ModelWorld | None = None

    def execute(self, action: Action) -> StepResult:
        """Step the environment; on success apply the action to the belief; always fold in the
        observation (replan reasons accumulate in ``pending``). Raises Stop on budgets."""
        if self.steps >= self.config.max_steps:
            raise Stop("step_limit")
        self.steps += 1
        res = self.env.step(action)
        self.travel += float(res.travel_m)
        if res.ok:
            self.actions.append(str(action))
            self.belief = apply_action(self.belief, action)
        elif res.error is not None:
            self.errors.append(f"{action}: {res.error}")
        upd = update_belief(self.belief, res.observation, self.task)
        # the environment is the authority on the hand and the robot's place
        self.belief = evolve(upd.belief, holding=self.env.holding, robot_place=self.env.robot_place)
        self.pending += upd.reasons
        return res

    def parking(self) -> str:
        """Return the parking node of the robot's current room."""
        room = self.belief.scene.room_of(self.belief.robot_place) or self.belief.robot_place
        return self.env.parking_place(room)

    def record_exception(self, exc: MotionException, during: int | None = None) -> int:
        """Record ``exc`` as unresolved, no planner asked yet (``during``: the exception whose repair
        raised it); return its index."""
        self.exceptions.append({**exc.to_dict(), "resolved": False, "repaired_by": None, "planner": None,
                                "asks": 0, "attempts": 0, "failed_attempts": 0, "model_rejections": 0,
                                "feedback": [], "during": during})
        return len(self.exceptions) - 1

    def mark_resolved(self, index: int, repaired_by: str | None = None) -> None:
        """Mark exception ``index`` resolved (``repaired_by``: the planner whose actions did it)."""
        self.exceptions[index]["resolved"] = True
        self.exceptions[index]["repaired_by"] = repaired_by

    def note_repair(self, index: int, planner: str, proposal) -> None:
        """Count one ask of ``planner`` about exception ``index`` and, when it had no usable answer,
        note why (``repair_failure``, ``repair_note``); ``repaired_by`` stays null until resolved."""
        e = self.exceptions[index]
        e["planner"] = planner
        e["asks"] += 1
        if proposal.failure is not None or not proposal.actions:
            self._note_failure(index, proposal.failure or "no_actions", proposal.raw or "")

    def note_attempt(self, index: int, failed: str | None = None, rejected: bool = False) -> None:
        """Count an answer about exception ``index``: rejected by the model world before execution
        (``rejected``), else executed in the true world — failed when ``failed`` says why; the
        sentence joins the exception's ``feedback`` (what the next ask is told)."""
        e = self.exceptions[index]
        if rejected:
            e["model_rejections"] += 1
        else:
            e["attempts"] += 1
            e["failed_attempts"] += failed is not None
        if failed is not None:
            e["feedback"].append(failed)

    def model_checker(self):
        """Return a function trying an action sequence in the model world of the current belief
        (``ModelWorld``: the robot's own PyBullet world of what it has seen, never the true world),
        or None when the episode has none."""
        return self.model(self.belief) if self.model is not None else None

    def _note_failure(self, index: int, failure: str, note: str) -> None:
        """Note on exception ``index`` why it found no repair (``repair_failure``, ``repair_note``
        cut to 500 characters); ``repaired_by`` stays null."""
        e = self.exceptions[index]
        e["repair_failure"] = failure
        e["repair_note"] = note[:500]

    def give_up(self, node: str, why: str | None) -> None:
        """Give instance ``node`` up (re-bind its category); ``why`` is the failure reason it
        leaves for its category (``None``: it could never serve, e.g. not reachable)."""
        if why is not None:
            self.failed[self.belief.scene.node(node).category] = why
        self.belief = mark_unusable(self.belief, node, self.task)
        self.pending += (f"gave up {node}",)

    def check_room(self, exc: MotionException, index: int) -> None:
        """Give up the goal parent ``exc`` shows full (:func:`full_parent`), and every known
        instance of its category that is no bigger (:func:`no_bigger`), note why on exception
        ``index`` (``exc`` as recorded: ``repair_failure`` ``no_room``), and raise Rebind; do nothing
        for any other exception.

        The reason the parent leaves for its category: ``unresolved_exception`` when what the
        robot knows shows it is not too small (:func:`room_not_disproved`: only the executor's
        motion exception says they do not fit, perhaps only in this order); else none (a
        missing category, ``object_not_found``)."""
        node = full_parent(self.belief, self.task, exc)
        if node is None:
            return
        why = "unresolved_exception" if room_not_disproved(self.belief.scene, self.task, node) else None
        peers = no_bigger(self.belief, node)
        self._note_failure(index, "no_room", f"{exc.objects[0]} already stands on {node} in its goal relation; "
                           f"{node}{' and ' + ', '.join(peers) if peers else ''} given up")
        for other in peers:
            self.give_up(other, None)
        self.give_up(node, why)
        raise Rebind(node)

    def count_invalid(self) -> None:
        """Count an invalid action no re-binding answered; raises Stop past the budget."""
        self.invalid += 1
        if self.invalid > self.config.max_invalid:
            raise Stop("invalid_action")

    def count_repair(self) -> None:
        """Count a repair request; raises Stop when the repair budget is spent."""
        if self.repairs >= self.config.max_repairs:
            raise Stop("repair_budget")
        self.repairs += 1


def run_epog(env: Environment, knowledge: Scene, task: Task, predictor: LocationPredictor,
             repairer: RepairPlanner, dist: Dist, config: EpogConfig,
             binding: Mapping[str, str] | None = None, furniture: frozenset[str] = frozenset(),
             model: ModelWorld | None = None) -> EpisodeOutcome:
    """Run one EPoG episode in ``env`` from ``knowledge`` (what the robot knows at the start);
    return its outcome. ``dist(a, b)`` is the travel distance between two places; ``binding``
    optionally fixes which known node serves each goal category ({category: node id});
    ``furniture`` names the categories that are furniture (a house lacking one shows it in
    ``knowledge``: the episode then fails at once, walking nothing); ``model`` builds the robot's
    model world of a belief, where the local planner may try repairs (None: it tries none)."""
    obs = env.observe()
    absent = absent_furniture(knowledge, task, furniture)
    if absent:
        return infeasible_outcome(absent, len({s.id for s in obs.seen}))
    st = EpisodeState(env, task, config, initial_belief(knowledge, task, obs.place, binding), dist=dist, model=model)
    st.belief = update_belief(st.belief, obs, task).belief
    reason: str | None = None
    missing: tuple[str, ...] = ()
    try:
        _global_loop(st, predictor, repairer, dist)
    except Stop as s:
        reason, missing = s.reason, s.missing
    return EpisodeOutcome(failure_reason=reason, actions=tuple(st.actions), exceptions=tuple(st.exceptions),
                          replans=st.replans, predictions=tuple(p.to_dict() for p in st.predictions),
                          planner_time_s=st.planner_time, travel_m=st.travel, explored_nodes=len(st.belief.observed),
                          steps=st.steps, repairs=st.repairs, invalid=tuple(st.errors), missing_categories=missing)


def _global_loop(st: EpisodeState, predictor: LocationPredictor, repairer: RepairPlanner, dist: Dist) -> None:
    first = True
    while True:
        _park_stray(st)
        plan = _plan(st, predictor, dist)
        if plan is None:
            return
        if not first:
            st.replans += 1
            if st.replans > st.config.max_replans:
                raise Stop("replan_budget")
        first = False
        try:
            _follow(st, plan, repairer)
        except Rebind:
            continue


def _park_stray(st: EpisodeState) -> None:
    """Set down a held node that is no goal object (left in the hand by a repair)."""
    h = st.belief.holding
    if h is not None and h not in {n for _, n in st.belief.bound}:
        res = st.execute(Action("Place", h, st.parking()))
        if not res.ok:
            raise Stop("unresolved_exception" if res.exception else "invalid_action")


def _plan(st: EpisodeState, predictor: LocationPredictor, dist: Dist) -> SearchResult | None:
    """Estimate the belief and return the ordered plan (``None``: the goal holds in the belief)."""
    while True:
        st.belief, recs = estimate_belief(st.belief, st.task, predictor)
        st.predictions += recs
        if needs_estimate(st.belief):
            raise _not_found(st, _search_rest(st, predictor))
        if not _exclude_unreachable(st, dist):
            break
    t0 = time.perf_counter()
    try:
        goal = bind_goal(st.belief, st.task, dist)
    except UnboundGoal as e:
        raise _not_found(st, (e.category,)) from None
    result = plan_order(st.belief, goal, dist, st.config.search, st.config.close_after, st.config.max_expansions)
    st.planner_time += time.perf_counter() - t0
    st.pending = ()
    if result is None:
        raise Stop("no_plan")
    return result if result.plan else None


def _search_rest(st: EpisodeState, predictor: LocationPredictor) -> tuple[str, ...]:
    """Return every goal category with no place left to look for it, once a first one has none: the
    task has failed, and the record should name all that are missing (DESIGN.md §5), so the robot
    goes on looking — only looking: it walks to the place predicted for each category still bound
    to a placeholder and opens a closed container there, never picks or places — until each is found
    or has no place left. Looking ends early (naming what it proved) when a step is refused, the step
    budget runs out, or a place it looked at is predicted again."""
    looked: set[tuple[str, str]] = set()
    while True:
        gone = needs_estimate(st.belief)
        b = st.belief
        looking = [(c, n) for c, n in b.bound if c not in gone and is_placeholder(n)]
        if not looking:
            return gone
        cat, node = looking[0]
        parent = b.scene.parent(node)
        if (cat, parent) in looked:
            return gone
        looked.add((cat, parent))
        p = b.scene.node(parent)
        act = Action("Open", parent) if p.openable and p.open is False else Action("Walk", location(b, node))
        try:
            if not st.execute(act).ok:
                return gone
        except Stop:
            return gone
        st.belief, recs = estimate_belief(st.belief, st.task, predictor)
        st.predictions += recs


def _not_found(st: EpisodeState, cats: tuple[str, ...]) -> Stop:
    """Return the Stop for goal categories no node is left for: ``object_not_found`` naming those
    never found usable (absent, or only in instances that cannot be picked up or walked to);
    when every one of them had an instance that failed, that failure's reason."""
    missing = tuple(c for c in cats if c not in st.failed)
    return Stop("object_not_found", missing) if missing else Stop(st.failed[cats[0]])


def _follow(st: EpisodeState, plan: SearchResult, repairer: RepairPlanner) -> None:
    """Roll out ``plan`` until it ends or the belief changed; an instance whose action was invalid
    or whose exception could not be repaired is given up.

    After a repair the rest of the plan goes on, as Algorithm 1 does (the local planner returns
    to the global loop's next action), unless the belief changed: an observation contradicted or
    extended it (``pending``), or the repair left the world so that the rest of the plan no longer
    replays symbolically from the current belief (say, the repair did not end with the failed
    action, or it moved a node the plan still counts on). Then the global planner replans."""
    steps = plan.plan
    for k, action in enumerate(steps):
        if _exclude_unbound(st, action):
            return
        res = st.execute(action)
        if st.pending:
            return
        if res.exception is not None:
            why = local.resolve(st, res.exception, repairer, st.config.repair_depth, asks=st.config.repair_asks)
            if why is None:
                if st.pending or not _rest_replays(st.belief, steps[k + 1:]):
                    return
                continue
            node = _failed_instance(st, action) if why == "unresolved_exception" else None
            if node is None:
                raise Stop(why)
            st.give_up(node, why)
            return
        if res.error is not None:
            node = _failed_instance(st, action)
            if node is None:
                st.count_invalid()
            else:
                st.give_up(node, None if _out_of_reach(action, res.error, node) else "invalid_action")
            return


def _out_of_reach(action: Action, error: str | None, node: str) -> bool:
    """Return whether the invalid ``action`` failed because ``node`` (the Pick's object, the
    Place's target) is out of the arm's reach from every side: no planner's mistake, the node
    can never serve."""
    return is_out_of_reach(error) and node == (action.obj if action.kind == "Pick" else action.target)


def _failed_instance(st: EpisodeState, action: Action) -> str | None:
    """Return the goal instance a failed ``action`` is about, if any: Pick → the goal object
    picked; Place → the goal parent placed on (a receptacle or a goal object), else the placed
    goal object."""
    b = st.belief
    bound = {n for _, n in b.bound if not is_placeholder(n)}
    parents = {g.parent for g in st.task.goals}
    if action.kind == "Pick":
        return action.obj if action.obj in bound else None
    if action.kind == "Place":
        t = action.target
        if t in b.scene and not is_placeholder(t) and b.scene.node(t).category in parents:
            return t
        return action.obj if action.obj in bound else None
    return None


def _rest_replays(b: Belief, rest: tuple[Action, ...]) -> bool:
    """Return whether the remaining plan ``rest`` still runs from belief ``b`` in the symbolic
    simulator (its Walks re-derived: the executor walks to each action's place itself)."""
    from epog_cli.planning.simulate import InvalidStep, replay

    cur = b
    try:
        for a in rest:
            if a.kind == "Walk":
                continue
            node = a.target if a.kind == "Place" else a.obj
            there = location(cur, node) if node in cur.scene else cur.robot_place
            walk = (Action("Walk", there),) if there != cur.robot_place else ()
            cur = replay(cur, walk + (a,)).belief
    except InvalidStep:
        return False
    return True


def _exclude_unreachable(st: EpisodeState, dist: Dist) -> bool:
    """Exclude predicted places the robot cannot walk to, and give up bound instances there;
    return whether the belief changed."""
    changed = False
    for cat, node in st.belief.bound:
        b = st.belief
        if node not in b.scene:
            continue
        there = location(b, node)
        if there == b.robot_place or not math.isinf(float(dist(b.robot_place, there))):
            continue
        if is_placeholder(node):
            st.belief = exclude(b, cat, [b.scene.parent(node)])
        else:
            st.give_up(node, None)
        changed = True
    return changed


def _exclude_unbound(st: EpisodeState, action: Action) -> bool:
    """If ``action`` names a placeholder the robot has not seen where predicted, exclude that
    place for its category; return whether the belief changed."""
    b = st.belief
    for n in (action.obj, action.target):
        if action.kind != "Walk" and n is not None and is_placeholder(n) and n in b.scene:
            st.belief = exclude(b, b.scene.node(n).category, [b.scene.parent(n)])
            return True
    return False
