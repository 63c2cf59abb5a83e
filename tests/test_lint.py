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
    planning, the registry a leaf, no circle inside a package, pybullet/litellm/pandas in their packages."""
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


def test_a_circle_inside_a_package_breaks_the_contracts(tmp_path):
    """The modules of a package import one another one way only, lazily or for type checking
    too: the three circles untangled (llm.backends <-> llm.local, scene.procthor <-> scene.dataset,
    planning.search.arrangement <-> bounds) each come back as a broken contract."""
    shutil.copytree(REPO / "epog_cli", tmp_path / "epog_cli", ignore=shutil.ignore_patterns("__pycache__", "scenes"))
    pkg = tmp_path / "epog_cli"
    edits = {pkg / "llm" / "backends.py": "\n\ndef _local():\n    from epog_cli.llm.local import PROVIDER\n\n    return PROVIDER\n",
             pkg / "scene" / "procthor.py": "\n\ndef _plan(p):\n    from epog_cli.scene.dataset import plan_sources\n\n"
                                            "    return plan_sources(p)\n",
             pkg / "planning" / "search" / "arrangement.py": "\n\nif TYPE_CHECKING:\n"
                                                             "    from epog_cli.planning.search.bounds import Bounds\n"}
    for path, tail in edits.items():
        head = "from typing import TYPE_CHECKING\n" if "TYPE_CHECKING" in tail else ""
        text = path.read_text()
        path.write_text(text.replace("from __future__ import annotations\n", f"from __future__ import annotations\n{head}", 1)
                        + tail)
    p = _lint_imports(tmp_path)
    assert p.returncode != 0, p.stdout
    for package in ("epog_cli.llm", "epog_cli.scene", "epog_cli.planning.search"):
        assert f"No cycles are allowed in {package}." in p.stdout, p.stdout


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
