"""What an episode draws at random is seeded from the scene file's content, the task and the seed —
never the scene's id or its set's folder name (DESIGN.md §7): one real house imported under two set
names gets the same exceptions and the same record."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

from epog_cli.executor.inject import plan_obstacles
from epog_cli.scene.catalog import load_task
from epog_cli.scene.io import content_digest
from epog_cli.scene.navigation import build_navmap

ROOT = Path(__file__).resolve().parents[1]
HOUSE = ROOT.parent / "shared" / "data" / "procthor-houses" / "house_2.json"
SAME = ("success", "failure_reason", "missing_categories", "explored_nodes", "travel_distance_m", "actions",
        "exceptions", "replans", "path", "predictions", "invalid_actions", "injected")


def _epog(*args: str, env: dict) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "epog_cli.cli", *args], capture_output=True, text=True,
                          env={**os.environ, **env})


def test_one_house_under_two_set_names_gets_the_same_exceptions_and_record(tmp_path):
    sets = tmp_path / "sets"
    for name in ("a", "b"):
        done = _epog("scenes", "import", str(HOUSE), "--out", str(sets / name), env={})
        assert done.returncode == 0, done.stderr
    recs = {}
    for name in ("a", "b"):
        done = _epog("run", "--json", f"scene.id={name}/house_2", "task=movie_snack", "seed=0",
                     "--out", str(tmp_path / f"out_{name}"), env={"EPOG_SCENES": str(sets)})
        assert done.returncode == 0, done.stderr
        recs[name] = json.loads(done.stdout)
    a, b = recs["a"], recs["b"]
    assert a["scene"] == "a/house_2" and b["scene"] == "b/house_2" and a["cell_id"] != b["cell_id"]
    assert a["injected"], "the house gets exceptions injected"
    assert {k: a[k] for k in SAME} == {k: b[k] for k in SAME}


def test_the_obstacle_plan_depends_on_the_content_not_the_id():
    from epog_cli.scene.procthor import checked_scene

    raw = json.loads(HOUSE.read_text())
    scene = checked_scene(raw, "a/house_2", str(HOUSE))
    other = checked_scene(raw, "some/other_name", str(HOUSE))
    assert content_digest(scene) == content_digest(other) and scene.id != other.id
    task = load_task("movie_snack")
    nav = build_navmap(scene)
    got = plan_obstacles(scene, task, 1, nav=nav)
    assert got and got == plan_obstacles(other, task, 1, nav=build_navmap(other))
    moved = scene.copy()
    n = next(n for n in moved.objects() if n.box is not None)
    moved.replace_node(replace(n, box=replace(n.box, center=(n.box.center[0] + 0.01, *n.box.center[1:]))))
    assert content_digest(moved) != content_digest(scene)  # the content, every float of it, is the seed
