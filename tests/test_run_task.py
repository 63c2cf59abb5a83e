"""`epog run` without ``task=`` plays the task the scene's manifest assigns (DESIGN.md §8), through
the real command line: a shipped id, a scene file beside a manifest, a scene with no task (one
line, exit 2, nothing written), and a ``task=`` other than the manifest's (allowed, noted)."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

from epog_cli.scene.catalog import resolve_scene


def epog(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "epog_cli.cli", *args], cwd=cwd, capture_output=True, text=True,
                          env=dict(os.environ), timeout=300)


def test_a_shipped_scene_runs_its_manifest_task_and_says_so(tmp_path):
    p = epog("run", "--json", "scene.id=paper/bath_00", "--out", str(tmp_path / "out"), cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    record = json.loads(p.stdout)
    assert record["task"] == "bath" and record["success"] is True, record["failure_reason"]
    assert record["config"]["task"]["name"] == "bath"
    assert "epog: task: bath (from the paper set's manifest)" in p.stderr.splitlines()
    summary = epog("run", "scene.id=paper/bath_00", "method=oracle", "--out", str(tmp_path / "out"), cwd=tmp_path)
    assert summary.returncode == 0, summary.stderr
    assert "task bath (from the paper set's manifest)" in summary.stdout


def test_a_scene_file_uses_its_folders_manifest_and_a_given_task_is_noted(tmp_path):
    folder = tmp_path / "myset"
    folder.mkdir()
    shutil.copy(resolve_scene("paper/bath_00"), folder / "house.json")
    (folder / "manifest.json").write_text(json.dumps({"set": "myset", "scenes": [{"file": "house.json",
                                                                               "task": "bath"}]}))
    p = epog("run", "--json", f"scene.id={folder / 'house.json'}", "method=oracle", "--out", str(tmp_path / "o"),
             cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout)["task"] == "bath"
    assert f"epog: task: bath (from {folder / 'manifest.json'})" in p.stderr.splitlines()
    # another task than the manifest's: played, with a one-line note naming the manifest's
    p = epog("run", "--json", "scene.id=paper/bath_00", "task=breakfast", "method=oracle", "--out", str(tmp_path / "o"),
             cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout)["task"] == "breakfast"
    notes = [ln for ln in p.stderr.splitlines() if "note:" in ln]
    assert notes == ["epog: note: task=breakfast, though the paper set's manifest assigns paper/bath_00 bath"]


def test_a_scene_with_no_task_and_no_task_override_exits_2_writing_nothing(tmp_path):
    lone = tmp_path / "lone.json"
    shutil.copy(resolve_scene("paper/bath_00"), lone)
    p = epog("run", f"scene.id={lone}", "--out", str(tmp_path / "out"), cwd=tmp_path)
    errors = [ln for ln in p.stderr.splitlines() if ln.startswith("epog: error:")]
    assert p.returncode == 2 and errors == [ln for ln in p.stderr.splitlines() if ln.strip()], p.stderr
    assert str(lone) in errors[0] and "task=NAME" in errors[0] and "bath" in errors[0]
    assert not (tmp_path / "out").exists()
    p = epog("run", "--json", f"scene.id={lone}", "task=bath", "method=oracle", "--out", str(tmp_path / "out"),
             cwd=tmp_path)
    assert p.returncode == 0 and json.loads(p.stdout)["task"] == "bath", p.stderr
    assert not [ln for ln in p.stderr.splitlines() if ln.startswith(("epog: task:", "epog: note:"))]
    # a set whose manifest assigns the scene no task (procgen/): the message says so
    p = epog("run", "scene.id=procgen/house_0007", "--out", str(tmp_path / "out2"), cwd=tmp_path)
    errors = [ln for ln in p.stderr.splitlines() if ln.startswith("epog: error:")]
    assert p.returncode == 2 and errors == [ln for ln in p.stderr.splitlines() if ln.strip()], p.stderr
    assert "the procgen set's manifest assigns it none" in errors[0] and "task=NAME" in errors[0]
    assert not (tmp_path / "out2").exists()
