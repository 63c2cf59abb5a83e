"""Inaccessibility from the world: a goal child in an open Box that shuts when the robot comes
to pick it (a container closed after the robot last saw it open); the planner's repair opens it."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_executor import BREAD, BREAKFAST, COUNTER, two_rooms  # noqa: E402

from epog_cli.bench.scene_cache import obstacle_from_dict, obstacle_to_dict  # noqa: E402
from epog_cli.executor.inject import _Occupied  # noqa: E402
from epog_cli.executor.inject_access import access_candidates, box_assets, works  # noqa: E402
from epog_cli.executor.world import World  # noqa: E402
from epog_cli.planning.primitives import Action  # noqa: E402
from epog_cli.scene.navigation import build_navmap  # noqa: E402


def _bread_box(scene):
    occ = _Occupied(scene)
    cands = [o for o in access_candidates(scene, BREAKFAST, box_assets(BREAKFAST), "Box|inj|0", 0.02,
                                          occ.free_arrays)
             if o.action == f"Pick({BREAD}, Box|inj|0)"]
    assert cands, "a Box asset fits around the bread"
    return cands[0]


def test_the_box_shuts_when_the_robot_comes_to_pick_and_opening_it_repairs():
    s = two_rooms()
    ob = _bread_box(s)
    (moved, inside), = ob.moves
    assert moved == BREAD and ob.parent == COUNTER and ob.node.open is True and ob.node.container
    bx = ob.node.box
    assert all(abs(inside.center[i] - bx.center[i]) + inside.size[i] / 2 <= bx.size[i] / 2 for i in (0, 1))
    assert bx.bottom < inside.bottom and inside.top <= bx.top  # standing on the floor, under the lid
    with World(s, build_navmap(s), start_room="room|2", obstacles=[ob]) as w:
        assert w.scene.parent(BREAD) == "Box|inj|0" and "Box|inj|0" not in w.lids  # open: no lid on
        assert works(w, ob) and "Box|inj|0" not in w.lids  # the check put it back open
        pick = Action("Pick", BREAD, "Box|inj|0")
        # a trial springs it too, and leaves it armed and open
        t = w.trial([pick])
        assert not t.ok and "Box|inj|0 is closed" in t.finding
        assert w.scene.node("Box|inj|0").open is True
        res = w.step(pick)
        assert res.exception is not None and res.exception.type == "inaccessible"
        assert res.exception.objects == ("Box|inj|0",) and "Box|inj|0" in w.lids  # the real lid is on
        assert w.step(Action("Open", "Box|inj|0")).ok
        assert w.step(pick).ok and w.holding == BREAD  # once opened it stays open


def test_obstacles_with_moves_round_trip_through_the_scene_cache():
    ob = _bread_box(two_rooms())
    assert obstacle_from_dict(obstacle_to_dict(ob)) == ob


def test_paper_scene_injection_draws_inaccessibility_among_the_four_types():
    from epog_cli.config import load_config, to_container
    from epog_cli.executor.inject import TYPES, plan_obstacles
    from epog_cli.scene.catalog import resolve_scene
    from epog_cli.scene.io import load_scene
    from epog_cli.scene.tasks import Task

    assert set(TYPES) == {"collision", "blocked", "unstable", "inaccessible"}
    scene = load_scene(resolve_scene("paper/bedroom_work_01"))
    task = Task.from_mapping(to_container(load_config("run", ["task=bedroom_work"]))["task"])
    obs = plan_obstacles(scene, task, 0)
    assert len(obs) == 2 and len({o.purpose for o in obs}) == 2
    assert "inaccessible" in {o.purpose for o in obs}
