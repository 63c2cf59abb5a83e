"""Import ProcTHOR houses as a scene set, streaming (DESIGN.md §3, §5, §12).

Inputs are house JSON files (one house each, scene id ``<set>/<stem>``) or dataset files as the
ProcTHOR-10k release ships them: JSON Lines, one house per line, optionally gzip-compressed
(``train.jsonl.gz``); house ``i`` (0-based line) of ``<split>.jsonl[.gz]`` becomes scene
``<set>/<split>_<i>``. ``<set>`` is the output folder's name.

One house at a time is read, converted, checked and written to a staging folder beside the
output, so memory stays flat however long the file is; a line (or house file) longer than
:data:`~epog_cli.scene.limits.MAX_HOUSE_BYTES` is an invalid house (``--skip-invalid`` skips it),
read past in constant memory and linear time. Only when every input has been read are
the staged files synced and renamed into the output folder and the ``manifest.json`` written;
any error before that removes the staging folder, so a failed import writes nothing.

``filter``: ``None`` keeps every house; a task name keeps the houses passing that task's filter
(:func:`~epog_cli.scene.tasks.passes_filter`); ``"paper"`` follows the released protocol: per task
the first houses in index order that pass its filter, up to the task's ``scene_count``
(10/10/10/10/6), skipping train house 4752, reading stops once every task is full. A house the
filter rejects by its room types alone is not converted (nor validated). The manifest assigns each
kept house its task: a house chosen for two tasks has one entry per task.
"""

from __future__ import annotations

import gzip
import hashlib
import json
import os
import shutil
import zlib
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO, cast

from epog_cli.atomic import disk_full_error, fsync_dir, is_disk_full
from epog_cli.errors import SceneFormatError, UserError
from epog_cli.interrupts import sigterm_interrupts
from epog_cli.scene.labels import is_safe_id
from epog_cli.scene.limits import MAX_HOUSE_BYTES

PAPER = "paper"
BROKEN_TRAIN_HOUSES = frozenset({4752})  # the released protocol skips it
DATASET_SUFFIXES = (".jsonl.gz", ".jsonl")
MANIFEST = "manifest.json"
SHOW_SKIPPED = 20  # skip reasons kept in the report (all go to the manifest)


# ------------------------------------------------------------------------------------ inputs
@dataclass(frozen=True)
class Source:
    """One input: a house JSON file (``split`` None) or a dataset file of one ``split``."""

    path: Path
    split: str | None

    @property
    def is_dataset(self) -> bool:
        """Return whether the input holds many houses (JSON Lines)."""
        return self.split is not None


def source_of(path: Path) -> Source:
    """Return the :class:`Source` for ``path``; UserError for a name that cannot be a scene id."""
    name = path.name
    for suffix in DATASET_SUFFIXES:
        if name.endswith(suffix):
            split = name[: -len(suffix)]
            if not is_safe_id(split) or "|" in split:
                raise UserError(str(path), f"file name {split!r} cannot prefix scene ids",
                                "rename it to letters, digits and _ . - (e.g. train.jsonl.gz)")
            return Source(path, split)
    if not name.endswith(".json"):
        raise UserError(str(path), "is neither a house JSON file nor a JSON Lines dataset",
                        "pass house .json files or a ProcTHOR dataset file (.jsonl or .jsonl.gz)")
    if not is_safe_id(path.stem) or "|" in path.stem:
        raise UserError(str(path), f"file name {path.stem!r} cannot be a scene id", "rename it to letters, digits and _ . -")
    return Source(path, None)


def plan_sources(paths: Sequence[Path]) -> list[Source]:
    """Return the sources of ``paths``; UserError if none are given, one is missing, or two would
    write the same scene names."""
    if not paths:
        raise UserError("scenes import", "no house files given",
                        "pass ProcTHOR house JSON files or a dataset file (train.jsonl.gz)")
    out: list[Source] = []
    seen: dict[str, Path] = {}
    for raw in paths:
        src = source_of(Path(raw))
        if not src.path.is_file():
            raise SceneFormatError(str(src.path), None, None, "cannot read: no such file",
                                   "pass an existing house or dataset file")
        key = f"dataset:{src.split}" if src.is_dataset else f"house:{src.path.stem}"
        if key in seen:
            raise UserError(str(src.path), f"same name as {seen[key]}: both would write the same scenes",
                            "rename one of them")
        seen[key] = src.path
        out.append(src)
    return out


class _Counting:
    """A binary file wrapper that counts the bytes read from the file itself (for progress)."""

    def __init__(self, f: BinaryIO) -> None:
        self.f, self.done = f, 0

    def read(self, n: int = -1) -> bytes:
        b = self.f.read(n)
        self.done += len(b)
        return b

    def readable(self) -> bool:
        return True


@dataclass(frozen=True)
class LongLine:
    """A house too long to be one (``size`` bytes, over ``MAX_HOUSE_BYTES``), not kept in memory."""

    size: int


def iter_houses(src: Source, counter: list[int] | None = None) -> Iterator[tuple[int, bytes | LongLine]]:
    """Yield (index, raw JSON bytes) per house of ``src``: the whole file for a house file, one
    non-blank line each (index = 0-based line) for a dataset; a :class:`LongLine` instead of a house
    longer than ``MAX_HOUSE_BYTES``. ``counter[0]`` follows the bytes read from disk.
    SceneFormatError if the file cannot be read or decompressed."""
    try:
        with open(src.path, "rb") as raw:
            if not src.is_dataset:
                data = raw.read(MAX_HOUSE_BYTES + 1)
                if counter is not None:
                    counter[0] = len(data)
                yield 0, (data if len(data) <= MAX_HOUSE_BYTES else LongLine(os.fstat(raw.fileno()).st_size))
                return
            counted = _Counting(raw)
            # _Counting reads like the binary file it wraps (all GzipFile asks of a fileobj)
            stream: Any = gzip.GzipFile(fileobj=cast(BinaryIO, counted)) if src.path.name.endswith(".gz") else counted
            for i, line in enumerate(bounded_lines(stream, MAX_HOUSE_BYTES)):
                if counter is not None:
                    counter[0] = counted.done
                if isinstance(line, LongLine) or line.strip():
                    yield i, line
    except (OSError, EOFError, zlib.error) as e:
        problem = str(e) if isinstance(e, (EOFError, zlib.error, gzip.BadGzipFile)) else (e.strerror or str(e))
        raise SceneFormatError(str(src.path), None, None, f"cannot read: {problem}",
                               "pass an intact ProcTHOR house or dataset file (gzip for .gz)") from None


def bounded_lines(stream: Any, limit: int, chunk: int = 1 << 20) -> Iterator[bytes | LongLine]:
    """Yield the lines of a binary stream (without the newline), reading ``chunk`` bytes at a
    time; a line longer than ``limit`` bytes comes as a :class:`LongLine` of its length, its bytes
    dropped as they are read. Memory stays below ``limit + 2 * chunk``; each byte is looked at once."""
    parts: list[bytes] = []
    size = 0  # of the line so far (parts hold it unless it is over the limit)
    while True:
        block = stream.read(chunk)
        if not block:
            break
        start = 0
        while (end := block.find(b"\n", start)) >= 0:
            size += end - start
            if size > limit:
                yield LongLine(size)
            else:
                yield b"".join([*parts, block[start:end]]) if parts else block[start:end]
            parts, size, start = [], 0, end + 1
        size += len(block) - start
        if size <= limit:
            parts.append(block[start:])
        else:
            parts = []
    if size > limit:
        yield LongLine(size)
    elif size:
        yield b"".join(parts)


# ------------------------------------------------------------------------------------ filter
class Selection:
    """Which tasks each kept house is assigned (``filter`` as in the module docstring)."""

    def __init__(self, filter: str | None, tasks: Mapping[str, Any]) -> None:
        self.filter = filter
        if filter is None:
            self.tasks: dict[str, Any] = {}
        elif filter == PAPER:
            self.tasks = dict(tasks)
        elif filter in tasks:
            self.tasks = {filter: tasks[filter]}
        else:
            raise UserError(f"--filter {filter}", "unknown filter",
                            f"use paper or one of {', '.join(tasks)}")
        self.counts = {t: 0 for t in self.tasks}

    def cap(self, task: str) -> float:
        """Return how many houses ``task`` takes (its scene_count under ``paper``, else no cap)."""
        return self.tasks[task].scene_count if self.filter == PAPER else float("inf")

    def done(self) -> bool:
        """Return whether no further house can be kept (every task full under ``paper``)."""
        return self.filter == PAPER and all(self.counts[t] >= self.cap(t) for t in self.tasks)

    def excluded(self, src: Source, index: int) -> bool:
        """Return whether the protocol leaves this house out whatever it holds (train 4752)."""
        return self.filter is not None and src.split == "train" and index in BROKEN_TRAIN_HOUSES

    def rooms_may_pass(self, house: Any) -> bool:
        """Return False only when ``house``'s room types alone fail every open task's filter
        (a cheap look before conversion; malformed rooms return True so the checks report them)."""
        if self.filter is None:
            return True
        rooms = house.get("rooms") if isinstance(house, dict) else None
        if not isinstance(rooms, list) or not all(isinstance(r, dict) for r in rooms):
            return True
        types: dict[Any, int] = {}
        for r in rooms:
            types[r.get("roomType")] = types.get(r.get("roomType"), 0) + 1
        return any(all(types.get(rt, 0) == 1 for rt in self.tasks[t].rooms)
                   for t in self.tasks if self.counts[t] < self.cap(t))

    def assign(self, scene) -> list[str | None]:
        """Return the tasks ``scene`` is kept for ([None] without a filter, [] if not kept), counting them."""
        if self.filter is None:
            return [None]
        from epog_cli.scene.tasks import passes_filter

        out = [t for t, task in self.tasks.items() if self.counts[t] < self.cap(t) and passes_filter(scene, task)]
        for t in out:
            self.counts[t] += 1
        return list(out)


# ----------------------------------------------------------------------------------- staging
class Staging:
    """A folder beside ``out_dir`` that receives the scene files until the import commits."""

    def __init__(self, out_dir: Path) -> None:
        self.out_dir = Path(out_dir)
        self.created: list[Path] = []
        parent = self.out_dir.resolve().parent
        missing = []
        while not parent.exists():
            missing.append(parent)
            parent = parent.parent
        for p in reversed(missing):
            p.mkdir()
            self.created.append(p)
        self.dir = self.out_dir.resolve().parent / f".{self.out_dir.resolve().name}.importing-{os.getpid()}"
        if self.dir.exists():
            shutil.rmtree(self.dir)
        self.dir.mkdir()
        self.names: list[str] = []
        self.entries = (self.dir / ".entries.jsonl").open("w", encoding="utf-8")
        self.skips = (self.dir / ".skipped.jsonl").open("w", encoding="utf-8")

    def put(self, name: str, text: str) -> None:
        """Stage one scene file (synced at commit)."""
        (self.dir / name).write_text(text, encoding="utf-8")
        self.names.append(name)

    def commit(self, head: dict) -> Path:
        """Sync the staged files, move them into ``out_dir``, write the manifest (``head`` plus the
        staged entries, merged with those of an existing manifest for other files); return its path."""
        self.entries.close()
        self.skips.close()
        old = _read_manifest(self.out_dir / MANIFEST)
        new_files = set(self.names)
        kept = [e for e in old.get("scenes", []) if isinstance(e, dict) and e.get("file") not in new_files]
        staged_manifest = self.dir / ".manifest.json"
        with staged_manifest.open("w", encoding="utf-8") as f:
            for piece in _manifest_pieces(head, kept, self.dir):
                f.write(piece)
        os.sync()  # every staged byte on disk before any rename makes it visible
        self.out_dir.mkdir(parents=True, exist_ok=True)
        for name in self.names:
            os.replace(self.dir / name, self.out_dir / name)
        path = self.out_dir / MANIFEST
        os.replace(staged_manifest, path)
        fsync_dir(self.out_dir)
        self.discard(keep_parents=True)
        return path

    def discard(self, keep_parents: bool = False) -> None:
        """Remove the staging folder (and, unless ``keep_parents``, the parents it created)."""
        for f in (self.entries, self.skips):
            if not f.closed:
                f.close()
        shutil.rmtree(self.dir, ignore_errors=True)
        if not keep_parents:
            for p in reversed(self.created):
                try:
                    p.rmdir()
                except OSError:
                    pass


def _read_manifest(path: Path) -> dict:
    if not path.is_file():
        return {}
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError):
        return {}
    return data if isinstance(data, dict) else {}


def _indent(text: str, pad: str) -> str:
    return "\n".join(pad + line for line in text.splitlines())


def _manifest_pieces(head: dict, kept: list[dict], staging: Path) -> Iterator[str]:
    """Yield the manifest's text piece by piece: canonical JSON (the bytes
    :func:`epog_cli.atomic.dumps_canonical` gives), the staged entries streamed from disk."""
    def dump(obj: Any) -> str:
        return json.dumps(obj, sort_keys=True, indent=2, ensure_ascii=True)

    def staged(name: str) -> Iterator[dict]:
        with (staging / name).open(encoding="utf-8") as f:
            for line in f:
                yield json.loads(line)

    def items(rows: Iterator[dict]) -> Iterator[str]:
        first = True
        for row in rows:
            yield ("[\n" if first else ",\n") + _indent(dump(row), "    ")
            first = False
        yield "[]" if first else "\n  ]"

    lists = {"scenes": lambda: items(_chain(kept, staged(".entries.jsonl"))),
             "skipped": lambda: items(staged(".skipped.jsonl"))}
    yield "{\n"
    for i, k in enumerate(sorted([*head, *lists])):
        yield ("" if i == 0 else ",\n") + f"  {json.dumps(k)}: "
        if k in lists:
            yield from lists[k]()
        else:
            yield _indent(dump(head[k]), "  ").lstrip()
    yield "\n}\n"


def _chain(first: list, rest: Iterator) -> Iterator:
    yield from first
    yield from rest


# ------------------------------------------------------------------------------------ import
@dataclass
class Progress:
    """What an import has done so far (passed to the progress callback after every house)."""

    source: str = ""
    bytes_done: int = 0
    bytes_total: int = 0
    read: int = 0
    imported: int = 0
    filtered_out: int = 0
    skipped: int = 0


@dataclass
class ImportReport:
    """The outcome of an import: counts, where it went, and why houses were skipped.

    ``skipped`` keeps the first SHOW_SKIPPED (scene id, reason) pairs; the manifest has them all.
    ``tasks`` counts the kept houses per task (with a filter); ``stopped_early`` says the paper
    filter filled every task before the inputs ended.
    """

    out_dir: Path
    manifest: Path | None
    read: int = 0
    imported: int = 0
    entries: int = 0
    filtered_out: int = 0
    skipped_count: int = 0
    skipped: list[tuple[str, str]] = field(default_factory=list)
    tasks: dict[str, int] = field(default_factory=dict)
    stopped_early: bool = False
    first_paths: list[Path] = field(default_factory=list)


def _house_entry(scene, sid: str, name: str, digest: str, task: str | None, src: Source, index: int) -> dict:
    entry = {"id": sid, "file": name, "task": task, "sha256": digest, "rooms": len(scene.rooms()),
             "receptacles": len(scene.receptacles()), "objects": len(scene.objects())}
    if src.is_dataset:
        entry.update({"split": src.split, "index": index})
    return entry


def _convert(data: "bytes | LongLine", sid: str, label: str, src: Source, index: int, selection: Selection):
    """Return (scene, text, tasks) for one house, or None when the filter passes it over.
    SceneFormatError when the house is malformed."""
    from epog_cli.scene.procthor import checked_scene_text

    if isinstance(data, LongLine):
        where = "line holds" if src.is_dataset else "file holds"
        raise SceneFormatError(label, None, None, f"{where} {data.size} bytes, more than the {MAX_HOUSE_BYTES} "
                               "a house may have", "a ProcTHOR house is well under 1 MB: check the file")
    try:
        house = json.loads(data)
    except UnicodeDecodeError:
        raise SceneFormatError(label, None, None, "not UTF-8 text") from None
    except json.JSONDecodeError as e:
        where = f"column {e.colno}" if src.is_dataset else f"line {e.lineno}"
        raise SceneFormatError(label, None, None, f"not valid JSON: {e.msg} at {where}") from None
    except RecursionError:
        raise SceneFormatError(label, None, None, "JSON nested too deeply to be a house") from None
    except ValueError as e:  # an integer of more digits than Python converts
        raise SceneFormatError(label, None, None, f"not valid JSON: {e}") from None
    if not selection.rooms_may_pass(house):
        return None
    extra = {"file": src.path.name, "split": src.split, "index": index} if src.is_dataset else None
    scene, text = checked_scene_text(house, sid, label, hashlib.sha256(data).hexdigest(), extra)
    tasks = selection.assign(scene)
    return (scene, text, tasks) if tasks else None


def import_sources(paths: Sequence[Path], out_dir: Path, filter: str | None = None,
                   limit: int | None = None, skip_invalid: bool = False, tasks: Mapping[str, Any] | None = None,
                   command: str = "", on_progress: Callable[[Progress], None] | None = None) -> ImportReport:
    """Import houses from ``paths`` into ``out_dir`` (see the module docstring); return the report.

    ``limit`` reads at most that many houses over all inputs; ``skip_invalid`` passes over a
    malformed house (recorded with its reason) instead of raising SceneFormatError at the first
    one, in which case nothing is written. ``tasks`` maps task names to Tasks (default: the
    shipped five). UserError as well for an unusable output folder or filter.
    """
    from epog_cli.scene.procthor import scene_prefix

    out_dir = Path(out_dir)
    prefix = scene_prefix(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise UserError(str(out_dir), "is a file, not a folder", "choose a folder for --out")
    if limit is not None and limit < 1:
        raise UserError(f"--limit {limit}", "must be at least 1")
    if tasks is None:
        from epog_cli.scene.catalog import load_task
        from epog_cli.vocabulary import TASKS

        tasks = {t: load_task(t) for t in TASKS}
    selection = Selection(filter, tasks)
    sources = plan_sources(paths)
    report = ImportReport(out_dir=out_dir, manifest=None)
    prog = Progress()
    staging = Staging(out_dir)
    try:
        with sigterm_interrupts():  # SIGTERM removes the staging folder too, as Ctrl-C does
            _run(sources, prefix, selection, limit, skip_invalid, staging, report, prog, on_progress)
            report.tasks = dict(selection.counts)
            head = {"set": prefix, "command": command, "filter": filter,
                    "sources": [{"file": s.path.name, "split": s.split} for s in sources]}
            report.manifest = staging.commit(head)
    except BaseException as e:
        staging.discard()
        if is_disk_full(e):  # nothing was committed: the same command, run again, starts afresh
            raise disk_full_error(out_dir) from None
        raise
    return report


def _run(sources, prefix, selection, limit, skip_invalid, staging, report, prog, on_progress) -> None:
    """Read every source into ``staging``, updating ``report`` and ``prog``."""
    for src in sources:
        prog.source, prog.bytes_total, prog.bytes_done = src.path.name, src.path.stat().st_size, 0
        counter = [0]
        for index, data in iter_houses(src, counter):
            if (limit is not None and report.read >= limit) or selection.done():
                report.stopped_early = selection.done()
                return
            report.read += 1
            stem = f"{src.split}_{index}" if src.is_dataset else src.path.stem
            sid = f"{prefix}/{stem}"
            label = f"{src.path}:{index + 1}" if src.is_dataset else str(src.path)
            if selection.excluded(src, index):
                report.filtered_out += 1
            else:
                _one(data, sid, stem, label, src, index, selection, skip_invalid, staging, report)
            prog.bytes_done, prog.read, prog.imported = counter[0], report.read, report.imported
            prog.filtered_out, prog.skipped = report.filtered_out, report.skipped_count
            if on_progress is not None:
                on_progress(prog)


def _one(data, sid, stem, label, src, index, selection, skip_invalid, staging, report) -> None:
    """Convert, check and stage one house (or record why it was skipped)."""
    try:
        done = _convert(data, sid, label, src, index, selection)
    except UserError as e:
        if not skip_invalid:
            raise
        text = str(e)
        reason = text[len(label) + 2:] if text.startswith(label + ": ") else text
        report.skipped_count += 1
        if len(report.skipped) < SHOW_SKIPPED:
            report.skipped.append((sid, reason))
        staging.skips.write(json.dumps({"id": sid, "reason": reason}, sort_keys=True) + "\n")
        return
    if done is None:
        report.filtered_out += 1
        return
    scene, text, tasks = done
    name = f"{stem}.json"
    staging.put(name, text)
    digest = hashlib.sha256(text.encode("utf-8")).hexdigest()
    for task in tasks:
        staging.entries.write(json.dumps(_house_entry(scene, sid, name, digest, task, src, index)) + "\n")
        report.entries += 1
    report.imported += 1
    if len(report.first_paths) < SHOW_SKIPPED:
        report.first_paths.append(report.out_dir / name)


def import_houses(paths: list[Path], out_dir: Path) -> list[Path]:
    """Import ProcTHOR house files into ``out_dir/<stem>.json`` (scene id ``<out_dir name>/<stem>``)
    with a ``manifest.json``; return the written paths in input order. Every input is read and
    checked before anything is written: on the first bad input this raises
    SceneFormatError/UserError and writes nothing (see the module doc)."""
    sources = plan_sources([Path(p) for p in paths])
    if any(s.is_dataset for s in sources):
        raise UserError("import_houses", "takes house JSON files only", "use import_sources")
    import_sources([s.path for s in sources], out_dir)
    return [Path(out_dir) / f"{s.path.stem}.json" for s in sources]
