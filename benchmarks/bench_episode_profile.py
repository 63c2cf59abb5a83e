"""Where an episode's time goes: the offline paper sweep (seed 0, explore_pog/epog/oracle) run serially
in this process with a cold scene cache, CPU time per phase per episode.

Phases: the navigation map and the obstacle plan (computed once per scene through the scene cache),
the PyBullet worlds the obstacle search probes with, the episode's own world, and the rest (the
method's episode and its record). Run: ``.venv/bin/python benchmarks/bench_episode_profile.py [OVERRIDES]``.
"""

from __future__ import annotations

import collections
import sys
import tempfile
import time

import epog_cli.bench.episode as episode
import epog_cli.bench.scene_cache as scene_cache
import epog_cli.executor.inject as inject
import epog_cli.executor.world as world
import epog_cli.scene.navigation as navigation
from epog_cli.commands.ablate import plan_ablation

SECONDS: collections.Counter = collections.Counter()
CALLS: collections.Counter = collections.Counter()
STACK: list[str] = []


def timed(module, name: str, key: str) -> None:
    """Replace ``module.name`` by a wrapper adding its CPU time to ``SECONDS[key]``."""
    fn = getattr(module, name)

    def wrapper(*a, **k):
        t = time.process_time()
        STACK.append(key)
        try:
            return fn(*a, **k)
        finally:
            STACK.pop()
            SECONDS[key] += time.process_time() - t
            CALLS[key] += 1

    setattr(module, name, wrapper)


def timed_worlds() -> None:
    """Time World construction, split by who builds it (the obstacle search or the episode)."""
    init = world.World.__init__

    def wrapper(self, *a, **k):
        t = time.process_time()
        init(self, *a, **k)
        key = "world build (obstacle search probes)" if "obstacle plan" in STACK else "world build (episode)"
        SECONDS[key] += time.process_time() - t
        CALLS[key] += 1

    world.World.__init__ = wrapper


def main() -> None:
    timed(navigation, "build_navmap", "navigation map")
    timed(inject, "plan_obstacles", "obstacle plan")
    timed(scene_cache, "load", "scene cache load")
    timed_worlds()
    t0 = time.process_time()
    _, cells = plan_ablation(["llm=offline", "ablation.seeds=[0]", "ablation.methods=[explore_pog,epog,oracle]",
                              *sys.argv[1:]])
    planning = time.process_time() - t0
    cache = tempfile.mkdtemp(prefix="epog-profile-")
    t1 = time.process_time()
    for c in cells:
        episode.run_cell(c, scene_cache=cache)
    total = time.process_time() - t1
    n = len(cells)
    print(f"{n} episodes, CPU per episode {1000 * total / n:.1f} ms (composing the sweep: {planning:.2f} s once)")
    own = ("navigation map", "obstacle plan", "scene cache load", "world build (episode)")
    for k in ("navigation map", "obstacle plan", "world build (obstacle search probes)", *own[2:]):
        print(f"  {k:<40}{1000 * SECONDS[k] / n:8.1f} ms/episode  ({CALLS[k]} calls)")
    rest = total - sum(SECONDS[k] for k in own)
    print(f"  {'the method episode + record':<40}{1000 * rest / n:8.1f} ms/episode")


if __name__ == "__main__":
    main()
