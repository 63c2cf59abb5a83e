"""A sweep directory: its layout, its manifest (``sweep.json``: config, versions, fingerprint,
the cells it holds) with the compatibility check, and its exclusive lock.

Layout::

    out_dir/sweep.json                 composed config, versions, git commit, fingerprint, cells
    out_dir/records/<cell_id>.json     one record per finished cell
    out_dir/errors/<cell_id>.txt       traceback of a cell whose episode crashed (re-runs on resume)

No symbolic link inside ``out_dir`` is followed (``out_dir`` itself may be one):
:func:`link_inside` finds one before anything runs, and every write, lock and deletion goes
through folders opened without following links (:mod:`epog_cli.atomic`).
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any, Mapping, Sequence

from epog_cli.bench.cells import (SWEEP_VERSIONS, Cell, cell_id, fingerprint, method_fingerprint, results_versions,
                                  short_hash, strip_config)
from epog_cli.bench.records import code_version, provenance
from epog_cli.errors import cut, quoted


class SweepError(ValueError):
    """A sweep that cannot start as asked: an incompatible, unreadable or busy results directory, or
    bad launcher settings. ``what`` names the thing, ``problem`` says why, ``fix`` what to do; the
    command layer turns it into its one-line message (exit 2)."""

    def __init__(self, what: str, problem: str, fix: str = "") -> None:
        self.what, self.problem, self.fix = what, problem, fix
        super().__init__(f"{what}: {problem}" + (f" ({fix})" if fix else ""))

    def __reduce__(self):
        """Return how to rebuild the error in another process."""
        return (type(self), (self.what, self.problem, self.fix))


SWEEP_FORMAT = "epog-sweep/2"  # 2: cells by results versions, the code version only as provenance
IDENTITY_FIELDS = ("scene", "task", "method", "llm", "seed")


def records_dir(out_dir: str | Path) -> Path:
    """Return the folder holding a sweep's records."""
    return Path(out_dir) / "records"


def record_path(out_dir: str | Path, cid: str) -> Path:
    """Return the path of cell ``cid``'s record in sweep ``out_dir``."""
    return records_dir(out_dir) / f"{cid}.json"


def cell_identity(cell: Cell) -> dict[str, Any]:
    """Return the identity fields a cell's record must carry (scene, task, method, llm, seed)."""
    return {k: getattr(cell, k) for k in IDENTITY_FIELDS}


def ablation_name(sweep_config: Mapping[str, Any] | None) -> str | None:
    """Return the ablation's name in a composed sweep config (``None`` when there is none)."""
    ablation = (sweep_config or {}).get("ablation")
    return str(ablation.get("name")) if isinstance(ablation, Mapping) and ablation.get("name") else None


def sweep_manifest(cells: Sequence[Cell], sweep_config: Mapping[str, Any] | None) -> dict[str, Any]:
    """Return the sweep.json content for these cells: composed config, the results versions the
    cells share (``results``), package versions and git commit (provenance), the compatibility
    ``fingerprint`` (those results versions and the config without per-cell and transport keys,
    plus the ablation's name), one hash per method (its config and results versions), and the
    identity of every cell by id."""
    fps = {fingerprint(c.settings()) for c in cells}
    if len(fps) > 1:
        raise ValueError("the cells of one sweep differ outside scene/task/method/seed; split the sweep")
    prov = provenance()
    base = fps.pop() if fps else fingerprint({})
    name = ablation_name(sweep_config)
    last = {c.method: c for c in sorted(cells, key=lambda c: c.method)}  # each method's config: its last cell's
    shared = results_versions(cells[0].settings() if cells else {})
    return {"format": SWEEP_FORMAT, "results": {k: shared[k] for k in SWEEP_VERSIONS if k in shared},
            "code_version": code_version(),
            "fingerprint": short_hash({"fingerprint": base, "ablation": name}) if name else base,
            "ablation": name,
            "methods": {m: method_fingerprint(c.settings()) for m, c in last.items()},
            "cells": {cell_id(c): cell_identity(c) for c in cells},
            "config": strip_config(sweep_config or {}), "versions": prov["versions"],
            "git_commit": prov["git_commit"]}


def read_manifest(out_dir: str | Path) -> dict[str, Any] | None:
    """Return the directory's sweep.json as a dict (``None`` when absent or unreadable)."""
    try:
        data = json.loads((Path(out_dir) / "sweep.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def check_compatible(out_dir: str | Path, manifest: Mapping[str, Any]) -> dict[str, Any]:
    """Return the manifest merged with the directory's sweep.json; SweepError if incompatible.

    Compatible: same format, shared results versions (executor, record schema) and fingerprint (so
    the same ablation), and the same config and results versions for every method both ran. The
    code version may differ (it is provenance): an edit that changes no results version resumes.
    Without a sweep.json (deleted, e.g. after it was found unreadable), records are accepted only
    when each is named after a cell of this sweep — a cell's id hashes its scene, task, method,
    llm, seed, the config that changes results and the results versions, so such a record is this
    sweep's (resume checks each one further).
    """
    path = Path(out_dir) / "sweep.json"
    if not path.exists():
        strangers = [p.stem for p in _record_files(out_dir) if p.stem not in manifest["cells"]]
        if strangers:
            raise SweepError(str(out_dir), f"holds {len(strangers)} record(s) of cells that are not this sweep's "
                            f"(e.g. {quoted(strangers[0])}) and no sweep.json to tell which sweep wrote them",
                            "run the overrides of the sweep that wrote them, or choose another --out directory")
        return dict(manifest)
    try:
        old = json.loads(path.read_text(encoding="utf-8"))
        old_fp, old_methods = old["fingerprint"], dict(old.get("methods", {}))
        old_cells = dict(old.get("cells") or {})
    except (OSError, ValueError, KeyError, TypeError, AttributeError) as e:
        raise unreadable_manifest(out_dir, e) from None
    fix = "use another --out directory, or the epog release and overrides that wrote it"
    if old.get("format") != manifest["format"] or old.get("results") != manifest["results"]:
        raise SweepError(str(out_dir), f"was written by epog {old.get('code_version')} (results versions "
                        f"{_versions_text(old.get('results'))}), this is epog {manifest['code_version']} "
                        f"({_versions_text(manifest['results'])})", fix)
    if old_fp != manifest["fingerprint"]:
        was = f"ablation={old.get('ablation')}, " if old.get("ablation") != manifest.get("ablation") else ""
        raise SweepError(str(out_dir), f"was swept with another config ({was}fingerprint {old_fp}, now "
                        f"{manifest['fingerprint']})", fix)
    for m, h in manifest["methods"].items():
        if m in old_methods and old_methods[m] != h:
            raise SweepError(str(out_dir), f"ran method {m!r} with another method config or results version "
                             "(its cells would re-run beside the old records)", fix)
    merged = dict(manifest)
    merged["methods"] = dict(sorted({**old_methods, **manifest["methods"]}.items()))
    merged["cells"] = dict(sorted({**old_cells, **manifest["cells"]}.items()))
    return merged


def _versions_text(results: Any) -> str:
    """Return e.g. ``executor 1, record epog-record/2`` (``unknown`` when absent)."""
    if not isinstance(results, Mapping) or not results:
        return "unknown"
    return ", ".join(f"{k} {v}" for k, v in sorted(results.items()))


#: The folders of a sweep directory whose entries :func:`link_inside` looks at (beside its own).
SWEEP_FOLDERS = ("records", "errors", "scene-cache")


def link_inside(out_dir: str | Path, paths: Sequence[str | Path] = ()) -> Path | None:
    """Return the first symbolic link inside the results folder ``out_dir`` (``None``: none): an
    entry of ``out_dir`` or of its :data:`SWEEP_FOLDERS`, or a part (below ``out_dir``) of one of
    ``paths`` (files the run will write, e.g. a record or the response cache; paths outside
    ``out_dir`` are not looked at)."""
    out = Path(out_dir)
    if not out.is_dir():
        return None
    for folder in (out, *(out / name for name in SWEEP_FOLDERS)):
        if folder != out and folder.is_symlink():
            return folder
        if folder.is_dir():
            with os.scandir(folder) as entries:
                for entry in entries:
                    if entry.is_symlink():
                        return Path(entry.path)
    for path in paths:
        try:
            rel = Path(os.path.abspath(path)).relative_to(os.path.abspath(out))
        except ValueError:
            continue
        here = out
        for part in rel.parts:
            here = here / part
            if here.is_symlink():
                return here
            if not here.exists():
                break
    return None


def refuse_links(out_dir: str | Path, paths: Sequence[str | Path] = ()) -> None:
    """Raise SweepError naming the first symbolic link inside ``out_dir`` (see :func:`link_inside`)."""
    link = link_inside(out_dir, paths)
    if link is not None:
        raise SweepError(str(link), f"is a symbolic link inside the results folder {out_dir}; epog never "
                         "writes, locks or deletes through one", "remove the link, or choose another --out")


def _record_files(out_dir: str | Path) -> list[Path]:
    folder = records_dir(out_dir)
    return sorted(folder.glob("*.json")) if folder.is_dir() else []


def manifest_problem(out_dir: str | Path) -> str | None:
    """Return what is wrong with the directory's sweep.json in a few words (``None``: readable or
    absent)."""
    path = Path(out_dir) / "sweep.json"
    if not path.exists():
        return None
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as e:
        return f"not JSON ({cut(str(e), 120)})" if isinstance(e, ValueError) else f"unreadable ({e.strerror or e})"
    if not isinstance(data, dict) or "fingerprint" not in data:
        return "JSON, but not a sweep manifest (no fingerprint)"
    return None


def unreadable_manifest(out_dir: str | Path, e: BaseException | None = None) -> SweepError:
    """Return the SweepError for a sweep.json that cannot be read, saying how to repair it."""
    path = Path(out_dir) / "sweep.json"
    problem = manifest_problem(out_dir) or f"not a sweep manifest ({type(e).__name__})"
    return SweepError(str(path), f"is {problem}; the {len(_record_files(out_dir))} record(s) beside it are "
                      "untouched", f"delete it (rm {path}) and run the same `epog ablate` again: it keeps the "
                      "records that are cells of the sweep and writes a new sweep.json")


class DirLock:
    """An exclusive lock on a sweep directory, released when the process ends (even by SIGKILL);
    a link where the lock file goes is refused (SweepError), never followed."""

    def __init__(self, out_dir: Path) -> None:
        self.path = out_dir / ".sweep.lock"
        self.fd: int | None = None

    def __enter__(self) -> "DirLock":
        import errno
        import fcntl

        try:
            self.fd = os.open(self.path, os.O_CREAT | os.O_RDWR | os.O_NOFOLLOW | os.O_CLOEXEC, 0o644)
        except OSError as e:
            if e.errno != errno.ELOOP:
                raise
            refuse_links(self.path.parent, [self.path])
            raise
        try:
            fcntl.flock(self.fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(self.fd)
            raise SweepError(str(self.path.parent), "another sweep is running in this directory",
                            "wait for it, or choose another --out directory") from None
        return self

    def __exit__(self, *exc: object) -> None:
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None


def remove_stale_temps(out_dir: Path) -> None:
    """Delete the temporaries an interrupted atomic write left in the records folder (a records
    folder that is a link is not looked into)."""
    from epog_cli.atomic import LinkRefused, open_folder

    try:
        fd = open_folder(records_dir(out_dir), out_dir, create=False)
    except (FileNotFoundError, LinkRefused):
        return
    try:
        for name in os.listdir(fd):
            if name.startswith(".") and name.endswith(".tmp"):
                try:
                    os.unlink(name, dir_fd=fd)
                except FileNotFoundError:
                    pass
    finally:
        os.close(fd)


def note_error(out_dir: Path, cid: str, text: str) -> None:
    """Write a crashed cell's error text to ``errors/<cid>.txt`` (atomically)."""
    from epog_cli.atomic import write_text_atomic

    write_text_atomic(out_dir / "errors" / f"{cid}.txt", text, within=out_dir)


def clear_error(out_dir: Path, cid: str) -> None:
    """Delete a cell's error file (it has a record now); nothing through a link."""
    from epog_cli.atomic import LinkRefused, open_folder

    try:
        fd = open_folder(out_dir / "errors", out_dir, create=False)
    except (FileNotFoundError, LinkRefused):
        return
    try:
        os.unlink(f"{cid}.txt", dir_fd=fd)
    except FileNotFoundError:
        pass
    finally:
        os.close(fd)
