"""Executor benchmark: time to build a PyBullet world and time per checked action.

For every shared ProcTHOR house: build the world (mean over repeats), then check Pick of every
pickupable object from its parent, and — holding each in turn — Place onto every receptacle of its
room that supports things; also time exception injection. Prints one table; run with
``.venv/bin/python benchmarks/bench_executor.py [--houses N] [--repeats R]``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from collections import Counter
from pathlib import Path

from epog_cli.executor import checks

from epog_cli.executor import check_place
from epog_cli.executor.inject import plan_obstacles
from epog_cli.executor.world import World
from epog_cli.planning.primitives import Action
from epog_cli.scene.navigation import build_navmap
from epog_cli.scene.procthor import house_to_scene
from epog_cli.scene.tasks import GoalRelation, Task
from epog_cli.vocabulary import PARKING_CATEGORY

HOUSES = Path(__file__).resolve().parents[2] / "shared" / "data" / "procthor-houses"
TASK = Task("bench", "bench", (GoalRelation("Bread", "on", "Plate"), GoalRelation("Plate", "on", "DiningTable"),
                               GoalRelation("RemoteControl", "on", "Sofa")))


def _mean_ms(xs: list[float]) -> str:
    return f"{1000 * statistics.fmean(xs):8.2f}" if xs else "       -"


def bench_house(path: Path, repeats: int) -> dict:
    """Return timings (seconds) and exception counts for one house."""
    scene = house_to_scene(json.loads(path.read_text()), path.stem, str(path))
    nav = build_navmap(scene)
    start = nav.rooms[0]
    builds = []
    for _ in range(repeats):
        t = time.perf_counter()
        World(scene, nav, start_room=start).close()
        builds.append(time.perf_counter() - t)
    picks, places, kinds = [], [], Counter()
    with World(scene, nav, start_room=start) as w:
        for n in w.scene.objects():
            if not n.pickupable:
                continue
            a = Action("Pick", n.id, w.scene.parent(n.id))
            t = time.perf_counter()
            exc = w.check(a) if checks.invalid(w, a) is None else None
            picks.append(time.perf_counter() - t)
            kinds[f"pick:{exc.type if exc else 'ok'}"] += 1
            for r in w.scene.receptacles(w.scene.room_of(n.id)):
                if not r.supports or r.category == PARKING_CATEGORY:
                    continue
                b = Action("Place", n.id, r.id)
                t = time.perf_counter()
                exc = check_place.place_pose(w, b)[1] if checks._reach(w, b) is None else None
                places.append(time.perf_counter() - t)
                kinds[f"place:{exc.type if exc else 'ok'}"] += 1
    t = time.perf_counter()
    plan_obstacles(scene, TASK, 0, nav=nav)
    inject = time.perf_counter() - t
    return {"house": path.stem, "bodies": len(scene.nodes()), "build": builds, "pick": picks,
            "place": places, "inject": inject, "kinds": kinds}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--houses", type=int, default=14)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    files = sorted(HOUSES.glob("house_*.json"), key=lambda p: int(p.stem.split("_")[1]))[: args.houses]
    rows = [bench_house(f, args.repeats) for f in files]
    print(f"{'house':<10}{'nodes':>6}{'build ms':>10}{'pick ms':>10}{'n':>5}{'place ms':>10}{'n':>6}{'inject ms':>11}")
    for r in rows:
        print(f"{r['house']:<10}{r['bodies']:>6}{_mean_ms(r['build']):>10}{_mean_ms(r['pick']):>10}{len(r['pick']):>5}"
              f"{_mean_ms(r['place']):>10}{len(r['place']):>6}{1000 * r['inject']:>11.1f}")
    allk = sum((r["kinds"] for r in rows), Counter())
    print(f"{'all':<10}{'':>6}{_mean_ms([x for r in rows for x in r['build']]):>10}"
          f"{_mean_ms([x for r in rows for x in r['pick']]):>10}{sum(len(r['pick']) for r in rows):>5}"
          f"{_mean_ms([x for r in rows for x in r['place']]):>10}{sum(len(r['place']) for r in rows):>6}"
          f"{1000 * statistics.fmean(r['inject'] for r in rows):>11.1f}")
    print("outcomes of the checked actions:", dict(sorted(allk.items())))


if __name__ == "__main__":
    main()
