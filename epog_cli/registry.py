"""One registry per extension point (methods, LLM backends, belief predictors).

A registry maps a name to a factory. Built-in entries are registered in code (as
``"module:attr"`` strings, so heavy backends are imported only when used). A registry may also be
given :class:`Extensions` — more names found elsewhere — by a layer above it: that is how
installed plug-ins are offered (:mod:`epog_cli.plugins` wires its entry-point discovery into the
three registries when it is imported, at the face). The registry itself knows nothing of plug-ins
and imports nothing of epog but its error type: it is a leaf (an import-linter contract).

Rules: registering a name twice is an error; the extensions decide what they refuse (a plug-in
taking a built-in name...); asking for an unknown name raises UserError with a "did you mean"
suggestion. Extensions are asked for their names on the first question that needs them, and an
extension is loaded only when its name is asked for.
"""

from __future__ import annotations

import difflib
import importlib
from typing import Any, Callable, Generic, Mapping, Protocol, TypeVar

from epog_cli.errors import UserError

T = TypeVar("T")


class Extensions(Protocol):
    """More entries for a registry, found by a layer above it (e.g. installed plug-ins)."""

    def find(self, registry: "Registry") -> Mapping[str, Any]:
        """Return {name: what :meth:`load` needs} (raise UserError for a refused one)."""
        ...

    def load(self, found: Any) -> Any:
        """Return the factory of one entry :meth:`find` returned (imported and checked)."""
        ...


class Registry(Generic[T]):
    """A named set of factories of one kind (``kind`` is used in messages, e.g. ``"method"``;
    ``override_key`` is how a user selects one, e.g. ``"method"`` for ``method=NAME``)."""

    def __init__(self, kind: str, override_key: str) -> None:
        self.kind = kind
        self.override_key = override_key
        self._entries: dict[str, T | str] = {}
        self._extensions: Extensions | None = None
        self._found: dict[str, Any] | None = None  # found lazily
        self._loaded: dict[str, T] = {}
        self._traits: dict[str, dict[str, Any]] = {}

    def register(self, name: str, target: T | str | None = None, **traits: Any) -> Callable[[T], T] | None:
        """Register built-in ``target`` under ``name``; used bare it returns a decorator.

        ``target`` may be a ``"package.module:attr"`` string resolved lazily by :meth:`get`;
        ``traits`` are attributes of the target declared here so that :meth:`trait` answers them
        without importing it (a test checks they equal the target's own).
        Returns the decorator when ``target`` is omitted, else ``None``.
        """
        if target is None:
            def deco(obj: T) -> T:
                self._add(name, obj, traits)
                return obj
            return deco
        self._add(name, target, traits)
        return None

    def _add(self, name: str, target: T | str, traits: dict[str, Any]) -> None:
        """Enter ``target`` (and its declared ``traits``) under ``name``; ValueError for a name
        taken already (its entry and traits stay as they were)."""
        if name in self._entries:
            raise ValueError(f"{self.kind} {name!r} is already registered")
        self._entries[name] = target
        if traits:
            self._traits[name] = dict(traits)

    def trait(self, name: str, key: str, default: Any = None) -> Any:
        """Return attribute ``key`` of the factory ``name`` (``default`` if it has none): the
        value declared at registration for a built-in, without importing it; else the loaded
        factory's own (UserError for an unknown name, as :meth:`get`)."""
        declared = self._traits.get(name, {})
        if key in declared and name not in self.extensions():
            return declared[key]
        return getattr(self.get(name), key, default)

    # ---- extensions -------------------------------------------------------------------------
    def extend_with(self, extensions: Extensions | None) -> None:
        """Offer the entries ``extensions`` finds beside the built-ins (``None``: none); what was
        found or loaded before is forgotten."""
        self._extensions = extensions
        self.reset_extensions()

    def extensions(self) -> dict[str, Any]:
        """Return the entries the extensions found, by name (asked once; none without extensions)."""
        if self._found is None:
            self._found = {} if self._extensions is None else dict(self._extensions.find(self))
        return self._found

    def extension(self, name: str) -> Any:
        """Return what the extensions found as ``name`` (``None`` for a built-in or unknown name)."""
        return self.extensions().get(name)

    def builtin_names(self) -> list[str]:
        """Return the built-in names, sorted."""
        return sorted(self._entries)

    def reset_extensions(self) -> None:
        """Forget found and loaded extensions (the next question asks the extensions again)."""
        self._found = None
        self._loaded.clear()

    # ---- lookup -----------------------------------------------------------------------------
    def names(self) -> list[str]:
        """Return the built-in and plug-in names, sorted."""
        return sorted({*self._entries, *self.extensions()})

    def __contains__(self, name: object) -> bool:
        return name in self._entries or (isinstance(name, str) and name in self.extensions())

    def get(self, name: str) -> T:
        """Return the factory registered as ``name`` (importing it if registered lazily; an
        extension is loaded by its :class:`Extensions`, which checks it).

        Raises UserError naming the unknown name, the closest match and the valid names, or the
        extensions' own UserError (a plug-in package that failed to import or does not fit).
        """
        found = self.extensions()  # a refused extension is refused whatever name is asked for
        if name in self._loaded:
            return self._loaded[name]
        if name in found:
            assert self._extensions is not None
            obj: Any = self._extensions.load(found[name])
        elif name in self._entries:
            obj = self._entries[name]
            if isinstance(obj, str):
                module, _, attr = obj.partition(":")
                obj = getattr(importlib.import_module(module), attr)
        else:
            close = difflib.get_close_matches(name, self.names(), n=1)
            hint = f"did you mean {close[0]!r}? " if close else ""
            raise UserError(
                f"{self.override_key}={name}",
                f"unknown {self.kind}",
                f"{hint}choose one of: {', '.join(self.names())}",
            )
        self._loaded[name] = obj
        return obj  # type: ignore[return-value]
