"""Configuration: Hydra config groups (``conf/``) with dataclass schemas, composed in one place.

``load_config(name, overrides)`` is used by the CLI and by the tests alike. It turns Hydra's own
errors (an unknown group option, a bad override, a wrong type) into one-line
:class:`~epog_cli.errors.UserError` messages. Configs never read the command line themselves.

Groups: ``scene/`` ``task/`` ``method/`` ``llm/`` ``executor/`` ``ablation/``; top-level configs
``run.yaml`` (one episode) and ``ablate.yaml`` (a sweep).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Optional

from epog_cli.errors import UserError
from epog_cli.executor.config import ExecutorConfig
from epog_cli.vocabulary import PAPER_METHODS, ROOM_TYPES

CONF_DIR = Path(__file__).resolve().parent / "conf"
RUN_CONFIG = "run"
ABLATE_CONFIG = "ablate"


# ---------------------------------------------------------------------------------- schemas
@dataclass
class SceneConf:
    """Which scene: an id as ``epog scenes list`` prints it, or a path to a scene file."""

    id: str = "paper/breakfast_00"


@dataclass
class GoalConf:
    child: str = "???"
    relation: str = "on"
    parent: str = "???"


@dataclass
class TaskConf:
    name: str = "???"
    title: str = "???"
    goals: list[GoalConf] = field(default_factory=list)
    rooms: list[str] = field(default_factory=lambda: list(ROOM_TYPES))
    placement: dict[str, str] = field(default_factory=dict)
    scene_count: int = 10


@dataclass
class MethodConf:
    """A planning method and its knobs (not every method reads every knob). These are the
    production defaults; ``conf/method/<name>.yaml`` sets only what a method changes."""

    name: str = "epog"
    search: str = "exact"              # exact | dfs (the paper's Algorithm 2) | brute (tests)
    max_expansions: Optional[int] = None  # dfs expansion cap
    close_after: bool = False          # Close(c) after taking things out of c
    repair_depth: int = 3              # local planner recursion limit
    max_steps: int = 300               # executor steps per episode
    max_repairs: int = 20              # local-planner calls per episode
    max_replans: int = 60              # global replans per episode
    max_invalid: int = 3               # invalid actions tolerated per episode (the next one ends it)
    max_failed_attempts: int = 20      # LLM-only planners: failed actions allowed
    predictor: Optional[str] = None    # fix the location predictor: offline | uninformed (None: the llm's)
    repair: str = "auto"               # local planner: llm | search | rules | auto (llm with a model, else search)
    repair_asks: int = 3               # repair=llm: asks per exception, each answer checked in a saved world state
    params: dict[str, Any] = field(default_factory=dict)  # a plug-in method's own knobs
    plugin: Optional[dict[str, str]] = None  # filled in: a plug-in method's identity (docs/plugins.md)


@dataclass
class LLMConf:
    """Which model answers the three decision points (DESIGN.md §11). Keys come from the
    environment only: ``api_key_env`` names the variable, never the key."""

    backend: str = "offline"           # offline | uninformed | local | litellm | replay
    model: Optional[str] = None        # litellm provider string, e.g. openai/gpt-4o-mini
    api_base: Optional[str] = None
    api_key_env: Optional[str] = None
    temperature: float = 0.0
    max_tokens: int = 512
    timeout_s: float = 60.0            # each attempt of a call
    episode_timeout_s: float = 1800.0  # all calls of one episode (0: unbounded); past it: `timeout`
    max_retries: int = 3               # after the first attempt; 429/5xx/timeouts only
    breaker_after: int = 3             # a sweep stops after this many cells in a row got no answer (0: never)
    cache: Optional[str] = "${out}/llm-cache.sqlite"  # beside the records, wherever --out puts them
    model_path: Optional[str] = None   # llm=local: any instruct GGUF file (None: the shipped SmolLM2)
    n_ctx: int = 8192                  # llm=local: context size in tokens
    # llm=local: CPU threads. One by default: llama.cpp's spinning worker threads slow down by an
    # order of magnitude when the cores are shared (measured: 0.9 s vs 13 s per SmolLM2 answer).
    n_threads: int = 1
    predictor: Optional[str] = None    # belief predictor: priors | llm | a plug-in (None: the backend's own)
    plugin: Optional[dict[str, str]] = None  # filled in: a plug-in backend's identity
    predictor_plugin: Optional[dict[str, str]] = None  # filled in: a plug-in predictor's identity


@dataclass
class RunConf:
    scene: SceneConf = field(default_factory=SceneConf)
    task: TaskConf = field(default_factory=TaskConf)
    method: MethodConf = field(default_factory=MethodConf)
    llm: LLMConf = field(default_factory=LLMConf)
    executor: ExecutorConfig = field(default_factory=ExecutorConfig)
    seed: int = 0
    out: str = "results/runs"


@dataclass
class AblationConf:
    name: str = "paper"
    methods: list[str] = field(default_factory=lambda: list(PAPER_METHODS))
    scene_set: str = "paper"
    tasks: Optional[list[str]] = None  # None: each scene's task from its set's manifest
    scenes: Optional[list[str]] = None  # None: every scene of the set
    seeds: list[int] = field(default_factory=lambda: [0])


@dataclass
class AblateConf(RunConf):
    ablation: AblationConf = field(default_factory=AblationConf)
    launcher: str = "local"            # local | dask | slurm
    workers: int = 1
    dask_address: Optional[str] = None
    slurm: dict[str, Any] = field(default_factory=lambda: {"partition": None, "timeout_min": 60})
    out: str = "results/ablate/${ablation.name}-${llm.backend}"


_SCHEMAS = {f"{RUN_CONFIG}_schema": RunConf, f"{ABLATE_CONFIG}_schema": AblateConf}
_registered: set[str] = set()


def _register_schemas(name: str) -> None:
    """Put the schema of top-level config ``name`` (``run`` or ``ablate``; what its defaults list
    names first) into Hydra's ConfigStore, once per process (each costs ~20 ms to build)."""
    schema = f"{name}_schema"
    if schema in _registered or schema not in _SCHEMAS:
        return
    from hydra.core.config_store import ConfigStore

    ConfigStore.instance().store(name=schema, node=_overridable(_SCHEMAS[schema]))
    _registered.add(schema)


def _overridable(schema: type) -> Any:
    """Return ``schema`` as an OmegaConf node that overrides may change.

    OmegaConf marks the nodes of frozen dataclasses (``ExecutorConfig``) read-only; composing
    writes into them, so the flag is lifted on the schema node while the dataclass stays frozen.
    """
    from omegaconf import DictConfig, OmegaConf

    node = OmegaConf.structured(schema)

    def lift(n: Any) -> None:
        if isinstance(n, DictConfig):
            OmegaConf.set_readonly(n, None)
            for k in n.keys():
                lift(n._get_node(k))

    lift(node)
    return node


def load_config(name: str = RUN_CONFIG, overrides: list[str] | tuple[str, ...] = ()) -> Any:
    """Return the composed, schema-checked config ``name`` with ``overrides`` applied (a DictConfig).

    Raises UserError for an unknown group option, a malformed override or a type mismatch.
    """
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra
    from hydra.errors import HydraException
    from omegaconf.errors import OmegaConfBaseException

    _register_schemas(name)
    overrides = list(overrides)
    for o in overrides:
        _check_group_choice(o)
        _store_plugin_option(o)
    GlobalHydra.instance().clear()
    try:
        with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3", job_name="epog"):
            cfg = compose(config_name=name, overrides=overrides)
    except (HydraException, OmegaConfBaseException, ValueError) as e:
        raise UserError("override", _one_line(e), _fix_for(e, overrides)) from None
    finally:
        GlobalHydra.instance().clear()
    from epog_cli.config_ranges import check_ranges

    check_ranges(cfg, _SCHEMAS.get(f"{name}_schema", RunConf))  # every number finite and in range
    _stamp_plugins(cfg)
    return cfg


GROUPS = ("scene", "task", "method", "llm", "executor", "ablation")


def _check_group_choice(override: str) -> None:
    """Raise UserError with "did you mean" when ``group=option`` names no option of the group."""
    import difflib

    key, eq, value = override.partition("=")
    key = key.lstrip("+~")
    if not eq or key not in GROUPS or key == "scene":
        return
    options = group_options(key)
    if value not in options:
        close = difflib.get_close_matches(value, options, n=1)
        hint = f"did you mean {key}={close[0]}? " if close else ""
        raise UserError(override, f"unknown {key} {value!r}", f"{hint}choose one of: {', '.join(options)}")


def _one_line(e: BaseException) -> str:
    parts = [str(e)]
    if e.__cause__ is not None and str(e.__cause__) not in parts[0]:
        parts.append(str(e.__cause__))
    text = " ".join(" ".join(parts).split())
    return text[:400]


def _fix_for(e: BaseException, overrides: list[str]) -> str:
    text = str(e)
    if "Could not find" in text or "MissingConfig" in type(e).__name__:
        return "see `epog run --help` for the groups and `ls conf/<group>` for their options"
    return f"check the overrides {overrides!r}; syntax is key=value, e.g. scene.id=paper/breakfast_00"


def to_container(cfg: Any) -> dict:
    """Return the composed config as plain, resolved Python containers."""
    from omegaconf import OmegaConf

    return OmegaConf.to_container(cfg, resolve=True)  # type: ignore[return-value]


def group_options(group: str) -> list[str]:
    """Return the option names of a config group (file stems under ``conf/<group>/``, plus the
    installed plug-ins for ``method`` and ``llm``)."""
    return sorted({p.stem for p in (CONF_DIR / group).glob("*.yaml")} | set(_plugin_names(group)))


# ---------------------------------------------------------------------------------- plug-ins
_PLUGIN_GROUPS = {"method": ("epog.methods", "name"), "llm": ("epog.llm_backends", "backend")}
_FILLED_IN = {"name", "backend", "plugin", "predictor_plugin"}


def plugin_config_keys(group: str) -> frozenset[str]:
    """Return the keys a plug-in's ``config`` defaults may set in ``group`` (method or llm)."""
    schema = MethodConf if group == "method" else LLMConf
    return frozenset(schema.__dataclass_fields__) - _FILLED_IN


def _plugin_names(group: str) -> list[str]:
    if group not in _PLUGIN_GROUPS:
        return []
    from epog_cli.plugins import registry_for

    return list(registry_for(_PLUGIN_GROUPS[group][0]).plugins())


def _store_plugin_option(override: str) -> None:
    """Offer ``method=NAME`` / ``llm=NAME`` of a plug-in as a group option (its ``config`` defaults)."""
    key, eq, value = override.partition("=")
    if not eq or key.lstrip("+~") not in _PLUGIN_GROUPS:
        return
    from hydra.core.config_store import ConfigStore

    from epog_cli.plugins import plugin_of, registry_for

    group, name_key = _PLUGIN_GROUPS[key.lstrip("+~")]
    if plugin_of(group, value) is None:
        return
    defaults = dict(getattr(registry_for(group).get(value), "config", None) or {})
    ConfigStore.instance().store(group=key.lstrip("+~"), name=value, node={**defaults, name_key: value})


def _stamp_plugins(cfg: Any) -> None:
    """Write the identity of every plug-in the config selects into it (method.plugin,
    llm.plugin, llm.predictor_plugin; a DictConfig or plain dicts holding ``method`` and ``llm``);
    UserError for an unknown ``llm.predictor``."""
    from epog_cli.plugins import PREDICTORS, identity, selected

    for section in ("method", "llm"):
        for key in ("plugin", "predictor_plugin"):
            if key in cfg[section]:
                cfg[section][key] = None
    predictor = cfg["llm"].get("predictor")
    if predictor is not None and predictor not in PREDICTORS:
        PREDICTORS.get(str(predictor))  # raises the "unknown predictor" UserError
    if predictor == "llm" and cfg["llm"].get("backend") == "offline":
        raise UserError("llm.predictor=llm", "needs a generative model, and llm=offline has none",
                        "use llm=local or llm=litellm llm.model=PROVIDER/MODEL, or llm.predictor=priors")
    for section, key, info in selected(cfg):
        cfg[section][key] = identity(info)
