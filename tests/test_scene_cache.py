"""Per-scene work done once (bench/scene_cache.py): records are the same with the cache cold, warm
or bypassed; a cache file is used only for exactly its key; the navigation map survives the disk."""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_sweep_doubles import records_without_times as _records  # noqa: E402

from epog_cli.bench import scene_cache  # noqa: E402
from epog_cli.bench.scene_cache import SceneWork, cache_path, load, spread_by_scene, store, work_key  # noqa: E402
from epog_cli.commands.ablate import ablate_command  # noqa: E402
from epog_cli.executor.inject import Obstacle  # noqa: E402
from epog_cli.scene.model import Box, Node  # noqa: E402
from epog_cli.scene.navigation import NavMap, build_navmap  # noqa: E402
from epog_cli.scene.procthor import house_to_scene  # noqa: E402

HOUSES = Path(__file__).resolve().parents[2] / "shared" / "data" / "procthor-houses"
NARROW = ["ablation.methods=[epog,oracle]", "ablation.scenes=[paper/breakfast_00,paper/bath_00]", "ablation.seeds=[0]"]


def _forbid_building(monkeypatch) -> None:
    """Make any computation of per-scene work fail (only the cache may answer)."""
    import epog_cli.executor.inject as inject
    import epog_cli.scene.navigation as navigation

    def refuse(*a, **k):
        raise AssertionError("per-scene work was recomputed although the cache holds it")

    monkeypatch.setattr(navigation, "build_navmap", refuse)
    monkeypatch.setattr(inject, "plan_obstacles", refuse)


def test_records_are_the_same_with_the_cache_cold_warm_or_bypassed(tmp_path, monkeypatch):
    scene_cache._MEMORY.clear()
    cold = ablate_command(NARROW, out=tmp_path / "cold", progress=False, show_table=False)
    assert cold.complete and cold.ran == 4
    files = sorted((tmp_path / "cold" / "scene-cache").glob("*.npz"))
    assert len(files) == 2  # one per (scene, task, seed): the two methods of a scene shared it

    # Warm: another sweep folder holding the first one's cache; nothing may be recomputed.
    shutil.copytree(tmp_path / "cold" / "scene-cache", tmp_path / "warm" / "scene-cache")
    scene_cache._MEMORY.clear()
    with monkeypatch.context() as m:
        _forbid_building(m)
        warm = ablate_command(NARROW, out=tmp_path / "warm", progress=False, show_table=False)
    assert warm.complete and warm.ran == 4

    # Bypassed: every episode computes its own work, as before the cache existed.
    scene_cache._MEMORY.clear()
    monkeypatch.setattr(scene_cache, "scene_work", lambda key, build, folder=None: build())
    plain = ablate_command(NARROW, out=tmp_path / "plain", progress=False, show_table=False)
    assert plain.complete and plain.ran == 4 and not (tmp_path / "plain" / "scene-cache").exists()

    a, b, c = _records(tmp_path / "cold"), _records(tmp_path / "warm"), _records(tmp_path / "plain")
    assert len(a) == 4 and a == b == c
    assert any(r["injected"] for r in a.values())  # the cached obstacles really took part


def _small_work() -> SceneWork:
    house = json.loads((HOUSES / "house_3.json").read_text())
    scene = house_to_scene(house, "procthor/house_3", str(HOUSES / "house_3.json"))
    box = Box((1.0, 2.0, 0.9), (0.3, 0.2, 0.25), 0.0)
    ob = Obstacle(Node(id="Box|inj|0", category="Box", kind="object", level=3, room=scene.rooms()[0].id, box=box,
                       pickupable=True, asset_id="Box_1"), scene.receptacles()[0].id, "on", "collision",
                  "Place(Apple|1, CounterTop|2)")
    return SceneWork(build_navmap(scene), (ob,))


def test_a_cache_file_is_used_only_for_its_own_key(tmp_path):
    work = _small_work()
    k1, k2 = "a" * 64, "b" * 64
    store(tmp_path, k1, work)
    got = load(tmp_path, k1)
    assert got is not None and got.obstacles == work.obstacles
    assert load(tmp_path, k2) is None  # no file
    shutil.copy(cache_path(tmp_path, k1), cache_path(tmp_path, k2))
    assert load(tmp_path, k2) is None  # a file under the wrong name holds another key
    data = cache_path(tmp_path, k1).read_bytes()
    cache_path(tmp_path, k1).write_bytes(data[: len(data) // 2])
    assert load(tmp_path, k1) is None  # truncated
    scene_cache._MEMORY.clear()
    calls = []
    again = scene_cache.scene_work(k1, lambda: calls.append(1) or work, tmp_path)
    assert calls == [1] and again is work and load(tmp_path, k1) is not None  # rebuilt and rewritten
    assert not list(tmp_path.glob(".*.tmp"))


def test_the_key_changes_with_everything_the_work_depends_on():
    base = dict(scene_sha256="0" * 64, scene_id="paper/bath_00", task={"name": "bath"}, seed=0,
                executor={"inject_exceptions": True}, executor_version=1)
    k = work_key(**base)
    changed = [dict(base, scene_sha256="1" * 64), dict(base, scene_id="paper/bath_01"), dict(base, task={"name": "x"}),
               dict(base, seed=1), dict(base, executor={"inject_exceptions": False}), dict(base, executor_version=2)]
    keys = {work_key(**c) for c in changed}
    assert k not in keys and len(keys) == len(changed)
    assert work_key(**base) == k


def test_the_navigation_map_round_trips_through_its_state():
    nav = _small_work().nav
    arrays, meta = nav.to_state()
    back = NavMap.from_state(arrays, json.loads(json.dumps(meta)))
    assert back.places == nav.places and back.rooms == nav.rooms and back.notes == nav.notes
    assert back.table() == nav.table()
    assert (back.free == nav.free).all() and (back.room_grid == nav.room_grid).all()
    for a in nav.places[:6]:
        assert back.approach_cells(a) == nav.approach_cells(a)
        assert back.moves(nav.cell_of(a)) == nav.moves(nav.cell_of(a))
        for b in nav.places:
            assert back.path(a, b) == nav.path(a, b)
    with pytest.raises(ValueError):
        NavMap.from_state({**arrays, "table": arrays["table"][:-1]}, meta)


def test_spreading_puts_cells_of_one_scene_apart():
    from epog_cli.bench.cells import Cell

    cells = [Cell(scene=s, task="bath", method=m) for s in ("a", "b", "c") for m in ("epog", "oracle")]
    order = [(c.scene, c.method) for c in spread_by_scene(cells)]
    assert order == [("a", "epog"), ("b", "epog"), ("c", "epog"), ("a", "oracle"), ("b", "oracle"), ("c", "oracle")]


def test_a_map_loaded_from_the_cache_needs_no_scipy(tmp_path):
    """A worker whose scene cache is warm never imports scipy (it costs a process ~30 MiB): the
    loaded map answers moves, distances and paths from its stored arrays alone."""
    import subprocess

    from epog_cli.bench.episode import load_true_scene

    nav = build_navmap(load_true_scene("paper/breakfast_00"))
    work = SceneWork(nav, ())
    store(tmp_path, "k" * 64, work)
    cells = [nav.cell_of(p) for p in nav.places[:6]]
    want = {"moves": [[list(map(list, [c for c, _ in nav.moves(rc)])), [w for _, w in nav.moves(rc)]] for rc in cells],
            "dist": nav.distance(nav.places[0], nav.places[-1]),
            "path": [list(q) for q in nav.path(nav.places[0], nav.places[-1])]}
    code = (
        "import json, sys\n"
        "from pathlib import Path\n"
        "from epog_cli.bench.scene_cache import load\n"
        f"w = load(Path({str(tmp_path)!r}), {'k' * 64!r})\n"
        "nav = w.nav\n"
        "cells = [nav.cell_of(p) for p in nav.places[:6]]\n"
        "print(json.dumps({'scipy': any(m.split('.')[0] == 'scipy' for m in sys.modules),\n"
        "  'moves': [[[list(c) for c, _ in nav.moves(rc)], [w for _, w in nav.moves(rc)]] for rc in cells],\n"
        "  'dist': nav.distance(nav.places[0], nav.places[-1]),\n"
        "  'path': [list(q) for q in nav.path(nav.places[0], nav.places[-1])]}))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    got = json.loads(out.stdout.strip().splitlines()[-1])
    assert got.pop("scipy") is False
    assert got == want
