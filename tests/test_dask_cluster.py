"""A sweep on a real multi-process Dask cluster, as on many machines: a ``dask scheduler`` and
``dask worker`` processes started separately on 127.0.0.1, ``epog ablate launcher=dask
dask_address=tcp://127.0.0.1:PORT``; a worker is killed (SIGKILL) mid-sweep and a fresh one joins,
and the sweep still completes with the same records as a serial run."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from test_sweep_doubles import records_without_times as _records

from epog_cli.commands.ablate import ablate_command

DASK = Path(sys.executable).with_name("dask")
CELLS = ["ablation=paper", "llm=offline", "ablation.seeds=[0]", "ablation.methods=[epog,oracle,explore_pog]",
         "ablation.scenes=[paper/bath_00,paper/breakfast_00]"]

pytestmark = pytest.mark.skipif(not DASK.exists(), reason="the dask command is not installed")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _env() -> dict:
    return dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path), LITELLM_LOCAL_MODEL_COST_MAP="True")


def _start(args: list[str], log: Path) -> subprocess.Popen:
    """Start a Dask process in its own process group (so its nanny and worker die together)."""
    return subprocess.Popen([str(DASK), *args], stdout=log.open("w"), stderr=subprocess.STDOUT, env=_env(),
                            start_new_session=True)


def _worker(address: str, log: Path) -> subprocess.Popen:
    return _start(["worker", address, "--nthreads", "1", "--nworkers", "1", "--host", "127.0.0.1",
                   "--no-dashboard", "--death-timeout", "60"], log)


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)


def _wait_for(what, timeout: float = 120.0, every: float = 0.2):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        got = what()
        if got:
            return got
        time.sleep(every)
    raise AssertionError("timed out waiting")


def _workers_up(address: str, n: int) -> bool:
    from distributed import Client

    with Client(address, timeout=10) as c:
        return len(c.scheduler_info()["workers"]) >= n


def test_a_sweep_survives_a_killed_dask_worker(tmp_path):
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    procs = [_start(["scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"], tmp_path / "s.log")]
    try:
        procs += [_worker(address, tmp_path / "w1.log"), _worker(address, tmp_path / "w2.log")]
        _wait_for(lambda: _workers_up(address, 2))
        out = tmp_path / "dask"
        sweep = subprocess.Popen([sys.executable, "-c", "from epog_cli.cli import main; main()", "ablate", *CELLS,
                                  "launcher=dask", f"dask_address={address}", "--out", str(out)],
                                 stdout=subprocess.PIPE, stderr=subprocess.STDOUT, env=_env())
        # kill a worker once the sweep is under way (some records written, not all), then add a fresh one
        done_at_kill = _wait_for(lambda: len(list((out / "records").glob("*.json"))) if (out / "records").is_dir()
                                 else 0, every=0.05)
        _stop(procs[1])
        procs.append(_worker(address, tmp_path / "w3.log"))
        log = sweep.communicate(timeout=600)[0].decode()
        assert sweep.returncode == 0, log[-2000:]
        assert done_at_kill < 6, "the sweep finished before the worker was killed"
    finally:
        for p in reversed(procs):
            _stop(p)
    serial = ablate_command(CELLS, out=tmp_path / "serial", progress=False, show_table=False)
    assert serial.complete and serial.total == 6
    got, want = _records(out), _records(tmp_path / "serial")
    assert len(got) == 6 and got == want
