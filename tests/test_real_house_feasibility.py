"""Real ProcTHOR houses through the whole episode (PyBullet executor, offline agents, records):
an infeasible task fails ``object_not_found`` naming the missing categories (furniture at once,
walking nothing; small objects after the search) and the oracle never walks in one; a goal object
hidden in nested closed Boxes on an open counter is found by epog, epog_dfs and explore_pog."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import pytest


from epog_cli.bench.episode import run_episode  # noqa: E402
from epog_cli.bench.records import validate_record  # noqa: E402
from epog_cli.config import load_config, to_container  # noqa: E402
from epog_cli.scene.io import save_scene  # noqa: E402
from epog_cli.scene.model import Box, Node  # noqa: E402

HOUSES = Path(__file__).resolve().parents[2] / "shared" / "data" / "procthor-houses"


def real_house(name: str):
    from epog_cli.scene.procthor import house_to_scene
    f = HOUSES / f"{name}.json"
    return house_to_scene(json.loads(f.read_text()), f"procthor/{name}", str(f))


def episode(scene_file: Path, task: str, method: str, *more: str) -> dict:
    cfg = to_container(load_config("run", [f"scene.id={scene_file}", f"task={task}", f"method={method}",
                                           "llm=offline", "seed=0", *more]))
    rec = run_episode(cfg)
    rec["cell_id"] = "0123456789abcdef"
    validate_record(rec)  # the record with missing_categories is a valid record
    return rec


@pytest.fixture(scope="module")
def house_0(tmp_path_factory):
    return save_scene(real_house("house_0"), tmp_path_factory.mktemp("h0") / "house_0.json")


@pytest.mark.parametrize("method", ["epog", "explore_pog", "oracle"])
def test_absent_desk_fails_at_once_walking_nothing(house_0, method):
    rec = episode(house_0, "bedroom_work", method)  # house_0 has no Desk (and no AlarmClock)
    assert rec["failure_reason"] == "object_not_found"
    assert "Desk" in rec["missing_categories"]
    assert rec["travel_distance_m"] == 0.0 and rec["actions"] == []
    if method == "oracle":  # it knows the truth: every category the house lacks
        assert rec["missing_categories"] == ["AlarmClock", "Desk"]


def test_absent_small_objects_are_named_after_the_search(house_0):
    truth = {"Apple", "Bread", "Fork"}  # breakfast categories with no node in house_0
    for method in ("epog", "explore_pog"):
        rec = episode(house_0, "breakfast", method)
        assert rec["failure_reason"] == "object_not_found", method
        assert rec["missing_categories"] and set(rec["missing_categories"]) <= truth, rec["missing_categories"]
        assert rec["travel_distance_m"] > 0  # it had to look
    rec = episode(house_0, "breakfast", "oracle")
    assert set(rec["missing_categories"]) == truth and rec["travel_distance_m"] == 0.0


def boxed(scene, obj: str, depth: int):
    """Return ``scene`` with ``obj`` inside ``depth`` nested closed Boxes standing where it stood."""
    s = scene.copy()
    ob = s.node(obj)
    parent = s.parent(obj)
    bottom = ob.box.bottom
    sx, sy, sz = ob.box.size
    pad = 0.03 * depth
    for i in range(depth):
        size = (sx + 2 * pad, sy + 2 * pad, sz + 2 * pad)
        center = (ob.box.center[0], ob.box.center[1], bottom + size[2] / 2)
        pn = s.node(parent)
        box = Node(id=f"Box|t|{i}", category="Box", kind="object", level=pn.level + 1, room=ob.room,
                   box=Box(center, size), pickupable=True, supports=True, container=True, open=False)
        s.add(box, parent, "in" if pn.container else "on")
        parent, bottom, pad = box.id, bottom + 0.03, pad - 0.03
    s.move(obj, parent, "in")
    s.replace_node(replace(ob, level=s.node(parent).level + 1,
                           box=Box((ob.box.center[0], ob.box.center[1], bottom + sz / 2), ob.box.size)))
    return s


@pytest.fixture(scope="module")
def house_11_boxed(tmp_path_factory):
    s = boxed(real_house("house_11"), "Bread|6|34", 2)
    return save_scene(s, tmp_path_factory.mktemp("h11") / "house_11_boxed.json")


@pytest.mark.parametrize("method", ["epog", "epog_dfs", "explore_pog", "oracle"])
def test_bread_in_nested_closed_boxes_on_a_counter_is_found(house_11_boxed, method):
    rec = episode(house_11_boxed, "movie_snack", method)
    assert rec["success"], (rec["failure_reason"], rec.get("invalid_actions"), rec["exceptions"])
    assert "Open(Box|t|0)" in rec["actions"] and "Open(Box|t|1)" in rec["actions"]
    assert rec["missing_categories"] == []


@pytest.fixture(scope="module")
def house_13(tmp_path_factory):
    return save_scene(real_house("house_13"), tmp_path_factory.mktemp("h13") / "house_13.json")


# house_13's only AlarmClock lies on a Bed, beyond the arm's reach from every side (benchmarks/real_assets.py)
ALARM_ON_DESK = ['task.goals=[{child: AlarmClock, relation: "on", parent: Desk},'
                 '{child: Pencil, relation: "on", parent: Desk}]', "executor.inject_exceptions=false"]


@pytest.mark.parametrize("method", ["epog", "explore_pog", "oracle"])
def test_a_goal_object_out_of_reach_is_named_not_counted_as_an_invalid_action(house_13, method):
    """Out of reach from every side is no planner's mistake: the AlarmClock is named in
    missing_categories (the house has no usable one), the executor's sentence in invalid_actions;
    the oracle knows it before any step."""
    rec = episode(house_13, "bedroom_work", method, *ALARM_ON_DESK)
    assert (rec["success"], rec["failure_reason"], rec["missing_categories"]) == (False, "object_not_found",
                                                                                   ["AlarmClock"])
    if method == "oracle":
        assert rec["actions"] == [] and rec["travel_distance_m"] == 0.0
    else:
        assert rec["invalid_actions"] == ["Pick(AlarmClock|4|3, Bed|4|0): AlarmClock|4|3 is out of reach "
                                          "from every side of Bed|4|0"]
