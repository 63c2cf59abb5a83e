"""One registry per extension point (methods, LLM backends, scene sources).

A registry maps a name to a factory. Registering a name twice is an error; asking for an unknown
name raises :class:`~epog_cli.errors.UserError` with a "did you mean" suggestion. Entries may be
given as ``"module:attr"`` strings so heavy backends are imported only when used.
"""

from __future__ import annotations

import difflib
import importlib
from typing import Callable, Generic, TypeVar

from epog_cli.errors import UserError

T = TypeVar("T")


class Registry(Generic[T]):
    """A named set of factories of one kind (``kind`` is used in messages, e.g. ``"method"``)."""

    def __init__(self, kind: str, override_key: str) -> None:
        self.kind = kind
        self.override_key = override_key
        self._entries: dict[str, T | str] = {}

    def register(self, name: str, target: T | str | None = None) -> Callable[[T], T] | None:
        """Register ``target`` under ``name``; used bare it returns a decorator.

        ``target`` may be a ``"package.module:attr"`` string resolved lazily by :meth:`get`.
        Returns the decorator when ``target`` is omitted, else ``None``.
        """
        if target is None:
            def deco(obj: T) -> T:
                self._add(name, obj)
                return obj
            return deco
        self._add(name, target)
        return None

    def _add(self, name: str, target: T | str) -> None:
        if name in self._entries:
            raise ValueError(f"{self.kind} {name!r} is already registered")
        self._entries[name] = target

    def names(self) -> list[str]:
        """Return the registered names, sorted."""
        return sorted(self._entries)

    def __contains__(self, name: object) -> bool:
        return name in self._entries

    def get(self, name: str) -> T:
        """Return the factory registered as ``name`` (importing it if registered lazily).

        Raises UserError naming the unknown name, the closest match and the valid names.
        """
        if name not in self._entries:
            close = difflib.get_close_matches(name, self._entries, n=1)
            hint = f"did you mean {close[0]!r}? " if close else ""
            raise UserError(
                f"{self.override_key}={name}",
                f"unknown {self.kind}",
                f"{hint}choose one of: {', '.join(self.names())}",
            )
        target = self._entries[name]
        if isinstance(target, str):
            module, _, attr = target.partition(":")
            target = getattr(importlib.import_module(module), attr)
            self._entries[name] = target
        return target  # type: ignore[return-value]


