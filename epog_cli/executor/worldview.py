"""What the checks read of a world (``executor.checks`` and its check modules): the :class:`WorldView`
protocol, which the executor's true world and a robot's model world (``executor.model``) both are, and
the approach poses in reach of a node."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Protocol

from epog_cli.executor.config import ExecutorConfig
from epog_cli.planning.primitives import Action
from epog_cli.scene.model import Box, Scene
from epog_cli.scene.reach import poses_in_reach as reach_poses

if TYPE_CHECKING:
    from epog_cli.scene.navigation import NavMap


class WorldView(Protocol):
    """A PyBullet world of a scene, as the checks see it (``executor.world.World``)."""

    cfg: ExecutorConfig
    """The geometry and simulation settings."""
    nav: "NavMap"
    """The house's navigation map (places, approach cells, distances)."""
    cid: int
    """The PyBullet client the world's bodies live in."""
    bodies: dict[str, int]
    """{node id: its body}."""
    node_at: dict[int, str]
    """{body: its node id}."""
    masses: dict[int, float]
    """{body: its mass} (0: static)."""
    shelf_owner: dict[int, str]
    """{shelf plate body: its furniture} (``geometry.shelves``)."""
    overlapping: dict[str, frozenset[str]]
    """{receptacle: the receptacles whose parts interpenetrate its own in the source house}."""
    robot: int
    """The robot base's body."""
    floor: int
    """The ground plane's body."""
    lift_memo: dict[Any, Any]
    """The lift simulations of this world by their starting state (``check_lift``)."""

    @property
    def scene(self) -> Scene:
        """The world's scene graph."""
        ...

    @property
    def lids(self) -> dict[str, int]:
        """{closed container: its lid body}."""
        ...

    @property
    def holding(self) -> str | None:
        """The object in the hand."""
        ...

    @property
    def robot_place(self) -> str:
        """Where the robot stands."""
        ...

    def action_place(self, action: Action) -> str:
        """Return the place ``action`` is carried out at."""
        ...

    def pose_bodies(self, boxes: dict[str, Box]) -> None:
        """Move the bodies of the given nodes to the given boxes (graph unchanged)."""
        ...


def poses_in_reach(world: WorldView, node: str) -> list[tuple[float, float]]:
    """Return the approach poses (base positions) of ``node``'s place from which the arm reaches
    its footprint (an L-shaped counter: the nearest of its arms), nearest to it first
    (:func:`~epog_cli.scene.reach.poses_in_reach`, which feasibility shares)."""
    return reach_poses(world.scene, world.nav, node, world.cfg.reach_m)
