"""The belief graph (paper §IV-A, DESIGN.md §6.1 and §6.5): what the robot knows plus where it
believes the unseen goal objects are.

A :class:`Belief` is the known scene (house, rooms, receptacles, every object observed so far) plus
one node per goal-object category. A category the robot has not seen yet is represented by a
*placeholder* node ``<Category>|goal`` hanging under a predicted receptacle (a ``predicted`` edge);
when a node of that category is observed, the placeholder is replaced by the real node (bound).
Each goal category keeps the set of places excluded for it (searched without finding it).

Places an unseen object may be predicted in are a room's receptacles and the object-level
containers seen there (a Box on a counter, a Box in that Box: any depth), so an object hidden in
a closed object-level container is searched for by opening it; a room counts as searched only when
no closed candidate place is left in it.

Beliefs are values: every function here returns a new Belief and never mutates its argument's
scene (scenes are copied before a change).

Binding rules (documented, deterministic):

* a goal-object category binds to the first observed node of that category whose parent has the
  category of its goal parent (it already satisfies its goal), else to the first by id; only nodes
  that can serve count: not marked ``unusable`` (an action on it was invalid or its exception could
  not be repaired, or its place cannot be walked to) and, for a category that must be moved,
  pickupable (what the robot sees the object is). Once bound to a real node the binding does not
  change unless that node is marked unusable (:func:`mark_unusable`), which re-binds the category
  to another known node or sends the search on;
* receptacle categories (DiningTable, CounterTop...) are bound per plan in
  :func:`epog_cli.planning.edits.bind_goal`.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Iterable, Mapping, Sequence

from epog_cli.planning.interfaces import KnownNode, LocationPredictor, PlaceOption, Prediction
from epog_cli.planning.primitives import Action, Observation, SeenNode
from epog_cli.scene.model import Kind, Node, Relation, Scene
from epog_cli.scene.tasks import Task
from epog_cli.vocabulary import PARKING_CATEGORY

PLACEHOLDER_SUFFIX = "|goal"
PLACE_KINDS = ("receptacle", "room")


def placeholder_id(category: str) -> str:
    """Return the placeholder node id of an unseen goal category, e.g. ``Apple|goal``."""
    return f"{category}{PLACEHOLDER_SUFFIX}"


def is_placeholder(node_id: str) -> bool:
    """Return whether ``node_id`` names a placeholder (an unseen, predicted goal object)."""
    return node_id.endswith(PLACEHOLDER_SUFFIX)


@dataclass(frozen=True)
class Belief:
    """The robot's belief graph and bookkeeping.

    ``bound`` maps each goal-object category to its node (placeholder or real); a category absent
    from it has no node yet (not estimated, or the house is exhausted). ``predicted`` holds node
    ids whose parent edge is a prediction. ``excluded`` maps a category to the place ids (rooms,
    receptacles) known not to hold it. ``opened`` holds containers the robot opened and has not
    closed. ``observed`` holds every node id the robot has seen (explored nodes). ``unusable``
    holds real nodes the planner gave up on (never bound again).
    """

    scene: Scene = field(compare=False)
    robot_place: str
    holding: str | None = None
    bound: tuple[tuple[str, str], ...] = ()
    predicted: frozenset[str] = frozenset()
    excluded: tuple[tuple[str, frozenset[str]], ...] = ()
    searched: frozenset[str] = frozenset()
    opened: frozenset[str] = frozenset()
    observed: frozenset[str] = frozenset()
    goal_categories: tuple[str, ...] = ()
    unusable: frozenset[str] = frozenset()

    def bound_id(self, category: str) -> str | None:
        """Return the node bound to goal category ``category`` (placeholder or real), if any."""
        return dict(self.bound).get(category)

    def excluded_for(self, category: str) -> frozenset[str]:
        """Return the explicit places excluded for ``category``."""
        return dict(self.excluded).get(category, frozenset())

    def is_found(self, category: str) -> bool:
        """Return whether ``category`` is bound to an observed (real) node."""
        b = self.bound_id(category)
        return b is not None and not is_placeholder(b)


_BELIEF_FIELDS = frozenset(Belief.__dataclass_fields__)


def evolve(b: Belief, **changes) -> Belief:
    """Return ``dataclasses.replace(b, **changes)`` (TypeError for a field Belief lacks), built
    without re-running the dataclass's generated ``__init__`` (a belief changes at every step)."""
    if not changes.keys() <= _BELIEF_FIELDS:
        raise TypeError(f"Belief has no field {sorted(changes.keys() - _BELIEF_FIELDS)[0]!r}")
    new = object.__new__(Belief)
    new.__dict__.update(b.__dict__)
    new.__dict__.update(changes)
    return new


@dataclass(frozen=True)
class PredictionRecord:
    """One belief-estimation question and what was used: ``level`` is ``room`` or
    ``receptacle``; ``answer`` the grounded answer (``None`` if unusable); ``chosen`` the place
    used (the answer, or the deterministic fallback); ``failure`` why the answer was not used."""

    category: str
    level: str
    answer: str | None
    chosen: str
    raw: str = ""
    failure: str | None = None
    excluded: tuple[str, ...] = ()

    def to_dict(self) -> dict:
        """Return a JSON-ready dict of the record."""
        return {"category": self.category, "level": self.level, "answer": self.answer,
                "chosen": self.chosen, "raw": self.raw, "failure": self.failure,
                "excluded": list(self.excluded)}


# ---- knowledge ------------------------------------------------------------------------------
def initial_knowledge(true_scene: Scene) -> Scene:
    """Return what the robot starts knowing: house, rooms and receptacles (incl. parking areas)
    with their open states, and no objects (DESIGN.md §5)."""
    k = true_scene.copy()
    tops = [n.id for n in k.objects() if k.node(k.parent(n.id)).kind != "object"]
    for t in tops:
        if t in k:
            k.remove(t)
    return k


def goal_object_categories(knowledge: Scene, task: Task) -> tuple[str, ...]:
    """Return the task categories the robot must locate: those with no room/receptacle node in
    ``knowledge`` (objects such as Apple, Plate; receptacles such as DiningTable are known)."""
    fixed = {n.category for n in knowledge.nodes() if n.kind in ("house", "room", "receptacle")}
    return tuple(c for c in task.categories() if c not in fixed)


def absent_furniture(knowledge: Scene, task: Task, furniture: frozenset[str]) -> tuple[str, ...]:
    """Return the task categories that are furniture (in ``furniture``) with no node in
    ``knowledge``, in the task's order: the house lacks them, as its initial graph already shows."""
    present = {n.category for n in knowledge.nodes()}
    return tuple(c for c in task.categories() if c in furniture and c not in present)


def goal_parent_category(task: Task, category: str) -> str | None:
    """Return the goal parent category of ``category`` (first goal naming it as child)."""
    for g in task.goals:
        if g.child == category:
            return g.parent
    return None


def initial_belief(knowledge: Scene, task: Task, robot_place: str,
                   binding: Mapping[str, str] | None = None) -> Belief:
    """Return the belief before any observation: ``knowledge`` (objects in it count as observed,
    as for the oracle) with goal categories bound where ``knowledge`` already has them —
    to the nodes ``binding`` names ({category: node id}) where given, else by the binding rule."""
    cats = goal_object_categories(knowledge, task)
    observed = frozenset(n.id for n in knowledge.objects())
    fixed = tuple(sorted((c, n) for c, n in (binding or {}).items() if c in cats and n in knowledge))
    b = Belief(scene=knowledge.copy(), robot_place=robot_place, observed=observed, goal_categories=cats,
               bound=fixed)
    return _bind_observed(b, task, [n.id for n in knowledge.objects()])


def _bind_observed(b: Belief, task: Task, candidates: Sequence[str]) -> Belief:
    bound = dict(b.bound)
    scene = b.scene
    changed = False
    for cat in b.goal_categories:
        cur = bound.get(cat)
        if cur is not None and not is_placeholder(cur):
            continue
        taken = {v for v in bound.values() if not is_placeholder(v)}
        gp = goal_parent_category(task, cat)
        now = b if scene is b.scene else evolve(b, scene=scene)
        movable = cat in task.movable()
        pool = sorted(c for c in candidates if c in scene and c not in taken and scene.node(c).category == cat
                      and can_serve(now, scene.node(c), movable, gp))
        if not pool:
            continue

        def rank(c: str) -> tuple[int, str]:
            p = scene.parent(c)
            return (0 if p is not None and scene.node(p).category == gp else 1, c)

        pick = min(pool, key=rank)
        if not changed:
            scene, changed = scene.copy(), True
        if cur is not None and cur in scene:
            scene.remove(cur)
        bound[cat] = pick
    if not changed:
        return b
    predicted = frozenset(p for p in b.predicted if p in scene)
    return evolve(b, scene=scene, bound=tuple(sorted(bound.items())), predicted=predicted)


def can_serve(b: Belief, node: Node, movable: bool, goal_parent: str | None = None) -> bool:
    """Return whether real node ``node`` may be bound to its goal category: not a placeholder, not
    given up on (``unusable``), and, when the category must be moved, pickupable or already
    on a node of its goal parent category ``goal_parent``."""
    if is_placeholder(node.id) or node.id in b.unusable:
        return False
    if node.pickupable or not movable:
        return True
    p = b.scene.parent(node.id)
    return goal_parent is not None and p is not None and b.scene.node(p).category == goal_parent


def mark_unusable(b: Belief, node_id: str, task: Task) -> Belief:
    """Return ``b`` with ``node_id`` given up on: a goal category bound to it is re-bound to
    another known node that can serve, else left unbound with every place searched so far
    excluded for it (so it is estimated again where the robot has not looked)."""
    b = evolve(b, unusable=b.unusable | {node_id})
    cats = [c for c, n in b.bound if n == node_id]
    if not cats:
        return b
    b = evolve(b, bound=tuple((c, n) for c, n in b.bound if n != node_id))
    b = _bind_observed(b, task, [n.id for n in b.scene.objects()])
    for cat in cats:
        if b.bound_id(cat) is None:
            b = exclude(b, cat, b.searched)
    return b


# ---- exclusion ------------------------------------------------------------------------------
def candidate_receptacles(scene: Scene, room: str) -> list[Node]:
    """Return the receptacles of ``room`` an unseen object may be predicted on (not parking)."""
    return [r for r in scene.receptacles(room) if r.category != PARKING_CATEGORY]


def object_containers(scene: Scene, room: str) -> list[Node]:
    """Return the object-level containers known in ``room`` (a Box on a counter, a Box in a Box),
    in id order: places an unseen object may be hidden in. One walk of the room's subtree
    (:meth:`Scene.room_walk`: the nodes whose room is ``room``), remembered until the scene changes."""
    if room not in scene or scene.node(room).kind != "room":
        return []
    return list(scene.memo(("object_containers", room), lambda: tuple(sorted(
        (n for _, _, _, _, n in scene.room_walk(room) if n.kind == "object" and n.container and not is_placeholder(n.id)),
        key=lambda n: n.id))))


def candidate_places(scene: Scene, room: str) -> list[Node]:
    """Return the places of ``room`` an unseen object may be predicted in: its receptacles (not
    parking) and its object-level containers."""
    return candidate_receptacles(scene, room) + object_containers(scene, room)


def effective_excluded(b: Belief, category: str) -> frozenset[str]:
    """Return the places excluded for ``category``: the explicit set plus every room whose
    candidate places are all excluded (or that was searched and has none)."""
    ex = set(b.excluded_for(category))
    for room in b.scene.rooms():
        places = candidate_places(b.scene, room.id)
        if all(r.id in ex for r in places) and (places or room.id in ex):
            ex.add(room.id)
    return frozenset(ex)


def _searched_places(scene: Scene, ids: Iterable[str]) -> set[str]:
    """Expand searched ids: a room covers its candidate places that are not closed (and itself
    when it has no closed one)."""
    out: set[str] = set()
    for i in ids:
        if i not in scene:
            continue
        n = scene.node(i)
        if n.kind != "room":
            out.add(i)
            continue
        places = _room_places(scene, i)
        out.update(r.id for r in places if r.open is not False)
        if all(r.open is not False for r in places):
            out.add(i)
    return out


def _room_places(scene: Scene, room: str) -> tuple[Node, ...]:
    """Return every place of ``room``: its receptacles, parking areas included
    (:meth:`Scene.receptacles`), then its object-level containers (:func:`object_containers`);
    remembered by the scene until it changes."""
    return scene.memo(("room_places", room), lambda: (*scene.receptacles(room), *object_containers(scene, room)))


def house_searched(b: Belief) -> bool:
    """Return whether every room of the belief has been searched (seen with no closed candidate
    place left in it): nothing is left to find."""
    return all(r.id in b.searched for r in b.scene.rooms())


def exclude(b: Belief, category: str, places: Iterable[str]) -> Belief:
    """Return ``b`` with ``places`` excluded for ``category``; a placeholder predicted on an
    excluded place is removed (so the category is estimated again)."""
    ex = dict(b.excluded)
    ex[category] = frozenset(ex.get(category, frozenset()) | set(places))
    b = evolve(b, excluded=tuple(sorted(ex.items())))
    ph = b.bound_id(category)
    if ph is None or not is_placeholder(ph):
        return b
    parent = b.scene.parent(ph)
    eff = effective_excluded(b, category)
    if parent in eff or b.scene.room_of(ph) in eff:
        scene = b.scene.copy()
        scene.remove(ph)
        bound = tuple((c, n) for c, n in b.bound if c != category)
        b = evolve(b, scene=scene, bound=bound, predicted=b.predicted - {ph})
    return b


# ---- estimation (EstimateBeliefGraph) ---------------------------------------------------------
def needs_estimate(b: Belief) -> tuple[str, ...]:
    """Return the goal categories with no node in the belief (to be predicted)."""
    return tuple(c for c in b.goal_categories if b.bound_id(c) is None)


def _choose(pred: Prediction, options: Sequence[PlaceOption]) -> tuple[str, str | None]:
    ids = [o.id for o in options]
    if pred.node is None:
        return ids[0], pred.failure or "ungrounded"
    if pred.node not in ids:
        return ids[0], "not_an_option"
    return pred.node, None


def estimate_belief(b: Belief, task: Task, predictor: LocationPredictor) -> tuple[Belief, list[PredictionRecord]]:
    """Return the belief with a predicted placeholder for every goal category lacking a node,
    and the prediction records. A category whose every room is excluded stays unbound (the
    caller reports ``object_not_found``). Failed or ungroundable answers fall back to the first
    non-excluded option in id order, recorded with the failure."""
    records: list[PredictionRecord] = []
    for cat in needs_estimate(b):
        placed = _estimate_one(b, cat, predictor, records)
        if placed is not None:
            b = placed
    return b, records


def _estimate_one(b: Belief, cat: str, predictor: LocationPredictor,
                  records: list[PredictionRecord]) -> Belief | None:
    ex = effective_excluded(b, cat)
    rooms = [PlaceOption(r.id, r.category) for r in b.scene.rooms() if r.id not in ex]
    if not rooms:
        return None
    p = predictor.predict_room(cat, rooms, ex)
    room, why = _choose(p, rooms)
    records.append(PredictionRecord(cat, "room", p.node, room, p.raw, why, tuple(sorted(ex))))
    recs = [PlaceOption(r.id, r.category, None if is_place(r) else location(b, r.id))
            for r in candidate_places(b.scene, room) if r.id not in ex]
    if not recs:  # a room with no candidate receptacle: searching the room is the only option
        return exclude(b, cat, [room])
    roomnode = b.scene.node(room)
    p = predictor.predict_receptacle(cat, PlaceOption(roomnode.id, roomnode.category), recs, ex)
    rec, why = _choose(p, recs)
    records.append(PredictionRecord(cat, "receptacle", p.node, rec, p.raw, why, tuple(sorted(ex))))
    return _add_placeholder(b, cat, rec)


def _add_placeholder(b: Belief, cat: str, parent: str) -> Belief:
    scene = b.scene.copy()
    pn = scene.node(parent)
    nid = placeholder_id(cat)
    scene.add(Node(id=nid, category=cat, kind="object", level=pn.level + 1, room=scene.room_of(parent),
                   pickupable=True), parent, "in" if pn.container else "on")
    bound = dict(b.bound)
    bound[cat] = nid
    return evolve(b, scene=scene, bound=tuple(sorted(bound.items())), predicted=b.predicted | {nid})


# ---- progression (effects of executed actions) and UpdateGraph ---------------------------------
def relation_for(scene: Scene, parent: str) -> Relation:
    """Return the relation a node placed on ``parent`` gets: ``in`` for containers, else ``on``."""
    return "in" if scene.node(parent).container else "on"


def apply_action(b: Belief, action: Action) -> Belief:
    """Return the belief after ``action`` ran successfully (its symbolic effect)."""
    k = action.kind
    if k == "Walk":
        return evolve(b, robot_place=action.obj)
    if k == "Pick":
        return evolve(b, holding=action.obj)
    scene = b.scene.copy()
    if k == "Place":
        if action.obj in scene and action.target in scene:
            scene.move(action.obj, action.target, relation_for(scene, action.target))
        return evolve(b, scene=scene, holding=None, predicted=b.predicted - {action.obj})
    node = scene.node(action.obj)
    scene.replace_node(replace(node, open=(k == "Open")))
    opened = b.opened | {action.obj} if k == "Open" else b.opened - {action.obj}
    return evolve(b, scene=scene, opened=opened)


@dataclass(frozen=True)
class Update:
    """The result of UpdateGraph: the new belief and why a replan is needed (empty: none)."""

    belief: Belief
    reasons: tuple[str, ...] = ()


def update_belief(b: Belief, obs: Observation, task: Task) -> Update:
    """Return the belief synchronised with ``obs`` (UpdateGraph) and the replan reasons: a goal
    category bound to a newly seen node, a goal-relevant node seen elsewhere than believed, a
    predicted place found empty."""
    reasons: list[str] = []
    scene, moved = b.scene, []
    if _may_change(scene, obs.seen):  # scenes are values: copied before they change, shared otherwise
        scene = scene.copy()
        moved = _merge_seen(scene, obs.seen)
    relevant = {x for _, n in b.bound if n in b.scene for x in [n, *b.scene.ancestors(n)]
                if b.scene.node(x).kind == "object"}
    reasons += [f"moved {m}" for m in moved if m in relevant]
    nb = evolve(b, scene=scene, robot_place=obs.place, holding=obs.holding,
                 observed=b.observed | {s.id for s in obs.seen},
                 predicted=b.predicted - set(moved))
    before = dict(nb.bound)
    nb = _bind_observed(nb, task, [s.id for s in obs.seen])
    reasons += [f"found {c} as {n}" for c, n in nb.bound if before.get(c) != n]
    places = _searched_places(nb.scene, obs.searched)
    nb = evolve(nb, searched=nb.searched | places)
    for cat in nb.goal_categories:
        if nb.is_found(cat) or not places:
            continue
        had = nb.bound_id(cat)
        nb = exclude(nb, cat, places)
        if had is not None and nb.bound_id(cat) is None:
            reasons.append(f"{cat} not at {b.scene.parent(had)}")
    return Update(nb, tuple(reasons))


def _may_change(scene: Scene, seen: Sequence[SeenNode]) -> bool:
    """Return whether :func:`_merge_seen` could change ``scene``: :func:`_change` finds something
    to change for a seen node; False means merging is a no-op."""
    nodes, pred = scene.graph._node, scene.graph._pred
    for s in seen:
        if _change(nodes, pred, s):
            return True
    return False


_ADD, _REOPEN, _REHANG, _REBOX = 1, 2, 4, 8  # what merging a seen node changes (:func:`_change`)


def _change(nodes: dict, pred: dict, s: SeenNode) -> int:
    """Return what merging ``s`` changes in the scene graph whose node and predecessor dicts are
    ``nodes`` and ``pred``: ``_ADD`` (a node it lacks), else the bits ``_REOPEN`` (another open
    state), ``_REHANG`` (an object under another parent) and ``_REBOX`` (an object seen at another
    pose); 0 for nothing."""
    d = nodes.get(s.id)
    if d is None:
        return _ADD
    node = d["node"]
    obj = node.kind == "object"
    return ((_REOPEN if s.open is not None and node.open != s.open else 0)
            | (_REHANG if obj and next(iter(pred[s.id]), None) != s.parent else 0)
            | (_REBOX if obj and s.box is not None and node.box != s.box else 0))


def _merge_seen(scene: Scene, seen: Sequence[SeenNode]) -> list[str]:
    """Add/re-hang seen nodes in ``scene`` (in place; parents first); return ids that moved."""
    moved: list[str] = []
    todo = list(seen)
    while todo:
        progress, rest = False, []
        for s in todo:
            if s.parent not in scene:
                rest.append(s)
                continue
            progress = True
            change = _change(scene.graph._node, scene.graph._pred, s)
            if change == _ADD:
                pn = scene.node(s.parent)
                kind: Kind = "receptacle" if pn.kind in ("house", "room") else "object"
                pick = kind == "object" if s.pickupable is None else bool(s.pickupable)
                scene.add(Node(id=s.id, category=s.category, kind=kind, level=pn.level + 1,
                               room=scene.room_of(s.parent), box=s.box, pickupable=pick, supports=True,
                               container=bool(s.container), open=s.open), s.parent, s.relation)
                continue
            if change & (_REOPEN | _REBOX):
                node = scene.node(s.id)
                scene.replace_node(replace(node, open=s.open if change & _REOPEN else node.open,
                                           box=s.box if change & _REBOX else node.box))
            if change & _REHANG and s.parent not in scene.subtree(s.id):
                scene.move(s.id, s.parent, s.relation)
                moved.append(s.id)
        if not progress:
            break
        todo = rest
    return moved


def known_nodes(b: Belief) -> tuple[KnownNode, ...]:
    """Return the belief's observed nodes (no placeholders) as KnownNode values, in id order
    (remembered by the belief's scene until it changes)."""
    s = b.scene

    def compute() -> tuple[KnownNode, ...]:
        return tuple(KnownNode(n.id, n.category, s.parent(n.id), s.relation(n.id), n.open) for n in s.nodes()
                     if not (is_placeholder(n.id) or n.kind == "house"))

    return s.memo(("known_nodes",), compute)


def is_place(node: Node) -> bool:
    """Return whether the robot stands at ``node`` to act there: rooms and receptacles, except
    parking areas, which are acted on from their room (as ``navigation.place_of`` says)."""
    return node.kind in PLACE_KINDS and node.category != PARKING_CATEGORY


def location(b: Belief, node_id: str) -> str:
    """Return the place (receptacle or room) where ``node_id`` is acted on now; a held node is
    where the robot is."""
    s = b.scene
    for n in [node_id, *s.ancestors(node_id)]:
        if n == b.holding:
            return b.robot_place
    for n in [node_id, *s.ancestors(node_id)]:
        if is_place(s.node(n)):
            return n
    return b.robot_place
