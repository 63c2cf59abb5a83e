"""Exception injection (DESIGN.md §7): real obstacle objects placed near task-relevant objects.

:func:`plan_obstacles` returns, per (scene, task, seed), obstacles meant to raise two motion
exceptions of distinct types among all four, ``collision``, ``blocked``, ``unstable`` and
``inaccessible`` (:mod:`~epog_cli.executor.inject_access`: a goal child put in an open Box on its
receptacle, which shuts when the robot comes to pick it — a container closed after the robot last
saw it open, which its plan does not expect). Each obstacle is a pickupable ProcTHOR asset at its real size
(``assets_of_type``; types that are task categories are never used), becomes an object node of
the true scene (``Box|inj|0``...) and can be moved to a parking place by a repair:

* ``collision`` — on the goal surface: an obstacle covering the top (or interior) of a node of a
  goal relation's parent category, so the goal child finds no free pose (``Place(child, parent)``).
* ``blocked`` — a *shield* around a goal child (:mod:`~epog_cli.executor.inject_block`): up to three
  bodies on the surface it stands on, one on each side through which an approach pose in reach sees
  it, so the Pick is blocked from every pose the executor tries; the body on the nearest pose's side
  is ``Obstacle.node`` (the one the exception names; moving it away repairs it), the others
  ``Obstacle.companions``; a child too near the edge for a body in front is first pushed back on
  its receptacle (``Obstacle.shifts``) (``Pick(child, its parent)``).
* ``unstable`` — on top of a goal child, overhanging its far edge (centre of mass outside its top
  face, half of the obstacle still on it): lifting the child drops it (``Pick(child, its parent)``).
* ``inaccessible`` — around a goal child on a receptacle: a Box holding it (``Pick(child, Box)``).

Every candidate is verified in a probe :class:`~epog_cli.executor.world.World`: it must raise its
exception type naming itself and (but an inaccessible box) be picked up itself without an exception,
and once both are placed each must still do so (re-checked when the newer one is within reach of
what the older one's checks look at); finally the choice
is checked again in a fresh world built exactly as an episode builds it (a candidate failing there
is banned and the search rerun). Candidates (for ``blocked`` the goal children, whose shields are
computed lazily) are tried in an order shuffled by a generator seeded from sha256(scene id, task
name, seed), so the
same seed gives the same obstacles. When a type has no feasible candidate, the next type is used,
then a type already used on another action; a scene offering fewer feasible exceptions gets fewer
obstacles (``Obstacle.purpose`` says which).
"""

from __future__ import annotations

import functools
import hashlib
import itertools
import random
from dataclasses import dataclass
from typing import Iterator

import numpy as np

from epog_cli.executor.config import ExecutorConfig
from epog_cli.executor.geometry import top_face
from epog_cli.executor.inject_screen import Occupied, overhang_centres
from epog_cli.executor.observe import closed_enclosure
from epog_cli.planning.primitives import Action, MotionException
from epog_cli.scene.assets import Asset, assets_of_type
from epog_cli.scene.model import Box, Node, Scene
from epog_cli.scene.navigation import place_of
from epog_cli.scene.reach import approach_point

OBSTACLE_TYPES = ("Box", "Statue", "Book", "Pot", "TeddyBear", "BasketBall", "Bowl", "Vase")
TYPES = ("collision", "blocked", "unstable", "inaccessible")
MIN_TOP = 0.04  # m: an instability obstacle needs a top face at least this wide to rest on


@dataclass(frozen=True)
class Obstacle:
    """An injected object: its node, where it hangs in the graph, and what it is for.

    ``purpose`` is the exception type it is meant to raise and ``action`` the action (as text)
    that raises it in the untouched scene.
    """

    node: Node
    parent: str
    relation: str = "on"
    purpose: str = "collision"
    action: str = ""
    moves: tuple = ()  # ((node id, its new Box), ...): nodes put inside this one (inaccessible)
    companions: tuple = ()  # more nodes of this obstacle on the same parent (a blocking shield's other sides)
    shifts: tuple = ()  # ((node id, its new Box), ...): nodes moved on their own parent (pushed back, blocked)

    def nodes(self) -> tuple[Node, ...]:
        """Return every node the obstacle adds: its own, then its companions."""
        return (self.node, *self.companions)


def injection_seed(scene_id: str, task_name: str, seed: int) -> int:
    """Return the integer that seeds the obstacle choice for (scene, task, seed)."""
    h = hashlib.sha256(f"{scene_id}\x1f{task_name}\x1f{seed}".encode()).hexdigest()
    return int(h[:16], 16)


def obstacle_assets(task) -> list[Asset]:
    """Return the pickupable obstacle assets not of a task category, sorted by asset id."""
    cats = set(task.categories())
    return list(_obstacle_assets(tuple(t for t in OBSTACLE_TYPES if t not in cats)))


@functools.lru_cache(maxsize=64)
def _obstacle_assets(types: tuple[str, ...]) -> tuple[Asset, ...]:
    """Return the assets of ``types`` marked pickupable, sorted by asset id (asked once per set of types)."""
    out = [a for t in types for a in assets_of_type(t) if a.marked_pickup]
    return tuple(sorted(out, key=lambda a: a.asset_id))


def _dims(a: Asset, yaw90: bool) -> tuple[float, float, float]:
    x, up, z = a.size_xyz  # ProcTHOR (x, y-up, z) → ours (x, y, z-up)
    return (z, x, up) if yaw90 else (x, z, up)


def _node(a: Asset, nid: str, parent: Node, scene: Scene, box: Box, room: str | None = None) -> Node:
    """Return the node of an obstacle of asset ``a`` at ``box`` on ``parent`` (``room``: its room, if known)."""
    return Node(id=nid, category=a.object_type, kind="object", level=parent.level + 1,
                room=room or scene.room_of(parent.id), box=box, pickupable=True, asset_id=a.asset_id)


#: the scene's boxes as arrays, one vectorised overlap test for many candidates (the same float
#: arithmetic as :func:`~epog_cli.executor.geometry.boxes_overlap`, so the same answers)
_Occupied = Occupied


def _goal_pairs(scene: Scene, task) -> list[tuple[str, str]]:
    out = []
    for g in task.goals:
        kids = [n.id for n in scene.by_category(g.child)]
        for y in scene.by_category(g.parent):
            if y.box is None or closed_enclosure(scene, y.id) or not (y.supports or y.container):
                continue
            for c in kids:
                if scene.parent(c) != y.id and closed_enclosure(scene, c) is None:
                    out.append((c, y.id))
                    break
    return out


def _targets(scene: Scene, task) -> list[str]:
    out = []
    for cat in task.movable():
        for n in scene.by_category(cat):
            if n.pickupable and n.box is not None and scene.enclosing_container(n.id) is None:
                out.append(n.id)
    return out


def _collision(scene, nav, task, assets, nid) -> Iterator[Obstacle]:
    occupied = _Occupied(scene)
    for child, y in _goal_pairs(scene, task):
        yn = scene.node(y)
        face = top_face(yn.box, 0.02 if yn.container else 0.0)
        z0 = yn.box.bottom + 0.02 if yn.container else yn.box.top
        w, h = face[2] - face[0], face[3] - face[1]
        fits = []
        for a in assets:
            for yaw90 in (False, True):
                dx, dy, dz = _dims(a, yaw90)
                if dx >= w - 0.02 and dy >= h - 0.02 and (not yn.container or (dx <= w and dy <= h)):
                    fits.append((round(dx * dy, 6), a.asset_id, yaw90, a))
        allowed = {y, *scene.ancestors(y)}
        for _, _, yaw90, a in sorted(fits)[:6]:
            dx, dy, dz = _dims(a, yaw90)
            box = Box(((face[0] + face[2]) / 2, (face[1] + face[3]) / 2, z0 + dz / 2 + 0.001), (dx, dy, dz))
            if occupied.free(box, allowed):
                yield Obstacle(_node(a, nid, yn, scene, box), y, "in" if yn.container else "on",
                               "collision", str(Action("Place", child, y)))


def _blocked(world, nav, task, assets, nid, targets=None) -> Iterator[Obstacle]:
    """Yield blocking shields (:mod:`~epog_cli.executor.inject_block`) around goal children
    (``targets``, in that order; default: every goal child), lazily."""
    from epog_cli.executor.inject_block import pick_of, shields

    scene = world.scene
    occupied = _Occupied(scene)
    for t in _targets(scene, task) if targets is None else targets:
        rec = scene.receptacle_of(t)
        if rec is None or scene.node(rec).box is None:
            continue
        for boxes, members in shields(scene, nav, t, world.cfg, assets, occupied.free_arrays):
            rn = scene.node(rec)
            nodes = [_node(a, nid if j == 0 else f"{nid}|{j}", rn, scene, box) for j, (a, box) in enumerate(members)]
            shifts = tuple((i, b) for i, b in boxes.items() if b != scene.node(i).box)
            yield Obstacle(nodes[0], rec, "on", "blocked", pick_of(scene, t), companions=tuple(nodes[1:]),
                           shifts=shifts)


def _unstable(scene, nav, task, assets, nid) -> Iterator[Obstacle]:
    """Yield instability obstacles (module doc) on goal children, per target the assets in order."""
    for make in _unstable_deferred(scene, nav, task, assets, nid):
        yield make()


def _unstable_deferred(scene, nav, task, assets, nid) -> list:
    """Return :func:`_unstable`'s candidates, in its order, each as a function of no argument
    that returns the obstacle (built only for the few candidates the search tries)."""
    occupied = Occupied(scene)
    dims = np.array([_dims(a, False) for a in assets], dtype=float).reshape(-1, 3)
    sizes = np.repeat(dims, 2, axis=0)
    out: list = []
    for t in _targets(scene, task):
        tn = scene.node(t)
        tb = tn.box
        if scene.children(t) or min(tb.size[0], tb.size[1]) < MIN_TOP or not assets:
            continue
        ax, ay = approach_point(nav, place_of(scene, t), tb.center[:2])
        ux, uy = tb.center[0] - ax, tb.center[1] - ay  # away from the robot
        first = abs(ux) >= abs(uy)
        centres = np.stack([overhang_centres(tb, dims, first, ux, uy),
                            overhang_centres(tb, dims, not first, ux, uy)], axis=1).reshape(-1, 3)
        free = occupied.free_arrays(centres, sizes, {t, *scene.ancestors(t)}).reshape(-1, 2)
        room, action = scene.room_of(t), str(Action("Pick", t, scene.parent(t)))
        for k in np.flatnonzero(free.any(axis=1)).tolist():  # the first orientation that is free
            along_x = first if free[k, 0] else not first
            out.append(functools.partial(_unstable_obstacle, assets[k], nid, tn, scene, along_x, ux, uy, room, action))
    return out


def _unstable_obstacle(a: Asset, nid: str, tn: Node, scene: Scene, along_x: bool, ux: float, uy: float,
                       room: str, action: str) -> Obstacle:
    """Return the instability obstacle of asset ``a`` on target node ``tn`` (:func:`_overhang`)."""
    box = _overhang(tn.box, _dims(a, False), along_x, ux, uy)
    return Obstacle(_node(a, nid, tn, scene, box, room), tn.id, "on", "unstable", action)


def _overhang(tb: Box, dims, along_x: bool, ux: float, uy: float) -> Box:
    """Return an obstacle of extents ``dims`` on ``tb``, overhanging its far edge along x or y
    (away from the robot: ``(ux, uy)``) by half its own length there."""
    sign = 1.0 if (ux if along_x else uy) >= 0 else -1.0
    dx, dy, dz = dims
    half = dx / 2 if along_x else dy / 2
    off = (tb.size[0] if along_x else tb.size[1]) / 2 + half / 2
    c = (tb.center[0] + sign * off, tb.center[1]) if along_x else (tb.center[0], tb.center[1] + sign * off)
    return Box((c[0], c[1], tb.top + dz / 2 + 0.001), dims)


_MAKERS = {"collision": _collision, "unstable": _unstable_deferred}


def raised(world, ob: Obstacle) -> MotionException | None:
    """Return the exception the obstacle's action raises in ``world`` (None if none or invalid);
    for ``inaccessible``, once its box has shut (it is opened again afterwards)."""
    from epog_cli.executor import checks
    from epog_cli.planning.primitives import parse_action
    a = parse_action(ob.action)
    if ob.purpose == "inaccessible":
        if checks.invalid(world, a) or ob.node.id not in world.scene:
            return None
        world.shut(ob.node.id)
        try:
            return checks.motion(world, a)[0]
        finally:
            world.reopen(ob.node.id)
    if a.kind == "Place":
        c = closed_enclosure(world.scene, a.target)
        return MotionException("inaccessible", a, (c,)) if c else checks.place_pose(world, a)[1]
    if checks.invalid(world, a):
        return None
    return checks.motion(world, a)[0]


def _works(world, ob: Obstacle) -> bool:
    """Return whether ``ob`` (in ``world``) raises its exception naming itself, and — but for an
    inaccessible box, which holds its target — can itself be picked up without one (a repair
    that moves it away meets no second exception)."""
    if ob.purpose == "inaccessible":
        from epog_cli.executor.inject_access import works
        return works(world, ob)
    if ob.purpose == "blocked":
        from epog_cli.executor.inject_block import works as shield_works
        ok = shield_works(world, ob)
    else:
        exc = raised(world, ob)
        ok = exc is not None and exc.type == ob.purpose and exc.objects[:1] == (ob.node.id,)
    return ok and _removable(world, ob)


def _removable(world, ob: Obstacle) -> bool:
    """Return whether ``Pick(ob's node, its parent)`` is valid and raises no motion exception."""
    from epog_cli.executor import checks
    a = Action("Pick", ob.node.id, world.scene.parent(ob.node.id))
    return checks.invalid(world, a) is None and checks.motion(world, a)[0] is None


def plan_obstacles(scene: Scene, task, seed: int, *, nav=None, config: ExecutorConfig = ExecutorConfig(),
                   count: int = 2, max_trials: int = 40) -> list[Obstacle]:
    """Return up to ``count`` verified obstacles for (scene, task, seed) (see the module doc)."""
    from epog_cli.executor.world import World
    from epog_cli.scene.navigation import build_navmap
    nav = nav or build_navmap(scene)
    banned: set[tuple[str, str, str]] = set()
    for _ in range(4):
        chosen = _search(scene, nav, task, seed, config, count, max_trials, banned)
        with World(scene, nav, start_room=nav.rooms[0], obstacles=chosen, config=config) as fresh:
            failed = [o for o in chosen if not _works(fresh, o)]
        if not failed:
            return chosen
        banned |= {_key(o) for o in failed}
    return [o for o in chosen if o not in failed]


def _key(ob: Obstacle) -> tuple[str, str, str]:
    return (ob.purpose, ob.action, ob.node.asset_id or "")


def _search(scene, nav, task, seed, config, count, max_trials, banned) -> list[Obstacle]:
    """Return the obstacles chosen by one seeded search in a probe world."""
    from epog_cli.executor.world import World
    rng = random.Random(injection_seed(scene.id, task.name, seed))
    types = list(TYPES)
    rng.shuffle(types)
    assets = obstacle_assets(task)
    chosen: list[Obstacle] = []
    with World(scene, nav, start_room=nav.rooms[0], config=config) as world:
        for second in (False, True):  # distinct types first; then repeat types on other actions
            for kind in types:
                if len(chosen) >= count or (not second and any(o.purpose == kind for o in chosen)):
                    continue
                ob = _first_working(world, nav, task, assets, kind, chosen, rng, max_trials, banned)
                if ob is not None:
                    chosen.append(ob)
    return chosen


def _first_working(world, nav, task, assets, kind, chosen, rng, max_trials, banned) -> Obstacle | None:
    k = len(chosen)
    used = {o.action for o in chosen}
    shuffled = list(assets)
    rng.shuffle(shuffled)
    if kind == "inaccessible":
        from epog_cli.executor.inject_access import BOX_TYPE, access_candidates
        occupied = _Occupied(world.scene)
        cands = list(access_candidates(world.scene, task, [a for a in shuffled if a.object_type == BOX_TYPE],
                                       f"{BOX_TYPE}|inj|{k}", world.cfg.wall_m, occupied.free_arrays))
    elif kind == "blocked":  # shields are costly to compute: the targets in a seeded order, lazily
        targets = _targets(world.scene, task)
        rng.shuffle(targets)
        cands = _blocked(world, nav, task, shuffled, f"inj|{k}", targets)
    else:
        cands = list(_MAKERS[kind](world.scene, nav, task, shuffled, f"inj|{k}"))
    if isinstance(cands, list):
        rng.shuffle(cands)
    for ob in itertools.islice(cands, max_trials):
        ob = ob() if callable(ob) else ob
        ob = _renamed(ob, f"{ob.node.category}|inj|{k}")
        if any(n.id in world.scene for n in ob.nodes()) or ob.action in used or _key(ob) in banned:
            continue
        world.add_obstacle(ob)
        if _works(world, ob) and all(_works(world, o) for o in chosen if _near(world, ob, o)):
            return ob
        world.remove_obstacle(ob)
    return None


def _zone(world, ob: Obstacle) -> list[Box]:
    """Return the boxes around which ``ob``'s checks look: its bodies, and its action's nodes."""
    from epog_cli.planning.primitives import parse_action
    a = parse_action(ob.action)
    ids = [n.id for n in ob.nodes()] + [i for i in (a.obj, a.target) if i is not None]
    return [world.scene.node(i).box for i in ids if i in world.scene and world.scene.node(i).box is not None]


def _near(world, new: Obstacle, old: Obstacle) -> bool:
    """Return whether ``new`` can change what ``old``'s checks see: a body of it (or a node it
    moves) within reach (plus a metre) of what ``old`` looks at. Farther, no ray from a pose in
    reach, no placed pose and no lifted body meets it; the fresh world checks everything at the end."""
    mine = [n.box for n in new.nodes()] + [b for _, b in (*new.moves, *new.shifts)]
    margin = world.cfg.reach_m + 1.0
    for a in mine:
        for b in _zone(world, old):
            if all(abs(a.center[i] - b.center[i]) <= (a.size[i] + b.size[i]) / 2 + margin for i in (0, 1)):
                return True
    return False


def _renamed(ob: Obstacle, nid: str) -> Obstacle:
    """Return ``ob`` with its node called ``nid`` and its companions ``<category>|<nid's tail>|1``, ..."""
    from dataclasses import replace
    tail = nid.split("|", 1)[1]
    return replace(ob, node=replace(ob.node, id=nid),
                   companions=tuple(replace(c, id=f"{c.category}|{tail}|{j}") for j, c in enumerate(ob.companions, 1)))
