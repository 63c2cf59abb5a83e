"""``epog ablate [--out DIR] [OVERRIDES...]``: the method × scene (× seed) sweep of an ablation
(``conf/ablation/NAME.yaml``, ``ablation=paper`` by default), resumable, then its table.

Each cell's config is the sweep's config composed with ``method=M task=T`` (once per pair) and
the cell's ``scene.id`` and ``seed``; the episode runs in a worker as
``epog_cli.bench.episode.run_cell(cell)`` (the cell carries its settings).
"""

from __future__ import annotations

import copy
import functools
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

from epog_cli.bench.cells import AblationSpec, Cell, expand, llm_label
from epog_cli.errors import UserError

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

    backend = str((llm or {}).get("backend") or "offline")
    needy = [m for m in methods if getattr(METHODS.get(m), "needs_generative_model", False)]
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


def cell_settings(cells: Sequence[Cell], overrides: Sequence[str], compose: Compose) -> list[Cell]:
    """Return the cells carrying their composed configs (one composition per method × task)."""
    cache: dict[tuple[str, str], Mapping[str, Any]] = {}
    out = []
    for c in cells:
        key = (c.method, c.task)
        if key not in cache:
            cache[key] = compose([*overrides, f"method={c.method}", f"task={c.task}"])
        settings = copy.deepcopy(dict(cache[key]))
        settings["scene"] = {**dict(settings.get("scene") or {}), "id": c.scene}
        settings["seed"] = c.seed
        out.append(c.with_settings(settings))
    return out


def plan_ablation(overrides: Sequence[str], compose: Compose = compose_ablate) -> tuple[dict[str, Any], list[Cell]]:
    """Return the sweep's composed config and its cells (with settings); UserError if malformed."""
    overrides = list(overrides)
    check_overrides(overrides)
    cfg = dict(compose(overrides))
    spec = AblationSpec.from_mapping(cfg.get("ablation") or {})
    kept, dropped = usable_methods(spec.methods, cfg.get("llm"))
    backend = str((cfg.get("llm") or {}).get("backend") or "offline")
    if dropped:
        print(f"epog: leaving out {', '.join(dropped)}: they need a generative model and llm={backend} has none "
              "(run with llm=local or llm=litellm llm.model=... for their rows)", file=sys.stderr)
    same = bound_duplicates(kept, backend)
    if same:
        print(f"epog: leaving out {', '.join(same)}: with llm={backend} it is the epog row", file=sys.stderr)
    if dropped or same:
        spec = replace(spec, methods=tuple(m for m in kept if m not in same))
    cells = expand(spec, llm=llm_label(cfg.get("llm")))
    return cfg, cell_settings(cells, overrides, compose)


def ablate_command(overrides: Sequence[str], out: Path | None = None, *, compose: Compose = compose_ablate,
                   run_cell: Callable[[Cell], Mapping[str, Any]] = run_ablation_cell, progress: bool = True,
                   show_table: bool = True):
    """Run (or resume) the sweep into ``out`` (default: the config's ``out``), print a summary and
    the table; return the :class:`~epog_cli.bench.sweep.SweepSummary`. Exits with status 1 when
    some episodes crashed (their tracebacks are in ``DIR/errors/``; re-running retries them)."""
    from epog_cli.bench.sweep import run_sweep

    cfg, cells = plan_ablation(overrides, compose)
    if cells:
        from epog_cli.commands.run import print_model_line

        print_model_line(cfg.get("llm"))
    out_dir = Path(out) if out is not None else Path(str(cfg.get("out") or "results/ablate"))
    workers = cfg.get("workers", 1)
    if run_cell is run_ablation_cell:  # per-scene work is shared through a cache beside the records
        run_cell = functools.partial(run_ablation_cell, scene_cache=str(out_dir / "scene-cache"))
    if workers != 1 or cfg.get("launcher", "local") != "local":
        from epog_cli.bench.scene_cache import spread_by_scene

        cells = spread_by_scene(cells)
    summary = run_sweep(cells, run_cell, out_dir, launcher=str(cfg.get("launcher", "local")),
                        workers=workers if isinstance(workers, int) else -1, progress=progress, sweep_config=cfg,
                        dask_address=cfg.get("dask_address"), slurm=cfg.get("slurm") or {})
    print(f"{out_dir}: {summary.total} cells, {summary.skipped} already recorded, {summary.ran} run now"
          f"{f' ({len(summary.rerun_corrupt)} re-run: corrupt record)' if summary.rerun_corrupt else ''}; "
          f"{summary.succeeded} succeeded, {summary.failed} failed, {len(summary.errors)} crashed "
          f"[{summary.wall_time_s:.1f} s]", file=sys.stderr)
    if show_table and summary.succeeded + summary.failed:
        from epog_cli.commands.report import load_groups, print_rich

        print_rich(load_groups(out_dir, allow_mixed=True, warn=False))
    if summary.errors:
        for cid, msg in summary.errors[:5]:
            print(f"epog: cell {cid} crashed: {msg} (see {out_dir / 'errors' / (cid + '.txt')})", file=sys.stderr)
        print("epog: run the same `epog ablate` again to retry the crashed cells", file=sys.stderr)
        raise SystemExit(1)
    return summary
