"""Blocking from the world: a shield of real obstacles on every side a goal child is reached from
(executor/inject_block.py), so the Pick is blocked from every approach pose the executor tries, and
moving the body the exception names away repairs it."""

from __future__ import annotations

import random
import sys
from pathlib import Path

import numpy as np
import pytest


sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_executor import BREAD, BREAKFAST, COUNTER, two_rooms  # noqa: E402

from epog_cli.bench.scene_cache import obstacle_from_dict, obstacle_to_dict  # noqa: E402
from epog_cli.executor import bodies as B  # noqa: E402
from epog_cli.executor import checks  # noqa: E402
from epog_cli.executor import worldview
from epog_cli.executor import check_rays
from epog_cli.executor.config import ExecutorConfig  # noqa: E402
from epog_cli.executor.inject import _blocked, _renamed, obstacle_assets, plan_obstacles  # noqa: E402
from epog_cli.executor.inject_block import Sight, ray_hits, reach_poses, works  # noqa: E402
from epog_cli.executor.world import World  # noqa: E402
from epog_cli.planning.primitives import Action, parse_action  # noqa: E402
from epog_cli.scene.model import Box  # noqa: E402
from epog_cli.scene.navigation import build_navmap  # noqa: E402


def _entry_by_sampling(o, e, lo, hi, n=4001) -> float:
    """The first sample fraction of segment o→e inside box [lo, hi] (inf if none): brute force."""
    ts = np.linspace(0.0, 1.0, n)
    pts = o[None] + ts[:, None] * (e - o)[None]
    inside = ((pts >= lo) & (pts <= hi)).all(axis=1)
    return float(ts[inside.argmax()]) if inside.any() else np.inf


def test_ray_box_entry_matches_sampling_along_the_segment():
    rng = np.random.default_rng(7)
    o, e = rng.uniform(-1, 1, (60, 3)), rng.uniform(-1, 1, (60, 3))
    e[::7, 2] = o[::7, 2]  # some rays run flat (parallel to the z slabs)
    c, h = rng.uniform(-0.8, 0.8, (9, 3)), rng.uniform(0.05, 0.5, (9, 3))
    t = ray_hits(o, e, c - h, c + h)
    assert t.shape == (60, 9)
    hits = 0
    for r in range(60):
        for b in range(9):
            brute = _entry_by_sampling(o[r], e[r], c[b] - h[b], c[b] + h[b])
            if np.isinf(brute):
                assert np.isinf(t[r, b]) or t[r, b] > 1 - 1e-3 or _grazes(o[r], e[r], c[b], h[b], t[r, b])
            else:
                hits += 1
                assert t[r, b] == pytest.approx(brute, abs=1 / 4000 + 1e-9)
    assert hits > 30  # the case is not vacuous


def _grazes(o, e, c, h, t) -> bool:
    """Whether the segment only touches the box (between two samples): its point at t is on it."""
    p = o + t * (e - o)
    return bool((np.abs(p - c) <= h + 1e-9).all())


def _shield(scene, nav, target=BREAD):
    """Return the first verified shield around ``target`` in a probe world of ``scene``."""
    assets = obstacle_assets(BREAKFAST)
    random.Random(3).shuffle(assets)
    with World(scene, nav, start_room="room|1") as w:
        for ob in _blocked(w, nav, BREAKFAST, assets, "inj|0"):
            ob = _renamed(ob, f"{ob.node.category}|inj|0")
            if ob.action != str(Action("Pick", target, COUNTER)):
                continue
            w.add_obstacle(ob)
            ok = works(w, ob)
            w.remove_obstacle(ob)
            if ok:
                return ob
    raise AssertionError(f"no verified shield around {target}")


def test_a_shield_blocks_every_approach_pose_and_moving_the_named_body_repairs_it():
    scene = two_rooms()
    nav = build_navmap(scene)
    ob = _shield(scene, nav)
    assert ob.purpose == "blocked" and all(n.pickupable and "|inj|0" in n.id for n in ob.nodes())
    assert len({n.id for n in ob.nodes()}) == len(ob.nodes())
    pick = Action("Pick", BREAD, COUNTER)
    with World(scene, nav, start_room="room|1", obstacles=[ob]) as w:
        bread = w.scene.node(BREAD).box
        poses = worldview.poses_in_reach(w, BREAD)
        assert len(poses) > 3
        for ap in poses:  # brute force over the poses: each one's own rays are blocked
            assert check_rays.blocked(w, pick, bread, {BREAD}, BREAD, ap) is not None, ap
        exc = w.check(pick)
        assert exc is not None and exc.type == "blocked" and exc.objects == (ob.node.id,)
        # the repair: the named body goes elsewhere, then the Pick runs
        assert w.step(Action("Pick", ob.node.id, COUNTER)).ok
        assert w.step(Action("Place", ob.node.id, w.parking_place("room|1"))).ok
        assert w.step(pick).ok and w.holding == BREAD


def test_the_numpy_rays_agree_with_the_executor_pose_by_pose():
    scene = two_rooms()
    nav = build_navmap(scene)
    ob = _shield(scene, nav)
    cfg = ExecutorConfig()
    pick = Action("Pick", BREAD, COUNTER)
    with World(scene, nav, start_room="room|1", obstacles=[ob]) as w:
        bread = w.scene.node(BREAD).box
        poses = worldview.poses_in_reach(w, BREAD)
        assert poses == reach_poses(nav, w.scene, BREAD, bread, cfg.reach_m)
        for keep in range(len(ob.nodes()) + 1):  # the shield, then with one body less each time
            shown = [n for j, n in enumerate(ob.nodes()) if j != keep]
            hidden = [n for n in ob.nodes() if n not in shown]
            bare = w.scene.copy()
            for n in hidden:
                bare.remove(n.id)
            sight = Sight(bare, BREAD, {BREAD: bread}, poses, cfg)
            predicted = sight.blocked_by(())
            for n in hidden:
                B.set_group(w.cid, w.bodies[n.id], B.HIDDEN)
            try:
                seen = [check_rays.blocked(w, pick, bread, {BREAD}, BREAD, ap) is not None for ap in poses]
            finally:
                for n in hidden:
                    B.set_group(w.cid, w.bodies[n.id], B.OBJECT)
            assert list(predicted) == seen


def test_a_target_at_the_front_edge_is_pushed_back_behind_its_shield():
    scene = two_rooms()
    edge = scene.node(COUNTER).box.footprint()[1]  # the counter's front (south) edge
    b = scene.node(BREAD).box
    scene.replace_node(_with_box(scene.node(BREAD), Box((b.center[0], edge + b.size[1] / 2 + 0.01, b.center[2]), b.size)))
    nav = build_navmap(scene)
    ob = _shield(scene, nav)
    (moved, where), = ob.shifts
    assert moved == BREAD and where.center[1] > scene.node(BREAD).box.center[1] + 0.05  # pushed back, north
    assert where.center[0] == b.center[0] and where.size == b.size and where.bottom == pytest.approx(b.bottom)
    with World(scene, nav, start_room="room|1", obstacles=[ob]) as w:
        assert w.scene.node(BREAD).box == where and w.scene.parent(BREAD) == COUNTER
        exc = w.check(Action("Pick", BREAD, COUNTER))
        assert exc is not None and exc.type == "blocked" and exc.objects == (ob.node.id,)
    with World(scene, nav, start_room="room|1") as w:  # a probe world: add, then remove restores it
        w.add_obstacle(ob)
        assert w.scene.node(BREAD).box == where
        w.remove_obstacle(ob)
        assert w.scene.node(BREAD).box == scene.node(BREAD).box
        assert all(n.id not in w.scene for n in ob.nodes())
        assert w.check(Action("Pick", BREAD, COUNTER)) is None


def _with_box(node, box):
    from dataclasses import replace
    return replace(node, box=box)


def test_shields_round_trip_through_the_scene_cache():
    scene = two_rooms()
    edge = scene.node(COUNTER).box.footprint()[1]
    b = scene.node(BREAD).box
    scene.replace_node(_with_box(scene.node(BREAD), Box((b.center[0], edge + b.size[1] / 2 + 0.01, b.center[2]), b.size)))
    ob = _shield(scene, build_navmap(scene))
    assert ob.companions and ob.shifts
    assert obstacle_from_dict(obstacle_to_dict(ob)) == ob


def test_injection_draws_blocking_and_it_fires_in_the_world():
    scene = two_rooms()
    nav = build_navmap(scene)
    got = [(seed, o) for seed in range(8) for o in plan_obstacles(scene, BREAKFAST, seed, nav=nav)
           if o.purpose == "blocked"]
    assert got, "blocking is drawn for some seed"
    for seed, o in got:
        obs = plan_obstacles(scene, BREAKFAST, seed, nav=nav)
        with World(scene, nav, start_room="room|1", obstacles=obs) as w:
            exc = w.check(parse_action(o.action))
            assert exc is not None and exc.type == "blocked" and exc.objects == (o.node.id,)


def test_an_obstacle_whose_own_pick_would_fail_is_refused():
    from epog_cli.executor.inject import Obstacle, _removable, _works
    from epog_cli.scene.model import Node

    scene = two_rooms()
    nav = build_navmap(scene)
    ob = _shield(scene, nav)
    lead = ob.node.box
    # a book resting on the lead, overhanging its edge: lifting the lead away would drop it
    book = Box((lead.center[0] + lead.size[0] / 2 + 0.06, lead.center[1], lead.top + 0.016), (0.25, 0.2, 0.03))
    rider = Obstacle(Node("Book|x|9", "Book", "object", ob.node.level + 1, room="room|1", box=book, pickupable=True),
                     ob.node.id, "on", "unstable", "")
    with World(scene, nav, start_room="room|1") as w:
        w.add_obstacle(ob)
        assert _removable(w, ob) and _works(w, ob)
        w.add_obstacle(rider)
        exc = checks.motion(w, Action("Pick", ob.node.id, COUNTER))[0]
        assert exc is not None and exc.type == "unstable"
        assert not _removable(w, ob) and not _works(w, ob)
