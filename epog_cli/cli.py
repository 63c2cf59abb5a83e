"""The ``epog`` command line (DESIGN.md §12). Thin: Hydra parses the overrides, the commands
under ``epog_cli/commands/`` do the work, and heavy modules are imported only when a command runs,
so ``epog --help`` answers at once.

Every :class:`~epog_cli.errors.UserError` is printed as one line on stderr with exit status 2.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import List, Optional

import typer

from epog_cli.errors import UserError

_EXTRA = {"allow_extra_args": True, "ignore_unknown_options": True}

app = typer.Typer(
    name="epog",
    help="EPoG benchmark: exploration and sequential manipulation planning on 3-D scene graphs.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


def _mount_scenes() -> None:
    from epog_cli.commands.scenes import app as scenes_app

    app.add_typer(scenes_app, name="scenes", help="List, show, generate and import scenes.")


_mount_scenes()

#: Override keys that would put a secret on the command line (shell history, ``ps``, logs).
_SECRET_KEY = ("api_key", "apikey", "token", "secret", "password")


def refuse_secret_overrides(overrides: List[str]) -> None:
    """Raise UserError (naming the key, never its value) for an override that carries a secret."""
    for o in overrides:
        key = o.partition("=")[0].lstrip("+~")
        last = key.rsplit(".", 1)[-1].lower()
        if last != "api_key_env" and any(last == s or last.endswith("_" + s) for s in _SECRET_KEY):
            raise UserError(key, "is refused: a key never goes on the command line (it would stay in the "
                            "shell history and the process list)", "export the key in the environment instead, e.g. "
                            "export OPENAI_API_KEY=..., or name its variable with llm.api_key_env=NAME")


def _version(value: bool) -> None:
    if value:
        from epog_cli import __version__

        typer.echo(f"epog {__version__}")
        raise typer.Exit()


@app.callback()
def _main(version: bool = typer.Option(False, "--version", callback=_version, is_eager=True,
                                       help="Print the epog version and exit.")) -> None:
    """EPoG benchmark: exploration and sequential manipulation planning on 3-D scene graphs."""


@app.command(context_settings=_EXTRA)
def run(
    overrides: Optional[List[str]] = typer.Argument(None, help="Hydra overrides: scene.id=ID task=NAME method=NAME llm=NAME seed=N ..."),
    json_out: bool = typer.Option(False, "--json", help="Print exactly one JSON object: the record."),
    out: Optional[Path] = typer.Option(None, "--out", help="Results directory (default: results/runs)."),
    snapshot: Optional[Path] = typer.Option(None, "--snapshot", help="Write a top-down PNG of the final PyBullet world and the path walked."),
) -> None:
    """Run one episode through the PyBullet executor and print its summary (or record)."""
    from epog_cli.commands.run import run_command

    refuse_secret_overrides(list(overrides or []))
    run_command(list(overrides or []), json_out=json_out, out=out, snapshot=snapshot)


@app.command(context_settings=_EXTRA)
def ablate(
    overrides: Optional[List[str]] = typer.Argument(None, help="Hydra overrides: ablation=NAME launcher=local|dask|slurm workers=N ..."),
    out: Optional[Path] = typer.Option(None, "--out", help="Sweep directory (default: results/ablate/<ablation>)."),
) -> None:
    """Run a sweep of method x scene (x seed) cells; resumable; prints the table at the end."""
    from epog_cli.commands.ablate import ablate_command

    refuse_secret_overrides(list(overrides or []))
    ablate_command(list(overrides or []), out=out)


@app.command()
def report(
    directory: Path = typer.Argument(..., help="A sweep directory (or a folder of records)."),
    fmt: str = typer.Option("rich", "--format", help="rich | markdown | latex | csv"),
    compare_paper: bool = typer.Option(False, "--compare-paper", help="Show the paper's Table II numbers beside ours."),
    figures: Optional[Path] = typer.Option(None, "--figures", help="Write PNG figures into this folder."),
    episodes: Optional[str] = typer.Option(None, "--episodes", help="Comma-separated cell ids to plot paths for."),
    allow_mixed: bool = typer.Option(False, "--allow-mixed", help="Report records of different code/config versions side by side."),
    total: str = typer.Option("scenes", "--total", help="Total EN/TD: pooled over all scenes (scenes) or the mean of the task columns, as the paper's Table II (tasks)."),
    ci: bool = typer.Option(False, "--ci", help="95% bootstrap intervals over scenes; * marks a difference a paired test over the same scenes finds significant."),
    exceptions: bool = typer.Option(False, "--exceptions", help="Instead of the table: motion exceptions raised and resolved per method and type, and which planner resolved them."),
) -> None:
    """Turn a sweep's records into the paper's Table II (and figures)."""
    from epog_cli.commands.report import report_command

    report_command(directory, fmt=fmt, compare_paper=compare_paper, figures=figures,
                   episodes=episodes, allow_mixed=allow_mixed, total=total, ci=ci, exceptions=exceptions)


def main(argv: list[str] | None = None) -> None:
    """Entry point of the ``epog`` script: run the app, turning UserError into one line and exit
    status 2 (1 for a full disk)."""
    try:
        app(args=argv, prog_name="epog", standalone_mode=True)
    except UserError as e:
        from epog_cli.llm.redact import scrub

        print(f"epog: error: {scrub(str(e))}", file=sys.stderr)
        sys.exit(e.exit_code)  # 2; 1 for a full disk (DiskFullError)
    except KeyboardInterrupt:
        print("epog: interrupted; nothing half-written was left", file=sys.stderr)
        sys.exit(130)


if __name__ == "__main__":  # pragma: no cover
    main()
