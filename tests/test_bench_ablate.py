"""``epog ablate`` end to end on the real config and scene catalogue, with the test episode double."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_sweep_doubles import fake_run_cell  # noqa: E402

from epog_cli.commands.ablate import ablate_command  # noqa: E402
from epog_cli.errors import UserError  # noqa: E402

NARROW = ["ablation.methods=[epog,oracle]", "ablation.scenes=[paper/breakfast_00,paper/bath_00]", "ablation.seeds=[0]"]


def test_ablate_runs_resumes_and_refuses_another_config(tmp_path, capsys):
    out = tmp_path / "sweep"
    summary = ablate_command(NARROW, out=out, run_cell=fake_run_cell, progress=False)
    assert (summary.total, summary.ran) == (4, 4) and summary.complete
    recs = [json.loads(p.read_text()) for p in sorted((out / "records").glob("*.json"))]
    assert {(r["scene"], r["task"], r["method"]) for r in recs} == {
        ("paper/breakfast_00", "breakfast", "epog"), ("paper/breakfast_00", "breakfast", "oracle"),
        ("paper/bath_00", "bath", "epog"), ("paper/bath_00", "bath", "oracle")}
    r = recs[0]
    assert r["config"]["scene"]["id"] == r["scene"] and r["config"]["method"]["name"] == r["method"]
    assert r["config"]["task"]["name"] == r["task"] and "workers" not in r["config"] and r["llm"] == "offline"
    captured = capsys.readouterr()
    assert "4 cells" in captured.err and "EPoG (ours)" in captured.out
    again = ablate_command([*NARROW, "workers=2"], out=out, run_cell=fake_run_cell, progress=False,
                           show_table=False)
    assert (again.skipped, again.ran) == (4, 0)
    with pytest.raises(UserError, match="another config"):
        ablate_command([*NARROW, "executor.reach_m=2.0"], out=out, run_cell=fake_run_cell, progress=False)
    with pytest.raises(UserError, match="ablation.methods"):
        ablate_command([*NARROW, "method=epog"], out=out, run_cell=fake_run_cell, progress=False)
    with pytest.raises(UserError, match="launcher"):
        ablate_command([*NARROW, "launcher=ray"], out=tmp_path / "other", run_cell=fake_run_cell, progress=False)


def test_a_run_config_names_the_same_cell_as_the_sweep():
    from epog_cli.bench.cells import cell_from_config, cell_id
    from epog_cli.commands.ablate import plan_ablation
    from epog_cli.config import load_config, to_container

    _, cells = plan_ablation(["ablation.methods=[oracle]", "ablation.scenes=[paper/bath_00]", "ablation.seeds=[0]"])
    run_cfg = to_container(load_config("run", ["scene.id=paper/bath_00", "task=bath", "method=oracle", "seed=0"]))
    cell = cell_from_config(run_cfg)
    assert len(cells) == 1 and cell_id(cell) == cell_id(cells[0])
    assert cell_id(cell_from_config({**run_cfg, "seed": 1})) != cell_id(cells[0])


def test_unknown_methods_and_llm_baselines_without_a_model_are_refused(tmp_path):
    with pytest.raises(UserError, match="did you mean"):
        ablate_command(["ablation.methods=[epgo]"], out=tmp_path / "a", run_cell=fake_run_cell, progress=False)
    with pytest.raises(UserError, match="llm=offline has none"):
        ablate_command(["ablation.methods=[llm,explore_llm]"], out=tmp_path / "b", run_cell=fake_run_cell,
                       progress=False)
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


def test_paper_ablation_offline_leaves_out_the_llm_baselines_and_says_so(capsys):
    from epog_cli.commands.ablate import plan_ablation

    _, cells = plan_ablation(["ablation=paper", "llm=offline"])
    assert {c.method for c in cells} == {"explore_pog", "epog", "epog_uninformed", "oracle"}
    assert len(cells) == 4 * 46 * 3
    err = capsys.readouterr().err
    assert "leaving out llm, explore_llm" in err and "leaving out epog_prior: with llm=offline it is the epog row" in err
    _, cells = plan_ablation(["ablation=paper", "llm=local"])
    assert {c.method for c in cells} == {"llm", "explore_llm", "explore_pog", "epog", "epog_prior", "epog_uninformed",
                                         "oracle"}
    _, cells = plan_ablation(["ablation=paper", "llm=uninformed"])
    assert {c.method for c in cells} == {"explore_pog", "epog", "epog_prior", "oracle"}


def test_a_sweep_reads_the_scene_files_it_runs_and_names_a_malformed_one(tmp_path, monkeypatch):
    """A malformed file among the sweep's scenes stops it before anything is written, naming the
    file, node and field; one the sweep does not run is not read (``epog scenes list`` names it)."""
    paper = Path(__file__).resolve().parents[1] / "epog_cli" / "scenes" / "paper"
    mini = tmp_path / "scenes" / "mini"
    mini.mkdir(parents=True)
    for name in ("bath_00.json", "bath_01.json"):
        (mini / name).write_text((paper / name).read_text())
    broken = json.loads((paper / "bath_01.json").read_text())
    broken["nodes"][3]["box"]["size"] = [0.4, -1.0, 0.3]
    (mini / "bath_01.json").write_text(json.dumps(broken))
    monkeypatch.setenv("EPOG_SCENES", str(tmp_path / "scenes"))
    base = ["ablation.scene_set=mini", "ablation.tasks=[bath]", "ablation.methods=[oracle]", "ablation.seeds=[0]"]

    with pytest.raises(UserError, match=r"bath_01\.json: node .*: field 'box\.size'.*positive"):
        ablate_command(base, out=tmp_path / "all", run_cell=fake_run_cell, progress=False)
    assert not (tmp_path / "all").exists()
    summary = ablate_command([*base, "ablation.scenes=[mini/bath_00]"], out=tmp_path / "one", run_cell=fake_run_cell,
                             progress=False, show_table=False)
    assert (summary.total, summary.ran) == (1, 1)
