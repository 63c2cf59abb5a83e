"""The kernel's parent-death signal, and its one use at import: the local pool's forkserver
imports this module first (``set_forkserver_preload``), so that the server process dies with the
coordinator that started it even while it is still importing the episode's modules (a second or
two) — otherwise a coordinator killed outright (SIGKILL) in that window leaves the server running
until its imports end. The server is the coordinator's child, so the parent-death signal does it
(:func:`epog_cli.bench.launchers.die_with` covers the workers, which are the server's children).

Standard library only, so that it acts before anything heavy is imported. Imported anywhere else
(no forkserver running this interpreter), the module sets nothing.
"""

from __future__ import annotations

import os
import signal
import sys

_PR_SET_PDEATHSIG = 1  # linux/prctl.h


def set_parent_death_signal(sig: int) -> None:
    """Ask the kernel to send ``sig`` to this process when its parent ends (Linux; else nothing)."""
    if not sys.platform.startswith("linux"):
        return
    import ctypes
    import ctypes.util

    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, int(sig), 0, 0, 0)
    except (OSError, AttributeError):
        pass


def in_forkserver() -> bool:
    """Return whether this interpreter is a multiprocessing forkserver (``python -c 'from
    multiprocessing.forkserver import main; main(...)'``)."""
    return sys.argv == ["-c"] and "multiprocessing.forkserver" in sys.modules


if in_forkserver():
    set_parent_death_signal(signal.SIGKILL)
    if os.getppid() == 1:  # the coordinator died before the signal was asked for: adopted by init
        os._exit(0)
