"""Per-episode records (DESIGN.md §9): the schema, validation, atomic writing and provenance.

A record is one JSON file per episode with the field names of DESIGN.md §9 (scripts read them),
plus ``schema`` (the record format version) and ``path`` (the robot's path as [x, y] points, for
figures). ``missing_categories`` names the task categories an infeasible episode found no usable
instance of (empty unless ``failure_reason`` is ``object_not_found``). Reading never trusts a file: a truncated, corrupt or mismatched record reads as ``None``
so the sweep re-runs just that cell.
"""

from __future__ import annotations

import functools
import importlib.metadata
import json
import math
import platform
import subprocess
from pathlib import Path
from typing import Any, Mapping

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from epog_cli.atomic import dumps_canonical, write_text_atomic
from epog_cli.versions import RECORD_SCHEMA, RecordSchema
from epog_cli.vocabulary import FAILURE_REASONS, ExceptionType

SCHEMA = RECORD_SCHEMA

#: Packages whose versions every record carries.
PROVENANCE_PACKAGES = ("epog", "pybullet", "litellm", "networkx", "numpy")


class ExceptionRecord(BaseModel):
    """One motion exception raised in an episode: its type, the action, and whether it was resolved.

    Extra keys (``objects``, ``sentence``, ``repair``...) are kept as they are.
    """

    model_config = ConfigDict(extra="allow", frozen=True)

    type: ExceptionType
    action: str
    resolved: bool


def _finite(v: float, name: str) -> float:
    if not math.isfinite(v) or v < 0:
        raise ValueError(f"{name} must be a finite number >= 0, got {v!r}")
    return v


class Record(BaseModel):
    """One episode's record (DESIGN.md §9 field names). Unknown extra keys are kept."""

    model_config = ConfigDict(extra="allow", frozen=True, strict=False)

    schema_: RecordSchema = Field(alias="schema")
    cell_id: str = Field(min_length=8, pattern=r"^[0-9a-f]+$")
    scene: str = Field(min_length=1)
    task: str = Field(min_length=1)
    method: str = Field(min_length=1)
    llm: str = Field(min_length=1)
    seed: int
    success: bool
    failure_reason: str | None
    explored_nodes: int = Field(ge=0)
    travel_distance_m: float
    actions: list[str]
    exceptions: list[ExceptionRecord]
    replans: int = Field(ge=0)
    llm_calls: int = Field(ge=0)
    tokens_in: int = Field(ge=0)
    tokens_out: int = Field(ge=0)
    cost_usd: float
    planner_time_s: float
    wall_time_s: float
    config: dict[str, Any]
    versions: dict[str, str]
    git_commit: str
    results_versions: dict[str, Any] = Field(default_factory=dict)
    path: list[tuple[float, float]] = Field(default_factory=list)
    missing_categories: list[str] = Field(default_factory=list)

    @field_validator("travel_distance_m", "cost_usd", "planner_time_s", "wall_time_s")
    @classmethod
    def _nonnegative(cls, v: float, info: Any) -> float:
        return _finite(v, info.field_name)

    @field_validator("failure_reason")
    @classmethod
    def _vocabulary(cls, v: str | None) -> str | None:
        if v is not None and v not in FAILURE_REASONS:
            raise ValueError(f"failure_reason {v!r} is not one of {', '.join(FAILURE_REASONS)}")
        return v

    @model_validator(mode="after")
    def _consistent(self) -> "Record":
        if self.success and self.failure_reason is not None:
            raise ValueError("a successful episode has failure_reason null")
        if not self.success and self.failure_reason is None:
            raise ValueError("a failed episode needs a failure_reason")
        if self.missing_categories and self.failure_reason != "object_not_found":
            raise ValueError("missing_categories is empty unless failure_reason is object_not_found")
        return self

    def to_dict(self) -> dict[str, Any]:
        """Return the record as a JSON-ready dict (with ``schema``, not ``schema_``)."""
        return self.model_dump(mode="json", by_alias=True)


class RecordError(ValueError):
    """A record that does not validate; ``str()`` names the fields that are wrong."""


def validate_record(data: Mapping[str, Any], expected_id: str | None = None) -> Record:
    """Return ``data`` as a validated :class:`Record`; raise :class:`RecordError` naming the problem.

    ``expected_id``, when given, must equal the record's ``cell_id`` (a record stored under the
    wrong cell is a mismatch, not a result).
    """
    if not isinstance(data, Mapping):
        raise RecordError(f"a record is a JSON object, got {type(data).__name__}")
    try:
        rec = Record.model_validate(dict(data))
    except ValidationError as e:
        problems = "; ".join(f"{'.'.join(map(str, err['loc'])) or 'record'}: {err['msg']}" for err in e.errors())
        raise RecordError(problems) from None
    if expected_id is not None and rec.cell_id != expected_id:
        raise RecordError(f"cell_id {rec.cell_id!r} does not match the expected {expected_id!r}")
    return rec


def dumps_record(record: Record | Mapping[str, Any]) -> str:
    """Return the record's canonical JSON text (validated first)."""
    rec = record if isinstance(record, Record) else validate_record(record)
    return dumps_canonical(rec.to_dict())


def write_record(path: str | Path, record: Record | Mapping[str, Any]) -> Path:
    """Validate ``record`` and write it atomically to ``path``; return the path.

    Nothing is written when the record does not validate (:class:`RecordError`).
    """
    return write_text_atomic(path, dumps_record(record))


def read_record(path: str | Path, expected_id: str | None = None) -> Record | None:
    """Return the record stored at ``path``, or ``None`` if it is missing, truncated, corrupt or
    mismatched (wrong schema, invalid field, or ``cell_id`` other than ``expected_id``)."""
    try:
        text = Path(path).read_text(encoding="utf-8")
        return validate_record(json.loads(text), expected_id)
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, RecursionError, RecordError):
        return None


@functools.lru_cache(maxsize=1)
def code_version() -> str:
    """Return the epog code version: the release (``epog_cli.__version__``, else the installed
    version) plus ``+src.<12 hex>``, a digest of the package's code, configs and prompts — so a
    record made by other code never passes as this code's (scene files are hashed per cell)."""
    import epog_cli

    v = getattr(epog_cli, "__version__", None)
    return f"{v or _dist_version('epog')}+src.{source_digest()}"


def source_digest() -> str:
    """Return 12 hex digits of the sha256 over the package's .py, .yaml and prompt .txt files."""
    import hashlib

    import epog_cli

    root = Path(epog_cli.__file__).resolve().parent
    h = hashlib.sha256()
    files = sorted(p for ext in ("*.py", "*.yaml", "*.txt") for p in root.rglob(ext)
                   if "__pycache__" not in p.parts and "scenes" not in p.relative_to(root).parts)
    for f in files:
        h.update(f.relative_to(root).as_posix().encode())
        h.update(b"\0")
        h.update(f.read_bytes())
    return h.hexdigest()[:12]


def _dist_version(name: str) -> str:
    try:
        return importlib.metadata.version(name)
    except importlib.metadata.PackageNotFoundError:
        return "not installed"


def git_commit(cwd: str | Path | None = None, timeout_s: float = 5.0) -> str:
    """Return the git commit (``git rev-parse HEAD``) of the tree holding epog, or ``"unknown"``."""
    where = Path(cwd) if cwd is not None else Path(__file__).resolve().parents[2]
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=where, capture_output=True, text=True,
                             timeout=timeout_s, check=False)
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    sha = out.stdout.strip()
    return sha if out.returncode == 0 and len(sha) >= 7 else "unknown"


@functools.lru_cache(maxsize=1)
def provenance() -> dict[str, Any]:
    """Return ``{"versions": {package: version, ..., "python": ...}, "git_commit": sha|"unknown"}``."""
    versions = {name: _dist_version(name) for name in PROVENANCE_PACKAGES}
    versions["epog"] = code_version()
    versions["python"] = platform.python_version()
    return {"versions": versions, "git_commit": git_commit()}
