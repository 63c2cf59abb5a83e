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
