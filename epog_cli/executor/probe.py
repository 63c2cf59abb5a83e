"""The geometric half of ``epog scenes stats``: which objects of a house are out of reach from
every side of their place, and which are blocked from the default approach pose (the executor's own
checks, :mod:`epog_cli.executor.checks`, in a fresh PyBullet world of the house)."""

from __future__ import annotations

from epog_cli.executor import checks

from epog_cli.executor import check_rays
from epog_cli.executor.config import ExecutorConfig
from epog_cli.executor.observe import closed_enclosure
from epog_cli.planning.primitives import Action
from epog_cli.scene.model import Scene
from epog_cli.scene.stats import Probe


def probe_scene(scene: Scene, config: ExecutorConfig = ExecutorConfig()) -> Probe:
    """Return the house's :class:`~epog_cli.scene.stats.Probe`: over its objects with a box and a
    parent, not inside a closed container, how many a Pick cannot reach and how many the rays
    from the default approach point find blocked (and by a body that cannot be picked up)."""
    from epog_cli.executor.world import World
    from epog_cli.scene.navigation import build_navmap

    nav = build_navmap(scene)
    out = {"objects": 0, "out_of_reach": 0, "blocked": 0, "blocked_by_fixed": 0}
    with World(scene, nav, start_room=nav.rooms[0], config=config) as w:
        for n in w.scene.nodes():
            parent = w.scene.parent(n.id)
            if n.kind != "object" or n.box is None or parent is None or closed_enclosure(w.scene, n.id):
                continue
            out["objects"] += 1
            a = Action("Pick", n.id, parent)
            place = w.action_place(a)
            if place not in w.nav.places or checks._reach(w, a) is not None:
                out["out_of_reach"] += 1
                continue
            exc = check_rays.blocked(w, a, n.box, set(w.scene.subtree(n.id)), n.id)
            if exc is not None:
                out["blocked"] += 1
                out["blocked_by_fixed"] += not w.scene.node(exc.objects[0]).pickupable
    return Probe(**out)
