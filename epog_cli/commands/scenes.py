"""``epog scenes``: list the shipped scene sets, show a scene, generate houses, import ProcTHOR houses.

Errors a user can cause raise :class:`~epog_cli.errors.UserError` (printed on one line, exit 2 by
``epog_cli.cli.main``). Heavy imports (rich, matplotlib, the generator) happen inside commands.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import List, Optional

import typer

from epog_cli.errors import UserError

app = typer.Typer(help="List, show, generate and import scenes.", no_args_is_help=True,
                  add_completion=False)


def _warn_skipped(skipped: list | None) -> None:
    for err in skipped or ():
        print(f"epog: warning: skipped {err}", file=sys.stderr)


@app.command("list")
def list_cmd(set_name: Optional[str] = typer.Option(None, "--set", help="only this scene set"),
             as_json: bool = typer.Option(False, "--json", help="print a JSON array")) -> None:
    """List the shipped scenes: id, set, task, room / receptacle / object counts (with --json also
    the tasks each scene supports, feasible_tasks, and whose paper filter it passes, filter_tasks)."""
    from epog_cli.scene.catalog import list_scenes

    skipped: list | None = [] if set_name is None else None  # all sets: one broken file hides no other
    if as_json:
        with _count_progress("checking tasks per scene") as on_scene:
            rows = list_scenes(set_name, feasibility=True, on_scene=on_scene, skipped=skipped)
        _warn_skipped(skipped)
        typer.echo(json.dumps(rows, indent=2))
        return
    rows = list_scenes(set_name, skipped=skipped)
    _warn_skipped(skipped)
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"scenes ({len(rows)})")
    for col in ("id", "set", "task", "rooms", "receptacles", "objects"):
        table.add_column(col, justify="right" if col in ("rooms", "receptacles", "objects") else "left")
    for r in rows:
        table.add_row(r["id"], r["set"], r["task"] or "-", str(r["rooms"]), str(r["receptacles"]), str(r["objects"]))
    Console().print(table)


def _count_progress(what: str):
    """Return a context manager yielding a ``(done, total)`` callback that drives a rich bar on stderr."""
    from contextlib import contextmanager

    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeRemainingColumn,
    )

    @contextmanager
    def bar():
        console = Console(stderr=True)
        with Progress(TextColumn(what), BarColumn(), MofNCompleteColumn(), TimeRemainingColumn(),
                      console=console, transient=True, disable=not console.is_terminal) as progress:
            task = progress.add_task(what, total=None)
            yield lambda done, total: progress.update(task, completed=done, total=total)

    return bar()


def scene_summary(scene) -> dict:
    """Return a JSON-ready summary of a scene: rooms, receptacles (open/closed), objects, doors."""
    return {
        "id": scene.id,
        "source": scene.source,
        "rooms": [{"id": r.id, "type": r.category} for r in scene.rooms()],
        "receptacles": [{"id": n.id, "category": n.category, "room": n.room, "container": n.container,
                         "open": n.open, "children": len(scene.children(n.id))} for n in scene.receptacles()],
        "objects": [{"id": n.id, "category": n.category, "room": n.room, "parent": scene.parent(n.id),
                     "relation": scene.relation(n.id), "pickupable": n.pickupable} for n in scene.objects()],
        "doors": [{"id": d.id, "room0": d.room0, "room1": d.room1,
                   "width_m": round(((d.p1[0] - d.p0[0]) ** 2 + (d.p1[1] - d.p0[1]) ** 2) ** 0.5, 3)}
                  for d in scene.doors],
    }


def _state(open_: bool | None) -> str:
    return "-" if open_ is None else ("open" if open_ else "closed")


@app.command("show")
def show_cmd(scene: str = typer.Argument(..., help="a scene id from `epog scenes list`, or a scene file"),
             as_json: bool = typer.Option(False, "--json", help="print one JSON object"),
             png: Optional[Path] = typer.Option(None, "--png", help="also draw the floor plan to this PNG")) -> None:
    """Show a scene's rooms, receptacles (open/closed), objects and doors."""
    from epog_cli.scene.catalog import resolve_scene
    from epog_cli.scene.io import load_scene

    sc = load_scene(resolve_scene(scene))
    if png is not None:
        from epog_cli.bench.floorplan import plot_floorplan

        plot_floorplan(sc, png)
    summary = scene_summary(sc)
    if as_json:
        typer.echo(json.dumps(summary, indent=2))
        return
    _print_summary(summary, png)


def _print_summary(s: dict, png: Path | None) -> None:
    from rich.console import Console
    from rich.table import Table

    con = Console()
    rooms = Table(title=f"{s['id']}: rooms")
    for col in ("id", "type"):
        rooms.add_column(col)
    for r in s["rooms"]:
        rooms.add_row(r["id"], r["type"])
    recs = Table(title="receptacles")
    for col in ("id", "category", "room", "state", "children"):
        recs.add_column(col)
    for r in s["receptacles"]:
        recs.add_row(r["id"], r["category"], r["room"], _state(r["open"]), str(r["children"]))
    objs = Table(title="objects")
    for col in ("id", "category", "room", "where"):
        objs.add_column(col)
    for o in s["objects"]:
        objs.add_row(o["id"], o["category"], o["room"], f"{o['relation']} {o['parent']}")
    doors = Table(title="doors")
    for col in ("id", "rooms", "width (m)"):
        doors.add_column(col)
    for d in s["doors"]:
        doors.add_row(d["id"], f"{d['room0']} - {d['room1']}", f"{d['width_m']:.2f}")
    for t in (rooms, recs, objs, doors):
        con.print(t)
    if png is not None:
        con.print(f"floor plan: {png}")


@app.command("generate")
def generate_cmd(out: Path = typer.Option(..., "--out", help="folder for the scene files and manifest.json"),
                 count: Optional[int] = typer.Option(None, "--count", min=1, help="number of houses"),
                 seed: int = typer.Option(0, "--seed", help="generator seed"),
                 task: Optional[str] = typer.Option(None, "--task", help="only houses passing this task's filter"),
                 paper_set: bool = typer.Option(False, "--paper-set", help="the 46-scene paper set (10/10/10/10/6)"),
                 set_name: Optional[str] = typer.Option(None, "--set",
                                                        help="scene-id prefix (default: the --out folder name)")) -> None:
    """Generate ProcTHOR-like 4-room houses (deterministic in --seed) with a manifest."""
    from epog_cli.scene import generator as gen

    name = set_name or out.resolve().name
    _check_set_name(name)
    if paper_set and (count is not None or task is not None):
        raise UserError("--paper-set", "takes no --count or --task", "the paper set fixes both (10/10/10/10/6)")
    if not paper_set and count is None:
        raise UserError("epog scenes generate", "missing --count", "e.g. --count 10 --seed 0 --out DIR")
    try:
        if paper_set:
            manifest = gen.build_paper_set(out, seed, name, command_out=str(out))
        else:
            manifest = _generate_plain(gen, out, count, seed, task, name)
    except gen.SetFolderTaken as e:
        raise UserError(str(e.folder), f"holds other scene files ({e.listing()}) that would join the set",
                        "use an empty folder, or delete them first") from None
    n = len(json.loads(manifest.read_text(encoding="utf-8"))["scenes"])
    typer.echo(f"wrote {n} scenes and {manifest}")


def _check_set_name(name: str) -> None:
    from epog_cli.scene.labels import is_safe_id

    if not is_safe_id(name) or "|" in name:
        raise UserError(f"--set {name!r}", "not a usable scene-set name", "use letters, digits, _ . -")


def _generate_plain(gen, out: Path, count: int, seed: int, task: str | None, name: str) -> Path:
    cmd = f"epog scenes generate --count {count} --seed {seed}"
    if task is None:
        scenes = gen.generate_houses(count, seed, name)
        tasks: list[str | None] = [None] * count
    else:
        from epog_cli.scene.catalog import load_task

        scenes = gen.generate_task_houses(load_task(task), count, seed, name)
        tasks = [task] * count
        cmd += f" --task {task}"
    cmd += f" --set {name} --out {out}"
    params = {"seed": seed, "count": count, "task": task, "mode": "task" if task else "plain"}
    return gen.write_scene_set(scenes, out, name, cmd, params, tasks)


@app.command("import")
def import_cmd(paths: List[Path] = typer.Argument(..., help="ProcTHOR house JSON files, or dataset files "
                                                           "(JSON Lines, one house a line: train.jsonl.gz)"),
               out: Path = typer.Option(..., "--out", help="folder for the scene files and manifest.json"),
               filter_: Optional[str] = typer.Option(None, "--filter",
                                                     help="paper (the released protocol: per task the first "
                                                          "passing houses, 10/10/10/10/6) or a task name"),
               limit: Optional[int] = typer.Option(None, "--limit", min=1, help="read at most N houses"),
               skip_invalid: bool = typer.Option(False, "--skip-invalid",
                                                 help="pass over malformed houses (listed) instead of stopping")) -> None:
    """Import ProcTHOR houses as a scene set, streaming (validated; nothing written on error)."""
    import shlex

    from epog_cli.scene.dataset import import_sources

    command = "epog scenes " + " ".join(shlex.quote(a) for a in sys.argv[2:]) if len(sys.argv) > 2 else ""
    with _import_progress() as on_progress:
        report = import_sources(list(paths), out, filter=filter_, limit=limit, skip_invalid=skip_invalid,
                                command=command, on_progress=on_progress)
    _print_import(report)


def _import_progress():
    """Return a context manager yielding a progress callback that drives a rich bar on stderr."""
    from contextlib import contextmanager

    from rich.console import Console
    from rich.progress import (
        BarColumn,
        DownloadColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    @contextmanager
    def bar():
        console = Console(stderr=True)
        with Progress(TextColumn("{task.description}"), BarColumn(), DownloadColumn(),
                      TextColumn("{task.fields[counts]}"), TimeElapsedColumn(), TimeRemainingColumn(),
                      console=console, disable=not console.is_terminal) as progress:
            tasks: dict[str, int] = {}

            def update(p) -> None:
                if p.source not in tasks:
                    tasks[p.source] = progress.add_task(p.source, total=p.bytes_total, counts="")
                counts = f"{p.read} read · {p.imported} imported · {p.filtered_out} filtered out · {p.skipped} skipped"
                progress.update(tasks[p.source], completed=p.bytes_done, counts=counts)

            yield update

    return bar()


def _print_import(report) -> None:
    """Print what an import wrote, what the filter kept per task, and why houses were skipped."""
    if report.imported <= len(report.first_paths):
        for p in report.first_paths:
            typer.echo(str(p))
    for sid, reason in report.skipped:
        typer.echo(f"skipped {sid}: {reason}")
    if report.skipped_count > len(report.skipped):
        typer.echo(f"... and {report.skipped_count - len(report.skipped)} more skipped "
                   f"(every reason is in {report.manifest})")
    if report.tasks:
        per_task = ", ".join(f"{t} {n}" for t, n in report.tasks.items())
        typer.echo(f"filter kept: {per_task}" + (" (every task full: stopped reading)" if report.stopped_early else ""))
    typer.echo(f"imported {report.imported} houses into {report.out_dir} ({report.read} read, "
               f"{report.filtered_out} filtered out, {report.skipped_count} skipped); manifest {report.manifest}")


@app.command("stats")
def stats_cmd(sets: List[str] = typer.Argument(..., help="set names (paper) or folders of scene / ProcTHOR house files"),
              as_json: bool = typer.Option(False, "--json", help="print a JSON object keyed by set name")) -> None:
    """How hard each set is: per-house sizes, containers, and the shares of objects in containers,
    not pickupable, out of reach, blocked from the default approach (by a fixed body), L/U counters."""
    from epog_cli.executor.probe import probe_scene
    from epog_cli.scene.stats import load_set, set_stats

    loaded = [load_set(s) for s in sets]  # every argument checked before any work
    names = [n for n, _ in loaded]
    if len(set(names)) != len(names):
        raise UserError(" ".join(sets), "names two sets alike", "give folders with different names")
    result = {name: set_stats(scenes, probe_scene).to_dict() for name, scenes in loaded}
    if as_json:
        typer.echo(json.dumps(result, indent=2))
        return
    from rich.console import Console
    from rich.table import Table

    table = Table(title="scene sets")
    table.add_column("")
    for name in result:
        table.add_column(name, justify="right")
    for key in next(iter(result.values())):
        vals = [result[n][key] for n in result]
        texts = [f"{100 * v:.1f} %" if key.endswith("_share") else (f"{v:.2f}" if isinstance(v, float) else str(v))
                 for v in vals]
        table.add_row(key, *texts)
    Console().print(table)
