"""The linters of ``make lint`` pass, with the settings of pyproject.toml: ruff on the code, the
tests, the benchmarks and the examples, mypy on the pure packages, the import contracts (so a change that breaks them
fails here, before CI)."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def test_ruff_is_clean():
    ruff = Path(sys.executable).with_name("ruff")
    exe = str(ruff) if ruff.exists() else shutil.which("ruff")
    if exe is None:
        pytest.skip("ruff is not installed (make install brings it: the lint extra)")
    p = subprocess.run([exe, "check", "--no-cache", "--output-format", "concise",
                        "epog_cli", "tests", "benchmarks", "examples"],
                       cwd=REPO, capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stdout + p.stderr


def test_mypy_is_clean_on_the_pure_packages():
    """The files and settings are pyproject.toml's [tool.mypy] (scene, planning, bench, the
    vocabulary and the results versions)."""
    mypy = Path(sys.executable).with_name("mypy")
    exe = str(mypy) if mypy.exists() else shutil.which("mypy")
    if exe is None:
        pytest.skip("mypy is not installed (make install brings it: the lint extra)")
    p = subprocess.run([exe], cwd=REPO, capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stdout + p.stderr


def _lint_imports(root: Path) -> subprocess.CompletedProcess:
    exe = Path(sys.executable).with_name("lint-imports")
    assert exe.exists(), "lint-imports is not installed (make install brings it: the lint extra)"
    return subprocess.run([str(exe), "--config", str(REPO / "pyproject.toml"), "--no-cache"], cwd=root,
                          capture_output=True, text=True, timeout=120, env={"PYTHONPATH": str(root), "PATH": "/usr/bin:/bin"})


def test_the_import_contracts_hold():
    """pyproject.toml's [tool.importlinter] contracts (DESIGN.md §2): the layers, pure scene and
    planning, the registry a leaf, pybullet/litellm/pandas in their packages."""
    p = _lint_imports(REPO)
    assert p.returncode == 0, p.stdout + p.stderr
    assert "0 broken" in p.stdout


def test_a_lazy_upward_import_breaks_the_contracts(tmp_path):
    """An import inside a function counts: the scene model reaching the executor lazily is refused."""
    shutil.copytree(REPO / "epog_cli", tmp_path / "epog_cli", ignore=shutil.ignore_patterns("__pycache__", "scenes"))
    tasks = tmp_path / "epog_cli" / "scene" / "tasks.py"
    tasks.write_text(tasks.read_text() + "\n\ndef _reach():\n    from epog_cli.executor.config import ExecutorConfig\n\n"
                     "    return ExecutorConfig.reach_m\n")
    p = _lint_imports(tmp_path)
    assert p.returncode != 0 and "epog_cli.scene.tasks -> epog_cli.executor.config" in p.stdout, p.stdout


def test_the_pre_commit_hooks_run_ruff_and_the_import_contracts():
    import yaml

    hooks = {h["id"]: h for r in yaml.safe_load((REPO / ".pre-commit-config.yaml").read_text())["repos"]
             for h in r["hooks"]}
    assert hooks["ruff"]["entry"].startswith(".venv/bin/ruff check")
    assert hooks["import-contracts"]["entry"] == ".venv/bin/lint-imports"
    for h in hooks.values():
        assert (REPO / h["entry"].split()[0]).exists(), h["entry"]


def test_no_test_skips_on_an_import():
    """A pinned dependency or one of epog's own modules that does not import is an install failure:
    it must fail the suite, never skip it (pytest.importorskip is not used)."""
    uses = [p.name for p in (REPO / "tests").glob("*.py") if "importorskip(" in p.read_text()
            and p.name != "test_lint.py"]
    assert uses == []
