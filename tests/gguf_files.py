"""Small, valid GGUF files for the tests (metadata only, no tensors): the layout of the GGUF
specification, written byte by byte."""

from __future__ import annotations

import struct
from pathlib import Path

_U32, _STR, _ARR, _U64 = 4, 8, 9, 10


def _s(text: str) -> bytes:
    raw = text.encode("utf-8")
    return struct.pack("<Q", len(raw)) + raw


def write_gguf(path: Path, *, name: str | None = "Tiny Instruct", arch: str = "llama", context: int = 2048,
               chat_template: str | None = "{% for m in messages %}{{ m['content'] }}{% endfor %}",
               vocab: int = 300, version: int = 3) -> Path:
    """Write a GGUF file with the given metadata (a string-array vocabulary before the template,
    as real files have) and return its path."""
    kv: list[bytes] = [_s("general.architecture") + struct.pack("<I", _STR) + _s(arch)]
    if name is not None:
        kv.append(_s("general.name") + struct.pack("<I", _STR) + _s(name))
    kv.append(_s(f"{arch}.context_length") + struct.pack("<I", _U32) + struct.pack("<I", context))
    tokens = b"".join(_s(f"tok{i}") for i in range(vocab))
    kv.append(_s("tokenizer.ggml.tokens") + struct.pack("<I", _ARR) + struct.pack("<IQ", _STR, vocab) + tokens)
    kv.append(_s("tokenizer.ggml.scores") + struct.pack("<I", _ARR) + struct.pack("<IQ", 6, vocab)
              + b"\0" * 4 * vocab)
    if chat_template is not None:
        kv.append(_s("tokenizer.chat_template") + struct.pack("<I", _STR) + _s(chat_template))
    kv.append(_s("general.file_type") + struct.pack("<I", _U64) + struct.pack("<Q", 7))
    path.write_bytes(b"GGUF" + struct.pack("<IQQ", version, 0, len(kv)) + b"".join(kv))
    return path
