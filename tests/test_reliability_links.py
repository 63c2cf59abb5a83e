"""Issue 25, point 3: no symbolic link inside ``--out`` is followed. Before: with ``OUT/records`` a
link to another folder, a sweep wrote its records there and deleted a ``*.tmp`` it found there; a
``.sweep.lock`` link created the lock at its target; a linked set folder made ``epog run`` lose its
finished episode (``ValueError ... escapes``, exit 1, after the episode ran). Now the pre-flight
check finds the link before any episode runs (one line, exit 2, nothing written anywhere), and
the writes themselves open every folder below ``--out`` without following links, so a link made
after the check is refused too. ``--out`` itself may be a link (the user chose it)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from epog_cli.atomic import LinkRefused, write_bytes_atomic
from epog_cli.cli import main

SWEEP = ["ablation=paper", "ablation.scenes=[paper/breakfast_00]", "ablation.methods=[oracle]", "ablation.seeds=[0]"]
RUN = ["scene.id=paper/breakfast_00", "task=breakfast", "method=oracle"]


def cli(capsys, *argv: str) -> tuple[int, str]:
    with pytest.raises(SystemExit) as done:
        main(list(argv))
    return int(done.value.code or 0), capsys.readouterr().err


def snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture
def elsewhere(tmp_path) -> Path:
    """A folder outside --out that a link points into, holding a temp file and a record-like file."""
    other = tmp_path / "elsewhere"
    other.mkdir()
    (other / ".precious.json.1234.tmp").write_text("keep me")
    (other / "notes.txt").write_text("mine")
    return other


@pytest.mark.parametrize("name, target", [
    ("records", "dir"), ("errors", "dir"), ("scene-cache", "dir"), (".sweep.lock", "missing"),
    ("sweep.json", "missing"), ("llm-cache.sqlite", "missing"),
])
def test_a_link_inside_out_stops_ablate_before_any_cell(name, target, tmp_path, elsewhere, capsys):
    out = tmp_path / "out"
    out.mkdir()
    os.symlink(elsewhere if target == "dir" else elsewhere / "made-through-the-link", out / name)
    before = snapshot(elsewhere)
    code, err = cli(capsys, "ablate", "--out", str(out), *SWEEP)
    lines = [ln for ln in err.splitlines() if ln.strip() and not ln.startswith("pybullet")]
    assert code == 2 and len(lines) == 1 and f"{out / name}: is a symbolic link inside --out" in lines[0], err
    assert snapshot(elsewhere) == before and not (elsewhere / "made-through-the-link").exists()
    assert sorted(p.name for p in out.iterdir()) == [name]  # nothing written in --out either


def test_a_linked_set_folder_stops_run_before_the_episode(tmp_path, elsewhere, capsys):
    out = tmp_path / "runs"
    out.mkdir()
    os.symlink(elsewhere, out / "paper")
    code, err = cli(capsys, "run", "--out", str(out), *RUN)
    assert code == 2 and f"{out / 'paper'}: is a symbolic link inside --out" in err and "escapes" not in err
    assert len([ln for ln in err.splitlines() if ln.startswith("epog: error")]) == 1
    assert snapshot(elsewhere) == {".precious.json.1234.tmp": b"keep me", "notes.txt": b"mine"}


def test_out_itself_may_be_a_link(tmp_path, capsys):
    real = tmp_path / "real"
    real.mkdir()
    os.symlink(real, tmp_path / "out")
    code, err = cli(capsys, "run", "--out", str(tmp_path / "out"), *RUN)
    assert code == 0, err
    assert len(list(real.rglob("*.json"))) == 1


def test_a_link_made_after_the_check_is_refused_by_the_write_itself(tmp_path, elsewhere):
    out = tmp_path / "out"
    (out / "a").mkdir(parents=True)
    write_bytes_atomic(out / "a" / "b" / "r.json", b"{}", within=out)  # folders made, no link
    os.symlink(elsewhere, out / "a" / "records")
    with pytest.raises(LinkRefused) as err:
        write_bytes_atomic(out / "a" / "records" / "r.json", b"{}", within=out)
    assert str(out / "a" / "records") in str(err.value)
    assert sorted(p.name for p in elsewhere.iterdir()) == [".precious.json.1234.tmp", "notes.txt"]
    os.symlink(elsewhere / "notes.txt", out / "a" / "b" / "n.json")  # a link where the file goes
    write_bytes_atomic(out / "a" / "b" / "n.json", b"new", within=out)
    assert (elsewhere / "notes.txt").read_text() == "mine" and not (out / "a" / "b" / "n.json").is_symlink()


def test_stale_temps_and_error_files_are_never_deleted_through_a_link(tmp_path, elsewhere):
    from epog_cli.bench.sweep_dir import clear_error, remove_stale_temps

    out = tmp_path / "out"
    out.mkdir()
    os.symlink(elsewhere, out / "records")
    os.symlink(elsewhere, out / "errors")
    (elsewhere / "cell.txt").write_text("an error file elsewhere")
    remove_stale_temps(out)
    clear_error(out, "cell")
    assert sorted(p.name for p in elsewhere.iterdir()) == [".precious.json.1234.tmp", "cell.txt", "notes.txt"]
