"""Atomic file writes: temp file in the same folder, fsync, rename. A reader never sees half a file.

The file gets the mode a plain ``open()`` would give it (0666 less the umask, so 0644 usually),
not the temp file's private 0600. The rename is made durable by an fsync of the folder, after
every file, or once for many files of a folder registered with :func:`deferred_dir_sync` /
:func:`defer_dir_sync` (a sweep's records: ~4 ms saved per record on this machine's disk).
"""

from __future__ import annotations

import json
import os
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator

#: Folders whose renames wait for one directory fsync at the end (see :func:`deferred_dir_sync`):
#: folder (absolute) -> how many registrations hold it.
_DEFERRED: dict[str, int] = {}


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


_MODE = 0o666 & ~_umask()

def write_bytes_atomic(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (creating parent folders); return the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.fchmod(fd, _MODE)
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    if os.path.abspath(path.parent) not in _DEFERRED:
        fsync_dir(path.parent)  # make the rename itself durable
    return path


@contextmanager
def deferred_dir_sync(*folders: str | os.PathLike) -> Iterator[None]:
    """Meanwhile, files written atomically into ``folders`` skip the per-file directory fsync;
    each folder is fsynced once on leaving (also on an error), which also makes durable the
    renames other processes made there with :func:`defer_dir_sync`. Every file's contents are
    still fsynced before its rename, so no reader ever sees half a file; only the durability of
    the renames against a system crash waits until the end. Yields nothing."""
    keys = [os.path.abspath(f) for f in folders]
    for k in keys:
        _DEFERRED[k] = _DEFERRED.get(k, 0) + 1
    try:
        yield
    finally:
        for k in keys:
            _DEFERRED[k] -= 1
            if not _DEFERRED[k]:
                del _DEFERRED[k]
            fsync_dir(k)


def defer_dir_sync(*folders: str | os.PathLike) -> None:
    """Skip the per-file directory fsync for ``folders`` in this process from now on: for a
    worker process of a sweep whose coordinator holds :func:`deferred_dir_sync` on the same
    folders (its fsync on leaving covers this process's renames too). Returns nothing."""
    for f in folders:
        _DEFERRED.setdefault(os.path.abspath(f), 1)


def fsync_dir(folder: str | os.PathLike) -> None:
    """Make the renames into ``folder`` durable (best effort: nothing happens where a directory
    cannot be opened or synced); return nothing."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def write_text_atomic(path: str | os.PathLike, text: str) -> Path:
    """Write UTF-8 ``text`` to ``path`` atomically; return the path."""
    return write_bytes_atomic(path, text.encode("utf-8"))


def dumps_canonical(obj: Any) -> str:
    """Return ``obj`` as canonical JSON (sorted keys, 2-space indent, trailing newline)."""
    return json.dumps(obj, sort_keys=True, indent=2, ensure_ascii=True) + "\n"


def write_json_atomic(path: str | os.PathLike, obj: Any) -> Path:
    """Write ``obj`` as canonical JSON to ``path`` atomically; return the path."""
    return write_text_atomic(path, dumps_canonical(obj))
