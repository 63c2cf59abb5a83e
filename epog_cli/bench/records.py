"""Per-episode records (DESIGN.md §9): the typed model, migration of older formats, validation,
atomic writing and provenance.

A record is one JSON file per episode. :class:`Record` declares every field it may hold, each with a
one-line docstring (``Record.model_fields[name].description``), statuses and reasons as
``Literal`` types, and refuses unknown keys, so a misspelt key never validates. The field names of
DESIGN.md §9 are kept (scripts read them). A record of an older format is migrated on read
(:data:`MIGRATIONS`); the file itself is never rewritten. Reading never trusts a file: a truncated,
corrupt or mismatched record reads as ``None`` so the sweep re-runs just that cell.

To add a field: declare it on :class:`Record` (or :class:`ExceptionRecord` for a per-exception
count) with a default and a docstring, then fill it where the record is built
(``bench/episode.build_record``). A field without a default is a new schema: bump ``RECORD_SCHEMA``
in :mod:`epog_cli.versions` and add a migration here.
"""

from __future__ import annotations

import functools
import importlib.metadata
import json
import math
import platform
import subprocess
from pathlib import Path
from typing import Any, Callable, Literal, Mapping

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from epog_cli.atomic import dumps_canonical, write_text_atomic
from epog_cli.versions import RECORD_SCHEMA, RecordSchema
from epog_cli.vocabulary import ExceptionType, FailureReason

SCHEMA = RECORD_SCHEMA

#: Packages whose versions every record carries.
PROVENANCE_PACKAGES = ("epog", "pybullet", "litellm", "networkx", "numpy")

#: The local planners a record names (``planner``: asked; ``repaired_by``: whose actions cleared it).
RepairPlanner = Literal["llm", "llm_checked", "search", "rules"]

#: What an LLM was asked (``llm_rejected.purpose``): a location (room, then receptacle), a repair,
#: or an LLM-only planner's next actions.
Purpose = Literal["room", "receptacle", "repair", "next_action"]

_MODEL = ConfigDict(extra="forbid", frozen=True, use_attribute_docstrings=True)


class ExceptionRecord(BaseModel):
    """One motion exception raised in an episode and what became of it."""

    model_config = _MODEL

    type: ExceptionType
    """Which of the four motion exceptions (paper Fig. 4)."""
    action: str
    """The action that raised it, e.g. ``Pick(Bread|4|7, CounterTop|4|0)``."""
    objects: list[str] = Field(default_factory=list)
    """The node ids involved (the obstacle, the closed container...)."""
    message: str = ""
    """The executor's sentence, e.g. "Picking v1 from v2 fails because v2 is closed"."""
    resolved: bool
    """Whether the action later ran (the exception was cleared)."""
    planner: RepairPlanner | None = None
    """The local planner that was asked to repair it (``None``: none was asked)."""
    repaired_by: RepairPlanner | None = None
    """The planner whose corrective actions cleared it (``None`` unless resolved by a repair)."""
    repair_failure: str | None = None
    """Why no repair was executed: the planner's classified failure (``no_action_list``,
    ``no_clearing_sequence``, ``no_room``...), ``None`` when it answered."""
    repair_note: str | None = None
    """The planner's unusable answer or the finding behind ``repair_failure`` (500 characters at most)."""
    asks: int = Field(0, ge=0)
    """How many times the local planner was asked about it (each counts against ``method.max_repairs``)."""
    attempts: int = Field(0, ge=0)
    """How many answers were executed in the true world (``method.repair=llm``: every usable answer)."""
    failed_attempts: int = Field(0, ge=0)
    """Of ``attempts``, those that did not clear it (an invalid action, or the same exception again)."""
    model_rejections: int = Field(0, ge=0)
    """Answers the robot's model world rejected before execution (``method.repair=llm_checked``)."""
    feedback: list[str] = Field(default_factory=list)
    """What became of each failed or rejected answer, as the next ask was told it."""
    during: int | None = Field(None, ge=0)
    """The index (in ``exceptions``) of the exception whose repair raised this one (``None``: the plan's)."""


class PredictionEntry(BaseModel):
    """One belief-estimation question (where is a goal category?) and the place used."""

    model_config = _MODEL

    category: str
    """The goal category asked about."""
    level: Literal["room", "receptacle"]
    """Whether a room or a receptacle in the chosen room was asked for."""
    answer: str | None
    """The grounded answer (a node id), ``None`` when the answer was unusable."""
    chosen: str
    """The place used: the answer, or the deterministic fallback."""
    raw: str = ""
    """The predictor's text (the model's answer, or the prior it read)."""
    failure: str | None = None
    """Why the answer was not used (``not_json``, ``unknown_option``...), ``None`` when it was."""
    excluded: list[str] = Field(default_factory=list)
    """The places ruled out before asking (visited and not holding it)."""


class RejectedAnswer(BaseModel):
    """A repair or next-action answer that could not be used, kept for diagnosis."""

    model_config = _MODEL

    purpose: Purpose
    """What the model was asked."""
    failure: str
    """Why the answer was refused (the parser's or the checker's class)."""
    raw: str
    """The answer's text (cut to a bounded length)."""


class PluginProvenance(BaseModel):
    """A plug-in the episode's config selected, and its identity."""

    model_config = _MODEL

    group: Literal["epog.methods", "epog.llm_backends", "epog.predictors"]
    """The entry-point group it was found in."""
    name: str
    """The name it was selected by (``method=NAME``, ``llm=NAME``, ``llm.predictor=NAME``)."""
    package: str
    """The installed distribution that declares it."""
    version: str
    """That distribution's version."""
    source: str
    """12 hex digits of the sha256 of its package's source files."""
    api: str
    """The plug-in API version it targets (``epog_api``)."""


class ComponentVersion(BaseModel):
    """The results version of one method or predictor (or a plug-in's identity instead)."""

    model_config = _MODEL

    name: str
    """The method or predictor name."""
    version: int | None = None
    """Its results version (``epog_cli.versions``); ``None`` for a plug-in or an unknown name."""
    plugin: dict[str, str] | None = None
    """A plug-in's identity (package, version, source digest, API) standing in for a version."""


class ResultsVersions(BaseModel):
    """The results versions the record's cell id hashed (docs/versions.md)."""

    model_config = _MODEL

    executor: int | None = None
    """The executor's results version."""
    record: str | None = None
    """The record schema the cell was run under."""
    method: ComponentVersion | None = None
    """The method's results version."""
    predictor: ComponentVersion | None = None
    """The location predictor's results version."""
    code_version: str | None = None
    """Records migrated from before results versions existed: the whole code version they were
    identified by (so they group as they did)."""

    def plain(self) -> dict[str, Any]:
        """Return the versions as a plain dict, unset entries left out (what fingerprints hash)."""
        return self.model_dump(mode="json", exclude_none=True)


def _finite(v: float, name: str) -> float:
    if not math.isfinite(v) or v < 0:
        raise ValueError(f"{name} must be a finite number >= 0, got {v!r}")
    return v


class Record(BaseModel):
    """One episode's record (DESIGN.md §9 field names)."""

    model_config = ConfigDict(extra="forbid", frozen=True, strict=False, use_attribute_docstrings=True)

    schema_: RecordSchema = Field(alias="schema")
    """The record format (``epog-record/N``); older formats are migrated on read."""
    cell_id: str = Field(min_length=8, pattern=r"^[0-9a-f]+$")
    """The cell's id: a hash of everything that makes its result (docs/versions.md)."""
    scene: str = Field(min_length=1)
    """The scene id (``epog scenes list``) or scene file path."""
    task: str = Field(min_length=1)
    """The task name (``breakfast``, ``bath``...)."""
    method: str = Field(min_length=1)
    """The method name (built-in or plug-in)."""
    llm: str = Field(min_length=1)
    """The llm label: ``backend`` or ``backend:model``."""
    seed: int
    """The episode's seed (injected obstacles, tie-breaks)."""
    success: bool
    """Whether the true world satisfied every goal relation at the end."""
    failure_reason: FailureReason | None
    """Why the episode failed (``epog_cli.vocabulary.FAILURE_REASONS``); ``None`` on success."""
    missing_categories: list[str] = Field(default_factory=list)
    """Task categories with no usable instance (empty unless ``failure_reason`` is ``object_not_found``)."""
    explored_nodes: int = Field(ge=0)
    """EN: distinct nodes the robot observed."""
    travel_distance_m: float
    """TD: metres walked."""
    actions: list[str]
    """The actions executed successfully, in order (``Pick(Apple|2|3, CounterTop|2|0)``)."""
    exceptions: list[ExceptionRecord]
    """Every motion exception raised, in order."""
    replans: int = Field(ge=0)
    """Global replans."""
    llm_calls: int = Field(ge=0)
    """Model calls answered (cached ones included)."""
    llm_calls_cached: int = Field(0, ge=0)
    """Of ``llm_calls``, those the response cache served."""
    tokens_in: int = Field(ge=0)
    """Prompt tokens of the answered calls."""
    tokens_out: int = Field(ge=0)
    """Completion tokens of the answered calls."""
    cost_usd: float
    """The calls' cost as billed when first made (cached calls count their original cost)."""
    cost_usd_billed: float = 0.0
    """The cost of the calls the cache did not serve (what this run paid)."""
    planner_time_s: float
    """Seconds the method spent planning (outside the environment)."""
    wall_time_s: float
    """Seconds the whole episode took."""
    config: dict[str, Any]
    """The composed config that makes results (run-time, transport and secret keys removed)."""
    results_versions: ResultsVersions = Field(default_factory=ResultsVersions)
    """The results versions the cell id hashed."""
    versions: dict[str, str]
    """Provenance: package versions (``epog`` with its source digest, ``+src.<12 hex>``) and python."""
    git_commit: str
    """Provenance: the commit of the tree epog ran from, or ``unknown``."""
    plugins: list[PluginProvenance] = Field(default_factory=list)
    """The plug-ins the config selected, with their identities."""
    path: list[tuple[float, float]] = Field(default_factory=list)
    """The robot's path as [x, y] points in metres (for figures)."""
    predictions: list[PredictionEntry] = Field(default_factory=list)
    """Every belief-estimation question and the place used."""
    invalid_actions: list[str] = Field(default_factory=list)
    """Actions the executor refused as invalid, each with its sentence (``action: why``)."""
    injected: list[ExceptionType] = Field(default_factory=list)
    """The exception types of the obstacles injected into the world."""
    llm_failures: list[str] = Field(default_factory=list)
    """Every unusable model answer as ``purpose:failure`` (``room:not_json``...)."""
    llm_rejected: list[RejectedAnswer] = Field(default_factory=list)
    """The raw text of refused repair and next-action answers (capped)."""
    error: str | None = None
    """For ``llm_error``/``timeout``/``interrupted``: the message (not a result; re-run on resume)."""

    @field_validator("travel_distance_m", "cost_usd", "cost_usd_billed", "planner_time_s", "wall_time_s")
    @classmethod
    def _nonnegative(cls, v: float, info: Any) -> float:
        return _finite(v, info.field_name)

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


# ------------------------------------------------------------------------------- migrations
_V1_EXCEPTION_KEYS = frozenset(ExceptionRecord.model_fields)


def _from_1(data: dict[str, Any]) -> dict[str, Any]:
    """Return an ``epog-record/1`` record in the ``epog-record/2`` format: the keys /1 allowed but
    did not declare are kept when /2 declares them and dropped otherwise; exception entries keep
    their declared keys; a record without results versions is identified by its code version."""
    out = {k: v for k, v in data.items() if k in Record.model_fields or k == "schema"}
    out["schema"] = "epog-record/2"
    out.setdefault("cost_usd_billed", data.get("cost_usd", 0.0))
    out["exceptions"] = [{k: v for k, v in e.items() if k in _V1_EXCEPTION_KEYS} if isinstance(e, Mapping) else e
                         for e in data.get("exceptions") or []]
    if not data.get("results_versions"):
        out["results_versions"] = {"code_version": str((data.get("versions") or {}).get("epog", "unknown"))}
    return out


#: Older schema → the function that returns the record in the next schema (applied in turn).
MIGRATIONS: dict[str, Callable[[dict[str, Any]], dict[str, Any]]] = {"epog-record/1": _from_1}


def migrate(data: Mapping[str, Any]) -> dict[str, Any]:
    """Return ``data`` in the current schema (:data:`MIGRATIONS` applied in turn; a record of the
    current or an unknown schema is returned as it is, for validation to judge)."""
    out = dict(data)
    seen = set()
    while out.get("schema") in MIGRATIONS and out.get("schema") not in seen:
        seen.add(out["schema"])
        out = MIGRATIONS[out["schema"]](out)
    return out


class RecordError(ValueError):
    """A record that does not validate; ``str()`` names the fields that are wrong."""


def validate_record(data: Mapping[str, Any], expected_id: str | None = None) -> Record:
    """Return ``data`` (migrated from an older schema first) as a validated :class:`Record`;
    raise :class:`RecordError` naming the problem.

    ``expected_id``, when given, must equal the record's ``cell_id`` (a record stored under the
    wrong cell is a mismatch, not a result).
    """
    if not isinstance(data, Mapping):
        raise RecordError(f"a record is a JSON object, got {type(data).__name__}")
    try:
        rec = Record.model_validate(migrate(data))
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


def write_record(path: str | Path, record: Record | Mapping[str, Any], within: str | Path | None = None) -> Path:
    """Validate ``record`` and write it atomically to ``path``; return the path. No link below
    ``within`` (the results folder) is followed (:mod:`epog_cli.atomic`).

    Nothing is written when the record does not validate (:class:`RecordError`).
    """
    return write_text_atomic(path, dumps_record(record), within=within)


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
