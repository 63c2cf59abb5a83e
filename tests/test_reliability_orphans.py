"""Issue 25, point 2: a sweep's coordinator killed outright (SIGKILL: nothing of it runs) takes
every process of the sweep with it — both pool workers, the forkserver and the resource tracker.
Before: all four were alive 80 s later, in 6 of 6 tries mid-episode (the workers wait forever on
a queue whose write end they hold themselves; the server and the tracker live while a worker
holds their pipes).

A real ``epog ablate ... workers=2`` runs in its own session, so each process it starts (however
deep) is found by the session id; it is killed 5 times at seeded random moments, from start-up
to mid-episode; within 3 s none may remain."""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

EPOG = str(Path(sys.executable).with_name("epog"))
SWEEP = ["workers=2", "ablation.methods=[epog,oracle]",
         "ablation.scenes=[paper/breakfast_00,paper/breakfast_01,paper/bath_00]"]
GRACE_S = 3.0


def session_processes(sid: int) -> dict[int, str]:
    """Return {pid: command line} of the live (not zombie) processes of session ``sid``."""
    found = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            stat = Path(f"/proc/{entry}/stat").read_text()
            cmd = Path(f"/proc/{entry}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        state, _ppid, _pgrp, session = stat.rsplit(")", 1)[1].split()[:4]
        if int(session) == sid and state != "Z":
            found[int(entry)] = cmd.strip()
    return found


def kind(cmd: str) -> str:
    for name in ("forkserver", "resource_tracker"):
        if name in cmd:
            return name
    return "coordinator" if "epog ablate" in cmd else "other"


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads /proc")
def test_sigkill_of_the_coordinator_leaves_no_process_of_the_sweep(tmp_path):
    rng = random.Random(25)
    moments = sorted(round(rng.uniform(1.0, 9.0), 2) for _ in range(5))
    seen_workers = 0
    for i, moment in enumerate(moments):
        proc = subprocess.Popen([EPOG, "ablate", "--out", str(tmp_path / f"sweep{i}"), *SWEEP], start_new_session=True,
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            time.sleep(moment)
            before = session_processes(proc.pid)
            proc.send_signal(signal.SIGKILL)
            proc.wait()
            deadline = time.monotonic() + GRACE_S
            left = session_processes(proc.pid)
            while left and time.monotonic() < deadline:
                time.sleep(0.05)
                left = session_processes(proc.pid)
        finally:
            for pid in session_processes(proc.pid):  # never leave any behind, whatever happened
                os.kill(pid, signal.SIGKILL)
        kinds = sorted(kind(c) for c in before.values())
        seen_workers += kinds.count("forkserver") >= 3  # the server and two workers forked from it
        assert not left, f"kill {i + 1} at {moment} s (running: {kinds}) left {sorted(kind(c) for c in left.values())}"
    assert seen_workers >= 2, f"the moments {moments} must catch the workers at work"
