"""An injected obstacle as a value (DESIGN.md §7): its nodes, where they hang in the true scene, what it
is for; and the small helpers every kind of injection shares. Pure data, no pybullet."""

from __future__ import annotations

from dataclasses import dataclass

from epog_cli.scene.assets import Asset
from epog_cli.scene.model import Box, Node, Scene


@dataclass(frozen=True)
class Obstacle:
    """An injected object: its node, where it hangs in the graph, and what it is for.

    ``purpose`` is the exception type it is meant to raise and ``action`` the action (as text)
    that raises it in the untouched scene.
    """

    node: Node
    parent: str
    relation: str = "on"
    purpose: str = "collision"
    action: str = ""
    moves: tuple = ()  # ((node id, its new Box), ...): nodes put inside this one (inaccessible)
    companions: tuple = ()  # more nodes of this obstacle (a blocking shield's other sides, a bridge's prop)
    shifts: tuple = ()  # ((node id, its new Box), ...): nodes moved on their own parent (pushed back, blocked)
    companion_parent: str | None = None  # where the companions stand (None: on ``parent`` too)

    def nodes(self) -> tuple[Node, ...]:
        """Return every node the obstacle adds: its own, then its companions."""
        return (self.node, *self.companions)

    def placements(self) -> tuple[tuple[Node, str, str], ...]:
        """Return (node, its parent, the relation) of every node the obstacle adds, its own first."""
        side = self.companion_parent or self.parent
        return ((self.node, self.parent, self.relation), *((c, side, "on" if self.companion_parent else self.relation)
                                                           for c in self.companions))


def dims(a: Asset, yaw90: bool) -> tuple[float, float, float]:
    """Return asset ``a``'s extents (x, y, z-up) in our frame, turned by 90° when ``yaw90``."""
    x, up, z = a.size_xyz  # ProcTHOR (x, y-up, z) → ours (x, y, z-up)
    return (z, x, up) if yaw90 else (x, z, up)


def obstacle_node(a: Asset, nid: str, parent: Node, scene: Scene, box: Box, room: str | None = None) -> Node:
    """Return the node of an obstacle of asset ``a`` at ``box`` on ``parent`` (``room``: its room, if known)."""
    return Node(id=nid, category=a.object_type, kind="object", level=parent.level + 1,
                room=room or scene.room_of(parent.id), box=box, pickupable=True, asset_id=a.asset_id)


def goal_children(scene: Scene, task) -> list[str]:
    """Return the pickupable instances of the task's movable categories that have a box and stand in
    no container, in category then scene order: what an obstacle is put near."""
    out = []
    for cat in task.movable():
        for n in scene.by_category(cat):
            if n.pickupable and n.box is not None and scene.enclosing_container(n.id) is None:
                out.append(n.id)
    return out
