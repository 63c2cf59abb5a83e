"""One registry per extension point (methods, LLM backends, belief predictors).

A registry maps a name to a factory. Built-in entries are registered in code (as
``"module:attr"`` strings, so heavy backends are imported only when used); a registry with an
``entry_point_group`` also offers the plug-ins installed packages declare in that group
(``epog.methods``, ``epog.llm_backends``, ``epog.predictors``; see :mod:`epog_cli.plugins`).

Rules: registering a name twice is an error; a plug-in may not take a built-in name, nor two
plug-ins one name (both refused with a :class:`~epog_cli.errors.UserError` naming the
packages); asking for an unknown name raises UserError with a "did you mean" suggestion.
Installed packages are scanned on the first question that needs them (reading their metadata,
importing nothing); a plug-in is imported and checked only when its name is asked for.
"""

from __future__ import annotations

import difflib
import importlib
from typing import TYPE_CHECKING, Any, Callable, Generic, TypeVar

from epog_cli.errors import UserError

if TYPE_CHECKING:
    from epog_cli.plugins import PluginInfo

T = TypeVar("T")


class Registry(Generic[T]):
    """A named set of factories of one kind (``kind`` is used in messages, e.g. ``"method"``;
    ``override_key`` is how a user selects one, e.g. ``"method"`` for ``method=NAME``)."""

    def __init__(self, kind: str, override_key: str, entry_point_group: str | None = None) -> None:
        self.kind = kind
        self.override_key = override_key
        self.entry_point_group = entry_point_group
        self._entries: dict[str, T | str] = {}
        self._plugins: dict[str, PluginInfo] | None = None  # discovered lazily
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
        if key in declared and name not in self.plugins():
            return declared[key]
        return getattr(self.get(name), key, default)

    # ---- plug-ins ---------------------------------------------------------------------------
    def plugins(self) -> dict[str, "PluginInfo"]:
        """Return the installed plug-ins of this registry's entry-point group, by name (none
        without a group). UserError when a plug-in takes a built-in name or two take one name."""
        if self._plugins is None:
            if self.entry_point_group is None:
                self._plugins = {}
            else:
                from epog_cli.plugins import discover

                self._plugins = discover(self.entry_point_group, self.kind, self.override_key,
                                         builtins=frozenset(self._entries))
        return self._plugins

    def plugin(self, name: str) -> "PluginInfo | None":
        """Return the plug-in registered as ``name`` (``None`` for a built-in or unknown name)."""
        return self.plugins().get(name)

    def builtin_names(self) -> list[str]:
        """Return the built-in names, sorted."""
        return sorted(self._entries)

    def reset_plugins(self) -> None:
        """Forget discovered and loaded plug-ins (the next question scans the packages again)."""
        self._plugins = None
        self._loaded.clear()

    # ---- lookup -----------------------------------------------------------------------------
    def names(self) -> list[str]:
        """Return the built-in and plug-in names, sorted."""
        return sorted({*self._entries, *self.plugins()})

    def __contains__(self, name: object) -> bool:
        return name in self._entries or (isinstance(name, str) and name in self.plugins())

    def get(self, name: str) -> T:
        """Return the factory registered as ``name`` (importing it if registered lazily; a
        plug-in is imported and checked against its interface and API version).

        Raises UserError naming the unknown name, the closest match and the valid names, or the
        plug-in package that failed to import or does not fit.
        """
        plugins = self.plugins()  # a name collision is refused whatever name is asked for
        if name in self._loaded:
            return self._loaded[name]
        if name in plugins:
            from epog_cli.plugins import load

            obj: Any = load(plugins[name])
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
