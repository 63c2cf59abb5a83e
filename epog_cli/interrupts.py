"""SIGTERM handled as Ctrl-C while long work runs, so that the same clean-up runs for both (a
sweep stops its workers and leaves no half record; an import removes its staging folder)."""

from __future__ import annotations

import signal
import threading
from contextlib import contextmanager
from typing import Iterator


class Terminated(KeyboardInterrupt):
    """SIGTERM arrived (handled as Ctrl-C is)."""


@contextmanager
def sigterm_interrupts() -> Iterator[list[str]]:
    """Turn SIGTERM into :class:`Terminated` (a KeyboardInterrupt) meanwhile, in the main thread
    only (elsewhere nothing changes); yield a list that receives the signal's name when one arrived."""
    got: list[str] = []
    if threading.current_thread() is not threading.main_thread():
        yield got
        return

    def on_term(signum, frame):
        got.append("SIGTERM")
        raise Terminated("SIGTERM")

    old = signal.signal(signal.SIGTERM, on_term)
    try:
        yield got
    finally:
        signal.signal(signal.SIGTERM, old)
