"""The exploration tour against brute force, and the house walk on a symbolic environment."""

import itertools
import random

from epog_cli.methods.exploration import nearest_first, shortest_room_tour


def metric(points):
    return lambda a, b: ((points[a][0] - points[b][0]) ** 2 + (points[a][1] - points[b][1]) ** 2) ** 0.5


def test_room_tour_is_the_shortest_open_tour():
    rng = random.Random(3)
    for _ in range(50):
        n = rng.randint(1, 6)
        pts = {f"room|{i}": (rng.uniform(0, 10), rng.uniform(0, 10)) for i in range(n)}
        d = metric(pts)
        start = "room|0"
        tour = shortest_room_tour(start, list(pts), d)
        assert sorted(tour) == sorted(r for r in pts if r != start)

        def length(order):
            return sum(d(a, b) for a, b in zip((start,) + tuple(order), order))

        best = min((length(p) for p in itertools.permutations([r for r in pts if r != start])), default=0.0)
        assert abs(length(tour) - best) < 1e-9


def test_nearest_first_visits_each_once_greedily():
    pts = {"a": (0, 0), "b": (1, 0), "c": (5, 0), "d": (2, 0)}
    assert nearest_first("a", ["c", "b", "d"], metric(pts)) == ["b", "d", "c"]


def test_house_walk_opens_every_container_and_sees_every_object():
    from test_planning_world import FakeWorld, dist, house

    from epog_cli.methods.exploration import explore_house
    from epog_cli.planning.belief import initial_knowledge
    from epog_cli.planning.primitives import MotionException

    scene = house([("Apple|1", "Fridge|1"), ("Bread|1", "CounterTop|2"), ("Cloth|1", "Sink|1")])
    env = FakeWorld(scene, "Bedroom|3")
    steps = explore_house(env, initial_knowledge(scene), "Bedroom|3", dist)
    walks = [s.action.obj for s in steps if s.action.kind == "Walk"]
    assert sorted(walks) == ["Bathroom|4", "Kitchen|1", "LivingRoom|2"]  # each other room once
    assert walks == shortest_room_tour("Bedroom|3", [r.id for r in scene.rooms()], dist)
    assert [str(s.action) for s in steps if s.action.kind == "Open"] == ["Open(Fridge|1)"]
    seen = {n.id for s in steps for n in s.observation.seen}
    assert {"Apple|1", "Bread|1", "Cloth|1"} <= seen and all(s.ok for s in steps)

    def stuck(world, action):
        return MotionException("inaccessible", action, ("Fridge|1",)) if action.kind == "Open" else None

    env = FakeWorld(scene, "Bedroom|3", stuck)
    steps = explore_house(env, initial_knowledge(scene), "Bedroom|3", dist)
    assert env.scene.node("Fridge|1").open is False  # refused: left closed, the walk goes on
    assert [s.action.obj for s in steps if s.action.kind == "Walk"] == walks
    assert "Apple|1" not in {n.id for s in steps for n in s.observation.seen}
