"""Resuming a sweep: which cells still need running, and completing a cell's record.

A cell whose valid record exists is skipped, unless the record is not a result (``llm_error``,
``timeout``, ``interrupted``: :data:`~epog_cli.vocabulary.NOT_RESULTS`) or its identity fields
(scene, task, method, llm, seed) disagree with the cell its id names — those re-run.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal, Mapping, Sequence

from epog_cli.bench.cells import Cell, cell_id, identity_config, results_versions
from epog_cli.bench.records import SCHEMA, Record, provenance, read_record, validate_record
from epog_cli.bench.sweep_dir import IDENTITY_FIELDS, cell_identity, record_path
from epog_cli.vocabulary import NOT_RESULTS


@dataclass
class Plan:
    """The cells to run (``todo``), the recorded results (cell id → success), and the cells that
    re-run because their record was corrupt, not a result, or of another cell."""

    todo: list[tuple[str, Cell]] = field(default_factory=list)
    done: dict[str, bool] = field(default_factory=dict)
    corrupt: list[str] = field(default_factory=list)
    not_results: list[str] = field(default_factory=list)
    mismatched: list[str] = field(default_factory=list)


def unique_cells(cells: Sequence[Cell]) -> list[tuple[str, Cell]]:
    """Return (cell id, cell) pairs, each id once, in the cells' order."""
    seen: dict[str, Cell] = {}
    for c in cells:
        seen.setdefault(cell_id(c), c)
    return list(seen.items())


def identity_mismatch(record: Any, identity: Mapping[str, Any]) -> str | None:
    """Return the first identity field on which ``record`` (a Record or a mapping) disagrees
    with ``identity``, as ``"field: record value != cell value"``; ``None`` when they agree."""
    get = record.get if isinstance(record, Mapping) else (lambda k: getattr(record, k, None))
    for k in IDENTITY_FIELDS:
        if k in identity and get(k) != identity[k]:
            return f"{k}: {get(k)!r} != {identity[k]!r}"
    return None


#: What a sweep folder holds for a cell: only a ``"result"`` is kept; every other state re-runs it.
RecordState = Literal["result", "missing", "corrupt", "mismatched", "not_result"]


def recorded(out_dir, cid: str, cell: Cell) -> tuple[RecordState, Record | None]:
    """Return what the folder ``out_dir`` holds for cell ``cid``: ``("result", record)`` for a valid
    record of this cell that is a result, else the state that makes it re-run and ``None``."""
    path = record_path(out_dir, cid)
    if not path.exists():
        return "missing", None
    rec = read_record(path, expected_id=cid)
    if rec is None:
        return "corrupt", None
    if identity_mismatch(rec, cell_identity(cell)) is not None:
        return "mismatched", None
    if rec.failure_reason in NOT_RESULTS:
        return "not_result", None
    return "result", rec


def plan_sweep(cells: Sequence[Cell], out_dir) -> Plan:
    """Return which cells still need running: no record, a corrupt one, one that is not a result,
    or one whose identity fields are another cell's."""
    plan = Plan()
    lists: dict[RecordState, list[str]] = {"corrupt": plan.corrupt, "mismatched": plan.mismatched,
                                           "not_result": plan.not_results}
    for cid, cell in unique_cells(cells):
        kind, rec = recorded(out_dir, cid, cell)
        if rec is None:
            if kind in lists:  # else missing
                lists[kind].append(cid)
            plan.todo.append((cid, cell))
        else:
            plan.done[cid] = rec.success
    return plan


def complete_record(raw: Mapping[str, Any], cell: Cell, cid: str, wall_time_s: float) -> dict[str, Any]:
    """Return the episode's record completed by the sweep and validated (RecordError if invalid).

    The cell fixes the identity fields (cell_id, scene, task, method, llm, seed) and ``config``
    (the settings its id hashed, when it carries any: without the transport settings, so records
    do not depend on where the cache lives); ``schema``, ``versions``, ``git_commit`` and
    ``wall_time_s`` are filled in when missing, ``results_versions`` from the cell's settings.
    """
    rec = dict(raw)
    rec.update(cell_id=cid, **cell_identity(cell))
    settings = cell.settings()
    if settings or "config" not in rec:  # transport settings (cache path, timeouts) say nothing of the result
        rec["config"] = identity_config(settings)
    prov = provenance()
    rec.setdefault("schema", SCHEMA)
    rec.setdefault("versions", prov["versions"])
    rec.setdefault("git_commit", prov["git_commit"])
    rec.setdefault("wall_time_s", wall_time_s)
    if settings:
        rec["results_versions"] = results_versions(settings)
    return validate_record(rec).to_dict()
