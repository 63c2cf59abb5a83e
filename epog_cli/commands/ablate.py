"""``epog ablate [--out DIR] [OVERRIDES...]``: the method × scene (× seed) sweep of an ablation
(``conf/ablation/NAME.yaml``, ``ablation=paper`` by default), resumable, then its table.

Each cell's config is the sweep's config composed with ``method=M task=T`` (once per pair) and
the cell's ``scene.id`` and ``seed``; the episode runs in a worker as
``epog_cli.bench.episode.run_cell(cell)`` (the cell carries its settings).
"""

from __future__ import annotations

import functools
import json
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

from epog_cli.bench.cells import AblationSpec, Cell, expand, llm_label
from epog_cli.bench.compose import compose_pairs
from epog_cli.errors import UserError
from epog_cli.scene.catalog import check_scene_files

Compose = Callable[[list[str]], Mapping[str, Any]]

#: Overrides the ablation sets per cell; a user narrows the sweep through ``ablation.*`` instead.
PER_CELL_OVERRIDES = {"method": "ablation.methods=[epog,oracle]", "task": "ablation.tasks=[breakfast]",
                      "scene.id": "ablation.scenes=[paper/breakfast_00]", "seed": "ablation.seeds=[0,1]"}


def run_ablation_cell(cell: Cell, scene_cache: str | None = None) -> dict:
    """Run one sweep cell with its own settings and return the episode's record (picklable);
    ``scene_cache`` is the folder of the per-scene work cache (navigation map, obstacles)."""
    from epog_cli.bench.episode import run_cell

    return run_cell(cell, scene_cache=scene_cache)


def usable_methods(methods: Sequence[str], llm: Mapping[str, Any] | None) -> tuple[list[str], list[str]]:
    """Return (methods to run, methods left out): with ``llm=offline`` the methods that need a
    generative model are left out (the sweep says so). UserError for an unknown method, or when
    nothing is left to run."""
    from epog_cli.methods import METHODS

    from epog_cli.llm.settings import is_generative

    backend = str((llm or {}).get("backend", "offline"))  # no llm group: the schema's default backend
    needy = [m for m in methods if METHODS.trait(m, "needs_generative_model", False)]
    if is_generative(backend) or not needy:
        return list(methods), []
    kept = [m for m in methods if m not in needy]
    if not kept:
        raise UserError(f"ablation.methods={','.join(needy)}", "need a generative model, and llm=offline has none",
                        "add llm=local (after `make install-local`) or llm=litellm llm.model=PROVIDER/MODEL")
    return kept, needy


def bound_duplicates(methods: Sequence[str], backend: str) -> list[str]:
    """Return the bound rows (``epog_prior``, ``epog_uninformed``) that would repeat the ``epog``
    row because the sweep's own backend is their predictor (e.g. ``epog_prior`` with llm=offline)."""
    from epog_cli.vocabulary import PREDICTOR_BOUNDS

    return [m for m in methods if "epog" in methods and PREDICTOR_BOUNDS.get(m) == backend]


def compose_ablate(overrides: Sequence[str]) -> dict[str, Any]:
    """Return the composed ``ablate`` config with ``overrides`` as plain containers (UserError if bad)."""
    from epog_cli.config import ABLATE_CONFIG, load_config, to_container

    return to_container(load_config(ABLATE_CONFIG, list(overrides)))


def check_overrides(overrides: Sequence[str]) -> None:
    """Raise UserError for an override the ablation sets per cell (method=, task=, scene.id=, seed=)."""
    for o in overrides:
        key = o.partition("=")[0].lstrip("+~")
        if key in PER_CELL_OVERRIDES:
            raise UserError(o, "is set per cell by the ablation",
                            f"narrow the sweep instead, e.g. {PER_CELL_OVERRIDES[key]}")


def cell_settings(cells: Sequence[Cell], overrides: Sequence[str], compose: Compose | None = None, base: Any = None,
                  resolved: Mapping[str, Any] | None = None) -> list[Cell]:
    """Return the cells carrying their composed configs (one per method × task): each pair composed
    by ``compose`` when given, else derived by :func:`compose_pairs` from the sweep's composition
    ``base``, whose plain resolved form ``resolved``, when given, is spliced into as it is."""
    cache: dict[tuple[str, str], Mapping[str, Any]] = {}
    if compose is None and cells:
        pairs = list(dict.fromkeys((c.method, c.task) for c in cells))
        cache.update(compose_pairs(pairs, overrides, base, resolved))
    out = []
    for c in cells:
        key = (c.method, c.task)
        if key not in cache:
            cache[key] = (compose or compose_ablate)([*overrides, f"method={c.method}", f"task={c.task}"])
        settings = dict(cache[key])  # top-level keys are replaced, never changed in place
        settings["scene"] = {**dict(settings["scene"]), "id": c.scene}
        settings["seed"] = c.seed
        if c.executor:
            settings["executor"] = {**dict(settings["executor"]), **dict(c.executor)}
        out.append(c.with_settings(settings))
    return out


def plan_ablation(overrides: Sequence[str]) -> tuple[dict[str, Any], list[Cell]]:
    """Return the sweep's composed config and its cells (with settings); UserError if malformed."""
    from epog_cli.config import ABLATE_CONFIG, load_config, to_container

    overrides = list(overrides)
    check_overrides(overrides)
    base = load_config(ABLATE_CONFIG, overrides)  # kept: the cells' configs are derived from it
    cfg = to_container(base)
    spec = AblationSpec.from_mapping(cfg["ablation"])
    kept, dropped = usable_methods(spec.methods, cfg.get("llm"))
    backend = str(cfg["llm"]["backend"])
    if dropped:
        print(f"epog: leaving out {', '.join(dropped)}: they need a generative model and llm={backend} has none "
              "(run with llm=local or llm=litellm llm.model=... for their rows)", file=sys.stderr)
    same = bound_duplicates(kept, backend)
    if same:
        print(f"epog: leaving out {', '.join(same)}: with llm={backend} it is the epog row", file=sys.stderr)
    if dropped or same:
        spec = replace(spec, methods=tuple(m for m in kept if m not in same))
    cells = expand(spec, llm=llm_label(cfg["llm"]))
    check_scene_files(c.scene_file for c in cells if c.scene_file)  # only the files the sweep runs
    return cfg, cell_settings(cells, overrides, None, base, cfg)


def effective_workers(workers: Any, launcher: str) -> int:
    """Return the worker count to use: a local pool is capped to this machine's cores (with a
    note on stderr); other launchers and malformed counts (checked by the sweep) pass through."""
    if launcher != "local" or not isinstance(workers, int) or isinstance(workers, bool) or workers < 1:
        return workers if isinstance(workers, int) else -1
    import os

    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    if workers > cores:
        print(f"epog: workers={workers} capped to {cores}, the cores this machine offers", file=sys.stderr)
        return cores
    return workers


def _asks_local_pool(overrides: Sequence[str]) -> bool:
    """Return whether the overrides ask for a local process pool (``workers=N``, N > 1, and no
    other launcher)."""
    workers, launcher = 1, "local"
    for o in overrides:
        key, _, value = o.partition("=")
        if key == "workers" and value.strip().isdigit():
            workers = int(value)
        elif key == "launcher":
            launcher = value.strip()
    return workers > 1 and launcher == "local"


def release_free_memory() -> None:
    """Close the PyBullet client kept for the next world and give the heap the process has freed
    back to the system (glibc's malloc_trim; elsewhere nothing): ~30 MiB after a sweep."""
    import ctypes
    import ctypes.util

    if "epog_cli.executor.bodies" in sys.modules:
        sys.modules["epog_cli.executor.bodies"].close_idle()

    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        trim = libc.malloc_trim
    except (OSError, AttributeError):
        return
    trim.argtypes, trim.restype = [ctypes.c_size_t], ctypes.c_int
    trim(0)


def _summary_line(out_dir: Path, summary) -> str:
    parts = [f"{summary.total} cells", f"{summary.skipped} already recorded", f"{summary.ran} run now"]
    if summary.rerun_corrupt:
        parts[-1] += f" ({len(summary.rerun_corrupt)} re-run: corrupt record)"
    if summary.rerun_not_results or summary.rerun_mismatched:
        parts[-1] += (f" ({summary.rerun_not_results + len(summary.rerun_mismatched)} re-run: "
                      "not a result or another cell's record)")
    return (f"{out_dir}: {', '.join(parts)}; {summary.succeeded} succeeded, {summary.failed} failed, "
            f"{len(summary.not_results)} not a result, {len(summary.errors)} crashed [{summary.wall_time_s:.1f} s]")


def report_unfinished(out_dir: Path, summary) -> bool:
    """Print what keeps the sweep from being complete (breaker, cells that are not results,
    crashes) on stderr; return whether anything did."""
    from collections import Counter

    if summary.stopped:
        print(f"epog: stopped the sweep: {summary.stopped}; {summary.not_run} cells not run "
              "(check the model server, then run the same `epog ablate` again)", file=sys.stderr)
    if summary.not_results:
        counts = ", ".join(f"{r} {n}" for r, n in sorted(Counter(r for _, r in summary.not_results).items()))
        print(f"epog: {len(summary.not_results)} cells ended without a result ({counts}); they are not in the "
              "table and re-run when you run the same `epog ablate` again", file=sys.stderr)
    for cid, msg in summary.errors[:5]:
        print(f"epog: cell {cid} crashed: {msg} (see {out_dir / 'errors' / (cid + '.txt')})", file=sys.stderr)
    if summary.errors:
        print("epog: run the same `epog ablate` again to retry the crashed cells", file=sys.stderr)
    return bool(summary.stopped or summary.not_results or summary.errors)


def import_table_modules() -> None:
    """Import what a sweep's final table needs (the report code, rich): a sweep's ``on_tail``,
    so that this runs while the last cells finish on the pool's other cores."""
    import rich.console  # noqa: F401
    import rich.table  # noqa: F401

    import epog_cli.bench.audit  # noqa: F401
    import epog_cli.bench.report  # noqa: F401
    import epog_cli.commands.report  # noqa: F401


def ablate_command(overrides: Sequence[str], out: Path | None = None, *,
                   run_cell: Callable[[Cell], Mapping[str, Any]] | None = None, progress: bool = True,
                   show_table: bool = True, preflight: bool = True):
    """Run (or resume) the sweep into ``out`` (default: the config's ``out``), print a summary and
    the table; return the :class:`~epog_cli.bench.sweep.SweepSummary`.

    ``run_cell`` plays one cell (default: the episode runner, :func:`run_ablation_cell`, sharing
    per-scene work through a cache beside the records, its pool started while the sweep is planned).

    Before anything is written, the pre-flight check (:mod:`epog_cli.bench.preflight`) turns set-up
    mistakes into a UserError. Exits with status 1 when cells crashed (tracebacks in
    ``DIR/errors/``), ended without a result (``llm_error``, ``timeout``) or the circuit breaker
    stopped the sweep — re-running retries them; with 130 (SIGINT) or 143 (SIGTERM) when interrupted.
    """
    from epog_cli.bench.sweep import SweepError, SweepInterrupted, run_sweep

    if out is not None:  # the response cache defaults beside the records (llm.cache=${out}/...)
        overrides = [*overrides, f"out={json.dumps(str(out))}"]
    if run_cell is None and _asks_local_pool(overrides):
        from epog_cli.bench.launchers import start_pool_server

        start_pool_server(run_ablation_cell)  # imports the episode code meanwhile, on another core
    cfg, cells = plan_ablation(overrides)
    out_dir = Path(out) if out is not None else Path(str(cfg["out"]))
    launcher = str(cfg["launcher"])
    if preflight:
        from epog_cli.bench.preflight import preflight_sweep

        preflight_sweep(cfg, out_dir)
    if cells:
        from epog_cli.commands.run import print_model_line

        print_model_line(cfg.get("llm"))
    workers = effective_workers(cfg["workers"], launcher)
    if run_cell is None:  # per-scene work is shared through a cache beside the records
        run_cell = functools.partial(run_ablation_cell, scene_cache=str(out_dir / "scene-cache"))
    if launcher != "local":  # a local pool keeps the serial order: each scene group goes to one worker
        from epog_cli.bench.scene_cache import spread_by_scene

        cells = spread_by_scene(cells)
    try:
        summary = run_sweep(cells, run_cell, out_dir, launcher=launcher, workers=workers, progress=progress,
                            sweep_config=cfg, dask_address=cfg["dask_address"], slurm=cfg["slurm"],
                            breaker_after=cfg["llm"]["breaker_after"],
                            on_tail=import_table_modules if show_table else None)
    except SweepError as e:  # the library's own terms → the command's one-line message
        raise UserError(e.what, e.problem, e.fix) from None
    except SweepInterrupted as stop:
        print(f"epog: interrupted ({stop.signame}): {stop.recorded} of {stop.total} cells recorded, no half "
              f"record left; run the same `epog ablate` again to resume", file=sys.stderr)
        raise SystemExit(143 if stop.signame == "SIGTERM" else 130) from None
    print(_summary_line(out_dir, summary), file=sys.stderr)
    if show_table and summary.succeeded + summary.failed:
        from epog_cli.commands.report import load_groups, print_rich

        release_free_memory()  # the episodes' freed heap goes back before the table's imports come in
        print_rich(load_groups(out_dir, allow_mixed=True, warn=False))
    if report_unfinished(out_dir, summary):
        raise SystemExit(1)
    return summary
