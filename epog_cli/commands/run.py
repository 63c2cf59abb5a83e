"""``epog run``: one episode, a readable summary (or the record as JSON), the record written
atomically under the results directory."""

from __future__ import annotations

import json
import os
import re
import sys
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator

from epog_cli.errors import UserError


@contextmanager
def stdout_to_stderr() -> Iterator[None]:
    """Send everything written to file descriptor 1 (C libraries included) to stderr meanwhile.

    pybullet prints its build banner on stdout from C; ``--json`` promises stdout holds exactly
    one JSON object.
    """
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        os.dup2(2, 1)
        yield
    finally:
        sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(saved)


_UNSAFE = re.compile(r"[^A-Za-z0-9_.@+-]")


def path_part(text: str) -> str:
    """Return ``text`` as one safe path component: characters outside ``[A-Za-z0-9_.@+-]``
    become ``_``, and ``.``/``..``/empty become ``_``/``__``/``_`` (never a way out of a folder)."""
    part = _UNSAFE.sub("_", str(text))
    return part if part.strip(".") else "_" * max(1, len(part))


def record_file(out: Path, record: dict) -> Path:
    """Return where ``record`` is stored under ``out``: ``<scene>/<task>/<method>/<cell_id>.json``,
    each scene-id segment made a safe path component (so ``a/../../x`` stays inside ``out``)."""
    scene = [path_part(p) for p in str(record["scene"]).split("/") if p] or ["_"]
    path = out.joinpath(*scene, path_part(record["task"]), path_part(record["method"]),
                        f"{path_part(record['cell_id'])}.json")
    # lexical (links inside ``out`` are the pre-flight's and the writer's to refuse)
    if not Path(os.path.normpath(path)).is_relative_to(os.path.normpath(out)):  # pragma: no cover - path_part forbids it
        raise ValueError(f"record path {path} escapes {out}")
    return path


def run_command(overrides: list[str], *, json_out: bool = False, out: Path | None = None,
                snapshot: Path | None = None) -> dict:
    """Compose the run config, play the episode, print and write its record; return the record.
    Exits with status 1 (after printing and writing the record) when the episode has no result."""
    from epog_cli.bench.cells import cell_from_config, cell_id
    from epog_cli.bench.records import validate_record, write_record
    from epog_cli.bench.preflight import preflight_run
    from epog_cli.config import load_config, to_container

    if out is not None:  # the response cache defaults beside the record (llm.cache=${out}/...)
        overrides = [*overrides, f"out={json.dumps(str(out))}"]
    cfg = to_container(load_config("run", overrides))
    task, source, note = manifest_task(overrides, str(cfg["scene"]["id"]), str(cfg["task"]["name"]))
    if task != cfg["task"]["name"]:
        cfg = to_container(load_config("run", [*overrides, f"task={task}"]))
    out_dir = Path(out) if out is not None else Path(cfg["out"])
    cell = cell_from_config(cfg)
    ident = {"scene": cell.scene, "task": cell.task, "method": cell.method, "cell_id": cell_id(cell)}
    preflight_run(cfg, out_dir, [record_file(out_dir, ident)])  # no link on the record's way, before the episode
    print_model_line(cfg.get("llm"))
    if source or note:  # where the task comes from (the manifest), or that task= differs from it
        print(f"epog: task: {task} ({source})" if source else f"epog: note: {note}", file=sys.stderr)
    with stdout_to_stderr():
        record = _play(cfg, cell, show_progress=not json_out and sys.stderr.isatty(),
                       snapshot=str(snapshot) if snapshot else None)
    record = validate_record(record).to_dict()
    try:
        path = write_record(record_file(out_dir, record), record, within=out_dir)
    except OSError as e:
        from epog_cli.atomic import disk_full_error, is_disk_full

        raise disk_full_error(out_dir) if is_disk_full(e) else e from None
    if json_out:
        sys.stdout.write(json.dumps(record, sort_keys=True) + "\n")
    else:
        print_summary(record, path, source)
    _exit_without_result(record)
    return record


def manifest_task(overrides: list[str], scene_id: str, composed: str) -> tuple[str, str, str]:
    """Return (the task ``epog run`` plays, the manifest it comes from or ``""``, a note or ``""``):
    ``task=`` when given (the note names the task the scene's manifest assigns, if another), else
    the task the manifest of the scene's set, or of a scene file's folder, assigns (DESIGN.md §8;
    ``composed``: the task the config composed). UserError when neither names one task."""
    from epog_cli.scene.catalog import assigned_tasks, resolve_scene, task_names

    file = resolve_scene(scene_id)
    assigned = assigned_tasks(file)
    manifest = (str(file.parent / "manifest.json") if Path(scene_id).is_file()
                else f"the {scene_id.split('/')[0]} set's manifest")
    if any(o.partition("=")[0].lstrip("+~") == "task" for o in overrides):
        other = assigned and composed not in assigned
        return composed, "", f"task={composed}, though {manifest} assigns {scene_id} {', '.join(assigned)}" if other else ""
    if not assigned:
        why = (f"{manifest} assigns it none" if (file.parent / "manifest.json").is_file()
               else "no scene-set manifest beside it assigns one")
        raise UserError(f"scene.id={scene_id}", f"has no task: {why}", f"add task=NAME, one of: {', '.join(task_names())}")
    if len(assigned) > 1:
        raise UserError(f"scene.id={scene_id}", f"is assigned several tasks by {manifest} ({', '.join(assigned)})",
                        f"choose one, e.g. task={assigned[0]}")
    return assigned[0], f"from {manifest}", ""


def _exit_without_result(record: dict) -> None:
    """Exit with status 1, saying why, when the episode ended without a result (``llm_error``,
    ``timeout``: the model could not be reached or the bound ran out; not a planning failure)."""
    from epog_cli.vocabulary import NOT_RESULTS

    if record.get("failure_reason") in NOT_RESULTS:
        print(f"epog: the episode ended without a result ({record['failure_reason']}): "
              f"{str(record.get('error', ''))[:300]} (fix the model server and run again)", file=sys.stderr)
        raise SystemExit(1)


def print_model_line(llm_conf: Any) -> None:
    """Print (stderr) which model answers, after checking it can; UserError when it cannot."""
    from epog_cli.llm.describe import describe_model
    from epog_cli.llm.settings import settings_from

    print(f"epog: model: {describe_model(settings_from(dict(llm_conf or {})))}", file=sys.stderr)


def _play(cfg: dict, cell: Any, show_progress: bool, snapshot: str | None) -> dict:
    from epog_cli.bench.episode import run_episode

    if not show_progress:
        return run_episode(cfg, snapshot=snapshot, cell=cell)
    from rich.console import Console
    from rich.progress import BarColumn, Progress, SpinnerColumn, TextColumn, TimeElapsedColumn

    console = Console(stderr=True)
    budget = int(cfg["method"]["max_steps"])
    with Progress(SpinnerColumn(), TextColumn("[bold]{task.description}"), BarColumn(),
                  TextColumn("{task.completed}/{task.total} steps"), TextColumn("{task.fields[last]}"),
                  TimeElapsedColumn(), console=console, transient=True) as bar:
        t = bar.add_task(f"{cfg['method']['name']} on {cfg['scene']['id']}", total=budget, last="")

        def on_step(res: Any) -> None:
            mark = "ok" if res.ok else (res.exception.type if res.exception else "invalid")
            bar.update(t, advance=1, last=f"{res.action} [{mark}]")

        return run_episode(cfg, on_step=on_step, snapshot=snapshot, cell=cell)


def print_summary(record: dict, path: Path, task_source: str = "") -> None:
    """Print the episode in words: plan, exceptions and repairs, outcome, EN, TD, LLM calls
    (``task_source``: where the task came from, :func:`manifest_task`)."""
    from rich.console import Console
    from rich.table import Table

    c = Console()
    ok = "[green]success[/green]" if record["success"] else f"[red]failure[/red] ({record['failure_reason']})"
    if record.get("missing_categories"):
        ok += f": the house has no usable {', '.join(record['missing_categories'])}"
    task = f"{record['task']} ({task_source})" if task_source else record["task"]
    c.print(f"[bold]{record['method']}[/bold] on [bold]{record['scene']}[/bold], task {task}, "
            f"llm {record['llm']}, seed {record['seed']}: {ok}")
    if not record["success"]:
        for line in record.get("invalid_actions", [])[:3]:  # the executor's why, naming the node
            c.print(f"  rejected {line}", markup=False, highlight=False)
    plan = Table(title="Actions executed", show_lines=False)
    plan.add_column("#", justify="right")
    plan.add_column("action")
    for i, a in enumerate(record["actions"], 1):
        plan.add_row(str(i), a)
    c.print(plan)
    if record["exceptions"]:
        ex = Table(title="Motion exceptions")
        for col in ("type", "failed action", "message", "repaired"):
            ex.add_column(col)
        for e in record["exceptions"]:
            ex.add_row(e["type"], e["action"], str(e.get("message", "")), "yes" if e["resolved"] else "no")
        c.print(ex)
    c.print(f"explored nodes (EN) {record['explored_nodes']}   travel distance (TD) "
            f"{record['travel_distance_m']:.2f} m   replans {record['replans']}   LLM calls {record['llm_calls']} "
            f"(tokens {record['tokens_in']} in / {record['tokens_out']} out, ${record['cost_usd']:.4f})   "
            f"planner {record['planner_time_s']:.2f} s   wall {record['wall_time_s']:.2f} s")
    c.print(f"record: {path}")
