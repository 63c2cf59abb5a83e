"""The ProcTHOR-10k house format (DESIGN.md §3): exterior walls, front doors, 1-10 rooms, several
rooms of one type, L-shaped rooms; the two real 10k houses in ../shared; size limits."""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path

import procthor10k_synth as synth
import pytest

from epog_cli.errors import SceneFormatError
from epog_cli.scene.catalog import load_task
from epog_cli.scene.io import dumps_scene, loads_scene, save_scene
from epog_cli.scene.navigation import build_navmap
from epog_cli.scene.dataset import import_houses
from epog_cli.scene.procthor import checked_scene
from epog_cli.scene.tasks import room_types, start_room
from epog_cli.vocabulary import TASKS

TENK = Path(__file__).resolve().parents[2] / "shared" / "data" / "procthor10k-houses"
REAL_10K = {"ai2thor_house_3703": 2, "ai2thor_train_4": 4}


def _segments(scene):
    return [tuple(sorted((round(p[0], 3), round(p[1], 3)) for p in (w.p0, w.p1))) for w in scene.walls]


def _check_house(raw: dict, scene) -> None:
    """Exterior walls recognised and not doubled, front doors dropped, every room reachable."""
    exterior = [w for w in raw["walls"] if w["id"].startswith("wall|exterior|")]
    assert exterior, "the house has exterior walls"
    room_segs = set(_segments(scene))
    ext_segs = {tuple(sorted((round(p["x"], 3), round(p["z"], 3)) for p in w["polygon"] if p["y"] == 0))
                for w in exterior}
    assert ext_segs <= room_segs  # every exterior wall backs a room wall ...
    assert not any(w.id.startswith("wall|exterior|") for w in scene.walls)  # each backs a room wall
    solid = [w for w in raw["walls"] if not w.get("empty") and not w["id"].startswith("wall|exterior|")]
    assert sorted(w.id for w in scene.walls) == sorted(w["id"] for w in solid)
    front = [d for d in raw["doors"] if d["wall1"].startswith("wall|exterior|")]
    assert front and all(d["room0"] == d["room1"] for d in front)
    ids = {d.id for d in scene.doors}
    assert not ids & {d["id"] for d in front}
    assert {d["id"] for d in raw["doors"]} - {d["id"] for d in front} <= ids
    nm = build_navmap(scene)
    rooms = [r.id for r in scene.rooms()]
    assert all(math.isfinite(nm.distance(a, b)) for a in rooms for b in rooms)
    # outside the floor polygons nothing is walkable: the front door leads nowhere
    assert nm.free[nm.room_grid < 0].sum() == 0


@pytest.mark.parametrize("stem, n_rooms", sorted(REAL_10K.items()))
def test_real_10k_houses_import(stem, n_rooms, tmp_path):
    path = TENK / f"{stem}.json"
    written = import_houses([path], tmp_path / "tenk")
    scene = loads_scene(written[0].read_text(), str(written[0]))
    raw = json.loads(path.read_text())
    assert len(scene.rooms()) == n_rooms
    assert all(r["roomId"] == "exterior" for r in raw["walls"] if r["id"].startswith("wall|exterior|"))
    _check_house(raw, scene)


def test_real_10k_house_keeps_its_l_shaped_kitchen():
    raw = json.loads((TENK / "ai2thor_house_3703.json").read_text())
    scene = checked_scene(raw, "t/h3703", "h3703")
    kitchen = scene.node("room|2")
    assert kitchen.category == "Kitchen" and len(kitchen.polygon) == 6


SYNTH = {"one_room": (synth.one_room, 1), "five_rooms": (synth.five_rooms, 5),
         "ten_rooms": (synth.ten_rooms, 10), "four_rooms": (synth.four_rooms, 4)}


@pytest.fixture(scope="module")
def synth_scenes():
    return {name: (make(), checked_scene(make(), f"synth/{name}", name)) for name, (make, _) in SYNTH.items()}


@pytest.mark.parametrize("name", sorted(SYNTH))
def test_synthetic_10k_houses_import(name, synth_scenes):
    raw, scene = synth_scenes[name]
    assert len(scene.rooms()) == SYNTH[name][1]
    assert all(w["roomId"] == "exterior" for w in raw["walls"] if w["id"].startswith("wall|exterior|"))
    _check_house(raw, scene)
    assert loads_scene(dumps_scene(scene)).walls == tuple(sorted(scene.walls, key=lambda w: w.id))


def test_l_shaped_room_and_rooms_of_one_type(synth_scenes):
    _, five = synth_scenes["five_rooms"]
    kitchen = next(r for r in five.rooms() if r.category == "Kitchen")
    assert len(kitchen.polygon) == 6  # an L
    nm = build_navmap(five)
    # every cell of the L's three squares belongs to the kitchen (16 x 16 cells each)
    k = nm.rooms.index(kitchen.id)
    assert (nm.room_grid == k).sum() == 3 * 16 * 16
    _, ten = synth_scenes["ten_rooms"]
    types = room_types(ten)
    assert [len(types[t]) for t in ("Kitchen", "LivingRoom", "Bedroom", "Bathroom")] == [1, 3, 3, 3]


@pytest.mark.parametrize("name", sorted(SYNTH))
def test_start_room_exists_for_any_room_count(name, synth_scenes):
    _, scene = synth_scenes[name]
    rooms = {r.id for r in scene.rooms()}
    for t in TASKS:
        task = load_task(t)
        start = start_room(scene, task)
        assert start in rooms
        named = {r for _, r in task.placement}
        if any(r.category not in named for r in scene.rooms()):
            assert scene.node(start).category not in named


def test_episode_runs_in_a_ten_room_house(synth_scenes, tmp_path):
    from epog_cli.bench.episode import run_episode
    from epog_cli.config import load_config, to_container

    path = save_scene(synth_scenes["ten_rooms"][1], tmp_path / "ten_rooms.json")
    # the house, not the repairs: without injected obstacles (with them, see the next test)
    for method in ("oracle", "epog"):
        cfg = to_container(load_config(overrides=[f"scene.id={path}", "task=breakfast", f"method={method}",
                                                  "executor.inject_exceptions=false"]))
        record = run_episode(cfg)
        assert record["success"] is True, (method, record["failure_reason"])
        assert record["travel_distance_m"] > 0


@pytest.mark.parametrize("seed", [0, 1])
def test_with_injected_obstacles_a_failure_in_the_ten_room_house_is_never_object_not_found(synth_scenes, tmp_path,
                                                                                          seed):
    """Every goal category of breakfast has a usable instance in the ten-room house (feasibility),
    so no method may end it ``object_not_found``: the rule-repairing methods succeed, or name the
    motion exception left unrepaired (an earlier executor made the oracle and Exp. + PoG give the
    only Plate up as full for seeds 0 and 1, and the record said the Plate was not found)."""
    from epog_cli.bench.episode import run_episode
    from epog_cli.config import load_config, to_container
    from epog_cli.scene.feasibility import task_feasibility
    from epog_cli.scene.navigation import build_navmap

    scene = synth_scenes["ten_rooms"][1]
    assert task_feasibility(scene, load_task("breakfast"), build_navmap(scene)).feasible
    path = save_scene(scene, tmp_path / "ten_rooms.json")
    for method in ("oracle", "explore_pog"):
        cfg = to_container(load_config(overrides=[f"scene.id={path}", "task=breakfast", f"method={method}",
                                                  f"seed={seed}"]))
        record = run_episode(cfg)
        assert record["failure_reason"] != "object_not_found", (method, record["missing_categories"])
        if record["failure_reason"] == "unresolved_exception":
            assert any(not e["resolved"] for e in record["exceptions"])


def test_door_on_an_exterior_wall_joining_two_rooms_is_refused(synth_scenes):
    raw = copy.deepcopy(synth_scenes["five_rooms"][0])
    front = next(d for d in raw["doors"] if d["wall1"].startswith("wall|exterior|"))
    front["room1"] = next(r["id"] for r in raw["rooms"] if r["id"] != front["room0"])
    with pytest.raises(SceneFormatError, match="exterior wall joins two rooms") as ei:
        checked_scene(raw, "t/x", "x.json")
    assert ei.value.node == front["id"]


def test_unknown_wall_room_still_refused(synth_scenes):
    raw = copy.deepcopy(synth_scenes["one_room"][0])
    raw["walls"][0]["roomId"] = "room|99"
    with pytest.raises(SceneFormatError, match="names no room of this house: 'room|99'"):
        checked_scene(raw, "t/x", "x.json")


# ---- size limits -------------------------------------------------------------------------------------
def _scaled(house: dict, k: float) -> dict:
    """Return ``house`` with every coordinate multiplied by ``k`` (a cm/m mix-up)."""
    def walk(v):
        if isinstance(v, dict):
            return {key: (x * k if key in ("x", "y", "z") and isinstance(x, (int, float)) and not isinstance(x, bool)
                          else walk(x)) for key, x in v.items()}
        if isinstance(v, list):
            return [walk(x) for x in v]
        return v
    return walk({key: house[key] for key in ("rooms", "walls", "doors", "objects")})


@pytest.mark.parametrize("k", [100, 1000])
def test_scaled_house_is_refused_before_any_grid(k):
    raw = json.loads((TENK / "ai2thor_train_4.json").read_text())
    big = _scaled(raw, k)
    with pytest.raises(SceneFormatError, match=r"floor plan spans .* beyond the 60 m limit") as ei:
        checked_scene(big, "t/big", "big.json")
    assert "\n" not in str(ei.value) and "cm/m" in str(ei.value)


def test_scaled_scene_file_is_refused_on_load(tmp_path):
    raw = json.loads((TENK / "ai2thor_train_4.json").read_text())
    data = json.loads(dumps_scene(checked_scene(raw, "t/s", "s.json")))
    for n in data["nodes"]:
        if n["polygon"]:
            n["polygon"] = [[x * 100, y * 100] for x, y in n["polygon"]]
    with pytest.raises(SceneFormatError, match="beyond the 60 m limit"):
        loads_scene(json.dumps(data), "scaled.json")


def test_limits_on_cells_nodes_and_segments():
    from epog_cli.scene import limits

    assert limits.size_problem(12.0, 10.0, 48 * 40, 100, 40) is None
    assert "navigation cells" in limits.size_problem(59.0, 59.0, 236 * 236, 100, 40)
    assert "rooms and objects" in limits.size_problem(10.0, 10.0, 1600, limits.MAX_NODES + 1, 40)
    assert "walls and doors" in limits.size_problem(10.0, 10.0, 1600, 100, limits.MAX_SEGMENTS + 1)
    assert limits.plan_size([[(0, 0), (12.33, 0), (12.33, 10.27)]]) == (12.33, 10.27, 50 * 42)
    assert limits.count_objects([{"children": [{"children": [{}]}, {}]}, {}]) == 5


def test_scaled_house_exits_2_with_one_line_on_import_and_run(tmp_path):
    """The CLI: `scenes import` of a 1000x house and `run` on a 100x scene file exit 2, one line each."""
    import subprocess
    import sys

    raw = json.loads((TENK / "ai2thor_train_4.json").read_text())
    big = tmp_path / "big.json"
    big.write_text(json.dumps(_scaled(raw, 1000)))
    env = {"PATH": "/usr/bin:/bin", "PYTHONPATH": str(Path(__file__).resolve().parents[1]),
           "LITELLM_LOCAL_MODEL_COST_MAP": "True"}
    p = subprocess.run([sys.executable, "-m", "epog_cli.cli", "scenes", "import", str(big), "--out", str(tmp_path / "o")],
                       capture_output=True, text=True, env=env, timeout=120)
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and "beyond the 60 m limit" in p.stderr
    assert not (tmp_path / "o").exists()
    data = json.loads(dumps_scene(checked_scene(raw, "t/s", "s.json")))
    for n in data["nodes"]:
        if n["polygon"]:
            n["polygon"] = [[x * 100, y * 100] for x, y in n["polygon"]]
    scaled = tmp_path / "scaled.json"
    scaled.write_text(json.dumps(data))
    p = subprocess.run([sys.executable, "-m", "epog_cli.cli", "run", f"scene.id={scaled}", "task=breakfast", "--out", str(tmp_path / "r")],
                       capture_output=True, text=True, env=env, timeout=120, cwd=tmp_path)
    errors = [line for line in p.stderr.splitlines() if line.startswith("epog: error:")]
    assert p.returncode == 2 and len(errors) == 1 and "beyond the 60 m limit" in errors[0]
    assert not (tmp_path / "r").exists()
