"""Issue 25, point 4: a dataset line (or a house file) longer than any house is refused in
constant memory and linear time, naming file and line; ``--skip-invalid`` skips it and keeps the
houses around it. Before: the reader joined the rest of a line with each new block, so a 261 KB
gzip holding one 256 MiB line peaked at 582 MB in 50 s (a 1 GiB line still grew after 3 min)."""

from __future__ import annotations

import gzip
import io
import json
import os
import random
import subprocess
import sys
import time
from pathlib import Path

import pytest

from epog_cli.scene.dataset import LongLine, bounded_lines
from epog_cli.scene.limits import MAX_HOUSE_BYTES

SHARED = Path(__file__).resolve().parents[2] / "shared" / "data"
LONG = 256 << 20  # the line: 256 MiB


def brute_lines(data: bytes, limit: int) -> list:
    parts = data.split(b"\n")
    if parts and parts[-1] == b"":
        parts.pop()
    return [p if len(p) <= limit else LongLine(len(p)) for p in parts]


def test_bounded_lines_agrees_with_split_on_every_small_case():
    rng = random.Random(4)
    for _ in range(2000):
        data = bytes(rng.choice(b"ab\n") for _ in range(rng.randint(0, 50)))
        limit, chunk = rng.randint(0, 9), rng.randint(1, 7)
        assert list(bounded_lines(io.BytesIO(data), limit, chunk)) == brute_lines(data, limit), (data, limit, chunk)


def house_line(name: str) -> bytes:
    return json.dumps(json.loads((SHARED / "procthor10k-houses" / name).read_text())).encode()


@pytest.fixture(scope="module")
def long_gz(tmp_path_factory) -> Path:
    """train.jsonl.gz: a real house, one 256 MiB line (a JSON string of 'x'), another real house."""
    path = tmp_path_factory.mktemp("long") / "train.jsonl.gz"
    with gzip.open(path, "wb", compresslevel=6) as f:
        f.write(house_line("ai2thor_train_4.json") + b"\n")
        f.write(b'{"rooms": "')
        block = b"x" * (1 << 20)
        for _ in range(LONG >> 20):
            f.write(block)
        f.write(b'"}\n')
        f.write(house_line("ai2thor_house_3703.json") + b"\n")
    assert path.stat().st_size < 2 << 20
    return path


#: Runs ``epog ARGS...`` and writes the process's peak resident memory (VmHWM: of this program
#: alone — ru_maxrss would count the test process it was forked from) to the file ``argv[1]``.
MEASURED = """
import atexit, sys
from pathlib import Path
out = Path(sys.argv[1])
atexit.register(lambda: out.write_text(next(ln for ln in open('/proc/self/status') if ln.startswith('VmHWM'))))
from epog_cli.cli import main
main(sys.argv[2:])
"""


def run_measured(*argv: str) -> tuple[int, str, float, float]:
    """Run epog with ``argv``; return (exit status, stderr, seconds, peak resident MB of that program)."""
    hwm = Path(__file__).parent / f".hwm-{os.getpid()}"
    t0 = time.monotonic()
    try:
        proc = subprocess.run([sys.executable, "-c", MEASURED, str(hwm), *argv], stdout=subprocess.DEVNULL,
                              stderr=subprocess.PIPE, text=True, timeout=600)
        peak_kb = int(hwm.read_text().split()[1])
    finally:
        hwm.unlink(missing_ok=True)
    return proc.returncode, proc.stderr, time.monotonic() - t0, peak_kb / 1024


def test_a_256_mib_line_is_one_line_exit_2_in_bounded_memory(long_gz, tmp_path):
    code, err, took, peak_mb = run_measured("scenes", "import", str(long_gz), "--out", str(tmp_path / "set"))
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert code == 2 and len(lines) == 1, err
    assert f"{long_gz}:2: line holds {LONG + 13} bytes, more than the {MAX_HOUSE_BYTES}" in lines[0]
    assert not (tmp_path / "set").exists() and not list(tmp_path.iterdir())
    assert peak_mb < 150, f"peak {peak_mb:.0f} MB in {took:.1f} s"  # the line alone is 256 MiB
    print(f"256 MiB line refused: peak RSS {peak_mb:.0f} MB, {took:.1f} s")


def test_skip_invalid_skips_the_long_line_and_keeps_the_houses_around_it(long_gz, tmp_path):
    out = tmp_path / "set"
    code, err, took, peak_mb = run_measured("scenes", "import", str(long_gz), "--out", str(out), "--skip-invalid")
    assert code == 0, err
    manifest = json.loads((out / "manifest.json").read_text())
    assert sorted(e["id"] for e in manifest["scenes"]) == ["set/train_0", "set/train_2"]
    assert [s["id"] for s in manifest["skipped"]] == ["set/train_1"]
    assert "more than the" in manifest["skipped"][0]["reason"] and len(manifest["skipped"][0]["reason"]) < 300
    assert peak_mb < 150, f"peak {peak_mb:.0f} MB in {took:.1f} s"


def test_a_house_file_beyond_the_bound_is_refused_unread(tmp_path, capsys):
    from epog_cli.cli import main

    big = tmp_path / "big.json"
    with open(big, "wb") as f:
        f.truncate(MAX_HOUSE_BYTES + 10)  # sparse: nothing to read, and it must not be read whole
    with pytest.raises(SystemExit) as done:
        main(["scenes", "import", str(big), "--out", str(tmp_path / "set")])
    err = capsys.readouterr().err.strip()
    assert done.value.code == 2 and len(err.splitlines()) == 1
    assert f"file holds {MAX_HOUSE_BYTES + 10} bytes" in err and not (tmp_path / "set").exists()


def test_a_5_mb_id_is_quoted_cut_in_the_message_and_the_manifest(tmp_path, capsys):
    """Point 7: before, a 10 MB id gave 20 MB of stderr and, with --skip-invalid, a 20 MB manifest."""
    from epog_cli.cli import main

    house = json.loads((SHARED / "procthor10k-houses" / "ai2thor_train_4.json").read_text())
    house["objects"][0]["id"] = "A" * (5 << 20)
    src = tmp_path / "train.jsonl"
    src.write_text(json.dumps(house) + "\n" + house_line("ai2thor_house_3703.json").decode() + "\n")
    with pytest.raises(SystemExit) as done:
        main(["scenes", "import", str(src), "--out", str(tmp_path / "set")])
    err = capsys.readouterr().err
    assert done.value.code == 2 and len(err) < 1000 and f"... ({5 << 20} characters)" in err, err[:2000]
    with pytest.raises(SystemExit) as done:
        main(["scenes", "import", str(src), "--out", str(tmp_path / "set"), "--skip-invalid"])
    assert done.value.code in (0, None)
    assert (tmp_path / "set" / "manifest.json").stat().st_size < 10_000
