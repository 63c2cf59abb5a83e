"""`epog scenes import` of ProcTHOR dataset files (DESIGN.md §3, §5, §12): JSON Lines (gzip or
not) built here from the shared houses of both folders plus synthetic ProcTHOR-10k houses;
stable ids, --limit, --skip-invalid, nothing written on error, --filter paper|TASK against a
brute-force selection, the manifest, and `scenes list --json` feasibility on the imported set."""

from __future__ import annotations

import dataclasses
import gzip
import json
from pathlib import Path

import procthor10k_synth as synth
import pytest
from typer.testing import CliRunner

from epog_cli.atomic import dumps_canonical
from epog_cli.commands.scenes import app
from epog_cli.errors import SceneFormatError, UserError
from epog_cli.scene.catalog import list_scenes, load_task
from epog_cli.scene.dataset import import_sources
from epog_cli.scene.io import load_scene
from epog_cli.scene.procthor import checked_scene
from epog_cli.scene.tasks import passes_filter
from epog_cli.vocabulary import TASKS

SHARED = Path(__file__).resolve().parents[2] / "shared" / "data"
runner = CliRunner()


def _shared_houses() -> list[dict]:
    files = sorted((SHARED / "procthor-houses").glob("house_*.json"), key=lambda p: int(p.stem.split("_")[1]))
    files += sorted((SHARED / "procthor10k-houses").glob("*.json"))
    assert len(files) == 16
    return [json.loads(f.read_text()) for f in files]


@pytest.fixture(scope="module")
def houses() -> list[dict]:
    """The 14 + 2 shared houses, then synthetic 10k houses of 1, 5, 10 and 4 rooms."""
    return _shared_houses() + [synth.one_room(), synth.five_rooms(), synth.ten_rooms(), synth.four_rooms()]


@pytest.fixture(scope="module")
def train_gz(houses, tmp_path_factory) -> Path:
    return synth.write_jsonl(houses, tmp_path_factory.mktemp("data") / "train.jsonl.gz")


@pytest.fixture(scope="module")
def imported(train_gz, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("sets") / "tenk"
    report = import_sources([train_gz], out)
    assert report.imported == report.read == 20 and report.skipped_count == 0
    return out


def _manifest(folder: Path) -> dict:
    return json.loads((folder / "manifest.json").read_text())


def _nothing_left(parent: Path, out: Path) -> None:
    assert not out.exists()
    assert not [p for p in parent.iterdir() if p.name.startswith(".")], "a staging folder was left behind"


def test_every_house_imports_with_a_stable_id(imported, houses):
    m = _manifest(imported)
    assert [e["id"] for e in m["scenes"]] == [f"tenk/train_{i}" for i in range(20)]
    assert [(e["split"], e["index"]) for e in m["scenes"]] == [("train", i) for i in range(20)]
    assert m["filter"] is None and m["skipped"] == [] and m["sources"] == [{"file": "train.jsonl.gz", "split": "train"}]
    for i, house in enumerate(houses):
        scene = load_scene(imported / f"train_{i}.json")
        ref = checked_scene(house, f"tenk/train_{i}", "ref")
        assert scene.id == ref.id and sorted(scene.graph.nodes) == sorted(ref.graph.nodes)
        assert scene.walls == tuple(sorted(ref.walls, key=lambda w: w.id))
        assert scene.source["file"] == "train.jsonl.gz" and scene.source["index"] == i
        assert [len(scene.rooms())] == [m["scenes"][i]["rooms"]]
    assert [m["scenes"][i]["rooms"] for i in (16, 17, 18, 19)] == [1, 5, 10, 4]


def test_manifest_is_canonical_json(imported):
    text = (imported / "manifest.json").read_text()
    assert text == dumps_canonical(json.loads(text))


def test_plain_jsonl_gives_the_same_scenes(houses, imported, tmp_path):
    plain = synth.write_jsonl(houses[:3], tmp_path / "train.jsonl")
    out = tmp_path / "tenk"
    import_sources([plain], out)
    for i in range(3):
        a = json.loads((out / f"train_{i}.json").read_text())
        b = json.loads((imported / f"train_{i}.json").read_text())
        assert a["source"].pop("file") == "train.jsonl" and b["source"].pop("file") == "train.jsonl.gz"
        assert a == b  # the same line bytes (source sha256 included), gzip or not


def test_limit_reads_only_the_first_houses(train_gz, tmp_path):
    report = import_sources([train_gz], tmp_path / "lim", limit=3)
    assert report.read == report.imported == 3
    assert sorted(p.name for p in (tmp_path / "lim").glob("train_*.json")) == ["train_0.json", "train_1.json", "train_2.json"]


def test_the_renames_are_synced_by_the_one_directory_fsync(train_gz, tmp_path, monkeypatch):
    """The import makes its renames durable with ``atomic.fsync_dir`` (the atomic writer's own),
    after the manifest is in place; that helper is best effort on a folder it cannot open."""
    import epog_cli.atomic as atomic
    import epog_cli.scene.dataset as dataset

    assert dataset.fsync_dir is atomic.fsync_dir
    synced: list[tuple[Path, bool]] = []
    monkeypatch.setattr(dataset, "fsync_dir", lambda d: synced.append((Path(d), (Path(d) / "manifest.json").is_file())))
    import_sources([train_gz], tmp_path / "sync", limit=1)
    assert synced == [(tmp_path / "sync", True)]
    atomic.fsync_dir(tmp_path / "no such folder")  # returns quietly


def _with_bad(houses: list[dict], path: Path) -> Path:
    bad = json.loads(json.dumps(houses[5]))
    bad["walls"][0]["roomId"] = "room|nowhere"
    lines = [json.dumps(h) for h in houses[:8]]
    lines[3] = json.dumps(bad)
    lines[6] = '{"rooms": ['  # truncated line
    with gzip.open(path, "wt") as f:
        f.write("\n".join(lines) + "\n")
    return path


def test_first_invalid_house_stops_the_import_and_writes_nothing(houses, tmp_path):
    data = _with_bad(houses, tmp_path / "train.jsonl.gz")
    parent = tmp_path / "sets"
    parent.mkdir()
    with pytest.raises(SceneFormatError, match="names no room of this house") as ei:
        import_sources([data], parent / "out")
    assert "train.jsonl.gz:4" in str(ei.value)  # line 4 holds house 3
    _nothing_left(parent, parent / "out")


def test_skip_invalid_reports_every_skipped_house_and_why(houses, tmp_path):
    data = _with_bad(houses, tmp_path / "train.jsonl.gz")
    report = import_sources([data], tmp_path / "out", skip_invalid=True)
    assert report.read == 8 and report.imported == 6 and report.skipped_count == 2
    assert [sid for sid, _ in report.skipped] == ["out/train_3", "out/train_6"]
    assert "names no room of this house: 'room|nowhere'" in report.skipped[0][1]
    assert "not valid JSON" in report.skipped[1][1]
    m = _manifest(tmp_path / "out")
    assert [s["id"] for s in m["skipped"]] == ["out/train_3", "out/train_6"]
    text = (tmp_path / "out" / "manifest.json").read_text()
    assert text == dumps_canonical(json.loads(text))
    assert not (tmp_path / "out" / "train_3.json").exists() and (tmp_path / "out" / "train_4.json").exists()


def test_cli_reports_skips_and_exits_2_without_skip_invalid(houses, tmp_path):
    data = _with_bad(houses, tmp_path / "train.jsonl.gz")
    res = runner.invoke(app, ["import", str(data), "--out", str(tmp_path / "a")])
    assert isinstance(res.exception, SceneFormatError) and not (tmp_path / "a").exists()
    res = runner.invoke(app, ["import", str(data), "--out", str(tmp_path / "b"), "--skip-invalid", "--limit", "6"])
    assert res.exit_code == 0, res.output
    assert "skipped b/train_3: node 'wall|" in res.stdout and "train_6" not in res.stdout  # --limit 6 stops before it
    assert "imported 5 houses" in res.stdout and "(6 read, 0 filtered out, 1 skipped)" in res.stdout


def test_main_exits_2_with_one_line(houses, tmp_path, capsys):
    from epog_cli.cli import main

    data = _with_bad(houses, tmp_path / "train.jsonl.gz")
    with pytest.raises(SystemExit) as e:
        main(["scenes", "import", str(data), "--out", str(tmp_path / "out")])
    assert e.value.code == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "names no room" in err


def test_corrupt_gzip_is_one_clear_error(train_gz, tmp_path):
    cut = tmp_path / "train.jsonl.gz"
    cut.write_bytes(train_gz.read_bytes()[: train_gz.stat().st_size // 2])
    with pytest.raises(SceneFormatError, match="cannot read") as ei:
        import_sources([cut], tmp_path / "out")
    assert str(cut) in str(ei.value)
    _nothing_left(tmp_path, tmp_path / "out")
    (tmp_path / "x.jsonl.gz").write_bytes(b"not gzip at all")
    with pytest.raises(SceneFormatError, match="cannot read"):
        import_sources([tmp_path / "x.jsonl.gz"], tmp_path / "out")


def test_bad_names_and_filters_are_user_errors(train_gz, tmp_path):
    with pytest.raises(UserError, match="unknown filter"):
        import_sources([train_gz], tmp_path / "out", filter="breakfastt")
    with pytest.raises(UserError, match="neither a house JSON"):
        import_sources([tmp_path / "houses.csv"], tmp_path / "out")
    with pytest.raises(UserError, match="both would write"):
        import_sources([train_gz, train_gz], tmp_path / "out")
    _nothing_left(tmp_path, tmp_path / "out")
    (tmp_path / "afile").write_text("x")
    with pytest.raises(UserError, match="is a file, not a folder"):
        import_sources([train_gz], tmp_path / "afile")


# ---- the paper filter -----------------------------------------------------------------------------
def _brute_paper(houses: list[dict], tasks: dict) -> list[tuple[int, str]]:
    """The released protocol, by hand: per task the first passing houses in index order, capped."""
    out = []
    for name, task in tasks.items():
        taken = 0
        for i, h in enumerate(houses):
            if taken < task.scene_count and passes_filter(checked_scene(h, f"b/{i}", "b"), task):
                out.append((i, name))
                taken += 1
    return sorted(out)


def test_filter_paper_matches_a_brute_force_selection(houses, train_gz, tmp_path):
    tasks = {t: dataclasses.replace(load_task(t), scene_count=2) for t in TASKS}
    report = import_sources([train_gz], tmp_path / "pp", filter="paper", tasks=tasks)
    m = _manifest(tmp_path / "pp")
    got = sorted((e["index"], e["task"]) for e in m["scenes"])
    assert got == _brute_paper(houses, tasks)
    assert m["filter"] == "paper" and report.entries == len(got)
    assert report.imported == len({i for i, _ in got}) < report.read
    # files only for kept houses; a house chosen for two tasks is one file with two entries
    assert sorted(p.name for p in (tmp_path / "pp").glob("train_*.json")) == sorted({f"train_{i}.json" for i, _ in got})


def test_filter_paper_stops_reading_once_every_task_is_full(train_gz, tmp_path):
    names = [t for t in TASKS if t != "bath"]  # only the last house has a bath set-up
    tasks = {t: dataclasses.replace(load_task(t), scene_count=1) for t in names}
    report = import_sources([train_gz], tmp_path / "p1", filter="paper", tasks=tasks)
    assert report.stopped_early and report.read < 20
    assert report.tasks == {t: 1 for t in names}
    assert report.read == max(e["index"] for e in _manifest(tmp_path / "p1")["scenes"]) + 1


def test_filter_paper_skips_train_house_4752(tmp_path):
    filler = json.dumps(synth.one_room())  # fails every filter by its rooms: not converted
    good = json.dumps(synth.four_rooms())
    path = tmp_path / "train.jsonl.gz"
    with gzip.open(path, "wt") as f:
        for _ in range(4752):
            f.write(filler + "\n")
        f.write(good + "\n" + good + "\n")  # houses 4752 and 4753
    tasks = {"breakfast": load_task("breakfast")}
    report = import_sources([path], tmp_path / "p", filter="paper", tasks=tasks)
    m = _manifest(tmp_path / "p")
    assert [(e["id"], e["task"]) for e in m["scenes"]] == [("p/train_4753", "breakfast")]
    assert report.read == 4754 and report.filtered_out == 4753
    # the same file under another split name keeps house 4752
    other = tmp_path / "val.jsonl.gz"
    other.write_bytes(path.read_bytes())
    import_sources([other], tmp_path / "v", filter="paper", tasks=tasks)
    assert [e["id"] for e in _manifest(tmp_path / "v")["scenes"]] == ["v/val_4752", "v/val_4753"]


def test_filter_one_task_keeps_every_passing_house(houses, train_gz, tmp_path):
    import_sources([train_gz], tmp_path / "bk", filter="breakfast")
    got = [(e["index"], e["task"]) for e in _manifest(tmp_path / "bk")["scenes"]]
    task = load_task("breakfast")
    want = [(i, "breakfast") for i, h in enumerate(houses) if passes_filter(checked_scene(h, "b/x", "b"), task)]
    assert got == want and want


# ---- the imported set as a scene set ---------------------------------------------------------------
def test_list_json_gives_feasible_and_filter_tasks(imported, monkeypatch):
    monkeypatch.setenv("EPOG_SCENES", str(imported.parent))
    res = runner.invoke(app, ["list", "--json", "--set", "tenk"])
    assert res.exit_code == 0, res.output
    rows = json.loads(res.stdout)
    assert len(rows) == 20 and all(r["task"] is None for r in rows)
    one = next(r for r in rows if r["id"] == "tenk/train_16")  # the 1-room Kitchen: no DiningTable
    assert one["feasible_tasks"] == [] and one["filter_tasks"] == []
    assert one["infeasible"]["breakfast"] == {"missing": ["DiningTable"]}
    ten = next(r for r in rows if r["id"] == "tenk/train_18")  # 10 rooms, three of a type: no filter passes
    assert "breakfast" in ten["feasible_tasks"] and ten["filter_tasks"] == []
    four = next(r for r in rows if r["id"] == "tenk/train_19")
    assert "breakfast" in four["filter_tasks"] and "breakfast" in four["feasible_tasks"]
    plain = list_scenes("tenk", root=imported.parent)  # what ablate reads: no feasibility, no navigation
    assert [r["id"] for r in plain] == [r["id"] for r in rows] and "feasible_tasks" not in plain[0]


def test_ablate_on_a_filtered_set_runs_each_house_with_its_task(train_gz, tmp_path, monkeypatch):
    from epog_cli.bench.cells import AblationSpec, expand

    root = tmp_path / "sets"
    tasks = {t: dataclasses.replace(load_task(t), scene_count=2) for t in TASKS}
    import_sources([train_gz], root / "real", filter="paper", tasks=tasks)
    monkeypatch.setenv("EPOG_SCENES", str(root))
    m = _manifest(root / "real")
    cells = expand(AblationSpec(name="t", methods=("oracle",), scene_set="real"))
    assert sorted((c.scene, c.task) for c in cells) == sorted((e["id"], e["task"]) for e in m["scenes"])


def test_a_second_import_keeps_the_first_ones_manifest_entries(train_gz, tmp_path):
    import_sources([SHARED / "procthor10k-houses" / "ai2thor_train_4.json"], tmp_path / "mix")
    import_sources([train_gz], tmp_path / "mix", limit=2)
    ids = [e["id"] for e in _manifest(tmp_path / "mix")["scenes"]]
    assert ids == ["mix/ai2thor_train_4", "mix/train_0", "mix/train_1"]
    text = (tmp_path / "mix" / "manifest.json").read_text()
    assert text == dumps_canonical(json.loads(text))
