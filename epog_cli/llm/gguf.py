"""GGUF model files: the metadata ``llm=local`` needs (name, architecture, context length, chat
template) and the file's content digest, read without llama-cpp-python.

A GGUF file starts with the magic ``GGUF``, a version (2 or 3), the tensor count and the number of
metadata key/value pairs, then the pairs: a length-prefixed UTF-8 key, a ``uint32`` value type
and the value (scalars, length-prefixed strings, or typed arrays). Only the metadata is read;
tensor data is never touched. Every length is bounded (:data:`MAX_STRING`, :data:`MAX_KEYS`,
:data:`MAX_ARRAY`) so a hostile or truncated file is a :class:`GGUFError`, never a huge allocation.

The digest (sha256 of the whole file) is what the response cache and the cell identity key on:
a moved copy of a file keeps its answers, a changed file never replays them.
"""

from __future__ import annotations

import hashlib
import os
import struct
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import BinaryIO

MAGIC = b"GGUF"
VERSIONS = (2, 3)
MAX_STRING = 16 << 20  # bytes in one string value (chat templates are a few KiB)
MAX_KEYS = 1 << 16  # metadata pairs
MAX_ARRAY = 1 << 24  # elements in one array (vocabularies are ~10^5)

#: value type → struct format of the scalar types
_SCALARS = {0: "<B", 1: "<b", 2: "<H", 3: "<h", 4: "<I", 5: "<i", 6: "<f", 7: "<?", 10: "<Q", 11: "<q", 12: "<d"}
_STRING, _ARRAY = 8, 9
#: keys whose values are kept (everything else is skipped)
_WANTED = ("general.name", "general.architecture", "tokenizer.chat_template")


class GGUFError(ValueError):
    """The file is not a readable GGUF model (the message says why)."""


@dataclass(frozen=True)
class GGUFInfo:
    """What a GGUF file says about its model.

    ``name``: ``general.name`` (``None`` if absent); ``architecture``: ``general.architecture``;
    ``context_length``: ``<architecture>.context_length`` (``None`` if absent);
    ``chat_template``: ``tokenizer.chat_template`` (``None``: the file has none).
    """

    version: int
    name: str | None
    architecture: str | None
    context_length: int | None
    chat_template: str | None


def _read(f: BinaryIO, n: int) -> bytes:
    data = f.read(n)
    if len(data) != n:
        raise GGUFError("the file ends inside its metadata (truncated)")
    return data


def _scalar(f: BinaryIO, vtype: int) -> object:
    fmt = _SCALARS[vtype]
    return struct.unpack(fmt, _read(f, struct.calcsize(fmt)))[0]


def _string(f: BinaryIO, keep: bool = True) -> str | None:
    (n,) = struct.unpack("<Q", _read(f, 8))
    if n > MAX_STRING:
        raise GGUFError(f"a metadata string of {n} bytes exceeds the {MAX_STRING}-byte limit")
    if not keep:
        f.seek(n, os.SEEK_CUR)
        return None
    try:
        return _read(f, n).decode("utf-8")
    except UnicodeDecodeError:
        raise GGUFError("a metadata string is not UTF-8") from None


def _value(f: BinaryIO, vtype: int, keep: bool) -> object:
    if vtype in _SCALARS:
        return _scalar(f, vtype)
    if vtype == _STRING:
        return _string(f, keep)
    if vtype == _ARRAY:
        (etype,) = struct.unpack("<I", _read(f, 4))
        (count,) = struct.unpack("<Q", _read(f, 8))
        if count > MAX_ARRAY:
            raise GGUFError(f"a metadata array of {count} elements exceeds the {MAX_ARRAY}-element limit")
        if etype in _SCALARS:
            f.seek(count * struct.calcsize(_SCALARS[etype]), os.SEEK_CUR)
        elif etype == _STRING:
            for _ in range(count):
                _string(f, keep=False)
        else:
            raise GGUFError(f"unsupported array element type {etype}")
        return None
    raise GGUFError(f"unknown metadata value type {vtype}")


def read_info(path: str | Path) -> GGUFInfo:
    """Return the model metadata of the GGUF file at ``path`` (GGUFError if it is not one)."""
    with open(path, "rb") as f:
        if f.read(4) != MAGIC:
            raise GGUFError("not a GGUF file (it does not start with 'GGUF')")
        (version,) = struct.unpack("<I", _read(f, 4))
        if version not in VERSIONS:
            raise GGUFError(f"GGUF version {version} is not supported (only {', '.join(map(str, VERSIONS))})")
        _tensors, n_keys = struct.unpack("<QQ", _read(f, 16))
        if n_keys > MAX_KEYS:
            raise GGUFError(f"{n_keys} metadata keys exceed the {MAX_KEYS}-key limit")
        meta: dict[str, object] = {}
        for _ in range(n_keys):
            key = _string(f) or ""
            (vtype,) = struct.unpack("<I", _read(f, 4))
            keep = key in _WANTED or key.endswith(".context_length")
            value = _value(f, vtype, keep)
            if keep:
                meta[key] = value
    arch = meta.get("general.architecture")
    ctx = meta.get(f"{arch}.context_length") if isinstance(arch, str) else None
    template = meta.get("tokenizer.chat_template")
    return GGUFInfo(version=version, name=_str_or_none(meta.get("general.name")),
                    architecture=_str_or_none(arch), context_length=int(ctx) if isinstance(ctx, int) else None,
                    chat_template=template if isinstance(template, str) and template.strip() else None)


def _str_or_none(v: object) -> str | None:
    return v if isinstance(v, str) and v.strip() else None


@lru_cache(maxsize=16)
def _digest(path: str, size: int, mtime_ns: int) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def file_digest(path: str | Path) -> str:
    """Return the sha256 hex digest of the file at ``path`` (memoised per process while the file's
    size and modification time are unchanged)."""
    real = os.path.realpath(path)
    st = os.stat(real)
    return _digest(real, st.st_size, st.st_mtime_ns)


def model_slug(info: GGUFInfo, path: str | Path) -> str:
    """Return a label-safe name of the model: ``general.name`` (else the file stem), lower case,
    runs of other characters replaced by ``-``."""
    raw = info.name or Path(path).stem
    out, dash = [], False
    for ch in raw.lower():
        if ch.isascii() and (ch.isalnum() or ch in "._"):
            out.append(ch)
            dash = False
        elif not dash:
            out.append("-")
            dash = True
    return "".join(out).strip("-") or "model"
