"""Configuration: Hydra config groups (``conf/``) with dataclass schemas, composed in one place.

``load_config(name, overrides)`` is used by the CLI and by the tests alike. It turns Hydra's own
errors (an unknown group option, a bad override, a wrong type) into one-line
:class:`~epog_cli.errors.UserError` messages. Configs never read the command line themselves.

Groups: ``scene/`` ``task/`` ``method/`` ``llm/`` ``executor/`` ``metrics/`` ``ablation/``; top-level configs
``run.yaml`` (one episode) and ``ablate.yaml`` (a sweep).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum
from pathlib import Path
from typing import Any, Mapping, Optional

from epog_cli.errors import UserError
from epog_cli.executor.config import ExecutorConfig
from epog_cli.llm.config import LLMConf
from epog_cli.methods.config import MethodConf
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
class MetricsConf:
    """How an episode's record measures what the robot did (docs/protocol-variants.md). Part of a
    cell's identity: it changes the numbers."""

    explored: str = "observed"         # EN: observed (nodes seen) | room (every node of each room stood in)


@dataclass
class RunConf:
    scene: SceneConf = field(default_factory=SceneConf)
    task: TaskConf = field(default_factory=TaskConf)
    method: MethodConf = field(default_factory=MethodConf)
    llm: LLMConf = field(default_factory=LLMConf)
    executor: ExecutorConfig = field(default_factory=ExecutorConfig)
    metrics: MetricsConf = field(default_factory=MetricsConf)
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
    # None: one executor; else each entry a set of executor settings every (scene, task, method, seed)
    # also runs with, e.g. [{exceptions_per_episode: 0}, {exceptions_per_episode: 2, compound: true}]
    variants: Optional[list[dict[str, Any]]] = None


class Launcher(str, Enum):
    """``launcher``: where a sweep's cells run (``bench.launchers.LAUNCHERS``)."""

    local = "local"  # this machine: serial, or a process pool with workers=N
    dask = "dask"    # a distributed cluster (local, or dask_address)
    slurm = "slurm"  # submitit jobs


@dataclass
class AblateConf(RunConf):
    ablation: AblationConf = field(default_factory=AblationConf)
    launcher: Launcher = Launcher.local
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


GROUPS = ("scene", "task", "method", "llm", "executor", "metrics", "ablation")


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
    """Return the composed config as plain, resolved Python containers (an Enum as its value:
    what a cell carries and hashes)."""
    from omegaconf import OmegaConf

    return OmegaConf.to_container(cfg, resolve=True, enum_to_str=True)  # type: ignore[return-value]


_TYPED: dict[str, RunConf] = {}  # run_conf's answers, by their canonical JSON input (a sweep's cells share a few)


def run_conf(plain: Mapping[str, Any]) -> RunConf:
    """Return a composed run config given as plain containers (``to_container``'s, or a cell's
    settings) as the schema's objects (:class:`RunConf`, ``OmegaConf.to_object``): the one place
    where a config becomes objects whose attributes code reads. Keys the schema does not have
    (a sweep's run-time keys) are left out; a value of the wrong type is a UserError."""
    import json

    from omegaconf import OmegaConf
    from omegaconf.errors import OmegaConfBaseException

    known = {k: v for k, v in plain.items() if k in RunConf.__dataclass_fields__}
    memo = json.dumps(known, sort_keys=True, default=str)
    if memo not in _TYPED:
        try:
            _TYPED[memo] = OmegaConf.to_object(OmegaConf.merge(_overridable(RunConf), known))  # type: ignore[assignment]
        except OmegaConfBaseException as e:
            raise UserError("config", _one_line(e), "compose it with load_config") from None
        while len(_TYPED) > 16:
            _TYPED.pop(next(iter(_TYPED)))
    return _TYPED[memo]


def group_options(group: str) -> list[str]:
    """Return the option names of a config group (file stems under ``conf/<group>/``, plus the
    installed plug-ins for ``method`` and ``llm``)."""
    return sorted({p.stem for p in (CONF_DIR / group).glob("*.yaml")} | set(_plugin_names(group)))


# ---------------------------------------------------------------------------------- plug-ins
_PLUGIN_GROUPS = {"method": ("epog.methods", "name"), "llm": ("epog.llm_backends", "backend")}
def _plugin_names(group: str) -> list[str]:
    if group not in _PLUGIN_GROUPS:
        return []
    from epog_cli.plugins import registry_for

    return list(registry_for(_PLUGIN_GROUPS[group][0]).extensions())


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
    from epog_cli.llm.predictor import PREDICTORS
    from epog_cli.plugins import identity, selected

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
