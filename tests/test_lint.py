"""The linters of ``make lint`` pass, with the settings of pyproject.toml: ruff on the code, the
tests, the benchmarks and the examples, mypy on the pure packages (so a change that breaks them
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
    """The files and settings are pyproject.toml's [tool.mypy] (scene, planning, bench/metrics)."""
    mypy = Path(sys.executable).with_name("mypy")
    exe = str(mypy) if mypy.exists() else shutil.which("mypy")
    if exe is None:
        pytest.skip("mypy is not installed (make install brings it: the lint extra)")
    p = subprocess.run([exe], cwd=REPO, capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stdout + p.stderr
