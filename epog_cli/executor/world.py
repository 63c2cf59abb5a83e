"""The true world of one episode, in PyBullet (DESIGN.md §5, §7; paper §IV RollOut).

:class:`World` builds the TRUE scene in its own DIRECT physics client: a ground plane, a static
body per receptacle (open-top hollow boxes for containers, plus a lid while an openable one is
closed), a dynamic body with mass per object at its :class:`~epog_cli.scene.model.Box`, a
ParkingArea floor mat per room and the robot (a cylinder mobile base with an arm reach limit).
It keeps its own copy of the scene graph and is the only thing that changes it.

Bodies never move on their own and are at rest between actions: the simulation is stepped only
inside the instability test, which puts the bodies it moved back where they were. The set of
bodies is fixed once the world is built (an open container's lid is parked far below the floor,
not removed), so :meth:`World.trial` can run a whole action sequence and restore the world
exactly afterwards by putting every body back at its pose. (PyBullet's ``saveState`` would do
it too, at 3-5 ms a call, and leaves the broadphase bounds of the moved bodies where they were
last, so later ray and overlap queries could miss them.) The object in the hand hangs under the house node
(relation ``in``) with its subtree, carried above the robot's base; :attr:`World.holding` names it.

Actions (``step``): ``Walk(place)``; ``Pick(x, y)`` lifts x with its whole subtree; ``Place(x, y)``
puts it on a surface (``on``) or in an open container (``in``) at the pose the collision search
chose (``StepResult.info``); ``Open(c)``/``Close(c)`` (allowed with a full hand, so a held object
can be put into a closed fridge after opening it; the lid body is removed / restored). A
manipulation at another place first walks there (counted in ``StepResult.travel_m``; the walk
stands even when the action then raises a motion exception). Invalid actions return
``StepResult.error`` and change nothing; motion exceptions come from
:mod:`~epog_cli.executor.checks`. :meth:`World.check` runs the same checks without acting (an
invalid action raises ValueError there).

Explored nodes: the distinct rooms, receptacles and objects the robot has seen (house and
ParkingArea mats excluded): everything visible in each room it stood in, from the start on.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

from epog_cli.executor import bodies as B
from epog_cli.executor import checks
from epog_cli.executor.config import ExecutorConfig
from epog_cli.executor.geometry import overlapping_furniture, shelves, subtree_boxes
from epog_cli.executor.observe import counted, observation
from epog_cli.executor.parking import add_parking
from epog_cli.executor.pool import BodyPool, build, mass_group, node_specs
from epog_cli.planning.primitives import Action, MotionException, Observation, StepResult
from epog_cli.scene.model import Box, Scene
from epog_cli.scene.navigation import place_of


PARKED_LID_Z = -50.0  # m: where an open container's lid waits (far below the floor, out of every test)


@dataclass
class WorldState:
    """Everything an action changes in a :class:`World` but the bodies' poses (which PyBullet holds):
    copied and restored as one value by :meth:`World.trial`, so a new piece of mutable state is added
    here once and is part of every trial."""

    scene: Scene  # the world's scene graph
    place: str  # where the robot stands (a room or receptacle id)
    holding: str | None = None  # the object in the hand
    travel: float = 0.0  # metres walked
    path: list[tuple[float, float]] = field(default_factory=list)  # the points walked through
    explored: set[str] = field(default_factory=set)  # the nodes seen (explored nodes)
    lids: dict[str, int] = field(default_factory=dict)  # closed container -> its lid body, on
    parked_lids: dict[str, int] = field(default_factory=dict)  # open container -> its lid body, parked
    closing: set[str] = field(default_factory=set)  # injected boxes that shut when acted in (once)
    ignored: set[tuple[int, int]] = field(default_factory=set)  # contact pairs off (bodies.ignore_initial_overlaps)
    last_obs: Observation | None = None  # the last observation

    def copy(self) -> "WorldState":
        """Return a copy whose scene and containers are new (the values in them are immutable)."""
        return WorldState(self.scene.copy(), self.place, self.holding, self.travel, list(self.path),
                          set(self.explored), dict(self.lids), dict(self.parked_lids), set(self.closing),
                          set(self.ignored), self.last_obs)


class World:
    """The executor's true world (see the module doc). Call :meth:`close` when done (or use it
    as a context manager).

    ``nav`` is the :class:`~epog_cli.scene.navigation.NavMap` of ``scene``; ``obstacles`` are
    :class:`~epog_cli.executor.obstacle.Obstacle` values added to the true scene; ``seed`` is kept
    for the record (the world itself draws no random numbers: same inputs, same episode).
    """

    def __init__(self, scene: Scene, nav, *, start_room: str, seed: int = 0,
                 obstacles: Sequence = (), config: ExecutorConfig = ExecutorConfig()) -> None:
        if start_room not in nav.rooms:
            raise ValueError(f"unknown start room {start_room!r}")
        self.cfg = config
        self.nav = nav
        self.seed = seed
        # containers that shut when the robot comes to act on their inside (inaccessibility, once)
        closing = {ob.node.id for ob in obstacles if ob.purpose == "inaccessible"}
        self.state = WorldState(scene.copy(), start_room, path=[nav.point(start_room)], closing=closing)
        self._moved_from: dict[str, tuple[str, str, Box]] = {}
        for ob in obstacles:
            for node, parent, relation in ob.placements():
                self.scene.add(node, parent=parent, relation=relation)
            self._apply_moves(ob)
        self.parking = add_parking(self.scene, nav, config)
        self.pool = BodyPool(config.gui)  # the bodies, fixed once built (an open container's lid is parked)
        self.cid = self.pool.cid
        self.bodies: dict[str, int] = {}
        self.node_at: dict[int, str] = {}
        self.masses: dict[int, float] = {}
        self._created: dict[str, tuple[float, float]] = {}
        self.lift_memo: dict = {}  # the lift simulations of this world by their starting state (checks)
        built = [n for n in self.scene.nodes() if n.box is not None and n.kind in ("receptacle", "object")]
        robot_spec = ("robot", config.robot_radius_m, config.robot_height_m)
        specs = {n.id: node_specs(n, config) for n in built}
        shelf_specs = [("shelf", n.id, k, plate) for n in built if n.kind == "receptacle"
                       for k, plate in shelves(self.scene, n.id, config.wall_m)]
        self.pool.take_stock([("floor",), robot_spec, *(s for n in built for s in specs[n.id]), *shelf_specs])
        self.floor = self.pool.make(("floor",), (0.0, 0.0, 0.0), B.FLOOR, lambda: B.floor(self.cid))
        self.overlapping = overlapping_furniture(self.scene)
        for n in built:
            self._add_body(n.id, specs[n.id])
        # the shelf plates (geometry.shelves): one body a plate, so a contact turned off is one plate's
        self.shelf_owner: dict[int, str] = {}  # {plate body: its furniture}
        self.shelf_under: dict[str, int] = {}  # {the thing a plate holds: the plate body}
        for spec in shelf_specs:
            plate = spec[3]
            body = self.pool.make(spec, plate.center, B.RECEPTACLE,
                                  lambda: B.solid_box(self.cid, plate.center, plate.size, 0.0, B.RECEPTACLE))
            self.shelf_owner[body] = spec[1]
            self.shelf_under[spec[2]] = body
        x, y = nav.point(start_room)
        self.robot = self.pool.make(robot_spec, (x, y, config.robot_height_m / 2), B.ROBOT,
                                    lambda: B.robot(self.cid, (x, y), config.robot_radius_m, config.robot_height_m))
        self.pool.done_building()
        self.state.ignored = B.ignore_initial_overlaps(self.cid, self._supports())
        self.state.last_obs = self._perceive()

    def _supports(self) -> dict[int, set[int]]:
        """Return {object body: the bodies whose contact with it stays on however deep, as built}: the
        floor. Anything else it interpenetrates as built — its parent's coarse box when it stands
        inside it (on a TV stand's shelf, in a sink's basin), a chair's box through a table's edge, a
        shelf plate under another thing — is turned off (``bodies.ignore_initial_overlaps``); resting
        on a top or a shelf is a contact within the tolerance, and stays."""
        return {b: {self.floor} for b in self.bodies.values() if self.masses.get(b, 0.0) > 0}

    # ---- bodies -------------------------------------------------------------------------
    def _add_body(self, nid: str, specs: list[tuple] | None = None) -> None:
        """Give node ``nid`` its body (of ``specs``, its ``pool.node_specs`` when not given; kept or
        new, ``BodyPool.make``) and, for an openable container, its lid: on while closed, parked while open."""
        n = self.scene.node(nid)
        box, cid = n.box, self.cid
        specs = node_specs(n, self.cfg) if specs is None else specs
        mass, group = mass_group(n, self.cfg)
        body = self.pool.make(specs[0], box.center, group, lambda: build(cid, specs[0], box.center))
        self.bodies[nid], self.node_at[body], self.masses[body] = body, nid, mass
        self._created[nid] = (box.size[0], box.size[1])
        if len(specs) > 1:
            lid = self.pool.make(specs[1], B.lid_center(box.center, box.size, self.cfg.wall_m), B.LID,
                                 lambda: build(cid, specs[1], box.center))
            if mass > 0:  # a box's lid rests in its walls' tops: they never push each other
                B.ignore_pair(cid, body, lid)
            if n.open is False:
                self.state.lids[nid] = lid
            else:
                self._park_lid(nid, lid)

    def _park_lid(self, nid: str, lid: int) -> None:
        box = self.scene.node(nid).box
        B.set_pose(self.cid, lid, (box.center[0], box.center[1], PARKED_LID_Z))
        self.state.parked_lids[nid] = lid

    def remove_node(self, nid: str) -> None:
        """Remove ``nid`` and its subtree from the graph and the simulation (for injection trials)."""
        for i in self.scene.subtree(nid):
            for lids in (self.state.lids, self.state.parked_lids):
                if i in lids:
                    self.pool.remove(lids.pop(i))
            if i in self.bodies:
                b = self.bodies.pop(i)
                self.state.ignored = {pr for pr in self.state.ignored if b not in pr}
                self.node_at.pop(b, None)
                self.masses.pop(b, None)
                self.pool.remove(b)
        self.scene.remove(nid)

    def _apply_moves(self, ob) -> list[str]:
        """Put the nodes ``ob.moves`` names inside ``ob``'s node, and those ``ob.shifts`` names on
        their own parents, at their new boxes; return them."""
        moved = []
        for m, box in ob.moves:
            n = self.scene.node(m)
            self._moved_from[m] = (self.scene.parent(m), self.scene.relation(m) or "on", n.box)
            self.scene.replace_node(_with_box(n, box))
            self.scene.move(m, ob.node.id, "in")
            moved.append(m)
        for m, box in ob.shifts:  # pushed back on its own parent (a blocking shield in front)
            n = self.scene.node(m)
            self._moved_from[m] = (self.scene.parent(m), self.scene.relation(m) or "on", n.box)
            self.scene.replace_node(_with_box(n, box))
            moved.append(m)
        return moved

    def add_obstacle(self, ob, moves: bool = True) -> None:
        """Add one obstacle (an :class:`~epog_cli.executor.obstacle.Obstacle`) to graph and simulation
        (``moves=False``: its nodes only, the nodes it moves left where they are)."""
        for node, parent, relation in ob.placements():
            self.scene.add(node, parent=parent, relation=relation)
            self._add_body(node.id)
        if moves:
            moved = self._apply_moves(ob)
            self.pose_bodies({m: self.scene.node(m).box for m in moved})
        if ob.purpose == "inaccessible":
            self.state.closing.add(ob.node.id)

    def remove_obstacle(self, ob, moves: bool = True) -> None:
        """Undo :meth:`add_obstacle`: the moved nodes go back where they were (``moves=False``: they
        stay), the obstacle's nodes go."""
        for m, _ in (*ob.moves, *ob.shifts) if moves else ():
            parent, rel, box = self._moved_from.pop(m)
            self.scene.replace_node(_with_box(self.scene.node(m), box))
            self.scene.move(m, parent, "in" if rel == "in" else "on")
            self.pose_bodies({m: box})
        self.state.closing.discard(ob.node.id)
        for node in ob.nodes():
            self.remove_node(node.id)

    def start_at(self, place: str, holding: str | None = None) -> None:
        """Put the robot at ``place`` with ``holding`` in the hand, as a model world of a belief starts
        (``executor.model``): no walk is counted, nothing is checked; then observe."""
        self.state.place = place
        self.state.path = [self.nav.point(place)]
        x, y = self.nav.point(place)
        B.set_pose(self.cid, self.robot, (x, y, self.cfg.robot_height_m / 2))
        if holding is not None:
            self._lifted(holding)
            self.scene.move(holding, self.scene.house, "in")
            self.state.holding = holding
            self._set_group(holding, B.HELD)
            self._carry()
        self.state.last_obs = self._perceive()

    def shut(self, c: str) -> None:
        """Close container ``c`` in graph and simulation (an event of the world, not an action)."""
        self._do_close(Action("Close", c), None)

    def reopen(self, c: str) -> None:
        """Open container ``c`` in graph and simulation (an event of the world, not an action)."""
        self._do_open(Action("Open", c), None)

    def _spring(self, action: Action) -> None:
        """Shut an injected open container when the robot comes to act on its inside (once)."""
        if not self.state.closing or action.kind not in ("Pick", "Place"):
            return
        node = action.obj if action.kind == "Pick" else action.target
        for c in [node, *self.scene.ancestors(node)]:
            if c in self.state.closing and self.scene.node(c).open is True and (c != node or action.kind == "Place"):
                self.state.closing.discard(c)
                self.shut(c)

    def quat(self, nid: str, box: Box):
        """Return the body orientation matching ``box`` (a 90° turn when its x/y extents swapped)."""
        cx, cy = self._created[nid]
        sx, sy = box.size[0], box.size[1]
        swapped = abs(sx - cy) < 1e-9 and abs(sy - cx) < 1e-9 and abs(sx - cx) > 1e-9
        return B.Q_YAW90 if swapped else B.Q_IDENTITY

    def pose_bodies(self, boxes: dict[str, Box]) -> None:
        """Move the bodies of the given nodes to the given boxes (graph unchanged)."""
        for nid, box in boxes.items():
            if nid in self.bodies:
                B.set_pose(self.cid, self.bodies[nid], box.center, self.quat(nid, box))
            if nid in self.state.lids:
                t = B.wall_thickness(box.size, self.cfg.wall_m)
                B.set_pose(self.cid, self.state.lids[nid], (box.center[0], box.center[1], box.top - t / 2),
                           self.quat(nid, box))

    def _move_subtree(self, root: str, center, yaw90: bool = False) -> None:
        boxes = subtree_boxes(self.scene, root, center, yaw90)
        for nid, box in boxes.items():
            self.scene.replace_node(_with_box(self.scene.node(nid), box))
        self.pose_bodies(boxes)

    def _set_group(self, root: str, group: int) -> None:
        for nid in self.scene.subtree(root):
            if nid in self.bodies:
                B.set_group(self.cid, self.bodies[nid], group)

    def _carry(self) -> None:
        if self.state.holding is None:
            return
        x, y = self.nav.point(self.state.place)
        box = self.scene.node(self.state.holding).box
        self._move_subtree(self.state.holding, (x, y, self.cfg.carry_height_m + box.size[2] / 2))

    # ---- public state ---------------------------------------------------------------------
    @property
    def scene(self) -> Scene:
        """Return the world's scene graph (the truth of this world; part of :attr:`state`)."""
        return self.state.scene

    @property
    def lids(self) -> dict[str, int]:
        """Return {closed container: its lid body} (part of :attr:`state`)."""
        return self.state.lids

    @property
    def robot_place(self) -> str:
        """Return the robot's current place (a room or receptacle id)."""
        return self.state.place

    @property
    def holding(self) -> str | None:
        """Return the id of the object in the hand, or None."""
        return self.state.holding

    @property
    def travel_distance_m(self) -> float:
        """Return the metres walked so far."""
        return self.state.travel

    @property
    def explored_nodes(self) -> int:
        """Return the number of distinct rooms, receptacles and objects observed so far."""
        return len(self.state.explored)

    @property
    def explored(self) -> frozenset[str]:
        """Return the ids counted by :attr:`explored_nodes`."""
        return frozenset(self.state.explored)

    @property
    def path(self) -> list[tuple[float, float]]:
        """Return the (x, y) points the robot walked through, from its start."""
        return list(self.state.path)

    def parking_place(self, room: str) -> str:
        """Return the ParkingArea node id of ``room``."""
        try:
            return self.parking[room]
        except KeyError:
            raise KeyError(f"unknown room {room!r}") from None

    def room(self) -> str:
        """Return the room the robot is in."""
        return self.scene.room_of(self.state.place)

    def goal_reached(self, task) -> bool:
        """Return whether ``task``'s goal relations hold in the true scene."""
        from epog_cli.scene.tasks import goal_satisfied
        return goal_satisfied(self.scene, task)

    def observe(self) -> Observation:
        """Return what the robot sees from where it stands (and count it as explored)."""
        return self._perceive()

    def _perceive(self) -> Observation:
        obs = observation(self.scene, self.state.place, self.room(), self.state.holding)
        self.state.explored.update(s.id for s in obs.seen if counted(self.scene, s.id))
        self.state.last_obs = obs
        return obs

    # ---- actions --------------------------------------------------------------------------
    def action_place(self, action: Action) -> str:
        """Return the place an action is carried out at (Walk: its argument; others: the place of
        the node acted on — Place: the target)."""
        if action.kind == "Walk":
            return place_of(self.scene, action.obj)
        node = action.target if action.kind == "Place" else action.obj
        if self.state.holding is not None and node in self.scene and node in self.scene.subtree(self.state.holding):
            return self.state.place  # acting on (something in) the load in the hand: where the robot is
        return place_of(self.scene, node)

    def _walk(self, place: str) -> float:
        if place == self.state.place:
            return 0.0
        d = self.nav.distance(self.state.place, place)
        self.state.path.extend(self.nav.path(self.state.place, place)[1:])
        self.state.travel += d
        self.state.place = place
        x, y = self.nav.point(place)
        B.set_pose(self.cid, self.robot, (x, y, self.cfg.robot_height_m / 2))
        self._carry()
        return d

    def check(self, action: Action) -> MotionException | None:
        """Return the motion exception ``action`` would raise, or None; nothing changes.

        ValueError (with the reason as its message) when the action is not valid at all.
        """
        err = checks.invalid(self, action)
        if err:
            raise ValueError(err)
        exc, _ = checks.motion(self, action)
        return exc

    def step(self, action: Action) -> StepResult:
        """Check ``action`` against geometry; run it if feasible; return the outcome."""
        err = checks.invalid(self, action)
        if err:
            return StepResult(action, None, self.state.last_obs, 0.0, error=err)
        travel = self._walk(self.action_place(action))
        if action.kind == "Walk":
            return StepResult(action, None, self._perceive(), travel)
        self._spring(action)
        exc, plan = checks.motion(self, action)
        if exc is not None:
            return StepResult(action, exc, self._perceive(), travel, info={"exception": exc.to_dict()})
        getattr(self, f"_do_{action.kind.lower()}")(action, plan)
        return StepResult(action, None, self._perceive(), travel, info=dict(plan or {}))

    def _do_pick(self, action: Action, plan) -> None:
        self._lifted(action.obj)
        self.scene.move(action.obj, self.scene.house, "in")
        self.state.holding = action.obj
        self._set_group(action.obj, B.HELD)
        self._carry()

    def _lifted(self, root: str) -> None:
        """Turn contact on again between the bodies of ``root``'s subtree and those they overlapped as
        built (``bodies.ignore_initial_overlaps``): once lifted, a thing is put down where it fits;
        the shelf plate that held ``root`` as built is parked (it held that thing only: what is put
        down goes onto the furniture's box)."""
        plate = self.shelf_under.get(root)
        if plate is not None and B.pose(self.cid, plate)[0][2] > PARKED_LID_Z / 2:
            x, y, _ = B.pose(self.cid, plate)[0]
            B.set_pose(self.cid, plate, (x, y, PARKED_LID_Z))
        mine = {self.bodies[i] for i in self.scene.subtree(root) if i in self.bodies}
        back = {pr for pr in self.state.ignored if pr[0] in mine or pr[1] in mine}
        if back:
            B.restore_pairs(self.cid, back)
            self.state.ignored = self.state.ignored - back

    def _do_place(self, action: Action, plan) -> None:
        y = self.scene.node(action.target)
        self._move_subtree(action.obj, plan["center"], plan["yaw90"])
        self.scene.move(action.obj, action.target, "in" if y.container else "on")
        self._set_group(action.obj, B.OBJECT)
        self.state.holding = None

    def _do_open(self, action: Action, plan) -> None:
        c = action.obj
        self.scene.replace_node(_with_open(self.scene.node(c), True))
        if c in self.state.lids:
            self._park_lid(c, self.state.lids.pop(c))

    def _do_close(self, action: Action, plan) -> None:
        c = action.obj
        n = _with_open(self.scene.node(c), False)
        self.scene.replace_node(n)
        if c in self.state.parked_lids and n.box is not None:  # every openable container has its lid (_add_body)
            self.state.lids[c] = self.state.parked_lids.pop(c)
            self.pose_bodies({c: n.box})

    # ---- trials in a saved state -------------------------------------------------------------
    def trial(self, actions: Sequence[Action]):
        """Return what running ``actions`` in turn would do (a
        :class:`~epog_cli.planning.interfaces.TrialResult`), then restore the world exactly: every
        body's pose (at rest, as all bodies are between actions) and the :class:`WorldState` (scene
        graph, hand, place, lids, travel, path, explored set, contacts). Stops at the first action that
        is invalid or raises."""
        from epog_cli.planning.interfaces import TrialResult

        saved = self.state
        self.state = saved.copy()  # the trial acts on a copy; the original (and its identity) comes back
        poses = B.all_poses(self.cid)
        travel = 0.0
        try:
            for i, a in enumerate(actions):
                res = self.step(a)
                travel += res.travel_m
                if res.error is not None:
                    return TrialResult(False, i, f"{a} is not possible: {res.error}", travel)
                if res.exception is not None:
                    return TrialResult(False, i, res.exception.sentence(), travel, tuple(res.exception.objects))
            return TrialResult(True, None, "", travel)
        finally:
            self._put_back(poses)
            B.ignore_pairs(self.cid, saved.ignored - self.state.ignored)  # a Pick in the trial turned them on
            self.state = saved
            self._reset_groups()

    def _put_back(self, poses: dict[int, tuple]) -> None:
        """Move every body whose pose differs from ``poses`` back to it (at rest)."""
        for b, was in poses.items():
            if B.pose(self.cid, b) != was:
                B.set_pose(self.cid, b, *was)

    def _reset_groups(self) -> None:
        """Put every object body back in its collision group (held subtree: HELD)."""
        held = set(self.scene.subtree(self.state.holding)) if self.state.holding is not None else set()
        for nid, body in self.bodies.items():
            if self.scene.node(nid).kind == "object":
                B.set_group(self.cid, body, B.HELD if nid in held else B.OBJECT)

    # ---- output ----------------------------------------------------------------------------
    def snapshot_png(self, path, width: int = 480, height: int = 480) -> None:
        """Write a top-down TinyRenderer image of the world to ``path`` (PNG, atomically)."""
        from epog_cli.executor.snapshot import render_png
        render_png(self, path, width, height)

    def close(self) -> None:
        """Give the physics client back with its bodies, for the next world (``BodyPool.release``;
        the next world keeps those it would make and removes the others); idempotent."""
        if self.cid is not None and self.cid >= 0:
            try:
                B.restore_pairs(self.cid, self.state.ignored)  # the next world's bodies start as new ones
                self.pool.release()
            finally:
                self.cid = -1

    def __enter__(self) -> "World":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:
            pass


def _with_box(node, box: Box):
    from dataclasses import replace
    return replace(node, box=box)


def _with_open(node, is_open: bool):
    from dataclasses import replace
    return replace(node, open=is_open)
