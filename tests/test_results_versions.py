"""Results versions (epog_cli/versions.py, docs/versions.md): a cell's identity changes when its
results can change — a bumped method, predictor, executor or record version — and not when a
comment or a docstring does; the table of behaviour digests names the version a change must bump."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from epog_cli import behaviour, versions
from epog_cli.bench.cells import Cell, cell_from_config, cell_id, results_versions
from epog_cli.config import load_config, to_container
from epog_cli.methods import METHODS
from epog_cli.llm.predictor import PREDICTORS

PACKAGE = Path(behaviour.__file__).resolve().parent


def test_the_table_of_behaviour_digests_matches_the_code():
    """Fails when a tracked module changed behaviour without `make versions`: the message names
    the version to bump (METHOD_VERSIONS["epog"], EXECUTOR_VERSION, ...)."""
    found = behaviour.problems()
    assert not found, "\n".join(found)


def test_every_builtin_has_a_version():
    assert sorted(versions.METHOD_VERSIONS) == METHODS.builtin_names()
    assert sorted(versions.PREDICTOR_VERSIONS) == PREDICTORS.builtin_names()
    assert {c for c in versions.TRACKED if c.startswith("method:")} == {f"method:{m}" for m in METHODS.builtin_names()}
    assert all(isinstance(v, int) and v >= 1 for v in (*versions.METHOD_VERSIONS.values(),
                                                       *versions.PREDICTOR_VERSIONS.values(), versions.EXECUTOR_VERSION))


def test_comments_and_docstrings_do_not_change_a_behaviour_digest_and_code_does(tmp_path):
    src = (PACKAGE / "planning" / "loop.py").read_text()
    copy = tmp_path / "loop.py"
    copy.write_text(src)
    before = behaviour.behaviour_digest(copy)
    assert '"""' in src and "def run_epog" in src
    edited = src.replace('"""', '"""Edited, with a typo fixed. ', 1).replace("def run_epog", "# a new comment\ndef run_epog")
    edited = edited.replace("\n\n\n", "\n\n\n\n", 1) + "\n# trailing comment\n"
    copy.write_text(edited)
    assert behaviour.behaviour_digest(copy) == before
    copy.write_text(src.replace("def run_epog", "LIMIT = 1\n\n\ndef run_epog"))
    assert behaviour.behaviour_digest(copy) != before


def _tree(tmp_path: Path) -> Path:
    """Return a copy of the package's code (no scenes, no caches) to edit."""
    root = tmp_path / "epog_cli"
    shutil.copytree(PACKAGE, root, ignore=shutil.ignore_patterns("__pycache__", "scenes", "*.json"))
    shutil.copy(behaviour.TABLE, root / behaviour.TABLE.name)
    return root


def test_a_changed_module_names_the_versions_to_bump(tmp_path):
    root = _tree(tmp_path)
    table = json.loads(behaviour.TABLE.read_text())
    oracle = root / "methods" / "oracle.py"
    oracle.write_text(oracle.read_text().replace('"""', '"""(Docstring edited.) ', 1) + "\n# a comment\n")
    assert behaviour.problems(table, root) == []
    oracle.write_text(oracle.read_text().replace("MAX_BINDINGS = 64", "MAX_BINDINGS = 63"))
    found = behaviour.problems(table, root)
    assert len(found) == 1 and 'bump METHOD_VERSIONS["oracle"] in epog_cli/versions.py' in found[0]
    assert "epog_cli/methods/oracle.py" in found[0]
    world = root / "executor" / "world.py"
    world.write_text(world.read_text() + "\nEXTRA = 1\n")
    assert any("executor (version" in p and "bump EXECUTOR_VERSION" in p for p in behaviour.problems(table, root))
    (root / "scene" / "brand_new.py").write_text("X = 1\n")
    assert any("epog_cli/scene/brand_new.py is neither tracked" in p for p in behaviour.problems(table, root))


def _configs() -> dict[str, dict]:
    """Return a composed run config per built-in method (llm=offline)."""
    return {m: to_container(load_config("run", [f"method={m}"])) for m in versions.METHOD_VERSIONS}


@pytest.fixture(scope="module")
def configs():
    return _configs()


def _ids(configs: dict[str, dict]) -> dict[str, str]:
    return {m: cell_id(cell_from_config(cfg)) for m, cfg in configs.items()}


def test_editing_comments_and_docstrings_everywhere_keeps_every_cell_id(tmp_path, configs):
    """The package copied, a comment and a docstring added to every tracked module: the cell
    ids computed by that copy equal this code's, while the source digest (provenance) moved."""
    root = _tree(tmp_path)
    for f in behaviour.source_files(root):
        if f.endswith(".py"):
            p = root / f
            text = p.read_text()
            text = text.replace('"""', '"""Edited docstring. ', 1) if text.startswith('"""') else text
            p.write_text("# an edited comment\n" + text + "\n# the end\n")
    cells = {m: cell_from_config(cfg) for m, cfg in configs.items()}
    (tmp_path / "cells.json").write_text(json.dumps({m: [c.scene, c.task, c.method, c.llm, c.seed, c.scene_sha256,
                                                          c.settings_json] for m, c in cells.items()}))
    script = ("import json, sys\nfrom epog_cli.bench.cells import Cell, cell_id\n"
              "from epog_cli.bench.records import source_digest\n"
              "cells = json.load(open(sys.argv[1]))\n"
              "ids = {m: cell_id(Cell(scene=s, task=t, method=me, llm=l, seed=sd, scene_sha256=h, settings_json=j))"
              " for m, (s, t, me, l, sd, h, j) in cells.items()}\n"
              "print(json.dumps({'ids': ids, 'source': source_digest(), 'file': __import__('epog_cli').__file__}))\n")
    out = subprocess.run([sys.executable, "-c", script, str(tmp_path / "cells.json")], capture_output=True, text=True,
                         cwd=tmp_path, env={"PYTHONPATH": str(tmp_path), "PATH": "/usr/bin:/bin"}, timeout=120)
    assert out.returncode == 0, out.stderr
    got = json.loads(out.stdout)
    from epog_cli.bench.records import source_digest

    assert got["file"].startswith(str(tmp_path))  # the edited copy answered
    assert got["ids"] == {m: cell_id(c) for m, c in cells.items()}
    assert got["source"] != source_digest()


def test_bumping_a_version_changes_the_cells_of_its_component_only(monkeypatch, configs):
    before = _ids(configs)
    monkeypatch.setattr(versions, "METHOD_VERSIONS", {**versions.METHOD_VERSIONS, "epog": versions.METHOD_VERSIONS["epog"] + 1})
    after = _ids(configs)
    assert [m for m in configs if after[m] != before[m]] == ["epog"]
    monkeypatch.undo()
    # the offline ProcTHOR priors serve epog, epog_dfs, epog_prior... but not the uninformed bound row
    monkeypatch.setattr(versions, "PREDICTOR_VERSIONS", {**versions.PREDICTOR_VERSIONS, "priors": versions.PREDICTOR_VERSIONS["priors"] + 1})
    moved = {m for m, i in _ids(configs).items() if i != before[m]}
    assert "epog" in moved and "epog_prior" in moved and "epog_uninformed" not in moved
    assert moved == {m for m, cfg in configs.items() if results_versions(cfg)["predictor"]["name"] == "priors"}
    monkeypatch.undo()
    monkeypatch.setattr(versions, "EXECUTOR_VERSION", versions.EXECUTOR_VERSION + 1)
    assert all(i != before[m] for m, i in _ids(configs).items())
    monkeypatch.undo()
    assert _ids(configs) == before


def test_a_plugin_is_identified_by_its_package_version_and_source_digest(configs):
    cfg = json.loads(json.dumps(configs["epog"]))
    ident = {"package": "epog-greedy", "version": "0.1.0", "source": "0123456789ab", "api": "1.1"}
    cfg["method"].update(name="greedy", plugin=ident)
    rv = results_versions(cfg)
    assert rv["method"] == {"name": "greedy", "plugin": ident}
    cell = Cell(scene="s", task="breakfast", method="greedy", scene_sha256="ab" * 32)
    changed = json.loads(json.dumps(cfg))
    changed["method"]["plugin"]["source"] = "ba9876543210"
    assert cell_id(cell.with_settings(cfg)) != cell_id(cell.with_settings(changed))
