"""The response cache, owned by the project (litellm's own disk cache is not used).

Key: sha256 of the canonical JSON of (provider, model, api_base, messages, temperature,
max_tokens, response schema, prompt version). Value: the response text and its usage. Stored in
SQLite in WAL mode, so several processes of a sweep can read and write one file. Each answer is
marked ``parsed`` or not (the client's caller says): the first parsed answer stored for a key
wins and is never replaced, which keeps a shared cache stable; an unparsed one is kept for
diagnosis until a later answer replaces it. Caches written before the mark existed count their
answers as parsed. Secrets never enter the key or the value (the API key is not a keyed field);
lone surrogates are replaced so any answer can be stored.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import re
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Sequence

from epog_cli.errors import UserError

if TYPE_CHECKING:  # sqlite3 itself (~2 MiB of a process) is imported by the first connection
    import sqlite3

SCHEMA_VERSION = 1


@dataclass(frozen=True)
class CacheKeyFields:
    """Everything a cached answer depends on (and nothing else)."""

    provider: str
    model: str
    api_base: str | None
    messages: tuple[tuple[str, str], ...]
    temperature: float
    max_tokens: int
    schema: dict | None
    prompt_version: str


@dataclass(frozen=True)
class CachedAnswer:
    """A stored response: text, token counts, cost of producing it, the finish reason and
    whether it parsed."""

    text: str
    tokens_in: int
    tokens_out: int
    cost_usd: float
    finish_reason: str | None = None
    parsed: bool = True


def messages_tuple(messages: Sequence[dict[str, Any]]) -> tuple[tuple[str, str], ...]:
    """Return chat messages as ``((role, content), ...)`` (the keyed form)."""
    return tuple((str(m["role"]), str(m["content"])) for m in messages)


def cache_key(fields: CacheKeyFields) -> str:
    """Return the hex sha256 of the canonical JSON of ``fields``."""
    temperature = float(fields.temperature)
    if not math.isfinite(temperature):
        raise ValueError("temperature must be finite")
    doc = {
        "v": SCHEMA_VERSION,
        "provider": fields.provider,
        "model": fields.model,
        "api_base": fields.api_base or None,
        "messages": [list(m) for m in fields.messages],
        "temperature": temperature,
        "max_tokens": int(fields.max_tokens),
        "schema": fields.schema,
        "prompt_version": fields.prompt_version,
    }
    text = json.dumps(doc, sort_keys=True, separators=(",", ":"), ensure_ascii=False)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


_DDL = """
CREATE TABLE IF NOT EXISTS responses (
    key TEXT PRIMARY KEY,
    text TEXT NOT NULL,
    tokens_in INTEGER NOT NULL,
    tokens_out INTEGER NOT NULL,
    cost_usd REAL NOT NULL,
    finish_reason TEXT,
    provider TEXT NOT NULL,
    model TEXT NOT NULL,
    purpose TEXT NOT NULL,
    prompt_version TEXT NOT NULL,
    created_unix REAL NOT NULL,
    parsed INTEGER NOT NULL DEFAULT 1
)
"""

_UPSERT = """
INSERT INTO responses VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)
ON CONFLICT(key) DO UPDATE SET text = excluded.text, tokens_in = excluded.tokens_in,
    tokens_out = excluded.tokens_out, cost_usd = excluded.cost_usd, finish_reason = excluded.finish_reason,
    purpose = excluded.purpose, created_unix = excluded.created_unix, parsed = excluded.parsed
WHERE responses.parsed = 0
"""


_SURROGATE = re.compile("[\ud800-\udfff]")


def clean_text(text: str) -> str:
    """Return ``text`` with lone surrogates (which no UTF-8 file or database can hold) replaced
    by U+FFFD."""
    return _SURROGATE.sub("\ufffd", text) if _SURROGATE.search(text) else text


def _set_up(conn: sqlite3.Connection, attempts: int = 50) -> None:
    """Switch ``conn`` to WAL and create the table, retrying while another process holds the lock
    (switching the journal mode can report "database is locked" without waiting)."""
    import sqlite3  # noqa: PLC0415 - see the module's imports

    for i in range(attempts):
        try:
            conn.execute("PRAGMA journal_mode=WAL")
            conn.execute("PRAGMA synchronous=NORMAL")
            conn.execute(_DDL)
            columns = {row[1] for row in conn.execute("PRAGMA table_info(responses)")}
            if "parsed" not in columns:  # a cache from before the parsed mark
                conn.execute("ALTER TABLE responses ADD COLUMN parsed INTEGER NOT NULL DEFAULT 1")
            return
        except sqlite3.OperationalError as err:
            if "locked" not in str(err) and "busy" not in str(err) or i == attempts - 1:
                raise
            time.sleep(0.05 * (i + 1))


class ResponseCache:
    """A SQLite-backed map from cache key to :class:`CachedAnswer`, safe across processes.

    Connections are opened per process (a forked child reconnects) and guarded by a lock within
    a process. The file is made by the first :meth:`put`, never by a read.
    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        self._lock = threading.Lock()
        self._conn: sqlite3.Connection | None = None
        self._pid = -1

    def _connection(self) -> sqlite3.Connection:
        if self._conn is None or self._pid != os.getpid():
            import sqlite3  # noqa: PLC0415 - an offline sweep opens no cache

            try:
                self.path.parent.mkdir(parents=True, exist_ok=True)
                conn = sqlite3.connect(str(self.path), timeout=30.0, isolation_level=None,
                                       check_same_thread=False)
                _set_up(conn)
            except sqlite3.DatabaseError as err:
                raise UserError(f"llm.cache={self.path}", f"cannot open the response cache: {err}",
                                "point llm.cache at a writable file, or delete a corrupt one") from None
            self._conn, self._pid = conn, os.getpid()
        return self._conn

    def _absent(self) -> bool:
        """Return whether no cache file exists yet (reading one must not make it: a call that
        fails, e.g. a rejected key, leaves nothing behind)."""
        return self._conn is None and not self.path.exists()

    def get(self, key: str, parsed_only: bool = False) -> CachedAnswer | None:
        """Return the stored answer for ``key`` (only a parsed one when ``parsed_only``), or ``None``."""
        if self._absent():
            return None
        with self._lock:
            row = self._connection().execute(
                "SELECT text, tokens_in, tokens_out, cost_usd, finish_reason, parsed FROM responses WHERE key = ?",
                (key,)).fetchone()
        if row is None or (parsed_only and not row[5]):
            return None
        return CachedAnswer(text=row[0], tokens_in=int(row[1]), tokens_out=int(row[2]),
                            cost_usd=float(row[3]), finish_reason=row[4], parsed=bool(row[5]))

    def put(self, key: str, answer: CachedAnswer, *, provider: str, model: str, purpose: str,
            prompt_version: str) -> bool:
        """Store ``answer`` under ``key`` unless a parsed answer is there; return whether it was stored."""
        with self._lock:
            cur = self._connection().execute(
                _UPSERT, (key, clean_text(answer.text), int(answer.tokens_in), int(answer.tokens_out),
                          float(answer.cost_usd), answer.finish_reason, provider, model, purpose, prompt_version,
                          time.time(), int(bool(answer.parsed))))
            return cur.rowcount == 1

    def __len__(self) -> int:
        if self._absent():
            return 0
        with self._lock:
            return int(self._connection().execute("SELECT COUNT(*) FROM responses").fetchone()[0])

    def close(self) -> None:
        """Close this process's connection (it reopens on next use)."""
        with self._lock:
            if self._conn is not None and self._pid == os.getpid():
                self._conn.close()
            self._conn, self._pid = None, -1
