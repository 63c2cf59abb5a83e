"""After a check, the world is where it was for the queries that come next: every body the check
moved (a simulated lift, a place-pose search, a trial) is back at its pose AND found there by
PyBullet's broadphase (overlap queries, ray tests). PyBullet's restoreState, which these checks
used before, puts bodies back without updating their broadphase bounds, so a lifted plate or a
fallen book stayed invisible to the next ray or overlap query at its true place."""

from __future__ import annotations

import pytest


import pybullet as p  # noqa: E402

from epog_cli.planning.primitives import Action  # noqa: E402
from test_executor import COUNTER, PLATE, add_object, poses, two_rooms, world  # noqa: E402
from epog_cli.scene.navigation import build_navmap  # noqa: E402


def found_where_they_are(w, nodes) -> dict[str, bool]:
    """Return, per node, whether an overlap query around its body's centre finds its body."""
    out = {}
    for n in nodes:
        b = w.bodies[n]
        c = p.getBasePositionAndOrientation(b, physicsClientId=w.cid)[0]
        near = p.getOverlappingObjects([v - 0.005 for v in c], [v + 0.005 for v in c], physicsClientId=w.cid) or []
        out[n] = b in {x[0] for x in near}
    return out


def ray_down_hits(w, node: str) -> bool:
    """Return whether a ray straight down onto the node's centre hits its body first."""
    c = p.getBasePositionAndOrientation(w.bodies[node], physicsClientId=w.cid)[0]
    hit = p.rayTest((c[0], c[1], c[2] + 1.0), (c[0], c[1], c[2] - 0.001), physicsClientId=w.cid)[0]
    return hit[0] == w.bodies[node]


@pytest.fixture()
def book_on_rim():
    s = two_rooms()
    add_object(s, "Book|x|1", PLATE, (0.97, 3.6, 0.935), (0.25, 0.2, 0.03))  # drops when the plate is lifted
    return s, build_navmap(s)


def test_a_simulated_lift_leaves_lifted_and_fallen_bodies_findable(book_on_rim):
    scene, nav = book_on_rim
    with world(scene, nav) as w:
        before = poses(w)
        exc = w.check(Action("Pick", PLATE, COUNTER))
        assert exc is not None and exc.type == "unstable"  # the lift was simulated: the book fell
        assert poses(w) == before
        assert found_where_they_are(w, [PLATE, "Book|x|1"]) == {PLATE: True, "Book|x|1": True}
        assert ray_down_hits(w, "Book|x|1")


def test_a_place_search_leaves_the_placed_subtree_findable(book_on_rim):
    scene, nav = book_on_rim
    with world(scene, nav) as w:
        assert w.step(Action("Pick", "Book|x|1", PLATE)).ok
        before = poses(w)
        w.check(Action("Place", "Book|x|1", COUNTER))  # moves the book over the counter, then back
        assert poses(w) == before
        assert found_where_they_are(w, ["Book|x|1"]) == {"Book|x|1": True}


def test_a_trial_leaves_every_body_findable(book_on_rim):
    scene, nav = book_on_rim
    with world(scene, nav) as w:
        before = poses(w)
        res = w.trial([Action("Pick", "Book|x|1", PLATE), Action("Place", "Book|x|1", "ParkingArea|1"),
                       Action("Pick", PLATE, COUNTER)])
        assert res.ok
        assert poses(w) == before and w.holding is None
        assert all(found_where_they_are(w, ["Book|x|1", PLATE]).values())
        assert ray_down_hits(w, "Book|x|1")


def test_a_lift_from_the_same_state_is_simulated_once(book_on_rim, monkeypatch):
    import epog_cli.executor.check_lift as check_lift

    scene, nav = book_on_rim
    runs = []
    real = check_lift._lift
    monkeypatch.setattr(check_lift, "_lift", lambda *a: runs.append(a[1:]) or real(*a))
    with world(scene, nav) as w:
        first = w.check(Action("Pick", PLATE, COUNTER))
        assert w.check(Action("Pick", PLATE, COUNTER)) == first and len(runs) == 1  # same world: answered
        assert w.step(Action("Walk", "room|2")).ok  # the robot moved: another world state
        assert w.step(Action("Pick", PLATE, COUNTER)).exception == first and len(runs) == 2
