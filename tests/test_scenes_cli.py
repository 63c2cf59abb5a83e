"""`epog scenes` list / show / generate / import, and the scene catalog behind them."""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path

import pytest
from typer.testing import CliRunner

from epog_cli.commands.scenes import app
from epog_cli.errors import UserError
from epog_cli.scene import catalog
from epog_cli.scene.io import load_scene

REPO = Path(__file__).resolve().parents[1]
SHARED_HOUSES = REPO.parent / "shared" / "data" / "procthor-houses"
runner = CliRunner()


def run(*args: str):
    return runner.invoke(app, list(args), catch_exceptions=True)


@pytest.fixture(scope="module")
def listing():
    res = run("list", "--json")
    assert res.exit_code == 0, res.output
    return json.loads(res.stdout)


# ---------------------------------------------------------------------------- list
def test_list_json_has_the_paper_set(listing):
    paper = [r for r in listing if r["set"] == "paper"]
    assert len(paper) == 46
    assert Counter(r["task"] for r in paper) == {"breakfast": 10, "bedroom_work": 10, "movie_snack": 10,
                                                 "tea_relax": 10, "bath": 6}
    for r in listing:
        assert {"id", "set", "task", "rooms", "receptacles", "objects", "file"} <= set(r)
        assert r["id"].startswith(r["set"] + "/")
        assert r["rooms"] == 4 and r["receptacles"] > 0 and r["objects"] > 0
    assert all(r["task"] is None for r in listing if r["set"] == "procgen")


def test_list_counts_match_the_files(listing):
    r = next(x for x in listing if x["id"] == "paper/bath_03")
    s = load_scene(r["file"])
    assert (r["rooms"], r["receptacles"], r["objects"]) == (len(s.rooms()), len(s.receptacles()), len(s.objects()))


def test_list_one_set_and_table():
    res = run("list", "--set", "procgen")
    assert res.exit_code == 0
    assert "procgen/house_0000" in res.stdout and "paper/" not in res.stdout
    res = run("list", "--set", "papr")
    assert isinstance(res.exception, UserError) and "did you mean paper" in str(res.exception)


# ---------------------------------------------------------------------------- show
def test_show_json_is_one_object():
    res = run("show", "paper/breakfast_00", "--json")
    assert res.exit_code == 0, res.output
    data = json.loads(res.stdout)
    assert data["id"] == "paper/breakfast_00"
    assert sorted(r["type"] for r in data["rooms"]) == ["Bathroom", "Bedroom", "Kitchen", "LivingRoom"]
    fridge = [r for r in data["receptacles"] if r["category"] == "Fridge"]
    assert fridge and all(r["open"] is False for r in fridge)
    assert {o["category"] for o in data["objects"]} >= {"Apple", "Bread", "Fork", "Plate"}
    assert data["doors"] and all(d["width_m"] == 1.0 for d in data["doors"])


def test_show_table_and_png(tmp_path):
    out = tmp_path / "plan.png"
    res = run("show", "paper/bath_00", "--png", str(out))
    assert res.exit_code == 0, res.output
    assert "Faucet" in res.stdout and "closed" in res.stdout
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_show_a_file_path_and_unknown_ids():
    path = REPO / "scenes" / "paper" / "tea_relax_01.json"
    res = run("show", str(path), "--json")
    assert json.loads(res.stdout)["id"] == "paper/tea_relax_01"
    res = run("show", "paper/breakfast_0")
    assert isinstance(res.exception, UserError)
    assert "did you mean paper/breakfast_0" in str(res.exception)
    with pytest.raises(UserError, match="no such scene file"):
        catalog.resolve_scene("missing/dir/house.json")


# ---------------------------------------------------------------------------- catalog
def test_resolve_scene_ids_and_env_override(tmp_path, monkeypatch):
    assert catalog.resolve_scene("paper/bath_05").resolve() == (REPO / "scenes" / "paper" / "bath_05.json").resolve()
    assert "paper" in catalog.scene_sets() and "procgen" in catalog.scene_sets()
    res = run("generate", "--count", "1", "--seed", "3", "--out", str(tmp_path / "mine"))
    assert res.exit_code == 0, res.output
    monkeypatch.setenv("EPOG_SCENES", str(tmp_path))
    assert catalog.scene_sets() == ["mine"]
    assert catalog.resolve_scene("mine/house_0000") == tmp_path / "mine" / "house_0000.json"
    assert [r["id"] for r in catalog.list_scenes()] == ["mine/house_0000"]
    with pytest.raises(UserError):
        catalog.resolve_scene("paper/bath_05")


# ---------------------------------------------------------------------------- generate
def test_generate_writes_scenes_and_manifest_deterministically(tmp_path):
    a, b = tmp_path / "a" / "gen", tmp_path / "b" / "gen"
    for out in (a, b):
        res = run("generate", "--count", "3", "--seed", "4", "--out", str(out))
        assert res.exit_code == 0, res.output
        assert "wrote 3 scenes" in res.stdout
    files = sorted(p.name for p in a.iterdir())
    assert files == ["house_0000.json", "house_0001.json", "house_0002.json", "manifest.json"]
    for f in files[:-1]:
        assert (a / f).read_bytes() == (b / f).read_bytes()
        assert load_scene(a / f).id == f"gen/{f[:-5]}"
    m = json.loads((a / "manifest.json").read_text())
    assert m["command"] == f"epog scenes generate --count 3 --seed 4 --set gen --out {a}"
    assert [e["task"] for e in m["scenes"]] == [None, None, None]


def test_generate_for_a_task(tmp_path):
    from epog_cli.scene.catalog import load_task
    from epog_cli.scene.tasks import passes_filter

    res = run("generate", "--count", "2", "--seed", "1", "--task", "bath", "--out", str(tmp_path / "b"))
    assert res.exit_code == 0, res.output
    m = json.loads((tmp_path / "b" / "manifest.json").read_text())
    assert [e["id"] for e in m["scenes"]] == ["b/bath_00", "b/bath_01"]
    for e in m["scenes"]:
        assert passes_filter(load_scene(tmp_path / "b" / e["file"]), load_task("bath"))


def test_generate_bad_input_is_a_user_error(tmp_path):
    res = run("generate", "--seed", "1", "--out", str(tmp_path / "x"))
    assert isinstance(res.exception, UserError) and "--count" in str(res.exception)
    res = run("generate", "--count", "1", "--task", "bathh", "--out", str(tmp_path / "y"))
    assert isinstance(res.exception, UserError) and "did you mean bath" in str(res.exception)
    res = run("generate", "--paper-set", "--count", "3", "--out", str(tmp_path / "z"))
    assert isinstance(res.exception, UserError)
    assert not (tmp_path / "x").exists() and not (tmp_path / "y").exists() and not (tmp_path / "z").exists()


def test_main_exits_2_on_user_error(capsys):
    from epog_cli.cli import main

    with pytest.raises(SystemExit) as e:
        main(["scenes", "show", "paper/nope"])
    assert e.value.code == 2
    assert "unknown scene id" in capsys.readouterr().err


# ---------------------------------------------------------------------------- import
def test_import_shared_house(tmp_path):
    house = SHARED_HOUSES / "house_0.json"
    res = run("import", str(house), "--out", str(tmp_path / "imp"))
    assert res.exit_code == 0, res.output
    written = [p for p in (tmp_path / "imp").glob("*.json") if p.name != "manifest.json"]
    assert len(written) == 1
    s = load_scene(written[0])
    assert sorted(r.category for r in s.rooms()) == ["Bathroom", "Bedroom", "Kitchen", "LivingRoom"]


def test_plot_floorplan_with_path_and_marks(tmp_path):
    from epog_cli.bench.floorplan import plot_floorplan

    s = load_scene(REPO / "scenes" / "paper" / "movie_snack_00.json")
    plain = plot_floorplan(s, tmp_path / "a" / "plain.png")
    marked = plot_floorplan(s, tmp_path / "b" / "path.png", path=[(1.0, 1.0), (2.0, 1.5), (3.0, 3.0)],
                            marks=[(2.0, 1.5, "Pick(Bread)"), (3.0, 3.0, "Place(Bread)")])
    assert plain.read_bytes()[:4] == marked.read_bytes()[:4] == b"\x89PNG"
    assert plain.read_bytes() != marked.read_bytes()
    assert [p.name for p in (tmp_path / "b").iterdir()] == ["path.png"]  # no temp file left behind


def test_procgen_set_regenerates_from_its_manifest_command(tmp_path):
    import shlex

    folder = REPO / "scenes" / "procgen"
    argv = shlex.split(json.loads((folder / "manifest.json").read_text())["command"])
    assert argv[:3] == ["epog", "scenes", "generate"] and argv[-2] == "--out"
    res = run(*argv[2:-1], str(tmp_path / "procgen"))
    assert res.exit_code == 0, res.output
    for f in sorted(folder.glob("house_*.json")):
        assert (tmp_path / "procgen" / f.name).read_bytes() == f.read_bytes(), f.name


def test_generate_refuses_a_folder_with_other_scenes(tmp_path):
    out = tmp_path / "set"
    assert run("generate", "--count", "2", "--seed", "1", "--out", str(out)).exit_code == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    assert run("generate", "--count", "2", "--seed", "1", "--out", str(out)).exit_code == 0  # same set: fine
    res = run("generate", "--count", "1", "--seed", "2", "--out", str(out))
    assert isinstance(res.exception, UserError) and "house_0001.json" in str(res.exception)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before  # nothing written
    # the library says it in its own terms; only the command turns it into the one-line error
    import inspect

    from epog_cli.scene import generator as gen
    with pytest.raises(gen.SetFolderTaken) as e:
        gen.write_scene_set(gen.generate_houses(1, 2, "set"), out, "set", "cmd", {}, [None])
    assert not isinstance(e.value, UserError) and e.value.others == ("house_0001.json",)
    assert "UserError" not in inspect.getsource(gen)


def _l_counter_scene(yaw: float):
    """A 4 m Kitchen with one L-shaped CounterTop (two abutting arms, turned by ``yaw``) and nothing
    else; returns the scene and a point inside the arms' hull but on neither arm, and one on an arm."""
    import math

    from epog_cli.scene.model import Box, Node, Part, Scene

    c, s_ = math.cos(math.radians(yaw)), math.sin(math.radians(yaw))

    def at(u: float, v: float) -> tuple[float, float]:  # the L's own frame, centred at (2, 2)
        return (2.0 + u * c - v * s_, 2.0 + u * s_ + v * c)

    # back arm 2.0 x 0.6 along -v, side arm 0.6 x 1.4 up the +u edge: an L in a 2 x 2 hull
    arms = (Part((*at(0.0, -0.7), 0.45), (2.0, 0.6, 0.9), yaw), Part((*at(0.7, 0.3), 0.45), (0.6, 1.4, 0.9), yaw))
    hull = [p for part in arms for p in (part.hull().footprint()[:2], part.hull().footprint()[2:])]
    xs, ys = [p[0] for p in hull], [p[1] for p in hull]
    box = Box(((min(xs) + max(xs)) / 2, (min(ys) + max(ys)) / 2, 0.45), (max(xs) - min(xs), max(ys) - min(ys), 0.9))
    scene = Scene.empty("synth/l_counter")
    room = ((0.0, 0.0), (4.0, 0.0), (4.0, 4.0), (0.0, 4.0))
    scene.add(Node("room|1", "Kitchen", "room", 1, room="room|1", polygon=room))
    scene.add(Node("CounterTop|1", "CounterTop", "receptacle", 2, room="room|1", box=box, supports=True, parts=arms),
              parent="room|1")
    return scene, at(0.1, -0.1), at(-0.5, -0.7)  # 0.3 m off both arms; the back arm's middle


@pytest.mark.parametrize("yaw", [0.0, 30.0])
def test_png_draws_an_l_counter_as_its_arms_not_their_hull(yaw):
    """A pixel in the notch of an L-shaped counter (inside the hull, outside both arms) keeps the
    room's colour; a pixel on an arm is painted as the counter."""
    import numpy as np
    from matplotlib import pyplot as plt

    from epog_cli.bench.floorplan import ROOM_COLOURS, floorplan_figure

    scene, notch, arm = _l_counter_scene(yaw)
    x0, y0, x1, y1 = scene.node("CounterTop|1").box.footprint()
    assert x0 < notch[0] < x1 and y0 < notch[1] < y1  # inside the hull the old drawing filled
    fig, ax = floorplan_figure(scene)
    try:
        fig.canvas.draw()
        img = np.asarray(fig.canvas.buffer_rgba())[:, :, :3].astype(int)

        def pixel(p):
            x, y = ax.transData.transform(p)
            return img[int(round(img.shape[0] - y)), int(round(x))]

        room = np.array([int(ROOM_COLOURS["Kitchen"][k:k + 2], 16) for k in (1, 3, 5)])
        assert np.abs(pixel(notch) - room).max() <= 2, "the notch is painted as the counter"
        assert np.abs(pixel(arm) - room).max() > 20, "the arm is not painted"
    finally:
        plt.close(fig)


def test_union_outline_drops_the_edge_two_arms_share():
    """The outline of an L of two abutting arms is the L's perimeter (brute force: 8 m for a
    2 x 2 L with 0.6 m arms), with no piece along the edge they share."""
    import math

    from epog_cli.bench.floorplan import union_outline

    scene, _, _ = _l_counter_scene(0.0)
    segments = union_outline(scene.node("CounterTop|1").parts)
    assert math.isclose(sum(math.dist(a, b) for a, b in segments), 8.0, abs_tol=1e-9)
    shared_y = 2.0 - 0.4  # the back arm's top edge, where the side arm stands on it
    assert not any(abs(a[1] - shared_y) < 1e-9 and abs(b[1] - shared_y) < 1e-9 and min(a[0], b[0]) >= 2.4 - 1e-9
                   for a, b in segments)
