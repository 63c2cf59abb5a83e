"""Plug-ins from installed packages (docs/plugins.md): discovery, loading, checks, identity.

A package declares plug-ins as entry points in three groups::

    [project.entry-points."epog.methods"]        greedy = "epog_greedy:GreedyMethod"
    [project.entry-points."epog.llm_backends"]   mymodel = "my_pkg.backend:MyBackend"
    [project.entry-points."epog.predictors"]     mypred = "my_pkg.pred:MyPredictor"

and is selected like a built-in: ``method=greedy``, ``llm=mymodel``, ``llm.predictor=mypred``.
Discovery reads package metadata only; a plug-in is imported when its name is used, then
checked: it must declare the plug-in API version it targets (``epog_api = "1.0"``, compatible
when the major version equals :data:`epog_cli.api.API_VERSION`'s and the minor is not newer)
and have its group's interface. Every failure is a one-line UserError naming the package.

A plug-in's identity (package, version, a digest of its source files, API version) is written
into the composed config (``method.plugin``, ``llm.plugin``, ``llm.predictor_plugin``), so it
is part of every cell id and record, and a changed plug-in never passes for the old one.
"""

from __future__ import annotations

import functools
import hashlib
import importlib.metadata
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping

from epog_cli.errors import UserError
from epog_cli.registry import Registry

DOCS = "see docs/plugins.md"

#: Entry-point group → (config group it selects in, the key in that group holding the identity).
GROUPS = {"epog.methods": ("method", "plugin"), "epog.llm_backends": ("llm", "plugin"),
          "epog.predictors": ("llm", "predictor_plugin")}


@dataclass(frozen=True)
class PluginInfo:
    """One installed plug-in as its package's metadata declares it (nothing imported yet)."""

    group: str
    kind: str
    override_key: str
    name: str
    value: str
    package: str
    version: str
    entry_point: Any = field(default=None, compare=False, repr=False)

    @property
    def where(self) -> str:
        """Return how a user selects it, e.g. ``method=greedy`` (the first word of its errors)."""
        return f"{self.override_key}={self.name}"

    @property
    def label(self) -> str:
        """Return e.g. ``plug-in package epog-greedy 0.1.0 (epog.methods: greedy = epog_greedy:GreedyMethod)``."""
        return f"plug-in package {self.package} {self.version} ({self.group}: {self.name} = {self.value})"


# ------------------------------------------------------------------------------- discovery
def discover(group: str, kind: str, override_key: str, builtins: frozenset[str]) -> dict[str, PluginInfo]:
    """Return the plug-ins installed packages declare in entry-point ``group``, by name.

    UserError when one takes a built-in name or two packages declare the same name.
    """
    found: dict[str, PluginInfo] = {}
    for ep in importlib.metadata.entry_points(group=group):
        dist = getattr(ep, "dist", None)
        package = dist.name if dist is not None else "an unknown package"
        version = dist.version if dist is not None else "unknown"
        info = PluginInfo(group, kind, override_key, ep.name, ep.value, package, version, ep)
        fix = (f"rename the entry point in {package}'s [project.entry-points.\"{group}\"] and reinstall it, "
               f"or remove the package: pip uninstall {package}")
        if ep.name in builtins:
            raise UserError(info.where, f"{info.label} takes the name of a built-in {kind}; a plug-in "
                            "cannot replace a built-in", fix)
        if ep.name in found and found[ep.name].package != package:
            other = found[ep.name]
            raise UserError(info.where, f"two plug-in packages declare {kind} {ep.name!r}: {other.package} "
                            f"{other.version} and {package} {version}", fix)
        found[ep.name] = info
    return found


# ------------------------------------------------------------------------------- loading
def load(info: PluginInfo) -> Any:
    """Return the object ``info``'s entry point names, imported and checked (API version and
    interface); UserError naming the package when it fails to import or does not fit."""
    try:
        obj = info.entry_point.load()
    except Exception as e:  # a plug-in's import may fail in any way; the message says which
        text = " ".join(f"{type(e).__name__}: {e}".split())[:300]
        raise UserError(info.where, f"{info.label} failed to import: {text}",
                        f"fix or reinstall {info.package}, or remove it: pip uninstall {info.package}") from None
    check_api_version(obj, info)
    problems = INTERFACE_CHECKS[info.group](obj)
    if problems:
        raise UserError(info.where, f"{info.label} does not satisfy the {info.kind} interface: "
                        + "; ".join(problems), f"{DOCS} (API {_api_version()})")
    return obj


def _api_version() -> str:
    from epog_cli.api import API_VERSION

    return API_VERSION


def parse_api_version(text: Any) -> tuple[int, int] | None:
    """Return (major, minor) of an API version written ``"1"`` or ``"1.0"``, else ``None``."""
    if not isinstance(text, str):
        return None
    parts = text.strip().split(".")
    if len(parts) not in (1, 2) or not all(p.isdigit() for p in parts):
        return None
    return int(parts[0]), int(parts[1]) if len(parts) == 2 else 0


def api_compatible(target: tuple[int, int], provided: tuple[int, int]) -> bool:
    """Return whether a plug-in targeting API ``target`` runs on API ``provided``: same major
    version, and the plug-in needs no minor version newer than the one provided."""
    return target[0] == provided[0] and target[1] <= provided[1]


def check_api_version(obj: Any, info: PluginInfo) -> None:
    """Raise UserError unless ``obj.epog_api`` names a plug-in API version this epog provides."""
    ours = _api_version()
    declared = getattr(obj, "epog_api", None)
    attr = f"{info.value.partition(':')[2] or info.value}.epog_api"
    if declared is None:
        raise UserError(info.where, f"{info.label} does not say which epog plug-in API it targets",
                        f"set {attr} = \"{ours}\" ({DOCS})")
    target = parse_api_version(declared)
    if target is None:
        raise UserError(info.where, f"{info.label} declares epog_api {declared!r}, which is not a version",
                        f"write it as MAJOR.MINOR, e.g. {attr} = \"{ours}\"")
    if not api_compatible(target, parse_api_version(ours)):  # type: ignore[arg-type]
        raise UserError(info.where, f"{info.label} targets epog plug-in API {declared}, which this epog "
                        f"(API {ours}) does not provide",
                        f"install a release of {info.package} written for API {ours.split('.')[0]}.x "
                        f"({ours} at most), or an epog that provides API {declared}")


# ------------------------------------------------------------------------------- interfaces
def _missing_callables(obj: Any, names: tuple[str, ...]) -> list[str]:
    return [f"it has no {n}() method" for n in names if not callable(getattr(obj, n, None))]


def _config_problems(obj: Any, allowed: frozenset[str]) -> list[str]:
    cfg = getattr(obj, "config", None)
    if cfg is None:
        return []
    if not isinstance(cfg, Mapping):
        return [f"its config is a {type(cfg).__name__}, not a mapping of defaults"]
    bad = sorted(str(k) for k in cfg if k not in allowed)
    return [f"its config sets {', '.join(bad)}, which the group does not have "
            f"(keys: {', '.join(sorted(allowed))}; a method's own knobs go under params)"] if bad else []


#: Keys of the ``method``/``llm`` groups that epog fills in (a plug-in's ``config`` may not set them).
_FILLED_IN = frozenset({"name", "backend", "plugin", "predictor_plugin"})


def plugin_config_keys(group: str) -> frozenset[str]:
    """Return the keys a plug-in's ``config`` defaults may set in ``group`` (method or llm)."""
    from epog_cli.llm.config import LLMConf
    from epog_cli.methods.config import MethodConf

    schema = MethodConf if group == "method" else LLMConf
    return frozenset(schema.__dataclass_fields__) - _FILLED_IN


def _check_method(obj: Any) -> list[str]:
    problems = [] if callable(obj) else ["it is not a class (or factory) to instantiate"]
    problems += _missing_callables(obj, ("run",))
    if not isinstance(getattr(obj, "needs_generative_model", False), bool):
        problems.append("needs_generative_model is not True or False")
    if getattr(obj, "needs_true_scene", False):
        problems.append("it declares needs_true_scene, and only the built-in oracle is handed the true scene")
    return problems + _config_problems(obj, plugin_config_keys("method"))


def _check_backend(obj: Any) -> list[str]:
    problems = [] if callable(obj) else ["it is not a class taking the LLM settings"]
    problems += _missing_callables(obj, ("check", "call"))
    problems += [f"{a} is not True or False" for a in ("generative", "cache_only")
                 if not isinstance(getattr(obj, a, None), bool)]
    return problems + _config_problems(obj, plugin_config_keys("llm"))


def _check_predictor(obj: Any) -> list[str]:
    problems = [] if callable(obj) else ["it is not a class taking (llm client, usage)"]
    return problems + _missing_callables(obj, ("predict_room", "predict_receptacle"))


INTERFACE_CHECKS: dict[str, Callable[[Any], list[str]]] = {
    "epog.methods": _check_method, "epog.llm_backends": _check_backend, "epog.predictors": _check_predictor}


# ------------------------------------------------------------------------------- identity
def source_digest(module_name: str) -> str:
    """Return 12 hex digits of the sha256 over the source of ``module_name``'s top-level
    package (its .py, .yaml, .json, .txt and .toml files), or of the module file itself."""
    top = sys.modules.get(module_name.split(".")[0])
    if top is None:
        return "unknown"
    roots = [Path(p) for p in getattr(top, "__path__", [])]
    files = sorted(f for r in roots for ext in ("*.py", "*.yaml", "*.json", "*.txt", "*.toml")
                   for f in r.rglob(ext) if "__pycache__" not in f.parts)
    if not roots and getattr(top, "__file__", None):
        files = [Path(top.__file__)]
    h = hashlib.sha256()
    for f in files:
        h.update(f.name.encode())
        h.update(b"\0")
        h.update(f.read_bytes())
    return h.hexdigest()[:12]


@functools.lru_cache(maxsize=None)
def _identity(info: PluginInfo) -> tuple[tuple[str, str], ...]:
    obj = load(info)
    return (("package", info.package), ("version", info.version),
            ("source", source_digest(info.value.partition(":")[0])), ("api", str(obj.epog_api)))


def identity(info: PluginInfo) -> dict[str, str]:
    """Return the plug-in's identity: package, version, source digest, targeted API version
    (importing and checking it first)."""
    return dict(_identity(info))


# ------------------------------------------------------------------------------- registries
def registry_for(group: str) -> Registry:
    """Return the registry serving entry-point ``group``."""
    if group == "epog.methods":
        from epog_cli.methods import METHODS

        return METHODS
    if group == "epog.llm_backends":
        from epog_cli.llm.backends import BACKENDS

        return BACKENDS
    from epog_cli.llm.predictor import PREDICTORS

    return PREDICTORS


@dataclass(frozen=True)
class EntryPoints:
    """The :class:`~epog_cli.registry.Extensions` of one entry-point group: installed plug-ins."""

    group: str

    def find(self, registry: Registry) -> dict[str, PluginInfo]:
        """Return the group's plug-ins by name (UserError for one taking a built-in's name)."""
        return discover(self.group, registry.kind, registry.override_key, frozenset(registry.builtin_names()))

    def load(self, found: PluginInfo) -> Any:
        """Return the plug-in, imported and checked (:func:`load`)."""
        return load(found)


def wire() -> None:
    """Offer the installed plug-ins in the three registries (done once, when this module is
    imported: by the face — the CLI's config composition, the episode runner)."""
    for group in GROUPS:
        registry_for(group).extend_with(EntryPoints(group))


def plugin_of(group: str, name: Any) -> PluginInfo | None:
    """Return the plug-in ``name`` in ``group`` (``None`` for built-ins, unknown names or no name)."""
    return registry_for(group).extension(name) if isinstance(name, str) and name else None


def selected(cfg: Mapping[str, Any]) -> list[tuple[str, str, PluginInfo]]:
    """Return (config group, identity key, plug-in) for every plug-in a composed config selects."""
    method, llm = dict(cfg["method"]), dict(cfg["llm"])
    names = {"epog.methods": method.get("name"), "epog.llm_backends": llm.get("backend"),
             "epog.predictors": llm.get("predictor")}
    out = []
    for group, name in names.items():
        info = plugin_of(group, name)
        if info is not None:
            out.append((*GROUPS[group], info))
    return out


def check_stamps(cfg: Mapping[str, Any]) -> None:
    """Raise UserError when a plug-in's identity in ``cfg`` (written when the config was
    composed) is not the installed one's: a cell never runs with another plug-in than its id says."""
    for section, key, info in selected(cfg):
        stamped = cfg[section].get(key)
        now = identity(info)
        if stamped and dict(stamped) != now:
            raise UserError(info.where, f"this cell was composed with {_describe(dict(stamped))}, and "
                            f"{_describe(now)} is installed here",
                            "install the same plug-in everywhere the sweep runs, or compose the cells again "
                            "(a new `epog run`/`epog ablate`) so they carry the installed one")


def _describe(ident: Mapping[str, str]) -> str:
    return f"{ident.get('package')} {ident.get('version')} (source {ident.get('source')})"


def provenance(cfg: Mapping[str, Any]) -> list[dict[str, str]]:
    """Return what a record says of the plug-ins its config selects: role, name and identity."""
    out = []
    for _section, _key, info in selected(cfg):
        out.append({"group": info.group, "name": info.name, **identity(info)})
    return out


# ------------------------------------------------------------------------------- playing
class BudgetExhausted(Exception):
    """Raised by :class:`TrackedEnvironment` when the episode's step budget is spent."""


class TrackedEnvironment:
    """The environment a plug-in method drives: the Environment protocol of the executor's world
    and nothing else (no true scene, no goal check: a planner decides from its own belief when it
    is done), every step counted against the budget and recorded."""

    def __init__(self, env: Any, max_steps: int) -> None:
        self._env, self.max_steps = env, int(max_steps)
        self.steps, self.travel_m, self.env_time_s = 0, 0.0, 0.0
        self.actions: list[str] = []
        self.exceptions: list[dict] = []
        self.invalid: list[str] = []
        self.exhausted = False

    @property
    def robot_place(self) -> str:
        """Return the robot's current place (room or receptacle id)."""
        return self._env.robot_place

    @property
    def holding(self) -> str | None:
        """Return the id of the object in the hand, if any."""
        return self._env.holding

    def observe(self) -> Any:
        """Return what the robot sees from where it stands, without acting."""
        return self._env.observe()

    def parking_place(self, room: str) -> str:
        """Return the parking node id of ``room``."""
        return self._env.parking_place(room)

    def step(self, action: Any) -> Any:
        """Run ``action`` (an ``epog_cli.api.Action``) and return the StepResult; raises
        BudgetExhausted once ``max_steps`` steps were taken."""
        from epog_cli.planning.primitives import Action

        if not isinstance(action, Action):
            raise TypeError(f"env.step takes an epog_cli.api.Action, got {type(action).__name__}")
        if self.steps >= self.max_steps:
            self.exhausted = True
            raise BudgetExhausted(f"the step budget ({self.max_steps}) is spent")
        self.steps += 1
        t0 = time.perf_counter()
        res = self._env.step(action)
        self.env_time_s += time.perf_counter() - t0
        self.travel_m += float(res.travel_m)
        if res.ok:
            self.actions.append(str(action))
            for e in self.exceptions:
                if e["action"] == str(action):
                    e["resolved"] = True
        elif res.exception is not None:
            self.exceptions.append({**res.exception.to_dict(), "resolved": False})
        else:
            self.invalid.append(f"{action}: {res.error}")
        return res


def play(name: str, method: Any, ctx: Any) -> Any:
    """Return the outcome of ``method`` (the registry's entry for ``name``) playing ``ctx``.

    A built-in runs as it is. A plug-in drives a :class:`TrackedEnvironment` with no true scene;
    its actions, exceptions, travel and planner time are measured here, its :class:`Result`
    (or outcome) gives the failure reason and its own counters.
    """
    from dataclasses import replace

    from epog_cli.methods.base import Result
    from epog_cli.planning.loop import EpisodeOutcome
    from epog_cli.vocabulary import FAILURE_REASONS

    info = plugin_of("epog.methods", name)
    if info is None:
        return method().run(ctx)
    env = TrackedEnvironment(ctx.env, ctx.budget.max_steps)
    t0 = time.perf_counter()
    try:
        result = method().run(replace(ctx, env=env, true_scene=None))
    except BudgetExhausted:
        result = Result("step_limit")
    spent = time.perf_counter() - t0
    if not isinstance(result, (Result, EpisodeOutcome)):
        raise TypeError(f"{info.label}: run() returned {type(result).__name__}, not an epog_cli.api.Result")
    reason = "step_limit" if env.exhausted else result.failure_reason
    if reason is not None and reason not in FAILURE_REASONS:
        raise ValueError(f"{info.label}: run() gave failure_reason {reason!r}, which is not one of "
                         f"epog_cli.api.FAILURE_REASONS ({', '.join(FAILURE_REASONS)})")
    return EpisodeOutcome(
        failure_reason=reason, actions=tuple(env.actions),
        exceptions=tuple(env.exceptions), replans=int(result.replans),
        predictions=tuple(dict(p) for p in result.predictions), planner_time_s=max(0.0, spent - env.env_time_s),
        travel_m=env.travel_m, explored_nodes=0, steps=env.steps, repairs=int(result.repairs),
        invalid=tuple(env.invalid))


wire()
