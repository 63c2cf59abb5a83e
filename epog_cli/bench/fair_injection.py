"""Fair injection (DESIGN.md §7): an injected exception must never make a feasible task impossible.

The benchmark's designer may use the truth, so the test is a full-knowledge episode in the true world
with the obstacles: EPoG's loop started from the true scene graph (every object known, the optimal
order), its local planner the bounded search (``planning.repair_search``) checked in the *true* world
itself — the designer's tool, not a planner's. The obstacles are fair when that episode reaches the goal, or when the same episode without
them does not either (then the obstacles are not what makes the task impossible: an infeasible house,
or one beyond the bounded search). ``executor.inject.plan_obstacles`` bans what this refuses and draws
again.
"""

from __future__ import annotations

import functools
from dataclasses import asdict
from typing import Callable

from epog_cli.executor.config import ExecutorConfig
from epog_cli.executor.obstacle import Obstacle


def fairness_test(scene, nav, task, config: ExecutorConfig) -> Callable[[list[Obstacle]], bool]:
    """Return the test ``plan_obstacles`` asks of a choice of obstacles in ``scene`` for ``task``."""
    baseline = functools.cache(lambda: solvable(scene, nav, task, (), config))

    def fair(obstacles: list[Obstacle]) -> bool:
        return not obstacles or solvable(scene, nav, task, tuple(obstacles), config) or not baseline()

    return fair


def solvable(scene, nav, task, obstacles, config: ExecutorConfig) -> bool:
    """Return whether a full-knowledge episode with the bounded search's repairs, checked in the true
    world, reaches ``task``'s goal in ``scene`` with ``obstacles`` (see the module doc)."""
    from epog_cli.methods.config import MethodConf
    from epog_cli.executor.world import World
    from epog_cli.llm.predictor import OfflineLocationPredictor
    from epog_cli.methods.common import epog_config
    from epog_cli.planning.loop import run_epog
    from epog_cli.planning.repair_search import SearchRepairer
    from epog_cli.scene.tasks import start_room

    cfg = epog_config(asdict(MethodConf()))
    with World(scene, nav, start_room=start_room(scene, task), obstacles=obstacles, config=config) as w:
        run_epog(w, w.scene.copy(), task, OfflineLocationPredictor(), SearchRepairer(), nav.distance, cfg,
                 model=lambda belief: w.trial)
        return w.goal_reached(task)
