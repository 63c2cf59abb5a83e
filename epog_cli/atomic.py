"""Atomic file writes: temp file in the same folder, fsync, rename. A reader never sees half a file.

The file gets the mode a plain ``open()`` would give it (0666 less the umask, so 0644 usually),
not the temp file's private 0600. ``within=ROOT`` (a results folder, ``--out``): no symbolic link
below ``ROOT`` is followed — each folder is opened with ``O_NOFOLLOW`` relative to the one above
it (``dir_fd``), missing ones are created the same way, the temp file is created and renamed
inside the last one — so a link planted in the results folder can neither redirect a write nor
make one happen elsewhere (:class:`LinkRefused`). ``ROOT`` itself may be a link (the user chose it).
"""

from __future__ import annotations

import errno
import json
import os
import secrets
from pathlib import Path
from typing import Any


DISK_FULL_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT})


def is_disk_full(e: BaseException) -> bool:
    """Return whether ``e`` says a disk (or the user's quota) is full."""
    return isinstance(e, OSError) and e.errno in DISK_FULL_ERRNOS


def disk_full_error(folder: str | os.PathLike) -> Any:
    """Return the :class:`~epog_cli.errors.DiskFullError` for ``folder``, with the free space of
    the disk that holds it (its nearest existing ancestor)."""
    import shutil

    from epog_cli.errors import DiskFullError

    here = Path(folder).absolute()
    while not here.exists() and here != here.parent:
        here = here.parent
    try:
        free: int | None = shutil.disk_usage(here).free
    except OSError:
        free = None
    return DiskFullError(str(folder), free)


def _write(fd: int, data: bytes) -> None:
    """Write all of ``data`` to ``fd`` and sync it (the seam where a full disk shows)."""
    view = memoryview(data)
    while view:
        view = view[os.write(fd, view):]
    os.fsync(fd)


class LinkRefused(OSError):
    """A write under a results folder met a symbolic link (or a file) where a folder should be."""

    def __init__(self, path: Path, root: Path) -> None:
        self.path, self.root = path, root
        super().__init__(errno.ELOOP, f"{path} is a symbolic link or not a folder; nothing is written through "
                                      f"links under {root}")


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


_MODE = 0o666 & ~_umask()

def write_bytes_atomic(path: str | os.PathLike, data: bytes, *, within: str | os.PathLike | None = None) -> Path:
    """Write ``data`` to ``path`` atomically (creating parent folders); return the path.

    ``within``: a folder above ``path`` below which no symbolic link is followed (LinkRefused);
    without it, ``path``'s own folder is where that starts."""
    path = Path(path)
    dir_fd = open_folder(path.parent, within)
    tmp = f".{path.name}.{secrets.token_hex(4)}.tmp"
    try:
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW | os.O_CLOEXEC, 0o600, dir_fd=dir_fd)
        try:
            try:
                os.fchmod(fd, _MODE)
                _write(fd, data)
            finally:
                os.close(fd)
            os.replace(tmp, path.name, src_dir_fd=dir_fd, dst_dir_fd=dir_fd)  # a link named so is replaced, not followed
        except BaseException:
            try:
                os.unlink(tmp, dir_fd=dir_fd)
            except FileNotFoundError:
                pass
            raise
        try:
            os.fsync(dir_fd)  # make the rename itself durable
        except OSError:
            pass
    finally:
        os.close(dir_fd)
    return path


_DIR_FLAGS = os.O_RDONLY | os.O_DIRECTORY | os.O_CLOEXEC


def open_folder(folder: str | os.PathLike, within: str | os.PathLike | None = None, create: bool = True) -> int:
    """Return a descriptor of ``folder`` (the caller closes it), reached from ``within`` (default:
    ``folder`` itself) without following a link; folders are made where missing (FileNotFoundError
    instead when not ``create``). LinkRefused where a part below ``within`` is a link or a file;
    ValueError when ``folder`` is not under ``within``."""
    folder = Path(folder)
    root = Path(within) if within is not None else folder
    parts = folder.relative_to(root).parts
    if create:
        root.mkdir(parents=True, exist_ok=True)
    fd = os.open(root, _DIR_FLAGS)
    here = root
    try:
        for part in parts:
            here = here / part
            sub = _open_part(part, fd, here, root, create)
            os.close(fd)
            fd = sub
    except BaseException:
        os.close(fd)
        raise
    return fd


def _open_part(part: str, fd: int, here: Path, root: Path, create: bool) -> int:
    """Return a descriptor of folder ``part`` in folder ``fd`` (made if missing and ``create``),
    never through a link."""
    for made in (False, True):
        try:
            return os.open(part, _DIR_FLAGS | os.O_NOFOLLOW, dir_fd=fd)
        except FileNotFoundError:
            if made or not create:
                raise
            try:
                os.mkdir(part, 0o777, dir_fd=fd)
            except FileExistsError:  # made meanwhile (another worker), or a dangling link
                pass
        except OSError as e:
            if e.errno in (errno.ELOOP, errno.ENOTDIR):
                raise LinkRefused(here, root) from None
            raise
    raise AssertionError("unreachable")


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


def write_text_atomic(path: str | os.PathLike, text: str, *, within: str | os.PathLike | None = None) -> Path:
    """Write UTF-8 ``text`` to ``path`` atomically (no link followed below ``within``); return the path."""
    return write_bytes_atomic(path, text.encode("utf-8"), within=within)


def dumps_canonical(obj: Any) -> str:
    """Return ``obj`` as canonical JSON (sorted keys, 2-space indent, trailing newline)."""
    return json.dumps(obj, sort_keys=True, indent=2, ensure_ascii=True) + "\n"


def write_json_atomic(path: str | os.PathLike, obj: Any, *, within: str | os.PathLike | None = None) -> Path:
    """Write ``obj`` as canonical JSON to ``path`` atomically (no link followed below ``within``); return the path."""
    return write_text_atomic(path, dumps_canonical(obj), within=within)
