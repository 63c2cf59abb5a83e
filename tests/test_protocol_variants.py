"""The two fidelity variants of docs/protocol-variants.md: ``metrics.explored=room`` (EN counted as
the authors' release counts it) against a count from the true scene, and Exp. + PoG's
``method.tour=until_found`` against the full tour on small synthetic houses and the paper set."""

from __future__ import annotations

import json
import os
import random
import subprocess
import sys
from types import SimpleNamespace

import pytest

from epog_cli.bench.episode import load_true_scene, run_episode
from epog_cli.config import load_config, to_container
from epog_cli.executor.observe import room_explored
from epog_cli.methods.explore_pog import explored_knowledge, unfound_categories
from epog_cli.planning.belief import initial_knowledge
from epog_cli.scene.model import Node
from epog_cli.scene.tasks import start_room
from test_planning_world import BREAKFAST, FakeWorld, dist, house

COUNTED = ("room", "receptacle", "object")


def counted_in(scene, rooms) -> int:
    """Brute force: the house's rooms, receptacles and objects (no ParkingArea) whose room is one
    of ``rooms``, found by walking up from every node."""
    return sum(1 for n in scene.nodes() if n.kind in COUNTED and n.category != "ParkingArea"
               and scene.room_of(n.id) in rooms)


def test_room_count_is_every_node_of_the_rooms_stood_in_hidden_ones_too():
    s = house([("Apple|1", "Fridge|1"), ("Bread|1", "CounterTop|2"), ("Cloth|1", "Sink|1"), ("Plate|1", "Sofa|1")])
    kitchen = counted_in(s, {"Kitchen|1"})
    assert kitchen == 6  # the room, 3 receptacles, the Apple in the closed Fridge and the Bread
    # observed ids of the kitchen and of receptacles elsewhere: only the rooms among them count
    assert len(room_explored(s, ["Kitchen|1", "CounterTop|1", "Sofa|1"])) == kitchen
    both = room_explored(s, ["Kitchen|1", "LivingRoom|2"])
    assert len(both) == counted_in(s, {"Kitchen|1", "LivingRoom|2"}) and "Apple|1" in both
    assert not any(i.startswith("ParkingArea") for i in both)
    # a load in the hand hangs under the house: it still counts, once
    s.move("Plate|1", s.house, "on")
    assert s.room_of("Plate|1") is None
    assert len(room_explored(s, ["LivingRoom|2"], holding="Plate|1")) == counted_in(s, {"LivingRoom|2"}) + 1


def _run(*overrides: str) -> dict:
    return run_episode(to_container(load_config("run", list(overrides))))


def test_room_count_in_an_episode_matches_the_true_scene():
    """Same episode, two counts: the actions are the same, ``room`` counts every node of the
    rooms the robot stood in (brute force from the scene file), and the cell ids differ."""
    base = ["scene.id=paper/bath_00", "task=bath", "executor.inject_exceptions=false"]
    for method in ("oracle", "explore_pog"):
        obs, room = _run(*base, f"method={method}"), _run(*base, f"method={method}", "metrics.explored=room")
        assert obs["success"] and room["success"]
        assert obs["actions"] == room["actions"] and obs["travel_distance_m"] == room["travel_distance_m"]
        assert obs["cell_id"] != room["cell_id"] and room["config"]["metrics"] == {"explored": "room"}
        scene = load_true_scene("paper/bath_00")
        task = SimpleNamespace(placement=tuple(load_config("run", ["task=bath"]).task.placement.items()))
        stood = {start_room(scene, task)} | {scene.room_of(a.strip()) for act in room["actions"]
                                             for a in act[act.index("(") + 1:-1].split(",")}
        assert room["explored_nodes"] == counted_in(scene, stood)
        assert room["explored_nodes"] >= obs["explored_nodes"]
    # the full tour stands in every room: the whole house counts
    assert room["explored_nodes"] == counted_in(scene, {r.id for r in scene.rooms()})


def _tour(scene, start: str, tour: str):
    env = FakeWorld(scene, start)
    ctx = SimpleNamespace(env=env, knowledge=initial_knowledge(scene), task=BREAKFAST, dist=dist)
    known, steps = explored_knowledge(ctx, tour)
    return env, known, steps


def _random_house(rng: random.Random):
    """The test house with breakfast's objects (and a few others) on random receptacles, some in
    the closed Fridge, some in a closed Box in it or on a counter."""
    places = ["CounterTop|1", "CounterTop|2", "Fridge|1", "DiningTable|1", "Sofa|1", "Bed|1", "Desk|1", "Sink|1"]
    s = house([(o, rng.choice(places)) for o in ("Apple|1", "Bread|1", "Plate|1", "Cup|1", "Cloth|1")])
    box_at = rng.choice(["Fridge|1", "CounterTop|1", "Desk|1"])
    s.add(Node(id="Box|1", category="Box", kind="object", level=3, room=s.room_of(box_at), pickupable=True,
               supports=True, container=True, open=False), box_at, "in" if box_at == "Fridge|1" else "on")
    inside = rng.choice(["Apple|1", "Bread|1", None])
    if inside:
        s.move(inside, "Box|1", "in")
    return s


def test_until_found_walks_no_more_than_the_full_tour_and_stops_at_the_first_room_that_shows_everything():
    rng = random.Random(21)
    rooms = ["Kitchen|1", "LivingRoom|2", "Bedroom|3", "Bathroom|4"]
    stopped_early = 0
    for _ in range(60):
        scene, start = _random_house(rng), rng.choice(rooms)
        env_full, known_full, full = _tour(scene, start, "full")
        env, known, steps = _tour(scene, start, "until_found")
        travel, travel_full = sum(s.travel_m for s in steps), sum(s.travel_m for s in full)
        assert travel <= travel_full + 1e-9
        assert unfound_categories(known, BREAKFAST) == ()  # every category seen, with a usable node
        walks = [s.action.obj for s in steps if s.action.kind == "Walk"]
        full_walks = [s.action.obj for s in full if s.action.kind == "Walk"]
        assert walks == full_walks[:len(walks)]  # the same tour, cut short
        toured = [start, *walks]
        # brute force over the true scene: the rooms toured before the last lacked a category
        have = {scene.node(i).category for r in toured[:-1] for i in scene.subtree(r)}
        if len(walks) < len(full_walks):
            stopped_early += 1
            assert not set(BREAKFAST.categories()) <= have
        # what it opened it closed, where it stood (no walk for a Close), inner boxes first
        assert all(s.travel_m == 0.0 for s in steps if s.action.kind == "Close")
        opened = [s.action.obj for s in steps if s.action.kind == "Open" and s.ok]
        assert sorted(s.action.obj for s in steps if s.action.kind == "Close") == sorted(opened)
        assert all(env.scene.node(c).open is False for c in opened)
        assert all(env_full.scene.node(c).open is True for c in opened)  # the full tour leaves them open
        if "Box|1" in opened and scene.parent("Box|1") == "Fridge|1":
            closes = [s.action.obj for s in steps if s.action.kind == "Close"]
            assert closes.index("Box|1") < closes.index("Fridge|1")
    assert stopped_early > 10  # the variant is exercised, not only the full tour


def _explore_pog(scene_id: str, task: str, tour: str) -> dict:
    return _run(f"scene.id={scene_id}", f"task={task}", "method=explore_pog", f"method.tour={tour}")


@pytest.mark.parametrize("scene_id, task", [("paper/bath_00", "bath"), ("paper/breakfast_03", "breakfast"),
                                            ("paper/tea_relax_05", "tea_relax")])
def test_until_found_on_the_real_executor_succeeds_walking_no_more(scene_id, task):
    full, until = _explore_pog(scene_id, task, "full"), _explore_pog(scene_id, task, "until_found")
    assert full["success"] and until["success"], (full["failure_reason"], until["failure_reason"])
    assert until["travel_distance_m"] <= full["travel_distance_m"] + 1e-6
    assert until["explored_nodes"] <= full["explored_nodes"]
    assert full["config"]["method"]["tour"] == "full" and until["cell_id"] != full["cell_id"]


def _epog(*args: str, cwd) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "epog_cli.cli", *args], cwd=cwd, capture_output=True, text=True,
                          env=dict(os.environ), timeout=300)


@pytest.mark.parametrize("override", ["metrics.explored=rooms", "method.tour=partial"])
def test_a_variant_that_is_none_exits_2_naming_it_and_writes_nothing(tmp_path, override):
    p = _epog("run", "--out", str(tmp_path / "out"), override, cwd=tmp_path)
    errors = [ln for ln in p.stderr.splitlines() if ln.startswith("epog: error:")]
    assert p.returncode == 2 and len(errors) == 1 and override in errors[0] and "one of" in errors[0], p.stderr
    assert not (tmp_path / "out").exists()


def test_ablate_refuses_a_variant_that_is_none_before_any_cell(tmp_path):
    p = _epog("ablate", "--out", str(tmp_path / "sweep"), "ablation=offline", "metrics.explored=all", cwd=tmp_path)
    errors = [ln for ln in p.stderr.splitlines() if ln.startswith("epog: error:")]
    assert p.returncode == 2 and len(errors) == 1 and "metrics.explored=all" in errors[0], p.stderr
    assert not (tmp_path / "sweep").exists()


def test_each_variant_is_part_of_what_a_sweep_keeps_apart():
    """``metrics`` is in the sweep's fingerprint; ``method.tour`` in the method's (sweep.json
    refuses to mix either with records of the other variant)."""
    from epog_cli.bench.cells import fingerprint, method_fingerprint

    a = to_container(load_config("ablate", []))
    b = to_container(load_config("ablate", ["metrics.explored=room"]))
    c = to_container(load_config("ablate", ["method.tour=until_found"]))
    assert fingerprint(a) != fingerprint(b) and method_fingerprint(a) != method_fingerprint(c)
    assert json.dumps(a["metrics"]) == '{"explored": "observed"}' and a["method"]["tour"] == "full"
