"""Resumable sweeps (DESIGN.md §10): run cells, one atomically written record per cell.

Layout of a sweep directory::

    out_dir/sweep.json                 composed config, versions, git commit, compatibility fingerprint
    out_dir/records/<cell_id>.json     one record per finished cell
    out_dir/errors/<cell_id>.txt       traceback of a cell whose episode crashed (re-runs on resume)

A cell whose valid record exists is skipped, so a killed sweep resumes where it stopped; a
truncated or corrupt record is detected and only its cell re-runs. Records are written by the
process that ran the episode (so a killed coordinator loses nothing finished), except on a remote
Dask scheduler, where the coordinator writes them. A directory written with another code version
or config is refused.
"""

from __future__ import annotations

import json
import multiprocessing
import os
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterator, Mapping, Sequence

from epog_cli.atomic import dumps_canonical, write_text_atomic
from epog_cli.bench.cells import Cell, cell_id, fingerprint, method_fingerprint, strip_config
from epog_cli.bench.records import SCHEMA, code_version, provenance, read_record, validate_record, write_record
from epog_cli.errors import UserError

SWEEP_FORMAT = "epog-sweep/1"
LAUNCHERS = ("local", "dask", "slurm")

RunCell = Callable[[Cell], Mapping[str, Any]]


@dataclass(frozen=True)
class SweepSummary:
    """What a sweep did: cells in total, skipped (valid record found), run now, re-run because
    their record was corrupt, episodes succeeded/failed among all recorded cells, crashed cells
    ``errors`` as (cell_id, message), and the wall time."""

    out_dir: Path
    total: int
    skipped: int
    ran: int
    rerun_corrupt: tuple[str, ...]
    succeeded: int
    failed: int
    errors: tuple[tuple[str, str], ...] = ()
    wall_time_s: float = 0.0

    @property
    def complete(self) -> bool:
        """Return whether every cell now has a valid record."""
        return not self.errors and self.succeeded + self.failed == self.total


@dataclass(frozen=True)
class _Outcome:
    cell_id: str
    record: dict[str, Any] | None
    error: str | None = None
    trace: str = ""


@dataclass
class _Plan:
    todo: list[tuple[str, Cell]] = field(default_factory=list)
    done: dict[str, bool] = field(default_factory=dict)  # cell id -> success
    corrupt: list[str] = field(default_factory=list)


def records_dir(out_dir: str | Path) -> Path:
    """Return the folder holding a sweep's records."""
    return Path(out_dir) / "records"


def record_path(out_dir: str | Path, cid: str) -> Path:
    """Return the path of cell ``cid``'s record in sweep ``out_dir``."""
    return records_dir(out_dir) / f"{cid}.json"


def complete_record(raw: Mapping[str, Any], cell: Cell, cid: str, wall_time_s: float) -> dict[str, Any]:
    """Return the episode's record completed by the sweep and validated (RecordError if invalid).

    The cell fixes the identity fields (cell_id, scene, task, method, llm, seed) and ``config``
    (the settings its id hashed, when it carries any); ``schema``, ``versions``, ``git_commit`` and
    ``wall_time_s`` are filled in when missing.
    """
    rec = dict(raw)
    rec.update(cell_id=cid, scene=cell.scene, task=cell.task, method=cell.method, llm=cell.llm, seed=cell.seed)
    settings = cell.settings()
    if settings or "config" not in rec:
        rec["config"] = settings
    prov = provenance()
    rec.setdefault("schema", SCHEMA)
    rec.setdefault("versions", prov["versions"])
    rec.setdefault("git_commit", prov["git_commit"])
    rec.setdefault("wall_time_s", wall_time_s)
    return validate_record(rec).to_dict()


def execute_cell(run_cell: RunCell, cell: Cell, cid: str, out_dir: str | None) -> dict[str, Any]:
    """Run one cell and return its validated record; write it atomically when ``out_dir`` is set.

    Module-level so every launcher can pickle it.
    """
    t0 = time.perf_counter()
    raw = run_cell(cell)
    rec = complete_record(raw, cell, cid, time.perf_counter() - t0)
    if out_dir is not None:
        write_record(record_path(out_dir, cid), rec)
    return rec


def _unique(cells: Sequence[Cell]) -> list[tuple[str, Cell]]:
    seen: dict[str, Cell] = {}
    for c in cells:
        seen.setdefault(cell_id(c), c)
    return list(seen.items())


def plan_sweep(cells: Sequence[Cell], out_dir: str | Path) -> _Plan:
    """Return which cells still need running: no record, or a corrupt/mismatched one."""
    plan = _Plan()
    for cid, cell in _unique(cells):
        path = record_path(out_dir, cid)
        rec = read_record(path, expected_id=cid) if path.exists() else None
        if rec is not None:
            plan.done[cid] = rec.success
        else:
            if path.exists():
                plan.corrupt.append(cid)
            plan.todo.append((cid, cell))
    return plan


def sweep_manifest(cells: Sequence[Cell], sweep_config: Mapping[str, Any] | None) -> dict[str, Any]:
    """Return the sweep.json content for these cells: composed config, versions, git commit, and
    the compatibility ``fingerprint`` plus one config hash per method."""
    fps = {fingerprint(c.settings()) for c in cells}
    if len(fps) > 1:
        raise ValueError("the cells of one sweep differ outside scene/task/method/seed; split the sweep")
    prov = provenance()
    return {"format": SWEEP_FORMAT, "schema": SCHEMA, "code_version": code_version(),
            "fingerprint": fps.pop() if fps else fingerprint({}),
            "methods": {c.method: method_fingerprint(c.settings()) for c in sorted(cells, key=lambda c: c.method)},
            "config": strip_config(sweep_config or {}), "versions": prov["versions"],
            "git_commit": prov["git_commit"]}


def check_compatible(out_dir: str | Path, manifest: Mapping[str, Any]) -> dict[str, Any]:
    """Return the manifest merged with the directory's sweep.json; UserError if incompatible.

    Compatible: same code version, schema and fingerprint, and the same config for every method
    both ran. A directory with records but no sweep.json is refused too.
    """
    path = Path(out_dir) / "sweep.json"
    if not path.exists():
        if records_dir(out_dir).is_dir() and any(records_dir(out_dir).glob("*.json")):
            raise UserError(str(out_dir), "holds records but no sweep.json, so they cannot be checked",
                            "choose another --out directory")
        return dict(manifest)
    try:
        old = json.loads(path.read_text(encoding="utf-8"))
        old_fp, old_methods = old["fingerprint"], dict(old.get("methods", {}))
    except (OSError, ValueError, KeyError, TypeError):
        raise UserError(str(path), "is not a readable sweep manifest", "choose another --out directory") from None
    fix = "use another --out directory, or the code version and overrides that wrote it"
    if old.get("code_version") != manifest["code_version"] or old.get("schema") != manifest["schema"]:
        raise UserError(str(out_dir), f"was written by epog {old.get('code_version')} (records "
                        f"{old.get('schema')}), this is epog {manifest['code_version']} ({manifest['schema']})", fix)
    if old_fp != manifest["fingerprint"]:
        raise UserError(str(out_dir), f"was swept with another config (fingerprint {old_fp}, now "
                        f"{manifest['fingerprint']})", fix)
    for m, h in manifest["methods"].items():
        if m in old_methods and old_methods[m] != h:
            raise UserError(str(out_dir), f"ran method {m!r} with another method config", fix)
    merged = dict(manifest)
    merged["methods"] = dict(sorted({**old_methods, **manifest["methods"]}.items()))
    return merged


class _DirLock:
    """An exclusive lock on a sweep directory, released when the process ends (even by SIGKILL)."""

    def __init__(self, out_dir: Path) -> None:
        self.path = out_dir / ".sweep.lock"
        self.fd: int | None = None

    def __enter__(self) -> "_DirLock":
        import fcntl

        self.fd = os.open(self.path, os.O_CREAT | os.O_RDWR, 0o644)
        try:
            fcntl.flock(self.fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(self.fd)
            raise UserError(str(self.path.parent), "another sweep is running in this directory",
                            "wait for it, or choose another --out directory") from None
        return self

    def __exit__(self, *exc: object) -> None:
        if self.fd is not None:
            os.close(self.fd)


def _remove_stale_temps(out_dir: Path) -> None:
    for tmp in records_dir(out_dir).glob(".*.tmp"):
        try:
            tmp.unlink()
        except FileNotFoundError:
            pass


def _safe(run_cell: RunCell, cell: Cell, cid: str, write_dir: str | None) -> _Outcome:
    try:
        return _Outcome(cid, execute_cell(run_cell, cell, cid, write_dir))
    except Exception as e:  # a crashing episode must not stop the sweep; it re-runs on resume
        return _Outcome(cid, None, f"{type(e).__name__}: {e}", traceback.format_exc())


def _run_serial(jobs, run_cell, out_dir: str) -> Iterator[_Outcome]:
    for cid, cell in jobs:
        yield _safe(run_cell, cell, cid, out_dir)


def _run_pool(jobs, run_cell, out_dir: str, workers: int, tasks_per_child: int | None) -> Iterator[_Outcome]:
    from concurrent.futures import ProcessPoolExecutor, as_completed

    ctx = _pool_context(run_cell)
    with ProcessPoolExecutor(max_workers=workers, mp_context=ctx, max_tasks_per_child=tasks_per_child) as pool:
        futures = {pool.submit(execute_cell, run_cell, cell, cid, out_dir): cid for cid, cell in jobs}
        for fut in as_completed(futures):
            yield _outcome_of(futures[fut], fut.result)


def _pool_context(run_cell: RunCell):
    """Return the multiprocessing context of the local pool: ``forkserver`` (a clean server
    process that has imported the sweep code and the episode's module once, so a fresh process
    per episode is cheap), else ``spawn``."""
    if "forkserver" in multiprocessing.get_all_start_methods():
        ctx = multiprocessing.get_context("forkserver")
        module = getattr(getattr(run_cell, "func", run_cell), "__module__", None)
        preload = ["epog_cli.bench.sweep"] + ([module] if module and module != "__main__" else [])
        ctx.set_forkserver_preload(preload)
        return ctx
    return multiprocessing.get_context("spawn")


def _outcome_of(cid: str, result: Callable[[], dict[str, Any]]) -> _Outcome:
    try:
        return _Outcome(cid, result())
    except Exception as e:
        return _Outcome(cid, None, f"{type(e).__name__}: {e}", "".join(traceback.format_exception(e)))


def _run_dask(jobs, run_cell, out_dir: str, workers: int, address: str | None) -> Iterator[_Outcome]:
    import logging

    from distributed import Client, LocalCluster, as_completed

    cluster = None
    if address is None:
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                               dashboard_address=None, silence_logs=logging.ERROR)
    client = Client(cluster if cluster is not None else address)
    write_dir = out_dir if cluster is not None else None  # a remote worker may not share our disk
    try:
        futures = {client.submit(execute_cell, run_cell, cell, cid, write_dir, key=f"epog-cell-{cid}", pure=False): cid
                   for cid, cell in jobs}
        for fut in as_completed(list(futures)):
            cid = futures[fut]
            out = _outcome_of(cid, fut.result)
            if write_dir is None and out.record is not None:
                write_record(record_path(out_dir, cid), out.record)
            yield out
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def submitit_executor(out_dir: str | Path, workers: int, cluster: str = "slurm",
                      params: Mapping[str, Any] | None = None):
    """Return the submitit executor of a sweep: jobs' folders under ``out_dir/submitit/``, one CPU
    per episode, at most ``workers`` array tasks at once, the user's ``slurm`` settings applied.

    UserError when ``cluster="slurm"`` and this machine has no SLURM (``srun`` not found).
    """
    import shutil

    import submitit

    if cluster == "slurm" and shutil.which("srun") is None:
        raise UserError("launcher=slurm", "SLURM is not available on this machine (no srun on PATH)",
                        "run `epog ablate` on the cluster's login node, or use launcher=local or dask")
    executor = submitit.AutoExecutor(folder=str(Path(out_dir) / "submitit" / "%j"), cluster=cluster)
    executor.update_parameters(**slurm_parameters(params or {}, workers, cluster))
    return executor


def _run_submitit(jobs, run_cell, out_dir: str, workers: int, cluster: str,
                  params: Mapping[str, Any]) -> Iterator[_Outcome]:
    executor = submitit_executor(out_dir, workers, cluster, params)
    cids = [cid for cid, _ in jobs]
    submitted = executor.map_array(execute_cell, [run_cell] * len(jobs), [c for _, c in jobs], cids,
                                   [out_dir] * len(jobs))
    for cid, job in zip(cids, submitted):
        yield _outcome_of(cid, job.result)


def slurm_parameters(params: Mapping[str, Any], workers: int, cluster: str = "slurm") -> dict[str, Any]:
    """Return submitit executor parameters: one CPU per episode, ``workers`` array tasks at a time,
    plus the user's ``slurm`` config (``partition``, ``timeout_min``, ``mem_gb``...; slurm-only keys
    get submitit's ``slurm_`` prefix and are dropped for the local/debug executors)."""
    generic = {"timeout_min", "mem_gb", "cpus_per_task", "name", "nodes", "tasks_per_node", "gpus_per_node"}
    out: dict[str, Any] = {"name": "epog-sweep", "cpus_per_task": 1, "timeout_min": 60}
    if cluster == "slurm":
        out["slurm_array_parallelism"] = max(1, workers)
    for k, v in params.items():
        if v is None:  # unset in the config: submitit's / the cluster's default
            continue
        if k in generic:
            out[k] = v
        elif cluster == "slurm":
            out[k if k.startswith("slurm_") else f"slurm_{k}"] = v
    return out


def _dispatch(jobs, run_cell, out_dir: str, launcher: str, workers: int, options: Mapping[str, Any]):
    if launcher == "local":
        if workers <= 1:
            return _run_serial(jobs, run_cell, out_dir)
        return _run_pool(jobs, run_cell, out_dir, workers, options.get("tasks_per_child"))
    if launcher == "dask":
        return _run_dask(jobs, run_cell, out_dir, workers, options.get("dask_address"))
    return _run_submitit(jobs, run_cell, out_dir, workers, options.get("cluster", "slurm"), options.get("slurm") or {})


def _note_error(out_dir: Path, out: _Outcome) -> None:
    write_text_atomic(out_dir / "errors" / f"{out.cell_id}.txt", f"{out.error}\n\n{out.trace}")


def run_sweep(cells: Sequence[Cell], run_cell: RunCell, out_dir: str | Path, launcher: str = "local",
              workers: int = 1, progress: bool = True, *, sweep_config: Mapping[str, Any] | None = None,
              dask_address: str | None = None, slurm: Mapping[str, Any] | None = None,
              cluster: str = "slurm", tasks_per_child: int | None = None) -> SweepSummary:
    """Run every cell without a valid record in ``out_dir``; return a :class:`SweepSummary`.

    ``run_cell(cell) -> record dict`` must be picklable (a module-level function, or a
    ``functools.partial`` of one). ``launcher``: ``local`` (serial when ``workers == 1``, else a
    forkserver/spawn process pool whose processes are reused — the episode builds a fresh world
    each time — or replaced after ``tasks_per_child`` episodes, e.g. 1 for a fresh process each),
    ``dask`` (a LocalCluster of ``workers`` processes on 127.0.0.1, or ``dask_address``) or
    ``slurm`` (submitit; ``cluster="debug"``/``"local"`` run the same submission path here).
    UserError: unknown launcher, bad worker count, incompatible or busy directory.
    """
    if launcher not in LAUNCHERS:
        raise UserError(f"launcher={launcher}", "is not a launcher", "use launcher=local, dask or slurm")
    if not isinstance(workers, int) or isinstance(workers, bool) or workers < 1:
        raise UserError(f"workers={workers}", "must be an integer >= 1")
    if launcher != "local" or workers > 1:
        _check_picklable(run_cell)
    out_dir = Path(out_dir)
    if launcher == "slurm":
        submitit_executor(out_dir, workers, cluster, slurm)  # fails early (UserError) without SLURM
    t0 = time.perf_counter()
    manifest = sweep_manifest(cells, sweep_config)
    out_dir.mkdir(parents=True, exist_ok=True)
    with _DirLock(out_dir):
        merged = check_compatible(out_dir, manifest)
        write_text_atomic(out_dir / "sweep.json", dumps_canonical(merged))
        records_dir(out_dir).mkdir(exist_ok=True)
        _remove_stale_temps(out_dir)
        plan = plan_sweep(cells, out_dir)
        total = len(plan.done) + len(plan.todo)
        outcomes = dict(plan.done)
        errors: list[tuple[str, str]] = []
        options = {"dask_address": dask_address, "slurm": slurm, "cluster": cluster, "tasks_per_child": tasks_per_child}
        with sweep_progress_for(total, len(plan.done), progress) as bar:
            if plan.todo:
                for out in _dispatch(plan.todo, run_cell, str(out_dir), launcher, workers, options):
                    if out.record is None:
                        errors.append((out.cell_id, out.error or "unknown error"))
                        _note_error(out_dir, out)
                        bar.advance(None)
                    else:
                        outcomes[out.cell_id] = bool(out.record["success"])
                        _clear_error(out_dir, out.cell_id)
                        bar.advance(outcomes[out.cell_id])
    succeeded = sum(outcomes.values())
    return SweepSummary(out_dir=out_dir, total=total, skipped=len(plan.done), ran=len(plan.todo) - len(errors),
                        rerun_corrupt=tuple(plan.corrupt), succeeded=succeeded,
                        failed=len(outcomes) - succeeded, errors=tuple(sorted(errors)),
                        wall_time_s=time.perf_counter() - t0)


def _check_picklable(run_cell: RunCell) -> None:
    import pickle

    try:
        pickle.dumps(run_cell)
    except (pickle.PicklingError, AttributeError, TypeError) as e:
        raise TypeError(f"run_cell {run_cell!r} cannot be sent to worker processes ({e}); "
                        "use a module-level function or a functools.partial of one") from None


def _clear_error(out_dir: Path, cid: str) -> None:
    try:
        (out_dir / "errors" / f"{cid}.txt").unlink()
    except FileNotFoundError:
        pass


def sweep_progress_for(total: int, done: int, enabled: bool):
    """Return the progress context for a sweep (see :func:`epog_cli.bench.progress.sweep_progress`)."""
    from epog_cli.bench.progress import sweep_progress

    return sweep_progress(total, done, enabled)
