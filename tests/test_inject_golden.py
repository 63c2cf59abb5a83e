"""The obstacle plans of a few real paper scenes are pinned (tests/golden/inject_plans.json, made by
the obstacle search as it was before its speed-ups): a change to the search that alters any
obstacle (its node, box floats, parent, action, companions, shifts, moves, or their order) fails
here. ``EPOG_UPDATE_GOLDEN=1`` rewrites the file, for a change meant to alter the plans."""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import pytest


from epog_cli.bench.scene_cache import obstacle_to_dict  # noqa: E402
from epog_cli.executor.inject import plan_obstacles  # noqa: E402
from epog_cli.scene.catalog import load_task  # noqa: E402
from epog_cli.scene.io import load_scene  # noqa: E402
from epog_cli.scene.navigation import build_navmap  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
GOLDEN = ROOT / "tests" / "golden" / "inject_plans.json"
# (scene of the paper set, its task, seed): every obstacle type, shields with companions and shifts
CASES = [("bath_05", "bath", 1), ("bedroom_work_01", "bedroom_work", 0), ("bath_02", "bath", 1),
         ("breakfast_01", "breakfast", 2), ("tea_relax_00", "tea_relax", 1), ("movie_snack_02", "movie_snack", 0),
         ("breakfast_00", "breakfast", 1)]


def _plan(scene_name: str, task_name: str, seed: int) -> dict:
    """Return the case's scene file digest and its planned obstacles as JSON-ready data."""
    path = ROOT / "epog_cli" / "scenes" / "paper" / f"{scene_name}.json"
    scene = load_scene(path)
    obs = plan_obstacles(scene, load_task(task_name), seed, nav=build_navmap(scene))
    return {"scene_sha256": hashlib.sha256(path.read_bytes()).hexdigest(),
            "obstacles": [obstacle_to_dict(o) for o in obs]}


@pytest.fixture(scope="module")
def golden() -> dict:
    if os.environ.get("EPOG_UPDATE_GOLDEN"):
        GOLDEN.write_text(json.dumps({f"{s}#{seed}": _plan(s, t, seed) for s, t, seed in CASES}, indent=1) + "\n")
    return json.loads(GOLDEN.read_text())


@pytest.mark.parametrize("scene_name,task_name,seed", CASES)
def test_obstacle_plan_equals_the_golden_one(golden, scene_name, task_name, seed):
    want = golden[f"{scene_name}#{seed}"]
    got = _plan(scene_name, task_name, seed)
    assert got["scene_sha256"] == want["scene_sha256"], (
        f"paper/{scene_name}.json changed since {GOLDEN.name} was made: check the plans, then "
        "EPOG_UPDATE_GOLDEN=1 rewrites it")
    assert got["obstacles"] == want["obstacles"], f"obstacles of paper/{scene_name} seed {seed} differ from {GOLDEN.name}"


def test_the_golden_cases_cover_every_obstacle_type(golden):
    kinds = [o["purpose"] for case in golden.values() for o in case["obstacles"]]
    assert set(kinds) == {"collision", "blocked", "unstable", "inaccessible"}
    blocked = [o for case in golden.values() for o in case["obstacles"] if o["purpose"] == "blocked"]
    assert any(o["companions"] for o in blocked) and any(o["shifts"] for o in blocked)
