"""Keeping API keys out of everything epog writes (pure: standard library only).

Keys are read from environment variables only. Before any text that came from a provider (an
exception message, an answer) is kept, :func:`scrub` replaces every secret-looking environment
value and every key-shaped token with ``[redacted]``.
"""

from __future__ import annotations

import os
import re
from typing import Iterable, Mapping

REDACTED = "[redacted]"
_SECRET_NAME_RE = re.compile(r"(KEY|TOKEN|SECRET|PASSWORD|PASSWD|CREDENTIAL|AUTH(?!OR))", re.IGNORECASE)
_KEY_SHAPES = (
    re.compile(r"(?i)\bsk-[A-Za-z0-9_\-]{6,}"),               # OpenAI / Anthropic style
    re.compile(r"(?i)\bbearer\s+[A-Za-z0-9_\-.=:/+]{6,}"),  # Authorization headers
    re.compile(r"(?i)(api[_-]?key['\"]?\s*[:=]\s*['\"]?)[^\s'\",}]{4,}"),
)
MIN_SECRET_LEN = 6


def secret_values(env: Mapping[str, str] | None = None, extra_names: Iterable[str] = ()) -> list[str]:
    """Return the values of secret-looking environment variables (and of ``extra_names``),
    longest first."""
    env = os.environ if env is None else env
    names = {n for n in env if _SECRET_NAME_RE.search(n)} | {n for n in extra_names if n}
    values = {env[n] for n in names if n in env and len(env[n]) >= MIN_SECRET_LEN}
    return sorted(values, key=len, reverse=True)


def scrub(text: str, extra_names: Iterable[str] = (), env: Mapping[str, str] | None = None) -> str:
    """Return ``text`` with secret environment values and key-shaped tokens redacted."""
    out = str(text)
    for value in secret_values(env, extra_names):
        out = out.replace(value, REDACTED)
    lower = out.lower()
    if "sk-" in lower:
        out = _KEY_SHAPES[0].sub(REDACTED, out)
    if "bearer" in lower:
        out = _KEY_SHAPES[1].sub("Bearer " + REDACTED, out)
    if "key" in lower:
        out = _KEY_SHAPES[2].sub(lambda m: m.group(1) + REDACTED, out)
    return out
