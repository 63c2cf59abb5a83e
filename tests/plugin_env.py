"""Installing plug-in packages for tests the way pip lays them out, without pip or a network:
the package's modules plus a ``NAME-VERSION.dist-info`` (METADATA, entry_points.txt) in a
directory put on ``sys.path``, so ``importlib.metadata`` — the machinery epog discovers
plug-ins with — finds them exactly as it finds an installed package."""

from __future__ import annotations

import importlib
import shutil
import sys
import tomllib
from pathlib import Path
from typing import Mapping

REPO = Path(__file__).resolve().parents[1]
EXAMPLE = REPO / "examples" / "epog-greedy"


def write_dist(target: Path, package: str, version: str, entry_points: Mapping[str, Mapping[str, str]],
               modules: Mapping[str, str] = {}) -> Path:
    """Write distribution ``package`` (its dist-info and ``modules``: file name → source) into
    ``target``; return ``target``."""
    target.mkdir(parents=True, exist_ok=True)
    for name, source in modules.items():
        (target / name).parent.mkdir(parents=True, exist_ok=True)
        (target / name).write_text(source)
    info = target / f"{package.replace('-', '_')}-{version}.dist-info"
    info.mkdir(exist_ok=True)
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {package}\nVersion: {version}\n")
    lines = []
    for group, eps in entry_points.items():
        lines.append(f"[{group}]")
        lines += [f"{n} = {v}" for n, v in eps.items()]
    (info / "entry_points.txt").write_text("\n".join(lines) + "\n")
    importlib.invalidate_caches()
    return target


def install_example(target: Path, version: str | None = None) -> Path:
    """Install examples/epog-greedy into ``target`` as its pyproject.toml declares it (name,
    version, entry points, the package under src/); return ``target``."""
    project = tomllib.loads((EXAMPLE / "pyproject.toml").read_text())["project"]
    for pkg in (EXAMPLE / "src").iterdir():
        if pkg.is_dir() and not pkg.name.endswith(".egg-info"):
            shutil.copytree(pkg, target / pkg.name, ignore=shutil.ignore_patterns("__pycache__"))
    return write_dist(target, project["name"], version or project["version"], project["entry-points"])


def reset_plugins(*module_prefixes: str) -> None:
    """Make epog scan for plug-ins afresh and forget the given plug-in modules."""
    from epog_cli.llm.backends import BACKENDS
    from epog_cli.methods import METHODS
    from epog_cli.llm.predictor import PREDICTORS
    from epog_cli.plugins import _identity

    for reg in (METHODS, BACKENDS, PREDICTORS):
        reg.reset_extensions()
    _identity.cache_clear()
    for name in list(sys.modules):
        if name.split(".")[0] in module_prefixes:
            del sys.modules[name]
    importlib.invalidate_caches()
