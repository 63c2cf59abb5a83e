"""Where a sweep's cells run: serially, in a local process pool, on Dask, or through submitit
(SLURM). Each launcher yields one :class:`Outcome` per cell as cells finish.

Interruption (DESIGN.md §10): pool workers ignore SIGINT, so a Ctrl-C reaches the coordinator
only; when the coordinator stops consuming (Ctrl-C, SIGTERM, the circuit breaker, a set-up error)
the pool's workers are terminated at once, queued cells never start, and records are only ever
written atomically, so no half record is left. A coordinator that is killed outright (SIGKILL, the
OOM killer) takes its workers with it (:func:`die_with`), and with them the forkserver and the
resource tracker, which live only as long as a process holds their pipes.
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import signal
import threading
import time
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterator, Mapping

from epog_cli.bench.cells import Cell
from epog_cli.bench.pool_server import set_parent_death_signal
from epog_cli.bench.records import write_record
from epog_cli.bench.resume import complete_record, recorded
from epog_cli.bench.sweep_dir import SweepError, record_path
from epog_cli.errors import UserError

LAUNCHERS = ("local", "dask", "slurm")
log = logging.getLogger("epog.sweep")
KILL_GRACE_S = 2.0

RunCell = Callable[[Cell], Mapping[str, Any]]


@dataclass(frozen=True)
class Outcome:
    """One cell's result: its record, or the error it raised (``user_error`` for a set-up
    mistake that stops the sweep)."""

    cell_id: str
    record: dict[str, Any] | None
    error: str | None = None
    trace: str = ""
    user_error: UserError | None = None
    disk_full: bool = False  # the error was a full disk (the sweep stops: DiskFullError)


def execute_cell(run_cell: RunCell, cell: Cell, cid: str, out_dir: str | None) -> dict[str, Any]:
    """Run one cell and return its validated record; write it atomically when ``out_dir`` is set.

    Module-level so every launcher can pickle it.
    """
    t0 = time.perf_counter()
    raw = run_cell(cell)
    rec = complete_record(raw, cell, cid, time.perf_counter() - t0)
    if out_dir is not None:
        write_record(record_path(out_dir, cid), rec, within=out_dir)
    return rec


def _failed(cid: str, e: Exception) -> Outcome:
    """Return the Outcome of cell ``cid`` that ended with ``e`` (its traceback as the trace)."""
    from epog_cli.atomic import is_disk_full

    return Outcome(cid, None, f"{type(e).__name__}: {e}", "".join(traceback.format_exception(e)),
                   e if isinstance(e, UserError) else None, is_disk_full(e))


def _safe(run_cell: RunCell, cell: Cell, cid: str, write_dir: str | None) -> Outcome:
    try:
        return Outcome(cid, execute_cell(run_cell, cell, cid, write_dir))
    except Exception as e:  # a crashing episode must not stop the sweep; it re-runs on resume
        return _failed(cid, e)


def outcome_of(cid: str, result: Callable[[], dict[str, Any]]) -> Outcome:
    """Return the Outcome of calling ``result`` (a future's ``result``)."""
    try:
        return Outcome(cid, result())
    except Exception as e:
        return _failed(cid, e)


def run_serial(jobs, run_cell: RunCell, out_dir: str) -> Iterator[Outcome]:
    """Yield the outcome of each job, run in this process."""
    for cid, cell in jobs:
        yield _safe(run_cell, cell, cid, out_dir)


_DONE = None  # in a pool worker: the queue each finished cell's Outcome goes to (per-cell progress)
_STARTED = None  # in a pool worker: the queue each cell's Started note goes to, before it runs


@dataclass(frozen=True)
class Started:
    """A pool worker's note that process ``pid`` begins cell ``cell_id`` (sent synchronously, so
    the coordinator knows which cell a worker had when it died)."""

    cell_id: str
    pid: int


class WorkerDied(RuntimeError):
    """The pool worker running a cell died (killed, out of memory, crashed in C code)."""


def worker_init(done=None, coordinator: int | None = None, started=None) -> None:
    """Set up a pool worker: ignore SIGINT (the coordinator stops the workers), die on SIGTERM and
    with the ``coordinator`` process (its pid); ``done``: the queue to report each finished cell
    on, ``started``: each cell as it begins (:func:`execute_group`)."""
    global _DONE, _STARTED
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    _DONE, _STARTED = done, started
    if coordinator is not None:
        die_with(coordinator)


EXIT_ORPHANED = 70  # a worker's exit status when its coordinator died first


def die_with(pid: int) -> None:
    """Make this process end (``os._exit``) as soon as process ``pid`` ends, however it ends.

    A forkserver's worker is the server's child, not the coordinator's, and the server lives as
    long as its children do, so the parent-death signal alone would never fire: a daemon thread
    waits on the coordinator's pidfd (Linux 5.3+; elsewhere it polls every 0.5 s). The parent-death
    signal (``prctl(PR_SET_PDEATHSIG, SIGKILL)``, Linux) is set too, for a ``spawn`` pool, whose
    workers are the coordinator's children."""
    set_parent_death_signal(signal.SIGKILL)
    try:
        fd: int | None = os.pidfd_open(pid)
    except ProcessLookupError:  # gone already
        os._exit(EXIT_ORPHANED)
    except (AttributeError, OSError):  # no pidfd here
        fd = None
    threading.Thread(target=_exit_when_gone, args=(pid, fd), name="epog-coordinator-watch", daemon=True).start()


def _exit_when_gone(pid: int, fd: int | None) -> None:
    import select

    if fd is not None:
        select.select([fd], [], [])  # a pidfd turns readable when its process has ended
    else:
        while True:
            time.sleep(0.5)
            try:
                os.kill(pid, 0)
            except ProcessLookupError:
                break
            except PermissionError:  # alive, another user's (cannot be ours, but do not exit)
                pass
    os._exit(EXIT_ORPHANED)


def stop_pool(pool) -> None:
    """Terminate the pool's worker processes at once (SIGKILL after a grace period), drop queued
    work and shut the pool down without waiting for it."""
    procs = list((getattr(pool, "_processes", None) or {}).values())
    for p in procs:
        if p.is_alive():
            p.terminate()
    deadline = time.monotonic() + KILL_GRACE_S
    for p in procs:
        p.join(max(0.0, deadline - time.monotonic()))
        if p.is_alive():
            p.kill()
            p.join(1.0)
    pool.shutdown(wait=False, cancel_futures=True)


def scene_key(cell: Cell) -> tuple:
    """Return what a cell shares its PyBullet bodies with: (scene, task). Each seed's per-scene
    work differs but stays in the scene cache's memory (a few entries) while the run lasts; with
    the seed in the key, a sweep of several seeds (seeds vary fastest, ``cells.expand``) would
    have runs of one cell."""
    return (cell.scene, cell.task)


def scene_groups(jobs) -> list[list]:
    """Return ``jobs`` cut into runs of consecutive jobs of one :func:`scene_key`, in order."""
    groups: list[list] = []
    for job in jobs:
        if groups and scene_key(groups[-1][-1][1]) == scene_key(job[1]):
            groups[-1].append(job)
        else:
            groups.append([job])
    return groups


def execute_group(run_cell: RunCell, jobs, out_dir: str | None) -> list[Outcome]:
    """Run the jobs (cid, cell) of one scene group in turn in this process, each record written
    atomically as soon as its cell ends (and its Outcome put on the worker's queue, if any);
    return their outcomes, up to the first set-up error (which stops the sweep). Module-level so
    the pool can pickle it."""
    out = []
    for cid, cell in jobs:
        if _STARTED is not None:
            _STARTED.put(Started(cid, os.getpid()))
        out.append(_safe(run_cell, cell, cid, out_dir))
        if _DONE is not None:
            _DONE.put(out[-1])
        if out[-1].user_error is not None:
            break
    return out


MAX_POOLS = 20  # pools one sweep may start (a new one after each worker death) before it gives up


def run_pool(jobs, run_cell: RunCell, out_dir: str, workers: int, tasks_per_child: int | None,
             on_tail: Callable[[], None] | None = None) -> Iterator[Outcome]:
    """Yield the outcome of each job as it finishes in a local process pool of ``workers``;
    ``on_tail`` is called once, here, as soon as fewer pool tasks are left than workers (a core
    idles).

    Each run of consecutive jobs of one (scene, task) is one pool task, run in order by one
    worker (:func:`execute_group`): its episodes share the scene's work in memory and take over the
    PyBullet bodies of the one before (``executor.world``), as in a serial sweep. Each cell's
    outcome still comes as soon as it ends (through a queue). With ``tasks_per_child`` (a fresh
    process after so many episodes) every job is its own task.

    A worker that dies (the OOM killer, a crash in C code) breaks the whole pool — Python's pool
    then fails every task and ends the other workers — so only the cell the dead worker had is
    marked (:class:`WorkerDied`; its record when it had written one), and every cell not done yet
    goes on in a new pool (at most :data:`MAX_POOLS` in all)."""
    ctx = pool_context(run_cell)
    todo = [[job] for job in jobs] if tasks_per_child else scene_groups(jobs)
    seen: set[str] = set()
    tail = [on_tail]
    for _ in range(MAX_POOLS):
        todo = yield from _pool_pass(todo, run_cell, out_dir, workers, tasks_per_child, ctx, seen, tail)
        if not todo:
            return
        log.warning("a pool worker died; the %d cell(s) not done go on in a new pool", sum(len(g) for g in todo))
    for cid, cell in (job for group in todo for job in group):
        yield _recorded_or_failed(out_dir, cid, cell, WorkerDied(f"pool workers died {MAX_POOLS} times"))


def _pool_pass(groups, run_cell: RunCell, out_dir: str, workers: int, tasks_per_child: int | None, ctx,
               seen: set[str], tail: list):
    """Run ``groups`` in one pool, yielding outcomes; return the groups (their cells not done)
    left when a worker died and broke the pool, else ``[]`` (a generator: ``yield from`` it).
    Each pool has queues of its own: a worker killed while writing may leave a queue's lock held."""
    import queue
    from concurrent.futures import ProcessPoolExecutor
    from concurrent.futures.process import BrokenProcessPool

    done, started = ctx.Queue(), ctx.SimpleQueue()
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=worker_init,
                               initargs=(done, os.getpid(), started), max_tasks_per_child=tasks_per_child)
    procs: dict[int, Any] = {}  # every worker this pool had, by pid
    running: dict[int, str] = {}  # the cell each worker began last
    finished = False

    def fresh(outcomes):  # each cell once: from the queue, or from its group's result if that came first
        while not started.empty():
            note = started.get()
            running[note.pid] = note.cell_id
        for o in outcomes:
            if o.cell_id not in seen:
                seen.add(o.cell_id)
                yield o

    try:
        pending = {pool.submit(execute_group, run_cell, group, out_dir): group for group in groups}
        while pending:
            procs.update(getattr(pool, "_processes", None) or {})
            try:
                yield from fresh([done.get(timeout=0.05)])
            except queue.Empty:
                yield from fresh([])
            for fut in [f for f in pending if f.done()]:
                yield from fresh(_drained(done))  # what the group's worker reported before it ended
                group = pending.pop(fut)
                if tail[0] is not None and len(pending) < workers:
                    tail[0], run_tail = None, tail[0]
                    run_tail()
                try:
                    outcomes = fut.result()
                except BrokenProcessPool:  # a worker died: every task of this pool fails alike
                    left = [group, *pending.values()]
                    for p in procs.values():  # the pool ends the others (SIGTERM): let them go
                        p.join(KILL_GRACE_S)
                    yield from fresh(_drained(done))  # what they reported meanwhile
                    dead = _cells_of_dead_workers(procs, running, seen)
                    yield from fresh(_recorded_or_failed(out_dir, cid, cell, WorkerDied(dead[cid]))
                                     for g in left for cid, cell in g if cid in dead)
                    return [kept for g in left if (kept := [job for job in g if job[0] not in seen])]
                except Exception as e:  # the task itself failed: its unreported cells
                    outcomes = [_recorded_or_failed(out_dir, cid, cell, e) for cid, cell in group if cid not in seen]
                yield from fresh(outcomes)
        finished = True
        return []
    finally:
        if finished:
            pool.shutdown(wait=True)
        else:  # a worker died, the run was interrupted, or the consumer stopped early
            stop_pool(pool)
        done.close()
        started.close()


def _cells_of_dead_workers(procs: Mapping[int, Any], running: Mapping[int, str], seen: set[str]) -> dict[str, str]:
    """Return {cell id: what happened} for the cells whose worker died. The pool ends the other
    workers with SIGTERM when one dies, so a worker that ended otherwise is the one; when that
    cannot be told (all ended by SIGTERM), every cell in progress counts."""
    busy = {pid: cid for pid, cid in running.items() if cid not in seen}
    dead = {}
    for pid, cid in busy.items():
        code = getattr(procs.get(pid), "exitcode", None)
        if code is not None and code != -signal.SIGTERM:
            how = f"killed by signal {-code}" if code < 0 else f"exit status {code}"
            dead[cid] = (f"the pool worker running this cell died ({how}{', e.g. the out-of-memory killer' if code == -9 else ''}); "
                         "the sweep went on in a new pool")
    return dead or {cid: "the pool worker running this cell ended abruptly; the sweep went on in a new pool"
                    for cid in busy.values()}


def _drained(done) -> list[Outcome]:
    """Return the outcomes waiting on the workers' queue ``done`` now (without waiting)."""
    import queue

    out = []
    while True:
        try:
            out.append(done.get_nowait())
        except queue.Empty:
            return out


def _recorded_or_failed(out_dir: str, cid: str, cell: Cell, e: Exception) -> Outcome:
    """Return the Outcome of cell ``cid`` of a group whose worker died with ``e``: its record when
    the worker wrote one before dying (its report was lost with the process) — a valid result of
    this cell, as resume would keep it, never a record an earlier sweep left there (of another
    cell, or not a result: that is why the cell ran) — else ``e``."""
    _, rec = recorded(out_dir, cid, cell)
    return Outcome(cid, rec.to_dict()) if rec is not None else _failed(cid, e)


#: What the pool's server process imports once, so that every worker forked from it starts with
#: the episode's code and libraries loaded (PyBullet, networkx, numpy, pydantic; scipy for the
#: navigation maps a cold scene cache builds) instead of importing them itself.
EPISODE_MODULES = ("epog_cli.bench.episode", "epog_cli.bench.records", "epog_cli.bench.scene_cache",
                   "epog_cli.executor.world", "epog_cli.executor.inject", "epog_cli.planning.loop",
                   "epog_cli.methods", "epog_cli.methods.epog", "epog_cli.methods.explore_pog", "epog_cli.methods.oracle",
                   "epog_cli.llm.predictor", "epog_cli.scene.navigation", "scipy.sparse.csgraph")


def pool_context(run_cell: RunCell | None = None):
    """Return the multiprocessing context of the local pool: ``forkserver`` (a clean server
    process that has imported the sweep code, the episode's modules and the run_cell's module
    once, so a fresh process per episode is cheap), else ``spawn``."""
    if "forkserver" in multiprocessing.get_all_start_methods():
        ctx = multiprocessing.get_context("forkserver")
        module = getattr(getattr(run_cell, "func", run_cell), "__module__", None)
        preload = ["epog_cli.bench.pool_server", "epog_cli.bench.launchers", *EPISODE_MODULES] + (
            [module] if module and module != "__main__" else [])
        ctx.set_forkserver_preload(preload)
        return ctx
    return multiprocessing.get_context("spawn")


def start_pool_server(run_cell: RunCell | None = None) -> None:
    """Start the local pool's server process now (it imports the episode's modules on another
    core while this process composes the sweep's configs); a no-op without ``forkserver``."""
    ctx = pool_context(run_cell)
    if ctx.get_start_method() == "forkserver":
        from multiprocessing import forkserver

        forkserver.ensure_running()


def run_dask(jobs, run_cell: RunCell, out_dir: str, workers: int, address: str | None) -> Iterator[Outcome]:
    """Yield outcomes from a Dask LocalCluster of ``workers`` processes on 127.0.0.1, or from the
    scheduler at ``address`` (whose workers may not share our disk: the coordinator writes)."""
    import logging

    from distributed import Client, LocalCluster, as_completed

    cluster = None
    if address is None:
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                               dashboard_address=None, silence_logs=logging.ERROR)
    client = Client(cluster if cluster is not None else address)
    write_dir = out_dir if cluster is not None else None
    futures: dict = {}
    try:
        futures = {client.submit(execute_cell, run_cell, cell, cid, write_dir, key=f"epog-cell-{cid}", pure=False): cid
                   for cid, cell in jobs}
        for fut in as_completed(list(futures)):
            cid = futures[fut]
            out = outcome_of(cid, fut.result)
            if write_dir is None and out.record is not None:
                write_record(record_path(out_dir, cid), out.record, within=out_dir)
            yield out
    finally:
        client.cancel(list(futures))
        client.close()
        if cluster is not None:
            cluster.close()


def submitit_executor(out_dir: str | Path, workers: int, cluster: str = "slurm",
                      params: Mapping[str, Any] | None = None):
    """Return the submitit executor of a sweep: jobs' folders under ``out_dir/submitit/``, one CPU
    per episode, at most ``workers`` array tasks at once, the user's ``slurm`` settings applied.

    SweepError when ``cluster="slurm"`` and this machine has no SLURM (``srun`` not found).
    """
    import shutil

    import submitit

    if cluster == "slurm" and shutil.which("srun") is None:
        raise SweepError("launcher=slurm", "SLURM is not available on this machine (no srun on PATH)",
                        "run `epog ablate` on the cluster's login node, or use launcher=local or dask")
    executor = submitit.AutoExecutor(folder=str(Path(out_dir) / "submitit" / "%j"), cluster=cluster)
    executor.update_parameters(**slurm_parameters(params or {}, workers, cluster))
    return executor


def run_submitit(jobs, run_cell: RunCell, out_dir: str, workers: int, cluster: str,
                 params: Mapping[str, Any]) -> Iterator[Outcome]:
    """Yield outcomes of the jobs submitted as one submitit array (cancelled if interrupted)."""
    executor = submitit_executor(out_dir, workers, cluster, params)
    cids = [cid for cid, _ in jobs]
    submitted = executor.map_array(execute_cell, [run_cell] * len(jobs), [c for _, c in jobs], cids,
                                   [out_dir] * len(jobs))
    finished = False
    try:
        for cid, job in zip(cids, submitted):
            yield outcome_of(cid, job.result)
        finished = True
    finally:
        if not finished:
            for job in submitted:
                try:
                    job.cancel(check=False)
                except Exception:  # a job that already ended
                    pass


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


def dispatch(jobs, run_cell: RunCell, out_dir: str, launcher: str, workers: int,
             options: Mapping[str, Any]) -> Iterator[Outcome]:
    """Return the outcome iterator of the launcher that ``launcher`` names."""
    if launcher == "local":
        if workers <= 1:
            return run_serial(jobs, run_cell, out_dir)
        return run_pool(jobs, run_cell, out_dir, workers, options.get("tasks_per_child"), options.get("on_tail"))
    if launcher == "dask":
        return run_dask(jobs, run_cell, out_dir, workers, options.get("dask_address"))
    return run_submitit(jobs, run_cell, out_dir, workers, options.get("cluster", "slurm"), options.get("slurm") or {})
