"""The ablation table: the metric definitions on a hand-computed example, grouping by fingerprint,
golden Markdown/LaTeX/CSV output, and figures."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_sweep_doubles import make_record  # noqa: E402

from epog_cli.bench.metrics import Episode, compute_table  # noqa: E402
from epog_cli.bench.records import write_record  # noqa: E402
from epog_cli.commands.report import render_report, report_command  # noqa: E402
from epog_cli.errors import UserError  # noqa: E402

GOLDEN = Path(__file__).resolve().parent / "golden"

# (task, scene, method, success, EN, TD) — the worked example of the tests below.
EXAMPLE = [
    ("breakfast", "A", "epog", True, 10, 20.0), ("breakfast", "B", "epog", True, 20, 40.0),
    ("bath", "C", "epog", False, 30, 50.0), ("bath", "D", "epog", True, 40, 10.0),
    ("breakfast", "A", "llm", True, 15, 10.0), ("breakfast", "B", "llm", False, 99, 99.0),
    ("bath", "C", "llm", True, 5, 5.0), ("bath", "D", "llm", True, 20, 20.0),
    ("breakfast", "A", "oracle", True, 10, 10.0), ("breakfast", "B", "oracle", True, 30, 40.0),
    ("bath", "C", "oracle", True, 8, 4.0), ("bath", "D", "oracle", False, 1, 1.0),
]


def _episodes() -> list[Episode]:
    return [Episode(s, t, m, 0, ok, en, td) for t, s, m, ok, en, td in EXAMPLE]


def _write_example(directory: Path, extra: list[dict] | None = None) -> Path:
    recs = directory / "records"
    for i, (t, s, m, ok, en, td) in enumerate(EXAMPLE):
        cid = f"{i:016x}"
        write_record(recs / f"{cid}.json", make_record(cid, scene=f"paper/{t}_{s}", task=t, method=m, success=ok,
                                                      failure_reason=None if ok else "unresolved_exception",
                                                      explored_nodes=en, travel_distance_m=td))
    for rec in extra or []:
        write_record(recs / f"{rec['cell_id']}.json", rec)
    return directory


def test_table_math_matches_the_hand_computation():
    t = compute_table(_episodes())
    assert t.methods == ("llm", "epog", "oracle") and t.columns == ("breakfast", "bath", "total")
    s = t.stats
    # EPoG: absolute means over its successful episodes.
    assert (s["epog", "breakfast"].sr, s["epog", "breakfast"].en, s["epog", "breakfast"].td) == (100.0, 15.0, 30.0)
    assert (s["epog", "bath"].sr, s["epog", "bath"].en, s["epog", "bath"].td) == (50.0, 40.0, 10.0)
    assert not s["epog", "bath"].relative and s["llm", "bath"].relative
    # LLM breakfast: only scene A has both successes: EN (15-10)/10 = +50 %, TD (10-20)/20 = -50 %.
    assert (s["llm", "breakfast"].sr, s["llm", "breakfast"].en, s["llm", "breakfast"].td) == (50.0, 50.0, -50.0)
    # LLM bath: C is unpaired (EPoG failed), D: EN -50 %, TD +100 %.
    assert (s["llm", "bath"].en, s["llm", "bath"].td, s["llm", "bath"].pairs) == (-50.0, 100.0, 1)
    # Oracle breakfast: A (0 %, -50 %), B (+50 %, 0 %) -> averaged.
    assert (s["oracle", "breakfast"].en, s["oracle", "breakfast"].td) == (25.0, -25.0)
    assert (s["oracle", "bath"].sr, s["oracle", "bath"].en, s["oracle", "bath"].td) == (50.0, None, None)
    # Total over all scenes: SR over all episodes, EN/TD pooled over the scenes.
    assert s["epog", "total"].sr == 75.0 and s["epog", "total"].en == pytest.approx(70 / 3)
    assert s["epog", "total"].td == pytest.approx(70 / 3)
    assert (s["llm", "total"].sr, s["llm", "total"].en, s["llm", "total"].td) == (75.0, 0.0, 25.0)
    assert (s["oracle", "total"].en, s["oracle", "total"].td, s["oracle", "total"].pairs) == (25.0, -25.0, 2)


def test_total_as_mean_of_task_columns():
    s = compute_table(_episodes(), total="tasks").stats
    assert (s["epog", "total"].sr, s["epog", "total"].en, s["epog", "total"].td) == (75.0, 27.5, 20.0)
    assert (s["llm", "total"].en, s["llm", "total"].td) == (0.0, 25.0)


def test_reference_value_zero_and_duplicates():
    eps = [Episode("A", "bath", "epog", 0, True, 10, 0.0), Episode("A", "bath", "llm", 0, True, 12, 3.0)]
    s = compute_table(eps).stats
    assert s["llm", "bath"].en == pytest.approx(20.0) and s["llm", "bath"].td is None
    with pytest.raises(ValueError, match="more than once"):
        compute_table(eps + eps[:1])


def _golden(name: str, text: str) -> None:
    path = GOLDEN / name
    if os.environ.get("EPOG_UPDATE_GOLDEN"):
        path.write_text(text)
    assert text == path.read_text(), f"{name} differs from the golden file (EPOG_UPDATE_GOLDEN=1 rewrites it)"


def test_markdown_latex_csv_golden(tmp_path):
    d = _write_example(tmp_path / "sweep")
    _golden("report_example.md", render_report(d, "markdown"))
    _golden("report_example_paper.tex", render_report(d, "latex", compare_paper=True))
    _golden("report_example.csv", render_report(d, "csv", compare_paper=True))


def test_report_command_prints_and_refuses_bad_format(tmp_path, capsys):
    d = _write_example(tmp_path / "sweep")
    text = report_command(d, fmt="csv")
    assert capsys.readouterr().out == text and text.startswith("fingerprint,method")
    assert report_command(d, fmt="rich", compare_paper=True) is None
    out = capsys.readouterr().out
    assert "EPoG (ours)" in out and "Breakfast Prep." in out and "paper" in out
    with pytest.raises(UserError, match="--format"):
        report_command(d, fmt="html")
    (tmp_path / "empty").mkdir()
    with pytest.raises(UserError, match="no valid episode records"):
        report_command(tmp_path / "empty", fmt="csv")
    with pytest.raises(UserError, match="is not a directory"):
        report_command(tmp_path / "missing", fmt="csv")


def test_corrupt_records_are_skipped_with_a_warning(tmp_path, capsys):
    d = _write_example(tmp_path / "sweep")
    clean = render_report(d, "csv")
    (d / "records" / "ffffffffffffffff.json").write_text('{"cell_id": "fff')
    assert render_report(d, "csv") == clean
    assert "skipped 1 unreadable record" in capsys.readouterr().err


def test_records_of_another_version_or_config_are_not_mixed(tmp_path):
    edited = make_record("aaaaaaaaaaaaaaaa", scene="paper/breakfast_Q", versions={"epog": "0.1.0+src.0123456789ab"})
    d = _write_example(tmp_path / "edited", [edited])  # other source, same results versions: one table
    assert "### records of" not in render_report(d, "markdown")
    old = make_record("aaaaaaaaaaaaaaaa", scene="paper/breakfast_A", versions={"epog": "0.0.9"},
                      results_versions={"executor": 0})
    d = _write_example(tmp_path / "sweep", [old])
    with pytest.raises(UserError, match="mixes records of 2"):
        render_report(d, "markdown")
    text = render_report(d, "markdown", allow_mixed=True)
    assert text.count("### records of epog") == 2 and "epog 0.0.9" in text
    csv = render_report(d, "csv", allow_mixed=True)
    assert csv.count("fingerprint,method") == 1 and len({line.split(",")[0] for line in csv.splitlines()[1:]}) == 2
    other = make_record("bbbbbbbbbbbbbbbb", scene="paper/breakfast_Z", config={
        "llm": {"backend": "offline"}, "executor": {"reach_m": 1.5}, "method": {"name": "epog", "search": "dfs"}})
    d2 = _write_example(tmp_path / "sweep2", [other])
    with pytest.raises(UserError, match="method 'epog'"):
        render_report(d2, "markdown")


def _two_stops(scene):
    """Return (receptacle with two objects on it, those two objects, another receptacle) of a scene."""
    recs = [r for r in scene.receptacles() if r.box is not None]
    src = next(r for r in recs if len([c for c in scene.children(r.id) if scene.node(c).kind == "object"]) >= 2)
    a, b = [c for c in scene.children(src.id) if scene.node(c).kind == "object"][:2]
    dst = next(r for r in recs if r.id != src.id)
    return src, scene.node(a), scene.node(b), dst


def test_figures_bars_and_paths(tmp_path):
    from epog_cli.bench.figures import path_marks
    from epog_cli.scene.catalog import resolve_scene
    from epog_cli.scene.io import load_scene

    scene = load_scene(resolve_scene("paper/breakfast_00"))
    src, a, b, dst = _two_stops(scene)
    actions = [f"Walk({src.id})", f"Pick({a.id}, {src.id})", f"Pick({b.id}, {src.id})", f"Walk({dst.id})",
               f"Place({a.id}, {dst.id})"]
    marks = path_marks(scene, actions)
    assert [m[2] for m in marks] == [f"Pick {a.category} …", f"Place {a.category}"]
    assert marks[1][:2] == pytest.approx(dst.box.center[:2]) and marks[0][:2] == pytest.approx(src.box.center[:2])
    d = _write_example(tmp_path / "sweep")
    rec = make_record("cccccccccccccccc", scene="paper/breakfast_00", task="breakfast", method="epog",
                      actions=actions, path=[[1.0, 1.0], list(src.box.center[:2]), list(dst.box.center[:2])])
    write_record(d / "records" / "cccccccccccccccc.json", rec)
    report_command(d, fmt="csv", figures=tmp_path / "figs", episodes="cccccccccccccccc")
    files = sorted(p.name for p in (tmp_path / "figs").iterdir())
    assert files == ["bars_bath.png", "bars_breakfast.png", "bars_total.png",
                     "path_epog_paper_breakfast_00_0_cccccccccccccccc.png"]
    assert all((tmp_path / "figs" / f).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for f in files)
    with pytest.raises(UserError, match="--episodes"):
        report_command(d, fmt="csv", figures=tmp_path / "figs", episodes="0000000000000bad")


def test_copies_of_one_cell_count_once(tmp_path):
    d = _write_example(tmp_path / "results" / "ablate")
    clean = render_report(d, "csv")
    copy = tmp_path / "results" / "runs" / "paper" / "x.json"
    copy.parent.mkdir(parents=True)
    copy.write_text((d / "records" / f"{0:016x}.json").read_text())
    assert render_report(tmp_path / "results", "csv") == clean


def test_the_table_without_pandas_equals_the_records_frame_path(tmp_path):
    import random

    from epog_cli.bench.records import Record
    from epog_cli.bench.report import episodes_from_frame, episodes_of, records_frame, table_of

    rng = random.Random(7)
    recs = []
    cells = [(t, m, i, seed) for t in ("breakfast", "bath", "tea_relax") for m in ("llm", "epog", "oracle", "explore_pog")
             for i in range(3) for seed in (0, 1)]
    for t, m, i, seed in cells:  # ids in random order, two seeds, failures, fractional distances
        ok = rng.random() < 0.8
        recs.append(Record.model_validate(make_record(
            f"{rng.getrandbits(64):016x}", scene=f"paper/{t}_{i:02d}", task=t, method=m, seed=seed, success=ok,
            failure_reason=None if ok else "unresolved_exception", explored_nodes=rng.randint(0, 90),
            travel_distance_m=rng.uniform(0, 80))))
    assert episodes_of(recs) == episodes_from_frame(records_frame(recs))
    order = [(e.scene, e.method, e.seed) for e in episodes_of(recs)]
    by_id = [(r.scene, r.method, r.seed) for r in sorted(recs, key=lambda r: r.cell_id)]
    assert order == by_id and order != [(r.scene, r.method, r.seed) for r in recs]
    for total in ("scenes", "tasks"):
        assert table_of(recs, total) == compute_table(episodes_from_frame(records_frame(recs)), total=total)
