"""The episode runner: a composed config in, one record out.

This is the one place where configuration becomes objects (DESIGN.md §2): the scene file is
loaded and checked, the navigation map and the PyBullet world are built fresh, obstacles are
injected from the seed, the LLM agents are made, the method plays the episode, and the outcome
becomes a record with the config and provenance. ``run_cell`` is the picklable entry point the
sweep launchers call.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Callable, Mapping

from epog_cli.errors import UserError

if TYPE_CHECKING:
    from epog_cli.bench.records import Record

@dataclass
class Episode:
    """Everything built for one episode (kept so callers can plot or inspect it)."""

    scene: Any
    task: Any
    nav: Any
    world: Any
    obstacles: list


_SCENES: dict[tuple[str, str], Any] = {}  # (path, sha256 of its bytes) -> the validated scene (a few)


def load_true_scene(scene_id: str):
    """Return the scene named by ``scene_id`` (a catalogue id or a file path), validated."""
    return read_true_scene(scene_id)[0]


def read_true_scene(scene_id: str) -> tuple[Any, str]:
    """Return (the scene named by ``scene_id``, validated; the sha256 of its file's bytes). A file
    read before with the same contents is not parsed again (the sweep's methods share a scene);
    the caller gets its own copy."""
    import hashlib

    from epog_cli.scene.catalog import resolve_scene
    from epog_cli.scene.io import loads_scene_bytes, read_scene_bytes

    path = resolve_scene(scene_id)
    data = read_scene_bytes(path)
    digest = hashlib.sha256(data).hexdigest()
    key = (str(path), digest)
    if key not in _SCENES:
        while len(_SCENES) >= 4:
            _SCENES.pop(next(iter(_SCENES)))
        _SCENES[key] = loads_scene_bytes(data, str(path))
    return _SCENES[key].copy(), digest


def check_has_rooms(scene) -> None:
    """Raise UserError when the scene has no room to start in (other checks are the episode's)."""
    if not scene.rooms():
        raise UserError(f"scene.id={scene.id}", "the scene has no rooms", "pick a house scene")


def build_episode(cfg: Mapping[str, Any], scene_cache: str | None = None) -> Episode:
    """Return a fresh episode (world built, obstacles injected) for the composed config; the
    navigation map and obstacles come from :func:`scene_work` (``scene_cache``: its folder)."""
    from epog_cli.executor.config import ExecutorConfig
    from epog_cli.executor.world import World
    from epog_cli.scene.tasks import Task, start_room

    scene, scene_sha256 = read_true_scene(str(cfg["scene"]["id"]))
    task = Task.from_mapping(cfg["task"])
    check_has_rooms(scene)
    ex_cfg = ExecutorConfig.from_mapping(cfg.get("executor"))
    seed = int(cfg.get("seed", 0))
    nav, obstacles = scene_work(cfg, scene, scene_sha256, task, ex_cfg, scene_cache)
    world = World(scene, nav, start_room=start_room(scene, task), seed=seed, obstacles=obstacles, config=ex_cfg)
    return Episode(scene, task, nav, world, list(obstacles))


def scene_work(cfg: Mapping[str, Any], scene, scene_sha256: str, task, ex_cfg,
               folder: str | None) -> tuple[Any, tuple]:
    """Return (navigation map, injected obstacles) of the episode's (scene file by its sha256,
    task, seed, executor settings and results version), computed once and shared
    (:mod:`epog_cli.bench.scene_cache`)."""
    from epog_cli.bench import scene_cache
    from epog_cli.bench.cells import strip_config
    from epog_cli.bench.fair_injection import fairness_test
    from epog_cli.executor.inject import plan_obstacles
    from epog_cli.scene.navigation import build_navmap
    from epog_cli.versions import EXECUTOR_VERSION

    seed = int(cfg.get("seed", 0))

    def build() -> scene_cache.SceneWork:
        nav = build_navmap(scene)
        obstacles = plan_obstacles(scene, task, seed, nav=nav, config=ex_cfg,
                                   accept=fairness_test(scene, nav, task, ex_cfg)) if ex_cfg.inject_exceptions else []
        return scene_cache.SceneWork(nav, tuple(obstacles))

    plain = strip_config({"task": cfg["task"], "executor": cfg["executor"]})
    key = scene_cache.work_key(scene_sha256, scene.id, plain["task"], seed,
                               plain["executor"], EXECUTOR_VERSION)
    work = scene_cache.scene_work(key, build, folder)
    return work.nav, work.obstacles


def run_episode(cfg: Mapping[str, Any], on_step: Callable[[Any], None] | None = None,
                snapshot: str | None = None, scene_cache: str | None = None, cell: Any = None) -> dict:
    """Play one episode for the composed config ``cfg``; return its record (a JSON-ready dict).

    ``cell`` is the episode's identity (``bench.cells.Cell``; default: the one ``cfg`` names, as
    ``epog run`` and a sweep compute it alike); the record carries its id. ``on_step`` is called
    with every executor StepResult (for progress displays); ``snapshot`` names a PNG to receive a
    top-down picture of the final world with the walked path; ``scene_cache`` the folder of the
    per-scene work cache (None: in memory only).
    Raises UserError for bad input (unknown scene, a method the backend cannot serve, ...).
    """
    from epog_cli.executor.model import ModelWorlds
    from epog_cli.llm.predictor import make_agents
    from epog_cli.llm.settings import is_generative, settings_from
    from epog_cli.methods import METHODS
    from epog_cli.methods.base import Budget, EpisodeContext
    from epog_cli.planning.belief import initial_knowledge
    from epog_cli.llm.predictor import make_predictor
    from epog_cli.plugins import check_stamps

    from epog_cli.bench.cells import cell_from_config
    from epog_cli.config import run_conf

    from epog_cli.bench.preflight import check_variants

    t0 = time.perf_counter()
    check_variants(cfg)
    cell = cell if cell is not None else cell_from_config(cfg)
    conf = run_conf(cfg)
    method_cls = METHODS.get(conf.method.name)
    check_stamps(cfg)
    settings = settings_from(conf.llm)
    if getattr(method_cls, "needs_generative_model", False) and not is_generative(settings.backend):
        raise UserError(f"method={conf.method.name}",
                        f"needs a generative model, and llm={settings.backend} has none",
                        "run it with llm=local (after `make install-local`) or llm=litellm llm.model=PROVIDER/MODEL")
    fixed = conf.method.predictor
    if fixed:  # a bound row (epog_prior, epog_uninformed): that predictor, and repairs as offline
        from dataclasses import replace

        from epog_cli.llm.settings import NON_GENERATIVE

        if fixed not in NON_GENERATIVE:
            raise UserError(f"method.predictor={fixed}", "is not a fixed predictor",
                            f"use one of: {', '.join(NON_GENERATIVE)} (or leave it null for the llm's own)")
        settings = replace(settings, backend=str(fixed))
    repair = conf.method.repair.value
    if repair == "auto" and not getattr(method_cls, "model_checked_repairs", False):
        # a method that cannot hand the search its belief and a model world (a plug-in): the backend's own
        repair = "llm" if is_generative(settings.backend) else "rules"
    predictor, repairer, usage = make_agents(settings, repair)
    client = getattr(predictor, "client", None)
    if conf.llm.predictor:
        predictor = make_predictor(conf.llm.predictor, client, usage)
    ep = build_episode(cfg, scene_cache)
    situate = getattr(predictor, "situate", None)
    if callable(situate):
        situate(lambda: ep.world.robot_place, ep.nav.distance)
    models = ModelWorlds(ep.nav, ep.world.cfg)
    try:
        env = _Observed(ep.world, on_step) if on_step else ep.world
        true_scene = ep.world.scene if getattr(method_cls, "needs_true_scene", False) else None
        reach = _reach_test(ep) if true_scene is not None else None
        ctx = EpisodeContext(env=env, knowledge=initial_knowledge(ep.world.scene), true_scene=true_scene,
                             task=ep.task, dist=ep.nav.distance, predictor=predictor, repairer=repairer,
                             usage=usage, method_cfg=dict(cfg["method"]), llm_settings=settings,
                             seed=conf.seed, llm=client,
                             budget=Budget.from_method_cfg(cfg["method"]), reach=reach, model=models.checker)
        outcome, error = _play_method(conf.method.name, method_cls, ctx, ep)
        if snapshot:
            ep.world.snapshot_png(snapshot)
        return build_record(cell, cfg, ep, outcome, usage, time.perf_counter() - t0, error).to_dict()
    finally:
        models.close()
        ep.world.close()


def _reach_test(ep: Episode) -> Callable[[str], bool]:
    """Return the executor's reach test on the episode's world: whether the arm gets to a node
    from an approach pose of its place (``executor.reach_m``)."""
    from epog_cli.scene.reach import poses_in_reach

    return lambda node: bool(poses_in_reach(ep.world.scene, ep.nav, node, ep.world.cfg.reach_m))


def _play_method(name: str, method_cls: Any, ctx: Any, ep: Episode) -> tuple[Any, str | None]:
    """Return (outcome, None) of the method's episode, or — when a model call got no answer or
    the episode's bound ran out — an unfinished outcome with reason ``llm_error``/``timeout``
    (not results: a resumed sweep runs them again) and the error message."""
    from epog_cli.llm.client import LLMCallError
    from epog_cli.planning.loop import EpisodeOutcome
    from epog_cli.plugins import play

    try:
        return play(name, method_cls, ctx), None
    except LLMCallError as err:
        w = ep.world
        return EpisodeOutcome(failure_reason=err.reason, actions=(), exceptions=(), replans=0, predictions=(),
                              planner_time_s=0.0, travel_m=float(w.travel_distance_m),
                              explored_nodes=int(w.explored_nodes), steps=0, repairs=0), str(err)


def build_record(cell: Any, cfg: Mapping[str, Any], ep: Episode, outcome: Any, usage: Any, wall_s: float,
                 error: str | None = None) -> "Record":
    """Return the episode's :class:`~epog_cli.bench.records.Record` (DESIGN.md §9 fields, plus
    path, predictions and what was injected), built once from the cell (identity), the outcome
    (what the method did) and the world (the scene, what was walked and seen, the judge of success:
    ``methods.base.judge``); ``error``: why an unfinished episode has no result."""
    from epog_cli.bench.cells import cell_id, identity_config, results_versions, strip_config
    from epog_cli.bench.records import (SCHEMA, ExceptionRecord, PluginProvenance, PredictionEntry, Record,
                                        RejectedAnswer, ResultsVersions, provenance)
    from epog_cli.methods.base import judge
    from epog_cli.plugins import provenance as plugin_provenance
    from epog_cli.vocabulary import NOT_RESULTS

    if outcome.failure_reason in NOT_RESULTS:  # the episode did not finish: not judged
        success, reason = False, outcome.failure_reason
    else:
        success, reason = judge(outcome, ep.world, ep.task)
    prov = provenance()
    plugins = plugin_provenance(cfg)
    return Record(
        schema=SCHEMA, cell_id=cell_id(cell),
        scene=ep.scene.id, task=cell.task, method=cell.method, llm=cell.llm, seed=cell.seed,
        success=success, failure_reason=reason,
        missing_categories=[] if success else list(getattr(outcome, "missing_categories", ())),
        explored_nodes=explored_count(ep.world, str(cfg["metrics"]["explored"])),
        travel_distance_m=round(float(ep.world.travel_distance_m), 6),
        actions=list(outcome.actions),
        exceptions=[ExceptionRecord(**e) for e in outcome.exceptions],
        replans=int(outcome.replans),
        llm_calls=usage.calls, tokens_in=usage.tokens_in, tokens_out=usage.tokens_out,
        cost_usd=float(usage.cost_usd), llm_calls_cached=int(getattr(usage, "cached_calls", 0)),
        cost_usd_billed=billed_cost(usage),
        planner_time_s=round(float(outcome.planner_time_s), 6),
        wall_time_s=round(wall_s, 6),
        config=identity_config(strip_config(cfg)),
        results_versions=ResultsVersions(**results_versions(cell.settings())),
        versions={**prov["versions"], **{p["package"]: p["version"] for p in plugins}},
        git_commit=prov["git_commit"], plugins=[PluginProvenance.model_validate(p) for p in plugins],
        path=[tuple(round(c, 4) for c in p) for p in ep.world.path],
        predictions=[PredictionEntry(**p) for p in outcome.predictions],
        invalid_actions=list(getattr(outcome, "invalid", ())),
        injected=[o.purpose for o in ep.obstacles],
        llm_failures=list(usage.failures),
        llm_rejected=[RejectedAnswer(**r) for r in getattr(usage, "rejected", ())],
        error=error,
    )


def explored_count(world: Any, how: str) -> int:
    """Return the episode's EN as ``metrics.explored`` says (docs/protocol-variants.md): the nodes
    the robot observed (``observed``), or every node of each room it stood in, hidden contents
    included (``room``, :func:`~epog_cli.executor.observe.room_explored`), from the true world."""
    from epog_cli.executor.observe import room_explored

    if how == "room":
        return len(room_explored(world.scene, world.explored, world.holding))
    return int(world.explored_nodes)  # observed (bench.preflight.check_variants refuses the rest)


def billed_cost(usage: Any) -> float:
    """Return the cost of the episode's calls that the response cache did not serve."""
    cached = float(getattr(usage, "cached_cost_usd", 0.0))
    return float(usage.cost_usd) if cached == 0 else max(0.0, round(float(usage.cost_usd) - cached, 12))


class _Observed:
    """Wraps a World so every step is reported to a callback (progress display)."""

    def __init__(self, world, on_step: Callable[[Any], None]) -> None:
        self._w, self._cb = world, on_step

    def __getattr__(self, name: str) -> Any:
        return getattr(self._w, name)

    def step(self, action):
        res = self._w.step(action)
        self._cb(res)
        return res


def run_cell(cell, scene_cache: str | None = None) -> dict:
    """Return the record of sweep cell ``cell`` (its composed settings travel with it);
    ``scene_cache``: the folder of the per-scene work cache."""
    return run_episode(cell.settings(), scene_cache=scene_cache, cell=cell)
