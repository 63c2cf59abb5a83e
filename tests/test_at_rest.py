"""A world is built at rest (DESIGN.md §7): built as an episode builds it and left under gravity for 2 s
with no action, no body of any shipped paper scene or shared real ProcTHOR house moves more than
``executor.fall_threshold_m`` or turns more than ``executor.fall_tilt_deg``
(``epog_cli.executor.rest.settle``); an injected unstable obstacle rests too, and falls when the goal
child under it is lifted."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from epog_cli.executor.rest import settle
from epog_cli.executor.world import World
from epog_cli.scene.catalog import load_task, resolve_scene
from epog_cli.scene.io import load_scene
from epog_cli.scene.navigation import build_navmap
from epog_cli.scene.tasks import start_room

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared" / "data"
PAPER = sorted(p.stem for p in (ROOT / "epog_cli" / "scenes" / "paper").glob("*.json") if p.name != "manifest.json")
REAL_DIRS = ("procthor-houses", "procthor10k-houses", "procthor-generated-houses")


def _task_of(stem: str):
    return load_task(stem.rsplit("_", 1)[0])


@pytest.mark.parametrize("stem", PAPER)
def test_every_paper_scene_is_built_at_rest(stem):
    scene = load_scene(resolve_scene(f"paper/{stem}"))
    nav = build_navmap(scene)
    with World(scene, nav, start_room=start_room(scene, _task_of(stem))) as w:
        objects = [n for n in w.scene.objects() if n.id in w.bodies]
        assert objects
        assert settle(w) == []


@pytest.fixture(scope="module")
def real_houses(tmp_path_factory) -> list[Path]:
    """The shared real houses, imported as the README says (one set; the old-schema house is skipped)."""
    files = [str(p) for d in REAL_DIRS for p in sorted((SHARED / d).glob("*.json"))]
    assert len(files) >= 29, "the shared real houses are beside the project (../shared/data)"
    out = tmp_path_factory.mktemp("real") / "real"
    done = subprocess.run([sys.executable, "-m", "epog_cli.cli", "scenes", "import", *files, "--out", str(out),
                           "--skip-invalid"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    return sorted(p for p in out.glob("*.json") if p.name != "manifest.json")


def test_every_shared_real_house_is_built_at_rest(real_houses):
    moved = {}
    for path in real_houses:
        scene = load_scene(path)
        with World(scene, build_navmap(scene), start_room=scene.rooms()[0].id) as w:
            got = settle(w)
            if got:
                moved[scene.id] = got[:3]
    assert len(real_houses) >= 29 and moved == {}


def test_an_injected_bridge_rests_and_falls_only_when_its_support_is_lifted():
    from epog_cli.executor import checks
    from epog_cli.executor.inject import obstacle_assets
    from epog_cli.executor.inject_unstable import candidates
    from epog_cli.planning.primitives import parse_action

    scene = load_scene(resolve_scene("paper/breakfast_00"))
    task = _task_of("breakfast_00")
    nav = build_navmap(scene)
    with World(scene, nav, start_room=start_room(scene, task)) as w:
        tried = 0
        for make in candidates(w.scene, nav, task, obstacle_assets(task), "Book|inj|0")[:6]:
            ob = make()
            w.add_obstacle(ob)
            try:
                ids = {n.id for n in ob.nodes()}
                if settle(w, nodes=ids):
                    continue  # a candidate the injection would refuse (it must rest)
                tried += 1
                exc, _ = checks.motion(w, parse_action(ob.action))
                assert exc is not None and exc.type == "unstable" and exc.objects[0] == ob.node.id
                assert settle(w) == []  # the whole world still at rest beside it
            finally:
                w.remove_obstacle(ob)
        assert tried >= 1
