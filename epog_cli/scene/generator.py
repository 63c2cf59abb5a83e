"""ProcTHOR-like house generator (DESIGN.md §3, "Generator") — no Unity, no ai2thor.

A house is four rectangular rooms (Kitchen, LivingRoom, Bedroom, Bathroom) tiling a rectangle on a
0.25 m grid (a guillotine partition; room areas drawn from the range of the shared ProcTHOR
houses), with one wall per room-polygon edge and 1 m door holes on shared walls along a spanning
tree of the room adjacency (the LivingRoom is the hub when it can be), plus sometimes one extra
door. Floor furniture is drawn by ProcTHOR's room priors (``placement-annotations.json``:
``inKitchens`` ... 0 = never, 1 = sometimes, 2 = often; every Kitchen gets a CounterTop and a
Fridge, LivingRoom a Sofa, Bedroom a Bed, Bathroom a Toilet and a Sink with a Faucet, as in the
real houses) with real asset boxes (``asset-database.json``), set against walls, kept off door
and room-centre zones, and rejected when it would cut the walkable floor apart
(:mod:`epog_cli.scene.floorgrid`). Small objects are drawn per receptacle by ProcTHOR's
receptacle priors (``receptacles.json``: receptacle type → object type → p, scaled by
``DENSITY``), placed on the top surface (or on a shelf inside, for containers) without
overlapping. Flags follow the importer: ``supports`` = the asset is a receptacle (and the Faucet,
which the bath task puts things on), ``container`` = it opens and encloses (not the Toilet),
``open=False`` for everything openable; contents of containers are ``in`` them.

``require`` ({category: room type}) forces categories into rooms, by the same priors: a floor
receptacle joins that room's furniture; a small object goes on/in a receptacle of that room chosen
by the receptacle prior (adding a receptacle the room priors allow when none present can hold it),
with ``TASK_HALO`` of free surface around it so that sampled clutter does not hem it in (motion
exceptions are the injector's job, DESIGN.md §7).
``avoid`` ({category: host category}) keeps objects of a category off hosts of another. The paper
set uses ``require`` = the task's filter placement (DESIGN.md §5) and ``avoid`` = each goal
child's goal parent, so every scene passes its filter and every goal object has to be moved.

Everything is deterministic: one local ``random.Random`` per (seed, tag, index, attempt), sorted
iteration, canonical JSON from :func:`epog_cli.scene.io.save_scene`.
"""

from __future__ import annotations

import hashlib
import random
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Mapping, Sequence

from epog_cli.scene.floorgrid import walkable
from epog_cli.scene.model import Node, Scene, Wall
from epog_cli.vocabulary import ROOM_TYPES, TASKS
from epog_cli.scene.gen_plan import (ANCHORS, GENERATOR_VERSION, HOUSE_BIAS_HI, HOUSE_BIAS_LO, GenerationError, MAX_ATTEMPTS,
                                     floor_categories, place_doors, room_polygon, room_walls, sample_floorplan)
from epog_cli.scene.gen_build import _Build, _Room
from epog_cli.scene.gen_furnish import furniture_plan, place_furniture
from epog_cli.scene.gen_groups import hang_paintings
from epog_cli.scene.gen_small import _in_room, place_object, populate, require_object
# re-exported: the pieces moved to gen_plan stay reachable as generator.<name>

# ------------------------------------------------------------------------------ houses
def _rng(seed: int, index: int, tag: str, attempt: int) -> random.Random:
    return random.Random(f"epog-generator/{GENERATOR_VERSION}/{seed}/{tag}/{index}/{attempt}")


@dataclass(frozen=True)
class Spec:
    """What a house must hold beyond the priors (see the module docstring): ``require``
    (category, room type) pairs, ``avoid`` (category, host category) pairs, and the ``roomy`` /
    ``snug`` categories whose required instance takes a large / small asset."""

    require: tuple[tuple[str, str], ...] = ()
    avoid: tuple[tuple[str, str], ...] = ()
    roomy: frozenset[str] = frozenset()
    snug: frozenset[str] = frozenset()

    @classmethod
    def for_task(cls, task) -> "Spec":
        """Return the paper-set spec of a task: its filter placement required, each goal child
        kept off its goal parent, goal parents with two or more children roomy, those children snug."""
        parents = [g.parent for g in task.goals]
        roomy = frozenset(c for c in parents if parents.count(c) >= 2)
        return cls(require=tuple(sorted(task.placement)),
                   avoid=tuple(sorted({(g.child, g.parent) for g in task.goals})),
                   roomy=roomy, snug=frozenset(g.child for g in task.goals if g.parent in roomy))

    def to_dict(self) -> dict:
        """Return the spec as JSON-ready data (recorded in each scene's ``source``)."""
        return {"require": dict(self.require), "avoid": dict(self.avoid),
                "roomy": sorted(self.roomy), "snug": sorted(self.snug)}


def _layout(rng: random.Random, scene_id: str, source: dict) -> tuple[Scene, dict[str, _Room], dict[str, str]]:
    """Return a scene with rooms, walls and doors only, its rooms by type, and room ids by type."""
    rects = sample_floorplan(rng)
    order = list(ROOM_TYPES)
    rng.shuffle(order)
    ids = {t: f"room|{k + 2}" for k, t in enumerate(order)}
    doors = place_doors(rng, rects, ids)
    scene = Scene.empty(scene_id, source=source)
    walls: list[Wall] = []
    rooms: dict[str, _Room] = {}
    for t in sorted(ROOM_TYPES, key=lambda t: ids[t]):
        poly = room_polygon(rects[t], [rects[o] for o in ROOM_TYPES if o != t])
        scene.add(Node(id=ids[t], category=t, kind="room", level=1, polygon=poly), None, "on")
        walls.extend(room_walls(ids[t], poly))
        rooms[t] = _Room(ids[t], t, rects[t])
    scene.doors, scene.walls = doors, tuple(walls)
    return scene, rooms, ids


def _furnish(b: _Build, require: Mapping[str, str], ids: Mapping[str, str]) -> None:
    """Place every room's floor furniture (anchors and required pieces must fit)."""
    floor = set(floor_categories())
    for t in sorted(ROOM_TYPES, key=lambda t: ids[t]):
        required = [c for c, rt in sorted(require.items()) if rt == t and c in floor]
        must = set(ANCHORS[t]) | set(required)
        for cat in furniture_plan(b.rng, t, required):
            first = cat in must and not _in_room(b, b.rooms[t], cat)
            if place_furniture(b, b.rooms[t], cat, must=first) is None and first:
                raise GenerationError(f"cannot place {cat} in the {t}")
        hang_paintings(b, b.rooms[t])
    footprints = [fp for r in sorted(b.footprints) for fp in b.footprints[r]]
    if not walkable(b.rects, b.doors, footprints, boxed_in_ok=b.loose):  # implied by the per-room checks; make sure
        raise GenerationError("the floor is not one walkable region")


def _fill(b: _Build, require: Mapping[str, str], ids: Mapping[str, str]) -> None:
    """Place the bathroom faucets, the required small objects, then the sampled small objects."""
    bath = b.rooms["Bathroom"]
    for sink in [n for n in b.scene.receptacles(bath.id) if n.category == "Sink"]:
        place_object(b, sink, "Faucet", bath)  # every ProcTHOR bathroom sink carries a faucet
    floor = set(floor_categories())
    for cat, rt in sorted(require.items()):
        if cat not in floor and not _in_room(b, b.rooms[rt], cat):
            require_object(b, b.rooms[rt], cat)
    for t in sorted(ROOM_TYPES, key=lambda t: ids[t]):
        for host in list(b.scene.receptacles(b.rooms[t].id)):
            populate(b, b.rooms[t], host)


def _build_once(rng: random.Random, scene_id: str, source: dict, spec: Spec) -> Scene:
    scene, rooms, ids = _layout(rng, scene_id, source)
    b = _Build(scene, rng, rooms, {ids[t]: rooms[t].rect for t in rooms}, scene.doors, {},
               dict(spec.avoid), spec.roomy, spec.snug)
    b.house_bias = HOUSE_BIAS_LO + (HOUSE_BIAS_HI - HOUSE_BIAS_LO) * rng.betavariate(3.5, 1.9)
    require = dict(spec.require)
    _furnish(b, require, ids)
    _fill(b, require, ids)
    return scene


def generate_house(seed: int, index: int, require: Mapping[str, str] | None = None,
                   scene_id: str | None = None, tag: str = "", spec: Spec | None = None,
                   max_attempts: int = MAX_ATTEMPTS) -> Scene:
    """Return house ``index`` of the stream ``seed`` (and ``tag``), a ProcTHOR-like 4-room scene.

    ``require`` maps categories to room types that must hold one; ``spec`` says the same and more
    (see :class:`Spec`; ``require`` is added to it). Deterministic: the same arguments give the
    same scene. Raises GenerationError if no attempt of ``max_attempts`` succeeds and ValueError
    for an unknown room type.
    """
    spec = spec or Spec()
    if require:
        spec = replace(spec, require=tuple(sorted({**dict(spec.require), **dict(require)}.items())))
    for cat, rt in spec.require:
        if rt not in ROOM_TYPES:
            raise ValueError(f"require: {cat} -> unknown room type {rt!r} (one of {ROOM_TYPES})")
    sid = scene_id or f"procgen/house_{index:04d}"
    for attempt in range(max_attempts):
        source = {"generator": "epog_cli.scene.generator", "version": GENERATOR_VERSION, "seed": seed,
                  "index": index, "tag": tag, "attempt": attempt, **spec.to_dict()}
        try:
            return _build_once(_rng(seed, index, tag, attempt), sid, source, spec)
        except GenerationError:
            continue
    raise GenerationError(f"house {index} (seed {seed}) failed {max_attempts} attempts")


def generate_houses(count: int, seed: int, set_name: str = "procgen",
                    require: Mapping[str, str] | None = None) -> list[Scene]:
    """Return ``count`` houses ``<set_name>/house_0000`` ... of stream ``seed``."""
    return [generate_house(seed, i, require, f"{set_name}/house_{i:04d}") for i in range(count)]


def unsatisfied_start(scene: Scene, task) -> bool:
    """Return whether no goal relation of ``task`` holds yet for any node: no goal child sits
    directly on/in a node of its goal parent's category (every goal object must be moved)."""
    for g in task.goals:
        for n in scene.by_category(g.child):
            parent = scene.parent(n.id)
            if parent is not None and scene.node(parent).category == g.parent:
                return False
    return True


def usable_for(scene: Scene, task) -> bool:
    """Return whether ``task`` can be run in ``scene`` as built: every place of its navigation map
    is a finite walk from every other (a hemmed-in piece stands at its nearest cell, as in the real
    houses, with a note; never one the task needs or one holding its objects) and the task is feasible (:func:`epog_cli.scene.feasibility.task_feasibility`)."""
    import math

    from epog_cli.scene.feasibility import task_feasibility
    from epog_cli.scene.navigation import build_navmap

    nav = build_navmap(scene)
    if not all(math.isfinite(nav.distance(nav.places[0], p)) for p in nav.places):
        return False
    cats = set(task.categories())
    for note in nav.notes:  # "receptacle <id> has no reachable free adjacent cell: ..."
        nid = note.split()[1]
        if nid in scene and (scene.node(nid).category in cats
                             or any(scene.node(c).category in cats for c in scene.children(nid))):
            return False
    return task_feasibility(scene, task, nav).feasible


def generate_task_houses(task, count: int, seed: int, set_name: str) -> list[Scene]:
    """Return ``count`` houses that pass ``task``'s filter with every goal relation unsatisfied
    (:func:`unsatisfied_start`) and the task usable (:func:`usable_for`), ids
    ``<set_name>/<task>_00`` ...; house indices 0, 1, ... of the stream (seed, task name) are drawn
    with :meth:`Spec.for_task`, and the first ``count`` that qualify are kept."""
    from epog_cli.scene.tasks import passes_filter

    spec = Spec.for_task(task)
    out: list[Scene] = []
    index = 0
    while len(out) < count:
        if index > 50 * (count + 1):
            raise GenerationError(f"too few houses pass the {task.name} filter")
        scene = generate_house(seed, index, None, f"{set_name}/{task.name}_{len(out):02d}", tag=task.name, spec=spec)
        index += 1
        if passes_filter(scene, task) and unsatisfied_start(scene, task) and usable_for(scene, task):
            scene.source["task"] = task.name
            out.append(scene)
    return out


# ------------------------------------------------------------------------------ scene sets
PAPER_SEED = 2025
PAPER_TASKS = TASKS


def sha256_file(path: Path) -> str:
    """Return the hex sha256 of a file's bytes."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


class SetFolderTaken(ValueError):
    """A scene set's folder already holds scene files of another set (``others``, sorted); nothing
    was written."""

    def __init__(self, folder: Path, others: Sequence[str]) -> None:
        self.folder, self.others = Path(folder), tuple(others)
        super().__init__(f"{self.folder} holds other scene files ({self.listing()})")

    def listing(self) -> str:
        """Return the first three other files, comma-separated (``...`` when there are more)."""
        return ", ".join(self.others[:3]) + (", ..." if len(self.others) > 3 else "")


def write_scene_set(scenes: Sequence[Scene], out_dir: Path, set_name: str, command: str,
                    params: dict, tasks: Sequence[str | None]) -> Path:
    """Write each scene as ``<out_dir>/<name>.json`` and a ``manifest.json``; return the manifest path.

    Scenes are validated (a round trip through the strict reader, then the geometry checks of
    :func:`epog_cli.scene.validate.validate_scene`) before anything is written; a folder holding
    other scene files raises :class:`SetFolderTaken`.
    """
    from epog_cli.atomic import write_json_atomic
    from epog_cli.scene.io import dumps_scene, loads_scene, save_scene
    from epog_cli.scene.validate import validate_scene

    for s in scenes:
        validate_scene(loads_scene(dumps_scene(s), s.id), s.id)
    out_dir = Path(out_dir)
    names = {f"{s.id.split('/')[-1]}.json" for s in scenes} | {"manifest.json"}
    stale = sorted(p.name for p in out_dir.glob("*.json") if p.name not in names) if out_dir.is_dir() else []
    if stale:
        raise SetFolderTaken(out_dir, stale)
    entries = []
    for s, task in zip(scenes, tasks):
        name = s.id.split("/")[-1]
        path = save_scene(s, out_dir / f"{name}.json")
        entries.append({"id": s.id, "file": path.name, "task": task, "sha256": sha256_file(path),
                        "rooms": len(s.rooms()), "receptacles": len(s.receptacles()), "objects": len(s.objects())})
    manifest = {"set": set_name, "command": command, "generator": {"version": GENERATOR_VERSION, **params},
                "scenes": entries}
    return write_json_atomic(out_dir / "manifest.json", manifest)


def paper_set_command(seed: int, set_name: str, out: str) -> str:
    """Return the ``epog scenes generate`` command line that builds a paper set."""
    return f"epog scenes generate --paper-set --seed {seed} --set {set_name} --out {out}"


def build_paper_set(out_dir: Path, seed: int = PAPER_SEED, set_name: str = "paper",
                    command_out: str | None = None) -> Path:
    """Generate the 46-scene paper set (10/10/10/10/6 per task) into ``out_dir``; return the
    manifest path. The manifest records the command with ``--out command_out`` (default
    ``scenes/<set_name>``, the shipped location), so regenerating anywhere with the same seed
    reproduces every file, the manifest included, byte for byte."""
    from epog_cli.scene.catalog import load_task

    scenes, tasks = [], []
    for name in PAPER_TASKS:
        task = load_task(name)
        got = generate_task_houses(task, task.scene_count, seed, set_name)
        scenes.extend(got)
        tasks.extend([name] * len(got))
    command = paper_set_command(seed, set_name, command_out or f"scenes/{set_name}")
    return write_scene_set(scenes, out_dir, set_name, command,
                           {"seed": seed, "tasks": list(PAPER_TASKS), "mode": "paper-set"}, tasks)
