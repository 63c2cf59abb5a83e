"""Shared fixtures: paths to the shared ProcTHOR houses and small synthetic scenes."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")

REPO = Path(__file__).resolve().parents[1]
SHARED_HOUSES = REPO.parent / "shared" / "data" / "procthor-houses"


@pytest.fixture(scope="session")
def shared_houses() -> list[Path]:
    """Return the shared ProcTHOR house files (the suite needs ../shared beside the repo)."""
    files = sorted(SHARED_HOUSES.glob("house_*.json"), key=lambda p: int(p.stem.split("_")[1]))
    assert files, f"no ProcTHOR houses at {SHARED_HOUSES}: CI lays ../shared beside the repo"
    return files
