"""ruff, with the rule set explained in pyproject.toml, passes on the code, the tests and the
benchmarks (``make lint`` also runs mypy on the pure packages; CI runs both)."""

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
    p = subprocess.run([exe, "check", "--no-cache", "--output-format", "concise", "epog_cli", "tests", "benchmarks"],
                       cwd=REPO, capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stdout + p.stderr
