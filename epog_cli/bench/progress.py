"""Sweep progress: a rich progress bar (done/total, failed episodes, errors, ETA), or nothing.

rich is imported only when a bar is actually shown.
"""

from __future__ import annotations

from contextlib import contextmanager
from typing import Iterator


class _Silent:
    """A progress sink that shows nothing (``progress=False``)."""

    def advance(self, success: bool | None) -> None:
        """Count one finished cell (``None``: the episode crashed)."""


class _RichBar:
    def __init__(self, progress, task_id) -> None:
        self._progress, self._task = progress, task_id
        self.failed = 0
        self.errors = 0

    def advance(self, success: bool | None) -> None:
        """Count one finished cell (``None``: the episode crashed) and redraw."""
        if success is False:
            self.failed += 1
        elif success is None:
            self.errors += 1
        self._progress.update(self._task, advance=1, failed=self.failed, errors=self.errors)


@contextmanager
def sweep_progress(total: int, done: int, enabled: bool, label: str = "episodes") -> Iterator[object]:
    """Yield an object with ``advance(success)``; draw a rich bar on stderr when ``enabled``.

    ``done`` cells (already recorded) start the bar filled that far.
    """
    if not enabled:
        yield _Silent()
        return
    from rich.console import Console
    from rich.progress import (BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn,
                               TimeRemainingColumn)

    columns = (TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
               TextColumn("failed {task.fields[failed]}  errors {task.fields[errors]}"),
               TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn())
    with Progress(*columns, console=Console(stderr=True), transient=False) as progress:
        task_id = progress.add_task(label, total=total, completed=done, failed=0, errors=0)
        yield _RichBar(progress, task_id)
