"""Action validity and the four motion exceptions, from the PyBullet geometry (paper Fig. 4).

Checks run before an action and leave the world as they found it (bodies they move are put
back at their poses, at rest). Order: Pick — inaccessible, blocked, unstable;
Place — inaccessible, then the pose search (collision or blocked); Open/Close — inaccessible.
The first that fires is returned as ``MotionException(type, action, objects)``, ``objects[0]``
being the offending body's node id (for ``inaccessible``: the closed container).

Validity (:func:`invalid`) comes first: unknown nodes, one hand (Pick needs an empty hand and the
true parent; Place needs the object in the hand and a target that supports or contains),
Open/Close only on openable nodes in the other state (a full hand may open and close), and
reach: a Pick or Place target farther than ``reach_m`` from every approach cell of its place is
an error (distance to its footprint: for furniture with ``parts``, to the nearest arm).

Like a mobile manipulator, a Pick or Place is tried from every *approach pose* in reach — the
centres of its place's approach cells, nearest to the target first (``scene.reach.approach_poses``)
— before a ``blocked`` or ``collision`` exception is raised; the exception is the one seen from
the nearest pose (for Place: the nearest with a spot in reach), naming its offending body. The
other checks (inaccessible, unstable) do not depend on where the base stands.

* **inaccessible** — picking something enclosed by a closed container, or placing into (or onto
  something inside) one; opening/closing a container that sits inside a closed one.
* **blocked** — rays from the approach pose to the target (:mod:`~epog_cli.executor.check_rays`).
* **collision** — the search for a free pose on the target (:mod:`~epog_cli.executor.check_place`).
* **unstable** — a simulated lift (:mod:`~epog_cli.executor.check_lift`).

Every check reads its world through :class:`~epog_cli.executor.worldview.WorldView`: the executor's true
world and a robot's model world (``executor.model``) alike.
"""
from __future__ import annotations

import math

from epog_cli.executor import check_lift, check_place, check_rays
from epog_cli.executor.observe import closed_enclosure
from epog_cli.executor.worldview import WorldView, poses_in_reach
from epog_cli.planning.primitives import Action, MotionException, out_of_reach_error
from epog_cli.scene.navigation import place_of


# ---- validity ---------------------------------------------------------------------------------
def invalid(world: WorldView, action: Action) -> str | None:
    """Return why action ``action`` is not valid in world ``world`` (a short sentence), or None."""
    s = world.scene
    for i in (action.obj, action.target):
        if i is not None and i not in s:
            return f"unknown node {i}"
    if action.kind == "Walk":
        if s.node(action.obj).kind not in ("room", "receptacle"):
            return f"{action.obj} is not a place (walk to a room or a receptacle)"
    else:
        why = _precondition(world, action)
        if why:
            return why
    place = world.action_place(action)
    if place not in world.nav.places or math.isinf(world.nav.distance(world.robot_place, place)):
        return f"{place} cannot be reached from {world.robot_place}"
    if action.kind in ("Pick", "Place"):
        return _reach(world, action)
    return None


def _precondition(world: WorldView, action: Action) -> str | None:
    s, x = world.scene, world.scene.node(action.obj)
    if action.kind == "Pick":
        if x.kind != "object" or not x.pickupable:
            return f"{action.obj} cannot be picked up"
        if world.holding is not None:
            return f"the hand already holds {world.holding}"
        if s.parent(action.obj) != action.target:
            return f"{action.obj} is not on or in {action.target}"
    elif action.kind == "Place":
        if world.holding is None:
            return "the hand is empty"
        if world.holding != action.obj:
            return f"the hand holds {world.holding}, not {action.obj}"
        y = s.node(action.target)
        if y.kind not in ("receptacle", "object") or not (y.supports or y.container) or y.box is None:
            return f"{action.target} cannot support objects"
        if action.target in s.subtree(action.obj):
            return f"{action.obj} cannot be placed on itself or on what it carries"
    else:
        if not x.openable:
            return f"{action.obj} cannot be opened or closed"
        if action.kind == "Open" and x.open:
            return f"{action.obj} is already open"
        if action.kind == "Close" and not x.open:
            return f"{action.obj} is already closed"
    return None


def _reach(world: WorldView, action: Action) -> str | None:
    node = action.obj if action.kind == "Pick" else action.target
    if not poses_in_reach(world, node):
        return out_of_reach_error(node, place_of(world.scene, node))
    return None


# ---- dispatch ---------------------------------------------------------------------------------
def motion(world: WorldView, action: Action) -> tuple[MotionException | None, dict | None]:
    """Return (the first motion exception of valid action ``action``, or None; the execution plan —
    for Place ``{"center", "yaw90"}``, else ``{}``)."""
    s = world.scene
    if action.kind == "Pick":
        c = closed_enclosure(s, action.obj)
        if c:
            return MotionException("inaccessible", action, (c,)), None
        exc = check_rays.pick_blocked(world, action)
        return (exc or check_lift.unstable(world, action)), {}
    if action.kind == "Place":
        y = s.node(action.target)
        c = action.target if (y.container and y.open is False) else closed_enclosure(s, action.target)
        if c:
            return MotionException("inaccessible", action, (c,)), None
        plan, exc = check_place.place_pose(world, action)
        return exc, plan
    if action.kind in ("Open", "Close"):
        c = closed_enclosure(s, action.obj)
        if c:
            return MotionException("inaccessible", action, (c,)), None
    return None, {}
