"""Behaviour digests: the check that holds results versions (:mod:`epog_cli.versions`) to the code.

A module's *behaviour digest* is the sha256 of its syntax tree (Python 3.11's ``ast.dump``) with
every docstring and other bare string statement removed — comments are not in the tree at all — so
a comment, a docstring or a blank line never changes it, while any change to what runs does. A prompt
template's digest is that of its text (line endings made ``\\n``).

``behaviour_digests.json`` beside this file records, per component (``executor``, ``record``,
``method:NAME``, ``predictor:NAME``), its version and the digests of the modules it answers for.
:func:`problems` compares that table with the tree; ``python -m epog_cli.behaviour`` prints them and
``--record`` (``make versions``) writes the table anew. See docs/versions.md.
"""

from __future__ import annotations

import ast
import fnmatch
import hashlib
import json
import sys
from pathlib import Path
from typing import Any

from epog_cli import versions

ROOT = Path(__file__).resolve().parent
TABLE = ROOT / "behaviour_digests.json"
BUMP_HOW = "docs/versions.md"


def _bare_string(stmt: ast.stmt) -> bool:
    return isinstance(stmt, ast.Expr) and isinstance(stmt.value, ast.Constant) and isinstance(stmt.value.value, str)


def _strip_strings(tree: ast.AST) -> ast.AST:
    """Remove docstrings and every other bare string statement (they do nothing when run)."""
    for node in ast.walk(tree):
        for name in ("body", "orelse", "finalbody"):
            body = getattr(node, name, None)
            if isinstance(body, list) and body and isinstance(body[0], ast.stmt):
                setattr(node, name, [s for s in body if not _bare_string(s)])
    return tree


def behaviour_digest(path: str | Path) -> str:
    """Return 16 hex digits of the behaviour digest of the file at ``path`` (see the module docstring)."""
    path = Path(path)
    text = path.read_text(encoding="utf-8")
    if path.suffix == ".py":
        text = ast.dump(_strip_strings(ast.parse(text, filename=str(path))), include_attributes=False)
    else:
        text = text.replace("\r\n", "\n")
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]


def source_files(root: Path = ROOT) -> list[str]:
    """Return the package's code files the tables classify (``*.py``, prompt templates), as
    posix paths relative to ``root``, sorted."""
    files = [p for p in root.rglob("*.py") if "__pycache__" not in p.parts]
    files += list((root / "llm" / "prompts").glob("*.txt"))
    rel = (p.relative_to(root).as_posix() for p in files)
    return sorted(r for r in rel if not r.startswith("scenes/"))


def _matches(rel: str, patterns: tuple[str, ...]) -> bool:
    return any(fnmatch.fnmatchcase(rel, p) for p in patterns)


def tracked_files(component: str, files: list[str]) -> list[str]:
    """Return the files of ``files`` that ``component`` answers for (its :data:`~epog_cli.versions.TRACKED`
    patterns, less :data:`~epog_cli.versions.NOT_RESULTS`)."""
    return [f for f in files if _matches(f, versions.TRACKED[component]) and not _matches(f, versions.NOT_RESULTS)]


def unclassified(files: list[str]) -> list[str]:
    """Return the files no component tracks and :data:`~epog_cli.versions.NOT_RESULTS` does not list."""
    every = tuple(p for pats in versions.TRACKED.values() for p in pats) + versions.NOT_RESULTS
    return [f for f in files if not _matches(f, every)]


def current_table(root: Path = ROOT) -> dict[str, Any]:
    """Return the table as the tree stands: per component its version and its modules' digests."""
    files = source_files(root)
    digests = {f: behaviour_digest(root / f) for f in files}
    return {c: {"version": versions.component_version(c),
                "modules": {f: digests[f] for f in tracked_files(c, files)}}
            for c in sorted(versions.TRACKED)}


def bump_hint(component: str) -> str:
    """Return where ``component``'s version is written, e.g. ``METHOD_VERSIONS["epog"]``."""
    kind, _, name = component.partition(":")
    where = {"method": f'METHOD_VERSIONS["{name}"]', "predictor": f'PREDICTOR_VERSIONS["{name}"]',
             "executor": "EXECUTOR_VERSION", "record": "RECORD_SCHEMA (and a migration in bench/records.py)"}
    return f"{where[kind]} in epog_cli/versions.py"


def problems(recorded: dict[str, Any] | None = None, root: Path = ROOT) -> list[str]:
    """Return one sentence per way the recorded table (default: ``behaviour_digests.json``)
    disagrees with the tree; empty when they agree."""
    if recorded is None:
        recorded = json.loads(TABLE.read_text(encoding="utf-8")) if TABLE.exists() else {}
    now = current_table(root)
    out = [f"epog_cli/{f} is neither tracked by a results version nor listed as NOT_RESULTS in "
           "epog_cli/versions.py: add it to the components whose results it can change" for f in
           unclassified(source_files(root))]
    for c in sorted(set(now) | set(recorded)):
        if c not in now or c not in recorded:
            out.append(f"{c}: in the {'table' if c in recorded else 'code'} only: run `make versions`")
            continue
        old, new = recorded[c], now[c]
        if old.get("version") != new["version"]:
            if old.get("modules") == new["modules"]:
                out.append(f"{c}: version {new['version']} in the code, {old.get('version')} in the table, and "
                           "none of its modules changed behaviour: run `make versions` if that bump is meant")
            else:
                out.append(f"{c}: bumped to {new['version']}; run `make versions` to record its modules")
            continue
        changed = sorted(f for f in set(old.get("modules", {})) | set(new["modules"])
                         if old.get("modules", {}).get(f) != new["modules"].get(f))
        if changed:
            out.append(f"{c} (version {new['version']}): {', '.join('epog_cli/' + f for f in changed)} changed "
                       f"behaviour. If a result of its cells can change, bump {bump_hint(c)} and note it in "
                       f"CHANGELOG.md; then (or if none can) run `make versions` ({BUMP_HOW})")
    return out


def record(root: Path = ROOT) -> Path:
    """Write the table as the tree stands to ``behaviour_digests.json``; return its path."""
    from epog_cli.atomic import write_text_atomic

    return write_text_atomic(TABLE, json.dumps(current_table(root), indent=1, sort_keys=True) + "\n")


def main(argv: list[str] | None = None) -> int:
    """Print the table's problems (exit 1 when there are any); ``--record`` writes it anew first."""
    args = sys.argv[1:] if argv is None else argv
    before = problems()
    if "--record" in args:
        for p in before:
            print(f"recorded: {p}")
        print(f"wrote {record()}")
        return 0
    for p in before:
        print(p)
    return 1 if before else 0


if __name__ == "__main__":
    raise SystemExit(main())
