"""Resumable sweeps (DESIGN.md §10): run cells, one atomically written record per cell.

The directory layout and manifest are in :mod:`epog_cli.bench.sweep_dir`, what a resumed sweep
re-runs in :mod:`epog_cli.bench.resume`, where cells run in :mod:`epog_cli.bench.launchers`.

A cell whose valid record exists is skipped, so a killed sweep resumes where it stopped; a
truncated, corrupt or mismatched record, or one that is not a result (``llm_error``, ``timeout``,
``interrupted``), re-runs. Records are written by the process that ran the episode (so a killed
coordinator loses nothing finished), except on a remote Dask scheduler, where the coordinator
writes them. A directory written with another code version, config or ablation is refused. A
circuit breaker stops the sweep after ``breaker_after`` cells in a row could not reach the model;
Ctrl-C or SIGTERM stops the workers at once and raises :class:`SweepInterrupted`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterator, Mapping, Sequence

from epog_cli.atomic import disk_full_error, dumps_canonical, is_disk_full, write_text_atomic
from epog_cli.bench.cells import Cell
from epog_cli.bench.launchers import LAUNCHERS, Outcome, RunCell, dispatch, submitit_executor
from epog_cli.bench.resume import plan_sweep
from epog_cli.bench.sweep_dir import (DirLock, SweepError, check_compatible, clear_error, note_error, record_path,
                                      records_dir, refuse_links, remove_stale_temps, sweep_manifest)
from epog_cli.interrupts import sigterm_interrupts
from epog_cli.llm.breaker import CircuitBreaker
from epog_cli.vocabulary import NOT_RESULTS


@dataclass(frozen=True)
class SweepSummary:
    """What a sweep did: cells in total, skipped (valid result found), run now, re-run because
    their record was corrupt, episodes succeeded/failed among the recorded results, crashed cells
    ``errors`` as (cell_id, message), cells whose record is not a result ``not_results`` as
    (cell_id, reason), records that re-ran because they were not results or named another cell,
    why the sweep stopped early (``stopped``: the circuit breaker) with the cells it did not run,
    and the wall time."""

    out_dir: Path
    total: int
    skipped: int
    ran: int
    rerun_corrupt: tuple[str, ...]
    succeeded: int
    failed: int
    errors: tuple[tuple[str, str], ...] = ()
    wall_time_s: float = 0.0
    not_results: tuple[tuple[str, str], ...] = ()
    rerun_not_results: int = 0
    rerun_mismatched: tuple[str, ...] = ()
    stopped: str | None = None
    not_run: int = 0

    @property
    def complete(self) -> bool:
        """Return whether every cell now has a valid record that is a result."""
        return not self.errors and not self.not_results and self.succeeded + self.failed == self.total


class SweepInterrupted(KeyboardInterrupt):
    """Ctrl-C or SIGTERM stopped the sweep: ``recorded`` of ``total`` cells hold records."""

    def __init__(self, signame: str, recorded: int, total: int) -> None:
        self.signame, self.recorded, self.total = signame, recorded, total
        super().__init__(f"{signame}: {recorded} of {total} cells recorded")


def _check_picklable(run_cell: RunCell) -> None:
    import pickle

    try:
        pickle.dumps(run_cell)
    except (pickle.PicklingError, AttributeError, TypeError) as e:
        raise TypeError(f"run_cell {run_cell!r} cannot be sent to worker processes ({e}); "
                        "use a module-level function or a functools.partial of one") from None


def _check_launch(launcher: str, workers: Any, run_cell: RunCell) -> None:
    if launcher not in LAUNCHERS:
        raise SweepError(f"launcher={launcher}", "is not a launcher", "use launcher=local, dask or slurm")
    if not isinstance(workers, int) or isinstance(workers, bool) or workers < 1:
        raise SweepError(f"workers={workers}", "must be an integer >= 1")
    if launcher != "local" or workers > 1:
        _check_picklable(run_cell)


@dataclass
class _Tally:
    results: dict[str, bool]
    not_results: dict[str, str]
    errors: list[tuple[str, str]]
    stopped: str | None = None
    finished: int = 0


def _consume(outcomes: Iterator[Outcome], tally: _Tally, out_dir: Path, bar, breaker: CircuitBreaker) -> None:
    """Fold the outcomes into ``tally`` until they end, the breaker opens or a set-up error
    comes back (re-raised after the launcher has stopped)."""
    user_error = None
    try:
        for out in outcomes:
            tally.finished += 1
            if out.record is None:
                if out.disk_full:  # its record could not be written: nor will the next one's
                    user_error = disk_full_error(out_dir)
                    break
                if out.user_error is not None:
                    user_error = out.user_error
                    break
                tally.errors.append((out.cell_id, out.error or "unknown error"))
                note_error(out_dir, out.cell_id, f"{out.error}\n\n{out.trace}")
                bar.advance(None)
                continue
            clear_error(out_dir, out.cell_id)
            reason = out.record.get("failure_reason")
            if reason in NOT_RESULTS:
                tally.not_results[out.cell_id] = reason
                bar.advance(None)
            else:
                tally.results[out.cell_id] = bool(out.record["success"])
                bar.advance(tally.results[out.cell_id])
            if breaker.observe(reason, out.record.get("error")):
                tally.stopped = (f"{breaker.consecutive} cells in a row could not get an answer from the model "
                                 f"(last: {str(breaker.last_error)[:300]})")
                break
    finally:
        close = getattr(outcomes, "close", None)
        if close is not None:
            close()  # stops the launcher's workers when it did not run to the end
    if user_error is not None:
        raise user_error


def run_sweep(cells: Sequence[Cell], run_cell: RunCell, out_dir: str | Path, launcher: str = "local",
              workers: int = 1, progress: bool = True, *, sweep_config: Mapping[str, Any] | None = None,
              dask_address: str | None = None, slurm: Mapping[str, Any] | None = None,
              cluster: str = "slurm", tasks_per_child: int | None = None, breaker_after: int = 0,
              on_tail: Callable[[], None] | None = None) -> SweepSummary:
    """Run every cell without a valid result in ``out_dir``; return a :class:`SweepSummary`.

    ``run_cell(cell) -> record dict`` must be picklable (a module-level function, or a
    ``functools.partial`` of one). ``launcher``: ``local`` (serial when ``workers == 1``, else a
    forkserver/spawn process pool whose processes are reused — the episode builds a fresh world
    each time — or replaced after ``tasks_per_child`` episodes, e.g. 1 for a fresh process each),
    ``dask`` (a LocalCluster of ``workers`` processes on 127.0.0.1, or ``dask_address``) or
    ``slurm`` (submitit; ``cluster="debug"``/``"local"`` run the same submission path here).
    ``breaker_after``: stop after that many cells in a row could not reach the model (0: never).
    ``on_tail``: called once in this process when a local pool has fewer cells left than workers
    (e.g. to import what comes after the sweep while a core is free).
    SweepError: unknown launcher, bad worker count, incompatible or busy directory; UserError: a set-up
    mistake a cell ran into; DiskFullError (a UserError, exit status 1): the disk filled up (the
    records written are whole; running again resumes). SweepInterrupted: Ctrl-C or SIGTERM (workers stopped, lock released).
    """
    _check_launch(launcher, workers, run_cell)
    out_dir = Path(out_dir)
    if launcher == "slurm":
        submitit_executor(out_dir, workers, cluster, slurm)  # fails early (SweepError) without SLURM
    t0 = time.perf_counter()
    manifest = sweep_manifest(cells, sweep_config)
    out_dir.mkdir(parents=True, exist_ok=True)
    refuse_links(out_dir)
    with DirLock(out_dir), sigterm_interrupts() as signals:
        merged = check_compatible(out_dir, manifest)
        try:
            write_text_atomic(out_dir / "sweep.json", dumps_canonical(merged), within=out_dir)
        except OSError as e:
            raise disk_full_error(out_dir) if is_disk_full(e) else e from None
        records_dir(out_dir).mkdir(exist_ok=True)
        remove_stale_temps(out_dir)
        plan = plan_sweep(cells, out_dir)
        total = len(plan.done) + len(plan.todo)
        tally = _Tally(dict(plan.done), {}, [])
        options = {"dask_address": dask_address, "slurm": slurm, "cluster": cluster, "tasks_per_child": tasks_per_child,
                   "on_tail": on_tail}
        try:
            with sweep_progress_for(total, len(plan.done), progress) as bar:
                if plan.todo:
                    outcomes = dispatch(plan.todo, run_cell, str(out_dir), launcher, workers, options)
                    _consume(outcomes, tally, out_dir, bar, CircuitBreaker(int(breaker_after)))
        except OSError as e:
            if not is_disk_full(e):
                raise
            remove_stale_temps(out_dir)
            raise disk_full_error(out_dir) from None
        except KeyboardInterrupt:
            remove_stale_temps(out_dir)
            recorded = sum(record_path(out_dir, cid).exists() for cid, _ in plan.todo) + len(plan.done)
            raise SweepInterrupted(signals[0] if signals else "SIGINT", recorded, total) from None
    succeeded = sum(tally.results.values())
    return SweepSummary(out_dir=out_dir, total=total, skipped=len(plan.done),
                        ran=tally.finished - len(tally.errors), rerun_corrupt=tuple(plan.corrupt),
                        succeeded=succeeded, failed=len(tally.results) - succeeded, errors=tuple(sorted(tally.errors)),
                        wall_time_s=time.perf_counter() - t0, not_results=tuple(sorted(tally.not_results.items())),
                        rerun_not_results=len(plan.not_results), rerun_mismatched=tuple(plan.mismatched),
                        stopped=tally.stopped, not_run=len(plan.todo) - tally.finished)


def sweep_progress_for(total: int, done: int, enabled: bool):
    """Return the progress context for a sweep (see :func:`epog_cli.bench.progress.sweep_progress`)."""
    from epog_cli.bench.progress import sweep_progress

    return sweep_progress(total, done, enabled)
