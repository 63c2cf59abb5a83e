"""Results versions (DESIGN.md §9; docs/versions.md): the numbers a cell's identity holds of the code.

A cell id hashes the scene, task, method, llm, seed, the config that changes results and these
explicit versions — never a digest of the source, which stays in each record as provenance. So
fixing a docstring keeps every old sweep resumable, and bumping one method's version re-runs that
method's cells only. Bump a version in the commit that changes what its cells record (a plan, a
number, a failure reason); ``tests/test_results_versions.py`` fails when a module it answers for
changed behaviour and names the version to bump (``make versions`` then records the new state).

Pure data: no imports beyond the standard library. A plug-in has no number here: its package
version and source digest (``method.plugin``, ``llm.predictor_plugin``) stand in for it.
"""

from __future__ import annotations

from types import MappingProxyType
from typing import Literal, get_args

#: The record format (``Record.schema``); records of an older format are migrated on read.
RecordSchema = Literal["epog-record/2"]
RECORD_SCHEMA: RecordSchema = get_args(RecordSchema)[0]

#: The benchmark's side of an episode: the PyBullet world, its exceptions and their injection,
#: navigation and travel, what the robot observes, the scene model and the judge.
EXECUTOR_VERSION = 3

#: Each built-in method (``method=NAME``), by name.
METHOD_VERSIONS = MappingProxyType({
    "epog": 2, "epog_dfs": 2, "epog_prior": 2, "epog_uninformed": 2, "epog_rules": 1,
    "explore_pog": 2, "oracle": 2, "llm": 2, "explore_llm": 2,
})

#: Each built-in location predictor (``llm.predictor=NAME``, or the backend's own), by name.
PREDICTOR_VERSIONS = MappingProxyType({"priors": 1, "llm": 1, "uninformed": 1})

# ---------------------------------------------------------------------------------- what each answers for
# Paths under epog_cli/ (shell-style patterns; ``**`` any depth). A module may serve several
# components; every module is either tracked or listed in NOT_RESULTS (a test holds both).
_SCENE = ("scene/model.py", "scene/io.py", "scene/validate.py", "scene/labels.py", "scene/limits.py",
          "scene/assets.py", "scene/tasks.py", "scene/feasibility.py", "scene/reach.py", "scene/navigation.py",
          "scene/nav_*.py", "scene/floorgrid.py")
_PLANNING = ("planning/**", "methods/base.py", "methods/common.py", "scene/assets.py")
_LLM = ("llm/client.py", "llm/backends.py", "llm/local.py", "llm/replay.py", "llm/gguf.py", "llm/parsing.py", "llm/prompts.py",
        "llm/prompts/*.txt", "llm/predictor.py", "llm/settings.py")
_EPOG = ("methods/epog.py", *_PLANNING, *_LLM)
_EXPLORE = ("methods/explore_pog.py", "methods/exploration.py")
_LLM_PLANNER = ("methods/llm_planner.py", *_EXPLORE, *_PLANNING, *_LLM)

TRACKED = MappingProxyType({
    "executor": ("executor/*.py", *_SCENE, "bench/episode.py", "bench/fair_injection.py", "methods/base.py",
                 "methods/common.py", "planning/**", "planning/primitives.py",
                 "planning/interfaces.py", "vocabulary.py"),
    **{f"method:{m}": _EPOG for m in ("epog", "epog_dfs", "epog_prior", "epog_uninformed", "epog_rules")},
    "method:explore_pog": (*_EXPLORE, *_PLANNING),
    "method:oracle": ("methods/oracle.py", *_PLANNING, "scene/feasibility.py"),
    "method:llm": _LLM_PLANNER,
    "method:explore_llm": _LLM_PLANNER,
    "predictor:priors": ("llm/predictor.py", "llm/priors.py"),
    "predictor:uninformed": ("llm/predictor.py", "llm/priors.py"),
    "predictor:llm": ("llm/priors.py", *_LLM),
    "record": ("bench/records.py", "bench/episode.py"),
})

#: Modules no result depends on: the face (CLI, commands, plug-in machinery), the config schemas
#: (the composed values are part of a cell's identity themselves), sweeps and their launchers,
#: reports and figures, scene import and generation (a scene file is hashed by its content),
#: transport (cache, breaker, redaction) and these tables themselves.
NOT_RESULTS = ("__init__.py", "api.py", "atomic.py", "cli.py", "config.py", "*/config.py", "config_ranges.py",
               "errors.py", "plugins.py", "registry.py", "interrupts.py", "bench/pool_server.py", "versions.py", "behaviour.py", "commands/*.py", "bench/__init__.py", "bench/audit.py",
               "bench/cells.py", "bench/compose.py", "bench/figures.py", "bench/floorplan.py", "bench/intervals.py",
               "bench/launchers.py", "bench/metrics.py", "bench/paper.py", "bench/preflight.py", "bench/progress.py",
               "bench/report.py", "bench/report_exceptions.py", "bench/resume.py", "bench/scene_cache.py", "bench/stress.py",
               "bench/sweep.py", "bench/sweep_dir.py", "bench/view*.py", "llm/__init__.py", "llm/breaker.py",
               "llm/cache.py", "llm/describe.py", "llm/redact.py", "methods/__init__.py", "scene/__init__.py",
               "scene/catalog.py", "scene/dataset.py", "scene/procthor.py", "scene/generator.py", "scene/gen_*.py",
               "scene/stats.py", "executor/snapshot.py")


def component_version(component: str) -> int | str:
    """Return the version of ``component`` (a key of :data:`TRACKED`: ``executor``, ``record``,
    ``method:NAME``, ``predictor:NAME``); KeyError for another name."""
    kind, _, name = component.partition(":")
    if kind == "method":
        return METHOD_VERSIONS[name]
    if kind == "predictor":
        return PREDICTOR_VERSIONS[name]
    shared: dict[str, int | str] = {"executor": EXECUTOR_VERSION, "record": RECORD_SCHEMA}
    return shared[component]
