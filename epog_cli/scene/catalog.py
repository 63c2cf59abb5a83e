"""Shipped scene sets: where they live, what they hold, and how an id becomes a file.

Scene sets are folders under the repository's ``scenes/`` (or ``$EPOG_SCENES``), each with scene
files and a ``manifest.json`` ({set, command, generator or filter/sources, scenes: [{id, file, task,
sha256, ...}]}; an imported set also lists the houses it ``skipped`` and why).
A scene id is ``<set>/<file stem>`` (``paper/breakfast_00``); any path to a scene file works too.
"""

from __future__ import annotations

import difflib
import json
import os
from collections.abc import Callable, Iterable
from pathlib import Path

from epog_cli.errors import UserError

ENV_VAR = "EPOG_SCENES"
TASK_DIR = Path(__file__).resolve().parents[1] / "conf" / "task"


def scenes_root() -> Path:
    """Return the folder holding the scene sets: ``$EPOG_SCENES`` or the package's ``scenes/`` (``scenes/`` at the repo top links to it)."""
    env = os.environ.get(ENV_VAR)
    if env:
        return Path(env)
    import epog_cli

    return Path(epog_cli.__file__).resolve().parent / "scenes"


def scene_sets(root: Path | None = None) -> list[str]:
    """Return the names of the scene sets (sub-folders holding scene files), sorted."""
    root = Path(root) if root is not None else scenes_root()
    if not root.is_dir():
        return []
    return sorted(p.name for p in root.iterdir()
                  if p.is_dir() and any(f.name != "manifest.json" for f in p.glob("*.json")))  # no listing sorted


def _scene_files(folder: Path) -> list[Path]:
    return sorted(p for p in folder.glob("*.json") if p.name != "manifest.json")


def _manifest(folder: Path) -> dict:
    path = folder / "manifest.json"
    if not path.is_file():
        return {}
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError, RecursionError) as e:
        raise UserError(str(path), f"unreadable scene-set manifest ({type(e).__name__})", "regenerate the set") from None


def list_scenes(set_name: str | None = None, root: Path | None = None, feasibility: bool = False,
                on_scene: Callable[[int, int], None] | None = None, skipped: list | None = None) -> list[dict]:
    """Return one dict per shipped scene and task (``id``, ``set``, ``task`` or None, ``rooms``,
    ``receptacles``, ``objects``, ``file``), sets and scenes in sorted order. A scene its manifest
    assigns several tasks (an import ``--filter paper`` that chose it for two) has one row per task.

    Counts come from the scene files themselves. With ``feasibility`` each row also has
    ``feasible_tasks`` and ``filter_tasks`` (of the five tasks, :mod:`epog_cli.scene.feasibility`)
    and ``infeasible`` ({task: the categories missing, not pickupable or unreachable});
    ``on_scene(done, total)`` follows progress. An unknown ``set_name`` raises UserError; so does
    an invalid scene file or manifest, unless ``skipped`` is a list, which then receives the error
    of each one left out (so one broken file does not hide every other set).
    """
    from epog_cli.scene.io import load_scene

    root = Path(root) if root is not None else scenes_root()
    sets = _known_sets(set_name, root)
    files = [(name, f) for name in (sets if set_name is None else [set_name]) for f in _scene_files(root / name)]
    tasks = _all_tasks() if feasibility else []
    out = []
    manifests: dict[str, dict[str, list]] = {}
    for done, (name, f) in enumerate(files):
        try:
            if name not in manifests:
                manifests[name] = _tasks_by_file(root / name)
            s = load_scene(f)
        except UserError as e:
            if skipped is None:
                raise
            manifests.setdefault(name, {})
            skipped.append(e)
            continue
        row = {"id": f"{name}/{f.stem}", "set": name, "rooms": len(s.rooms()),
               "receptacles": len(s.receptacles()), "objects": len(s.objects()), "file": str(f)}
        if feasibility:
            row.update(_feasibility_fields(s, tasks))
        out += [{**row, "task": t} for t in manifests[name].get(f.name, [None])]
        if on_scene is not None:
            on_scene(done + 1, len(files))
    return out


def _known_sets(set_name: str | None, root: Path) -> list[str]:
    """Return the scene sets under ``root``; UserError when ``set_name`` is given and not one."""
    sets = scene_sets(root)
    if set_name is not None and set_name not in sets:
        raise UserError(f"scene set {set_name!r}", "no such set", _did_you_mean(set_name, sets, "sets"))
    return sets


def scene_rows(set_name: str, root: Path | None = None) -> list[dict]:
    """Return one dict per scene file and task of set ``set_name`` (``id``, ``set``, ``task`` or
    None, ``file``) in the order of :func:`list_scenes`, without reading the scene files
    (:func:`check_scene_files` does). UserError for an unknown set or an unreadable manifest."""
    root = Path(root) if root is not None else scenes_root()
    _known_sets(set_name, root)
    tasks = _tasks_by_file(root / set_name)
    return [{"id": f"{set_name}/{f.stem}", "set": set_name, "task": t, "file": str(f)}
            for f in _scene_files(root / set_name) for t in tasks.get(f.name, [None])]


def check_scene_files(files: Iterable[str]) -> None:
    """Read each scene file once, in order; raise the UserError of the first one that is not a
    valid scene (:class:`~epog_cli.errors.SceneFormatError` names its file, node and field)."""
    from epog_cli.scene.io import load_scene

    for f in dict.fromkeys(files):
        load_scene(f)


def assigned_tasks(scene_file: str | Path) -> list[str]:
    """Return the tasks the manifest of ``scene_file``'s folder (its set's) assigns the file, in
    manifest order; ``[]`` when the folder has no manifest or it assigns none. UserError for an
    unreadable manifest."""
    f = Path(scene_file)
    return [t for t in _tasks_by_file(f.parent).get(f.name, []) if t]


def _tasks_by_file(folder: Path) -> dict[str, list]:
    """Return {scene file name: [its tasks in manifest order]} of a set's manifest."""
    out: dict[str, list] = {}
    for e in _manifest(folder).get("scenes", []):
        if isinstance(e, dict) and e.get("file"):
            out.setdefault(e["file"], []).append(e.get("task"))
    return out


def _all_tasks() -> list:
    from epog_cli.vocabulary import TASKS

    return [load_task(t) for t in TASKS]


def _feasibility_fields(scene, tasks: list) -> dict:
    """Return ``feasible_tasks``, ``filter_tasks`` and ``infeasible`` of one scene."""
    from epog_cli.scene.feasibility import filter_tasks, task_feasibility
    from epog_cli.scene.navigation import build_navmap

    nav = build_navmap(scene)
    verdicts = [task_feasibility(scene, t, nav) for t in tasks]
    infeasible = {v.task: {k: list(getattr(v, k)) for k in ("missing", "not_pickupable", "unreachable", "no_room")
                           if getattr(v, k)} for v in verdicts if not v.feasible}
    return {"feasible_tasks": [v.task for v in verdicts if v.feasible],
            "filter_tasks": filter_tasks(scene, tasks), "infeasible": infeasible}


def known_ids(root: Path | None = None) -> list[str]:
    """Return every shipped scene id (``<set>/<stem>``) without loading the files."""
    root = Path(root) if root is not None else scenes_root()
    return [f"{s}/{f.stem}" for s in scene_sets(root) for f in _scene_files(root / s)]


def resolve_scene(id_or_path: str, root: Path | None = None) -> Path:
    """Return the scene file for a shipped id (``paper/breakfast_00``) or an existing file path.

    Raises UserError naming the id, with a did-you-mean over the known ids.
    """
    root = Path(root) if root is not None else scenes_root()
    text = str(id_or_path)
    p = Path(text)
    if p.is_file():
        return p
    stem = text.removesuffix(".json")
    cand = root / f"{stem}.json"
    if "/" in stem and not stem.startswith("/") and ".." not in Path(stem).parts and cand.is_file():
        return cand
    ids = known_ids(root)
    if text.endswith(".json") or os.sep in text and not ids:
        raise UserError(text, "no such scene file", "check the path, or use an id from `epog scenes list`")
    raise UserError(f"scene {text!r}", "unknown scene id or file", _did_you_mean(text, ids, "ids"))


def _did_you_mean(text: str, options: list[str], what: str) -> str:
    close = difflib.get_close_matches(text, options, n=3, cutoff=0.5)
    if close:
        return f"did you mean {' or '.join(close)}? see `epog scenes list`"
    return f"see `epog scenes list` for the known {what}"


def task_names() -> list[str]:
    """Return the task names of ``conf/task/`` (sorted)."""
    return sorted(p.stem for p in TASK_DIR.glob("*.yaml"))


def load_task(name: str):
    """Return the :class:`~epog_cli.scene.tasks.Task` defined by ``conf/task/<name>.yaml``."""
    from omegaconf import OmegaConf

    from epog_cli.scene.tasks import Task

    path = TASK_DIR / f"{name}.yaml"
    if not path.is_file():
        raise UserError(f"task {name!r}", "unknown task", _did_you_mean(name, task_names(), "tasks")
                        .replace("`epog scenes list`", "conf/task/"))
    data = OmegaConf.to_container(OmegaConf.load(path), resolve=True)
    return Task.from_mapping(data, str(path))  # type: ignore[arg-type]
