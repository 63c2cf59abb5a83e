"""What a report may table (DESIGN.md §9): records checked against the sweep they belong to.

A record whose identity fields (scene, task, method, llm, seed) are not those of the cell its id
names in ``sweep.json`` is left out, as are records that are not results (``llm_error``,
``timeout``, ``interrupted``); cells of the sweep without a record are counted. Each finding
becomes a warning line for the user.
"""

from __future__ import annotations

from collections import Counter
from pathlib import Path
from typing import Any, Sequence

from epog_cli.bench.resume import identity_mismatch
from epog_cli.bench.sweep_dir import manifest_problem, read_manifest
from epog_cli.vocabulary import NOT_RESULTS


def audit_records(directory: str | Path, records: Sequence[Any]) -> tuple[list[Any], list[str]]:
    """Return (the records a table may use, warning lines) for the records of ``directory``."""
    manifest = read_manifest(directory) or {}
    cells = manifest.get("cells") if isinstance(manifest.get("cells"), dict) else {}
    notes: list[str] = []
    broken = manifest_problem(directory)
    if broken:  # the table is still right for the records it has; what it cannot check, it says
        path = Path(directory) / "sweep.json"
        notes.append(f"{path} is {broken}: the records are tabled without their cells' check and missing cells "
                     f"cannot be counted (repair: rm {path}, then run the same `epog ablate` again)")
    kept: list[Any] = []
    mismatched: list[str] = []
    not_results: Counter[str] = Counter()
    for r in records:
        ident = cells.get(r.cell_id)
        wrong = identity_mismatch(r, ident) if isinstance(ident, dict) else None
        if wrong is not None:
            mismatched.append(f"{r.cell_id} ({wrong})")
        elif r.failure_reason in NOT_RESULTS:
            not_results[r.failure_reason] += 1
        else:
            kept.append(r)
    if mismatched:
        notes.append(f"left out {len(mismatched)} record(s) that are not their cell's, e.g. {mismatched[0]}; "
                     "`epog ablate` re-runs them")
    if not_results:
        counts = ", ".join(f"{k} {n}" for k, n in sorted(not_results.items()))
        notes.append(f"left out {sum(not_results.values())} cell(s) without a result ({counts}); "
                     "`epog ablate` re-runs them")
    missing = sorted(set(cells) - {r.cell_id for r in records})
    if missing:
        notes.append(f"{len(missing)} of {len(cells)} cells of this sweep have no record yet (e.g. "
                     f"{_describe(cells[missing[0]])}); the table covers the other {len(cells) - len(missing)}")
    return kept, notes


def _describe(ident: Any) -> str:
    if not isinstance(ident, dict):
        return "?"
    return f"{ident.get('method')} on {ident.get('scene')} seed {ident.get('seed')}"
