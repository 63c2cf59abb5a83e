"""The robot's model world (DESIGN.md §6.6): a PyBullet world the robot builds from its belief, where a
local planner tries its repairs before one is executed.

A robot cannot try an action and take it back; it can imagine it. :func:`model_scene` is the belief's
scene as the robot knows it — the house, rooms and receptacles it knew from the start, and the objects it
has observed, at the poses and sizes it saw them, nothing else (a predicted object, or one hidden in a
container it never opened, is absent) — and :class:`ModelWorlds` builds an executor
:class:`~epog_cli.executor.world.World` of it, with the robot where it believes it stands and the object
it believes it holds in its hand. Trials (``World.trial``) run there and restore it; the true world is
never stepped, read or copied by a planner. A trial can check only what the robot has seen: from the
first action naming a node the model lacks (an object the executor's exception named inside a closed
container), the rest is left unchecked, for execution to judge. A repair that works in the model and fails in the true world
raises the true exception, which goes back to the planner.

The model of a belief is built once, when a planner first asks about it, and kept while the belief's
scene, place and hand stay the same (beliefs are values: a changed belief is a new scene object).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Callable, Sequence

from epog_cli.executor.config import ExecutorConfig
from epog_cli.planning.belief import Belief, is_placeholder
from epog_cli.planning.interfaces import TrialResult
from epog_cli.planning.primitives import Action
from epog_cli.scene.model import Scene

if TYPE_CHECKING:
    from epog_cli.executor.world import World


def model_scene(belief: Belief) -> Scene:
    """Return the scene of ``belief`` the robot can build: without placeholders (predicted objects)
    and without objects it has no pose for (never seen), with their subtrees."""
    s = belief.scene.copy()
    gone = [n.id for n in s.nodes() if n.kind == "object" and (is_placeholder(n.id) or n.box is None)]
    for nid in gone:
        if nid in s:
            s.remove(nid)
    return s


def _seen_prefix(scene: Scene, actions: Sequence[Action]) -> int:
    """Return how many of ``actions``, from the first, name only nodes of ``scene`` (the model's)."""
    for i, a in enumerate(actions):
        if any(n is not None and n not in scene for n in (a.obj, a.target)):
            return i
    return len(actions)


class ModelWorlds:
    """Builds and keeps the model world of the belief a planner asks about (see the module doc).

    ``nav`` is the navigation map of the house (rooms and receptacles: known from the start),
    ``config`` the executor's settings (the robot's own body and reach). Call :meth:`close` at the end of
    the episode."""

    def __init__(self, nav, config: ExecutorConfig) -> None:
        self.nav = nav
        self.config = config
        self._world: World | None = None
        self._of: tuple | None = None  # (scene, place, holding) the world was built from
        self.built = 0  # model worlds built this episode (for the record)
        self.trials = 0  # sequences tried in them

    def checker(self, belief: Belief) -> Callable[[Sequence[Action]], TrialResult]:
        """Return a function that runs an action sequence in the model world of ``belief`` and says
        what it did (``World.trial``: the model world is restored afterwards)."""
        world = self._world_for(belief)

        def trial(actions: Sequence[Action]) -> TrialResult:
            self.trials += 1
            seen = _seen_prefix(world.scene, actions)
            got = world.trial(actions[:seen])
            if got.ok and seen < len(actions):  # the rest acts on what the robot has not seen: not checkable
                return TrialResult(True, None, f"from step {seen + 1} on it acts on nodes the robot has not seen "
                                   "(not checked)", got.travel_m)
            return got

        return trial

    def _world_for(self, belief: Belief):
        from epog_cli.executor.world import World

        key = (belief.scene, belief.robot_place, belief.holding)
        if self._world is not None and self._of is not None and all(a is b for a, b in zip(self._of, key)):
            return self._world
        self.close()
        scene = model_scene(belief)
        room = scene.room_of(belief.robot_place) or belief.robot_place
        world = World(scene, self.nav, start_room=room, config=self.config)
        world.start_at(belief.robot_place, belief.holding if belief.holding in world.scene else None)
        self._world, self._of = world, key
        self.built += 1
        return world

    def close(self) -> None:
        """Give the model world's physics client back (idempotent)."""
        if self._world is not None:
            self._world.close()
        self._world, self._of = None, None
