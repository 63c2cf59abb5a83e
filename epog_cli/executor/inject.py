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
* ``unstable`` — a bridge (:mod:`~epog_cli.executor.inject_unstable`): a plank lying across a gap
  between a goal child's far side and a prop of the child's height; it rests on both, and tips into the
  gap when the child is lifted (``Pick(child, its parent)``).
* ``inaccessible`` — around a goal child on a receptacle: a Box holding it (``Pick(child, Box)``).

Every candidate is verified in a probe :class:`~epog_cli.executor.world.World`: it must rest (the rest
test, :mod:`~epog_cli.executor.rest`), raise its exception type naming itself and (but an inaccessible
box) be picked up itself without an exception,
and once both are placed each must still do so (re-checked when the newer one is within reach of
what the older one's checks look at); finally the choice
is checked again in a fresh world built exactly as an episode builds it (a candidate failing there
is banned and the search rerun). Candidates (for ``blocked`` the goal children, whose shields are
computed lazily) are tried in an order shuffled by a generator seeded from sha256(the scene's
content digest, task name, seed) (:func:`injection_seed`), so the same house, task and seed give the
same obstacles whatever the house's id or set folder. When a type has no feasible candidate, the next type is used,
then a type already used on another action; a scene offering fewer feasible exceptions gets fewer
obstacles (``Obstacle.purpose`` says which).
"""

from __future__ import annotations

import functools
import hashlib
import itertools
import random
from typing import Any, Callable, Iterable, Iterator


from epog_cli.executor.config import ExecutorConfig
from epog_cli.executor.geometry import top_face
from epog_cli.executor.inject_screen import Occupied
from epog_cli.executor.inject_unstable import candidates as bridge_candidates
from epog_cli.executor.obstacle import Obstacle, dims as _dims, goal_children as _targets, obstacle_node as _node
from epog_cli.executor.observe import closed_enclosure
from epog_cli.planning.primitives import Action, MotionException
from epog_cli.scene.assets import Asset, assets_of_type
from epog_cli.scene.model import Box, Scene

OBSTACLE_TYPES = ("Box", "Statue", "Book", "Pot", "TeddyBear", "BasketBall", "Bowl", "Vase")
TYPES = ("collision", "blocked", "unstable", "inaccessible")
MIN_TOP = 0.04  # m: an instability obstacle needs a top face at least this wide to rest on


def injection_seed(content: str, task_name: str, seed: int) -> int:
    """Return the integer that seeds the obstacle choice for (the scene's content digest,
    ``scene.io.content_digest``; the task; the seed) — never the scene's id or its set's folder."""
    h = hashlib.sha256(f"{content}\x1f{task_name}\x1f{seed}".encode()).hexdigest()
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


_MAKERS = {"collision": _collision, "unstable": bridge_candidates}


def raised(world, ob: Obstacle) -> MotionException | None:
    """Return the exception the obstacle's action raises in ``world`` (None if none or invalid);
    for ``inaccessible``, once its box has shut (it is opened again afterwards)."""
    from epog_cli.executor import checks
    from epog_cli.executor import check_place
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
        return MotionException("inaccessible", a, (c,)) if c else check_place.place_pose(world, a)[1]
    if checks.invalid(world, a):
        return None
    return checks.motion(world, a)[0]


def _works(world, ob: Obstacle) -> bool:
    """Return whether ``ob`` (in ``world``) raises its exception naming itself, and — but for an
    inaccessible box, which holds its target — can itself be picked up without one (a repair
    that moves it away meets no second exception); and whether it rests (:func:`rests`)."""
    if ob.purpose == "inaccessible":
        from epog_cli.executor.inject_access import works
        return works(world, ob) and rests(world, ob)
    if ob.purpose == "blocked":
        from epog_cli.executor.inject_block import works as shield_works
        ok = shield_works(world, ob)
    else:
        exc = raised(world, ob)
        ok = exc is not None and exc.type == ob.purpose and exc.objects[:1] == (ob.node.id,)
    return ok and _removable(world, ob) and rests(world, ob)


def rests(world, ob: Obstacle) -> bool:
    """Return whether the bodies ``ob`` adds (and those it moves) stay put in the rest test: 2 s of
    gravity with no action (:func:`~epog_cli.executor.rest.settle`), the rest of the world held."""
    from epog_cli.executor.rest import settle
    ids = {n.id for n in ob.nodes()} | {m for m, _ in (*ob.moves, *ob.shifts)}
    return not settle(world, nodes=ids)


def _removable(world, ob: Obstacle) -> bool:
    """Return whether ``Pick(ob's node, its parent)`` is valid and raises no motion exception."""
    from epog_cli.executor import checks
    a = Action("Pick", ob.node.id, world.scene.parent(ob.node.id))
    return checks.invalid(world, a) is None and checks.motion(world, a)[0] is None


def plan_obstacles(scene: Scene, task, seed: int, *, nav=None, config: ExecutorConfig = ExecutorConfig(),
                   count: int | None = None, max_trials: int = 40,
                   accept: Callable[[list[Obstacle]], bool] | None = None) -> list[Obstacle]:
    """Return up to ``count`` (default: ``config.exceptions_per_episode``) verified obstacles for
    (scene, task, seed) (see the module doc); with ``config.compound`` they come in pairs on one action.

    ``accept`` is the benchmark's fairness test (``bench.fair_injection``): a choice it refuses — the
    task, feasible without it, cannot be done with it — is not returned; the obstacles it blames are
    banned and the search is run again (at most :data:`ROUNDS` times), then the largest prefix it
    accepts is kept."""
    from epog_cli.executor.world import World
    from epog_cli.scene.io import content_digest
    from epog_cli.scene.navigation import build_navmap

    nav = nav or build_navmap(scene)
    count = config.exceptions_per_episode if count is None else count
    if count <= 0:
        return []
    draws = injection_seed(content_digest(scene), task.name, seed)
    banned: set[tuple[str, str, str]] = set()
    chosen: list[Obstacle] = []
    for _ in range(ROUNDS):
        chosen = _search(scene, nav, task, draws, config, count, max_trials, banned)
        with World(scene, nav, start_room=nav.rooms[0], obstacles=chosen, config=config) as fresh:
            failed = [o for o in chosen if not _works_among(fresh, o, chosen)]
        if failed:
            banned |= {_key(o) for o in failed}
            chosen = [o for o in chosen if o not in failed]
            continue
        if accept is None or accept(chosen):
            return chosen
        blamed = [o for o in chosen if not accept([o])] or chosen[-1:]
        banned |= {_key(o) for o in blamed}
    keep: list[Obstacle] = []
    for o in chosen:
        if accept is None or accept(keep + [o]):
            keep.append(o)
    return keep


ROUNDS = 4  # searches of one plan_obstacles, each banning what the last one's checks refused


def _key(ob: Obstacle) -> tuple[str, str, str]:
    return (ob.purpose, ob.action, ob.node.asset_id or "")


def _search(scene, nav, task, seed, config, count, max_trials, banned) -> list[Obstacle]:
    """Return the obstacles chosen by one search in a probe world, its draws from ``seed``
    (:func:`injection_seed`): distinct types on distinct actions first, then types again on other
    actions; with ``config.compound`` every second obstacle is its predecessor's partner — another
    type on the same action (blocked and unstable on one Pick) — when one works there."""
    from epog_cli.executor.world import World
    rng = random.Random(seed)
    types = list(TYPES)
    rng.shuffle(types)
    assets = obstacle_assets(task)
    chosen: list[Obstacle] = []
    with World(scene, nav, start_room=nav.rooms[0], config=config) as world:
        if config.compound:
            _pairs(world, nav, task, assets, [k for k in types if k in PAIRABLE], chosen, rng, max_trials,
                   banned, count)
        for second in (False, True):
            for kind in types:
                if len(chosen) >= count or (not second and any(o.purpose == kind for o in chosen)):
                    continue
                ob = _first_working(world, nav, task, assets, kind, chosen, rng, max_trials, banned)
                if ob is not None:
                    chosen.append(ob)
    return chosen


PAIRABLE = ("blocked", "unstable")  # the types that can fire on one action (a Pick): a compound pair
PAIR_TRIES = 6  # first obstacles of a pair tried, per type, before the pair is given up


def _pairs(world, nav, task, assets, kinds, chosen, rng, max_trials, banned, count) -> None:
    """Add compound pairs to ``chosen`` (in ``world``) while two more fit in ``count``: an obstacle of
    one of ``kinds``, then one of the other kind on the same action; a first obstacle with no partner
    is taken away again and another tried (at most :data:`PAIR_TRIES` per kind)."""
    skip = set(banned)
    for kind in kinds:
        tries = 0
        while len(chosen) + 2 <= count and tries < PAIR_TRIES:
            tries += 1
            first = _first_working(world, nav, task, assets, kind, chosen, rng, max_trials, skip)
            if first is None:
                break
            chosen.append(first)
            mate = next((m for k in kinds if k != kind for m in
                         [_first_working(world, nav, task, assets, k, chosen, rng, max_trials, banned,
                                         on=first.action)] if m is not None), None)
            if mate is not None:
                chosen.append(mate)
                continue
            chosen.pop()
            world.remove_obstacle(first)
            skip.add(_key(first))


def _first_working(world, nav, task, assets, kind, chosen, rng, max_trials, banned, on: str | None = None
                   ) -> Obstacle | None:
    """Return the first candidate of ``kind`` (seeded order) that works in ``world`` beside
    ``chosen`` and is added to it, else None; ``on``: only on that action (a compound partner)."""
    k = len(chosen)
    used = {o.action for o in chosen}
    shuffled = list(assets)
    rng.shuffle(shuffled)
    cands: Iterable[Any]
    if kind == "inaccessible":
        from epog_cli.executor.inject_access import BOX_TYPE, access_candidates
        occupied = _Occupied(world.scene)
        cands = list(access_candidates(world.scene, task, [a for a in shuffled if a.object_type == BOX_TYPE],
                                       f"{BOX_TYPE}|inj|{k}", world.cfg.wall_m, occupied.free_arrays))
    elif kind == "blocked":  # shields are costly to compute: the targets in a seeded order, lazily
        targets = _targets(world.scene, task)
        rng.shuffle(targets)
        if on is not None:
            targets = [t for t in targets if on.startswith(f"Pick({t}, ")]
        cands = _blocked(world, nav, task, shuffled, f"inj|{k}", targets)
    else:
        cands = list(_MAKERS[kind](world.scene, nav, task, shuffled, f"inj|{k}"))
    if isinstance(cands, list):
        rng.shuffle(cands)
    if on is not None:
        cands = (ob for ob in (c() if callable(c) else c for c in cands) if ob.action == on)
    for ob in itertools.islice(cands, max_trials):
        ob = ob() if callable(ob) else ob
        ob = _renamed(ob, f"{ob.node.category}|inj|{k}")
        if any(n.id in world.scene for n in ob.nodes()) or _key(ob) in banned \
                or (ob.action != on if on is not None else ob.action in used):
            continue
        world.add_obstacle(ob)
        placed = chosen + [ob]
        if _works_among(world, ob, placed) and all(_works_among(world, o, placed) for o in chosen
                                                   if o.action == ob.action or _near(world, ob, o)):
            return ob
        world.remove_obstacle(ob)
    return None


def _works_among(world, ob: Obstacle, chosen: list[Obstacle]) -> bool:
    """Return whether ``ob`` works (:func:`_works`) in ``world`` with the ``chosen`` obstacles, its
    compound partners (the others on its action) taken away while it is checked — the action raises
    the first of them; ``ob`` is met once that one is repaired — and, with partners, whether the
    action then raises an exception naming one of them."""
    mates = [o for o in chosen if o is not ob and o.action == ob.action]
    if not mates:
        return _works(world, ob)
    first = raised(world, ob)
    ours = {n.id for o in (ob, *mates) for n in o.nodes()}
    for m in mates:  # its bodies go; what it moved (a child a shield pushed back) stays where it was put
        world.remove_obstacle(m, moves=False)
    try:
        return first is not None and first.objects[:1] != () and first.objects[0] in ours and _works(world, ob)
    finally:
        for m in mates:
            world.add_obstacle(m, moves=False)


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
