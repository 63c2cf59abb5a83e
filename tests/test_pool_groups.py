"""A local pool runs each (scene, task) group of cells in one worker, in the given order (so
its episodes share the scene's work and PyBullet bodies as in a serial sweep), with the same
records as a serial sweep."""

from __future__ import annotations

import sys
from functools import partial
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from pool_doubles import dying_run_cell, gated_run_cell, pid_run_cell  # noqa: E402
from test_sweep_doubles import grid_cells, records_without_times  # noqa: E402

from epog_cli.bench.launchers import execute_group, run_pool, scene_groups  # noqa: E402
from epog_cli.bench.sweep import run_sweep  # noqa: E402
from epog_cli.errors import UserError  # noqa: E402


def test_scene_groups_are_the_runs_of_one_scene_and_task():
    cells = grid_cells(scenes=2, tasks=("breakfast", "bath"))
    jobs = [(str(i), c) for i, c in enumerate(cells)]
    groups = scene_groups(jobs)
    assert [[j for j, _ in g] for g in groups] == [[str(3 * k + i) for i in range(3)] for k in range(4)]
    assert scene_groups(jobs[:2] + jobs[6:7] + jobs[2:3]) == [jobs[:2], jobs[6:7], jobs[2:3]]  # runs, not sets


def test_a_scene_groups_run_holds_every_method_and_seed_of_its_scene_and_task():
    from dataclasses import replace

    cells = [replace(c, seed=s) for c in grid_cells(scenes=2, tasks=("breakfast",)) for s in (0, 1, 2)]
    groups = scene_groups([(str(i), c) for i, c in enumerate(cells)])
    assert [len(g) for g in groups] == [9, 9]  # 3 methods x 3 seeds per scene, not runs of one cell
    assert all(len({(c.scene, c.task) for _, c in g}) == 1 for g in groups)


def test_a_group_stops_at_a_set_up_error():
    cells = grid_cells(scenes=1, tasks=("breakfast",))
    calls = []

    def run_cell(cell):
        calls.append(cell.method)
        if cell.method == "epog":
            raise UserError("method=epog", "is broken", "fix it")
        return {}

    out = execute_group(run_cell, [(str(i), c) for i, c in enumerate(cells)], None)
    assert calls == ["llm", "epog"] and [o.cell_id for o in out] == ["0", "1"]
    assert out[0].error is not None and out[1].user_error is not None  # {} is no valid record; then the stop


def test_each_group_runs_in_one_worker_in_order_with_the_serial_records(tmp_path):
    cells = grid_cells(scenes=2, tasks=("breakfast", "bath"))
    run_sweep(cells, partial(pid_run_cell, folder=str(tmp_path / "markers")), tmp_path / "pool", workers=2,
              progress=False)
    runs = sorted(p.name.split("~") for p in (tmp_path / "markers").iterdir())
    assert len(runs) == len(cells)
    by_group: dict = {}
    for _, pid, scene, task, method in runs:  # in time order
        by_group.setdefault((scene, task), []).append((pid, method))
    assert len(by_group) == 4
    for group in by_group.values():
        assert len({pid for pid, _ in group}) == 1  # one worker
        assert [m for _, m in group] == ["llm", "epog", "oracle"]  # the given order
    run_sweep(cells, partial(pid_run_cell, folder=str(tmp_path / "serial")), tmp_path / "serial", progress=False)
    assert records_without_times(tmp_path / "pool") == records_without_times(tmp_path / "serial")


def test_each_cell_is_reported_when_it_ends_not_when_its_group_does(tmp_path):
    from epog_cli.bench.cells import cell_id
    cells = grid_cells(scenes=1, tasks=("breakfast",))  # one group: llm, epog, oracle
    (tmp_path / "records").mkdir()
    outcomes = run_pool([(cell_id(c), c) for c in cells], partial(gated_run_cell, gate=str(tmp_path)), str(tmp_path),
                        2, None)
    first = next(outcomes)  # the oracle cell is still waiting for the gate
    assert first.cell_id == cell_id(cells[0]) and first.record is not None
    assert not (tmp_path / "oracle-done").exists()
    (tmp_path / "go").touch()
    rest = list(outcomes)
    assert [o.cell_id for o in rest] == [cell_id(c) for c in cells[1:]] and all(o.record for o in rest)


def test_a_worker_dying_mid_group_loses_only_the_cells_it_had_not_recorded(tmp_path):
    """The cells a worker recorded before it died are results, whether or not their report left
    the process; only the rest of its group are errors (re-run on resume)."""
    from epog_cli.bench.cells import cell_id

    cells = grid_cells(scenes=1, tasks=("breakfast",))  # one group: llm, epog, oracle (which dies)
    (tmp_path / "records").mkdir()
    outcomes = list(run_pool([(cell_id(c), c) for c in cells], partial(dying_run_cell, folder=str(tmp_path)),
                             str(tmp_path), 2, None))
    assert (tmp_path / "oracle-started").exists()
    by_id = {o.cell_id: o for o in outcomes}
    assert sorted(by_id) == sorted(cell_id(c) for c in cells) and len(outcomes) == 3  # each cell once
    assert all(by_id[cell_id(c)].record is not None for c in cells[:2])
    last = by_id[cell_id(cells[2])]
    assert last.record is None and last.error and last.user_error is None


def test_a_dead_workers_cell_is_a_result_when_its_record_was_written(tmp_path):
    from epog_cli.bench.cells import cell_id
    from epog_cli.bench.launchers import _recorded_or_failed, execute_cell
    from test_sweep_doubles import fake_run_cell

    done, lost = grid_cells(scenes=1, tasks=("breakfast",))[:2]
    (tmp_path / "records").mkdir()
    rec = execute_cell(fake_run_cell, done, cell_id(done), str(tmp_path))  # written, report lost
    died = RuntimeError("A process in the process pool was terminated abruptly")
    kept = _recorded_or_failed(str(tmp_path), cell_id(done), done, died)
    assert kept.record == rec and kept.error is None
    gone = _recorded_or_failed(str(tmp_path), cell_id(lost), lost, died)
    assert gone.record is None and "terminated abruptly" in gone.error


def test_a_dead_workers_cell_is_not_answered_by_a_record_an_earlier_sweep_left(tmp_path):
    """A cell runs again because its record was not a result (an outage) or another cell's; if its
    worker then dies before writing, that old record is not its outcome: the death is."""
    import json

    from epog_cli.bench.cells import cell_id
    from epog_cli.bench.launchers import _recorded_or_failed, execute_cell
    from epog_cli.bench.records import write_record
    from epog_cli.bench.sweep_dir import record_path
    from test_sweep_doubles import fake_run_cell

    cell, other = grid_cells(scenes=1, tasks=("breakfast",))[:2]
    (tmp_path / "records").mkdir()
    rec = execute_cell(fake_run_cell, cell, cell_id(cell), str(tmp_path))
    died = RuntimeError("A process in the process pool was terminated abruptly")
    path = record_path(str(tmp_path), cell_id(cell))
    outage = dict(rec, success=False, failure_reason="llm_error")
    write_record(path, outage)
    assert json.loads(path.read_text())["failure_reason"] == "llm_error"  # the stale record is valid
    left = _recorded_or_failed(str(tmp_path), cell_id(cell), cell, died)
    assert left.record is None and "terminated abruptly" in left.error
    write_record(path, dict(rec, method=other.method))  # another cell's record under this id
    mixed = _recorded_or_failed(str(tmp_path), cell_id(cell), cell, died)
    assert mixed.record is None and "terminated abruptly" in mixed.error
