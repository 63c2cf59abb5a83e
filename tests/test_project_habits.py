"""Project habits: the version is written once (pyproject.toml; the package reads it through
importlib.metadata), and CHANGELOG.md keeps the Keep a Changelog form with the results-version bumps."""

from __future__ import annotations

import importlib.metadata
import re
import tomllib
from pathlib import Path

import epog_cli
from epog_cli import versions

REPO = Path(__file__).resolve().parents[1]


def test_the_version_is_written_once():
    declared = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["version"]
    assert epog_cli.__version__ == importlib.metadata.version("epog") == declared
    sources = [p for p in (REPO / "epog_cli").rglob("*.py") if re.search(rf"['\"]{re.escape(declared)}['\"]", p.read_text())]
    assert sources == []  # no module restates it


def test_the_changelog_names_every_release_and_the_current_record_schema():
    text = (REPO / "CHANGELOG.md").read_text()
    assert "Keep a Changelog" in text and "## [Unreleased]" in text and "### Results versions" in text
    releases = re.findall(r"^## \[(\d+\.\d+\.\d+)\] - \d{4}-\d{2}-\d{2}$", text, re.M)
    assert releases and importlib.metadata.version("epog").split("+")[0] in releases + ["unreleased"]
    assert f"`{versions.RECORD_SCHEMA}`" in text  # a schema bump is written down
