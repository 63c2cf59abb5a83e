"""Sweep cells: one (scene, task, method, llm, seed) episode, its content-addressed id, and the
expansion of an ablation spec (``conf/ablation/*.yaml``) into cells.

A cell id is the short sha256 of the canonical JSON of everything that changes the episode's
result: the scene id and the scene file's digest, task, method, llm, seed, the cell's composed
config (method, task, llm and executor groups; run-time keys such as ``workers`` and secrets
removed) and the *results versions* of its method, predictor, the executor and the record schema
(:mod:`epog_cli.versions`; a plug-in's package version and source digest are in the config). The
source digest is not part of it (it stays in each record as provenance), so editing a comment keeps
every id. Two cells with the same id give the same record.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping, Sequence

from epog_cli import versions
from epog_cli.errors import UserError
from epog_cli.llm.settings import predictor_name

ID_LENGTH = 16

#: Top-level config keys that say how or where to run, never what the result is.
RUNTIME_KEYS = frozenset({"ablation", "launcher", "workers", "dask_address", "out", "hydra", "progress",
                          "slurm", "submitit"})

#: Config keys that vary from cell to cell of one sweep (left out of the sweep's fingerprint).
PER_CELL_KEYS = frozenset({"scene", "task", "seed", "method"})

#: Executor settings an ablation's variants vary (``ablation=stress``): per-cell too; a report
#: shows them as rows of their own (``bench.report``), never mixed into one cell.
VARIANT_KEYS = frozenset({"exceptions_per_episode", "compound"})

#: Transport settings: how a model is reached, never what it answers (DESIGN.md §10). They stay
#: in a record's config but not in a cell's identity or a sweep's fingerprint, so raising a
#: timeout or moving the cache resumes the same sweep.
TRANSPORT_KEYS = {"llm": frozenset({"cache", "cache_path", "timeout_s", "episode_timeout_s", "max_retries",
                                    "backoff_s", "breaker_after", "api_key_env"})}

_SECRET_NAMES = frozenset({"api_key", "apikey", "token", "access_token", "secret", "password", "passwd",
                           "credentials", "authorization", "auth", "bearer"})
_SECRET_SUFFIXES = ("_api_key", "_apikey", "_token", "_secret", "_password", "_credentials")


@dataclass(frozen=True)
class Cell:
    """One episode of a sweep.

    ``overrides`` are the Hydra overrides that select this cell on top of the sweep's base
    overrides; ``settings_json`` is the cell's composed config as canonical JSON (run-time keys and
    secrets stripped), so a cell is self-contained, hashable and picklable.
    """

    scene: str
    task: str
    method: str
    llm: str = "offline"
    seed: int = 0
    scene_file: str | None = None
    scene_sha256: str | None = None
    overrides: tuple[str, ...] = ()
    settings_json: str = "{}"
    executor: tuple[tuple[str, Any], ...] = ()  # the ablation variant's executor settings (none: the sweep's)

    def settings(self) -> dict[str, Any]:
        """Return the cell's composed config as a plain dict."""
        return json.loads(self.settings_json)

    def with_settings(self, settings: Mapping[str, Any]) -> "Cell":
        """Return a copy of the cell carrying ``settings`` (stripped of run-time keys and secrets)."""
        return replace(self, settings_json=canonical_json(strip_config(settings)))


@dataclass(frozen=True)
class AblationSpec:
    """An ablation (``conf/ablation/NAME.yaml``): methods × scenes of a set (× tasks) × seeds.

    ``tasks=None`` runs each scene with the task its manifest assigns; ``scenes=None`` takes every
    scene of ``scene_set``. ``variants`` (``None``: one) are sets of executor settings each cell also
    runs with (``ablation=stress``: exceptions per episode × compound), as sorted (key, value) pairs.
    """

    name: str
    methods: tuple[str, ...]
    scene_set: str
    tasks: tuple[str, ...] | None = None
    seeds: tuple[int, ...] = (0,)
    scenes: tuple[str, ...] | None = None
    variants: tuple[tuple[tuple[str, Any], ...], ...] | None = None

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any], where: str = "ablation") -> "AblationSpec":
        """Return the spec described by a mapping (the composed ``ablation`` group); UserError if malformed."""
        if not isinstance(data, Mapping):
            raise UserError(where, "is not a mapping", "see conf/ablation/paper.yaml")
        unknown = set(data) - {"name", "methods", "scene_set", "tasks", "seeds", "scenes", "variants"}
        if unknown:
            raise UserError(f"{where}.{sorted(unknown)[0]}", "is not an ablation key",
                            "keys are name, methods, scene_set, tasks, seeds, scenes, variants")
        return cls(name=_word(data.get("name"), f"{where}.name"),
                   methods=_words(data.get("methods"), f"{where}.methods"),
                   scene_set=_word(data.get("scene_set"), f"{where}.scene_set"),
                   tasks=_words(data["tasks"], f"{where}.tasks") if data.get("tasks") is not None else None,
                   seeds=_ints(data.get("seeds", [0]), f"{where}.seeds"),
                   scenes=_words(data["scenes"], f"{where}.scenes") if data.get("scenes") is not None else None,
                   variants=_variants(data["variants"], f"{where}.variants")
                   if data.get("variants") is not None else None)


def _variants(v: Any, where: str) -> tuple[tuple[tuple[str, Any], ...], ...]:
    """Return the ablation's executor variants as sorted (key, value) pairs, each checked by the
    executor's own schema (UserError naming the variant and the key)."""
    from epog_cli.executor.config import ExecutorConfig

    if isinstance(v, (str, bytes)) or not isinstance(v, Sequence) or not v:
        raise UserError(where, f"must be a non-empty list of executor settings, got {v!r}",
                        f"e.g. {where}=[{{exceptions_per_episode:0}},{{exceptions_per_episode:2}}]")
    out = []
    for i, item in enumerate(v):
        if not isinstance(item, Mapping):
            raise UserError(f"{where}[{i}]", f"must map executor settings to values, got {item!r}")
        ExecutorConfig.from_mapping(dict(item), f"{where}[{i}]")
        out.append(tuple(sorted((str(k), item[k]) for k in item)))
    if len(set(out)) != len(out):
        raise UserError(where, "lists a variant twice")
    return tuple(out)


def _override_value(v: Any) -> str:
    """Return ``v`` as a Hydra override value (``true``/``false``, numbers, plain strings)."""
    return ("true" if v else "false") if isinstance(v, bool) else str(v)


def _word(v: Any, where: str) -> str:
    if not isinstance(v, str) or not v.strip():
        raise UserError(where, f"must be a non-empty string, got {v!r}")
    return v


def _words(v: Any, where: str) -> tuple[str, ...]:
    if isinstance(v, str) or not isinstance(v, Sequence) or not v:
        raise UserError(where, f"must be a non-empty list of names, got {v!r}", f"e.g. {where}=[epog,oracle]")
    out = tuple(_word(x, where) for x in v)
    if len(set(out)) != len(out):
        raise UserError(where, f"lists a name twice: {list(out)}")
    return out


def _ints(v: Any, where: str) -> tuple[int, ...]:
    if isinstance(v, (str, bytes)) or not isinstance(v, Sequence) or not v:
        raise UserError(where, f"must be a non-empty list of integers, got {v!r}", f"e.g. {where}=[0,1,2]")
    if not all(isinstance(x, int) and not isinstance(x, bool) for x in v):
        raise UserError(where, f"must hold integers only, got {list(v)!r}")
    if len(set(v)) != len(v):
        raise UserError(where, f"lists a seed twice: {list(v)}")
    return tuple(v)


def canonical_json(obj: Any) -> str:
    """Return ``obj`` as compact canonical JSON (sorted keys, no whitespace, ASCII)."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), ensure_ascii=True, allow_nan=False)


def _is_secret(key: str) -> bool:
    k = key.lower()
    return k in _SECRET_NAMES or k.endswith(_SECRET_SUFFIXES)


def _strip_secrets(obj: Any) -> Any:
    if isinstance(obj, Mapping):
        return {str(k): _strip_secrets(v) for k, v in obj.items() if not _is_secret(str(k))}
    if isinstance(obj, (list, tuple)):
        return [_strip_secrets(v) for v in obj]
    return obj


def strip_config(config: Mapping[str, Any]) -> dict[str, Any]:
    """Return ``config`` without run-time keys (workers, launcher, out, ablation...) and secrets,
    a local model named by its file's content rather than its path (see :func:`_model_by_content`)."""
    return _model_by_content(_strip_secrets({k: v for k, v in config.items() if k not in RUNTIME_KEYS}))


def _model_by_content(config: dict[str, Any]) -> dict[str, Any]:
    """Return ``config`` with ``llm.model_path`` replaced by the file's sha256 (``llm.model_sha256``),
    so a moved copy of a model file keeps its cells and a changed file never resumes as valid."""
    llm = config.get("llm")
    if not isinstance(llm, Mapping) or "model_path" not in llm:
        return config
    from epog_cli.llm.local import model_sha256  # noqa: PLC0415 - only for llm groups with a model file

    rest = {k: v for k, v in llm.items() if k != "model_path"}
    if str(llm.get("backend")) in ("local", "replay") and (llm.get("model_path") or llm.get("backend") == "local"):
        rest["model_sha256"] = model_sha256(llm.get("model_path"))
    return {**config, "llm": rest}


def identity_config(config: Mapping[str, Any]) -> dict[str, Any]:
    """Return ``config`` (already stripped) without the transport settings (:data:`TRANSPORT_KEYS`)."""
    out = dict(config)
    for group, keys in TRANSPORT_KEYS.items():
        if isinstance(out.get(group), Mapping):
            out[group] = {k: v for k, v in out[group].items() if k not in keys}
    return out


def short_hash(obj: Any, length: int = ID_LENGTH) -> str:
    """Return the first ``length`` hex digits of the sha256 of ``obj``'s canonical JSON."""
    return hashlib.sha256(canonical_json(obj).encode("ascii")).hexdigest()[:length]


def file_sha256(path: str | Path) -> str:
    """Return the sha256 hex digest of the file at ``path``."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 16), b""):
            h.update(chunk)
    return h.hexdigest()


def scene_digest(cell: Cell) -> str | None:
    """Return the sha256 of the cell's scene file (from the cell, else read from ``scene_file``)."""
    if cell.scene_sha256:
        return cell.scene_sha256
    if cell.scene_file and Path(cell.scene_file).is_file():
        return file_sha256(cell.scene_file)
    return None


def _versioned(name: str, table: Mapping[str, int], plugin: Any) -> dict[str, Any]:
    """Return ``{"name", "version"}`` of a built-in, ``{"name", "plugin"}`` of a plug-in (its
    identity: package, version, source digest), ``{"name", "version": None}`` of an unknown name."""
    if plugin:
        return {"name": name, "plugin": dict(plugin)}
    return {"name": name, "version": table.get(name)}


def results_versions(config: Mapping[str, Any]) -> dict[str, Any]:
    """Return the results versions a cell of composed config ``config`` (plain, stripped or not)
    depends on: ``executor``, ``record`` (the schema), ``method`` and ``predictor`` (each its name
    and version, or a plug-in's identity)."""
    method, llm = dict(config.get("method", {})), dict(config.get("llm", {}))  # {}: a sweep of no cells
    predictor = predictor_name(method.get("predictor"), llm.get("predictor"), str(llm.get("backend", "offline")))
    return {"executor": versions.EXECUTOR_VERSION, "record": versions.RECORD_SCHEMA,
            "method": _versioned(str(method.get("name")), versions.METHOD_VERSIONS, method.get("plugin")),
            "predictor": _versioned(predictor, versions.PREDICTOR_VERSIONS,
                                    llm.get("predictor_plugin") if llm.get("predictor") == predictor else None)}


#: The results versions every cell of a sweep shares (the others are per method).
SWEEP_VERSIONS = ("executor", "record", "code_version")


def cell_key(cell: Cell, code_config: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Return the mapping a cell id hashes (see the module docstring)."""
    config = identity_config(strip_config(code_config) if code_config is not None else cell.settings())
    return {"scene": cell.scene, "scene_sha256": scene_digest(cell), "task": cell.task,
            "method": cell.method, "llm": cell.llm, "seed": cell.seed, "config": config,
            "results": results_versions(config)}


def cell_id(cell: Cell, code_config: Mapping[str, Any] | None = None) -> str:
    """Return the cell's id: 16 hex digits of the sha256 of :func:`cell_key`.

    ``code_config`` is the cell's composed config (default: the settings the cell carries).
    """
    return short_hash(cell_key(cell, code_config))


def fingerprint(config: Mapping[str, Any], results: Mapping[str, Any] | None = None) -> str:
    """Return the compatibility fingerprint of a sweep: the results versions its cells share
    (``results``: a record's ``results_versions``; default: this code's for ``config``; see
    :data:`SWEEP_VERSIONS`) and the config without per-cell keys (scene, task, seed, method, the
    executor settings an ablation varies: :data:`VARIANT_KEYS`) and run-time keys. Records with
    different fingerprints must not be mixed in one table."""
    results = results_versions(config) if results is None else results
    base = {k: v for k, v in identity_config(strip_config(config)).items() if k not in PER_CELL_KEYS}
    if isinstance(base.get("executor"), Mapping):
        base["executor"] = {k: v for k, v in base["executor"].items() if k not in VARIANT_KEYS}
    return short_hash({"results": {k: results[k] for k in SWEEP_VERSIONS if k in results}, "config": base})


def method_fingerprint(config: Mapping[str, Any], results: Mapping[str, Any] | None = None) -> str:
    """Return the short hash of a cell config's ``method`` group and the results versions of its
    method and predictor (one per method per sweep; ``results`` as in :func:`fingerprint`)."""
    results = results_versions(config) if results is None else results
    return short_hash({"method": strip_config(config).get("method"),
                       "results": {k: results.get(k) for k in ("method", "predictor")}})


def llm_label(llm_config: Mapping[str, Any]) -> str:
    """Return the llm label a record carries: ``backend`` or ``backend:model`` (of a composed
    ``llm`` group)."""
    backend = str(llm_config["backend"])
    model = llm_config.get("model")
    if backend == "local" or (backend == "replay" and llm_config.get("model_path")):
        from epog_cli.llm.local import model_label  # noqa: PLC0415

        model = model_label(llm_config.get("model_path"))
    return f"{backend}:{model}" if model else backend


def catalog_scenes(scene_set: str) -> list[dict[str, Any]]:
    """Return the scene catalogue entries of ``scene_set`` (``epog_cli.scene.catalog.scene_rows``:
    id, task and file; the files themselves are checked by the sweep's caller)."""
    from epog_cli.scene.catalog import scene_rows

    return scene_rows(scene_set)


def _scene_tasks(entry: Mapping[str, Any], tasks: tuple[str, ...] | None) -> list[str]:
    """Return the tasks to run on one catalogue scene (see :func:`expand`)."""
    own = entry.get("task")
    if tasks is None:
        return [own] if own else []
    if own:
        return [own] if own in tasks else []
    return list(tasks)


def expand(spec: AblationSpec, llm: str = "offline",
           catalog: Callable[[str], Iterable[Mapping[str, Any]]] | None = None) -> list[Cell]:
    """Return the spec's cells, ordered by (scene, task, method in spec order, seed). The scene
    files are hashed, not read as scenes (``scene.catalog.check_scene_files`` checks them).

    A scene with a manifest task runs that task (only if it is in ``spec.tasks`` when tasks are
    given); a scene with no task runs every task of ``spec.tasks``. UserError if nothing is left or
    a requested scene id is not in the set.
    """
    entries = list((catalog or catalog_scenes)(spec.scene_set))
    if spec.scenes is not None:
        known = {e["id"] for e in entries}
        missing = [s for s in spec.scenes if s not in known]
        if missing:
            raise UserError(f"ablation.scenes={missing[0]}", f"is not a scene of set {spec.scene_set!r}",
                            "see `epog scenes list --set " + spec.scene_set + "`")
        entries = [e for e in entries if e["id"] in spec.scenes]
    cells = []
    for e in sorted(entries, key=lambda e: str(e["id"])):
        file = str(e["file"]) if e.get("file") else None
        digest = file_sha256(file) if file and Path(file).is_file() else None
        for task in _scene_tasks(e, spec.tasks):
            for method in spec.methods:
                for variant in spec.variants or ((),):
                    for seed in spec.seeds:
                        cells.append(Cell(scene=str(e["id"]), task=task, method=method, llm=llm, seed=seed,
                                          scene_file=file, scene_sha256=digest, executor=variant,
                                          overrides=(f"scene.id={e['id']}", f"task={task}", f"method={method}",
                                                     f"seed={seed}",
                                                     *(f"executor.{k}={_override_value(v)}" for k, v in variant))))
    if not cells:
        raise UserError(f"ablation={spec.name}", f"selects no cells from scene set {spec.scene_set!r}",
                        "check ablation.tasks / ablation.scenes against `epog scenes list`")
    return cells


def cell_from_config(config: Mapping[str, Any]) -> Cell:
    """Return the cell a composed run config describes (``scene.id``, ``task.name``,
    ``method.name``, ``llm``, ``seed``), carrying the config as its settings.

    ``epog run`` with the overrides of an ablation cell gets that cell's id, so its record is
    interchangeable with the sweep's. UserError for an unknown scene (from the catalogue).
    """
    from epog_cli.scene.catalog import resolve_scene

    try:
        scene, task, method = str(config["scene"]["id"]), str(config["task"]["name"]), str(config["method"]["name"])
    except (KeyError, TypeError):
        raise UserError("config", "needs scene.id, task.name and method.name", "compose it with load_config") from None
    file = resolve_scene(scene)
    return Cell(scene=scene, task=task, method=method, llm=llm_label(config["llm"]), seed=int(config["seed"]),
                scene_file=str(file), scene_sha256=file_sha256(file)).with_settings(config)
