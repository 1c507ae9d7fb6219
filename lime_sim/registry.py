"""Name → class registries for plug-ins (backends, robots, policies, strategies, tasks).

A plug-in is one class plus one ``@REGISTRY.register("name")`` line. A duplicate name raises;
an unknown name raises with a "did you mean" suggestion.

Plug-ins of other packages register where they live too: a package names the module(s) holding its
``@REGISTRY.register`` lines as entry points of the group ``lime_sim.plugins``::

    [project.entry-points."lime_sim.plugins"]
    my_policy = "my_package.policy"

The first lookup of a name no registry knows imports them (once per process), so
``--policies my_policy`` works without lime_sim importing anything by name.

lime_sim's own packages are layered (``[tool.importlinter]`` in ``pyproject.toml``): a lower package never
imports an upper one. Two ways let a lower package name a plug-in that lives above it:

* :meth:`Registry.register_lazy` names a plug-in by the module that registers it, imported on the first
  lookup of the name (the ``remote`` policy lives in ``lime_sim.serve``, above ``lime_sim.policy``);
* :func:`lookup` resolves a name in a registry of another package by kind, through :data:`LOOKUPS` (the
  scene checks a spawn's ``robot`` by name and footprint below ``lime_sim.embodiment``, which defines robots).
"""

from __future__ import annotations

import difflib
import importlib
from collections.abc import Callable, Iterator
from typing import Any, Generic, TypeVar

T = TypeVar("T")

#: the entry-point group of third-party plug-in modules (see the module docstring)
ENTRY_POINT_GROUP = "lime_sim.plugins"
_plugins_loaded = False
_plugin_errors: list[str] = []


def load_plugins() -> list[str]:
    """Import every module named in the ``lime_sim.plugins`` entry-point group (once per process); returns the
    ``name: error`` lines of those that failed to import (they are reported with an unknown-name error)."""
    global _plugins_loaded
    if _plugins_loaded:
        return list(_plugin_errors)
    _plugins_loaded = True
    from importlib.metadata import entry_points

    for ep in entry_points(group=ENTRY_POINT_GROUP):
        try:
            ep.load()
        except Exception as e:  # a broken third-party plug-in must not break lime_sim; it is named on lookup
            _plugin_errors.append(f"{ep.name} ({ep.value}): {type(e).__name__}: {e}")
    return list(_plugin_errors)


#: ``kind: "module:function"``: the lookups a lower package makes by kind (:func:`lookup`); the function takes a name
#: and returns the plug-in, raising :class:`RegistryError` (with a "did you mean") for an unknown one.
LOOKUPS: dict[str, str] = {
    "robot": "lime_sim.embodiment.base:robot_class",  # the registered robot class
    "robot body": "lime_sim.embodiment.base:body_of",  # its BodySpec (footprint, reach, capabilities)
}


def lookup(kind: str, name: str) -> Any:
    """The plug-in ``name`` of ``kind`` (one of :data:`LOOKUPS`), its module imported on first use."""
    if kind not in LOOKUPS:
        raise RegistryError(f"no lookup for {kind!r} (known: {', '.join(sorted(LOOKUPS))})")
    module, _, function = LOOKUPS[kind].partition(":")
    return getattr(importlib.import_module(module), function)(name)


def did_you_mean(name: str, known, n: int = 3, cutoff: float = 0.5) -> str:
    """``"; did you mean 'a', 'b'?"`` for the known names closest to ``name`` (empty when none is close): the one
    suggestion helper of every unknown-name error."""
    close = difflib.get_close_matches(str(name), [str(k) for k in known], n=n, cutoff=cutoff)
    return f"; did you mean {', '.join(repr(c) for c in close)}?" if close else ""


class RegistryError(KeyError):
    """Unknown or duplicate registry name."""

    def __str__(self) -> str:  # KeyError quotes its message; show it plainly
        return str(self.args[0]) if self.args else ""


class Registry(Generic[T]):
    """A named collection of plug-in factories of one kind."""

    def __init__(self, kind: str) -> None:
        self.kind = kind
        self._items: dict[str, T] = {}
        self._lazy: dict[str, str] = {}  # name -> module that registers it on import

    def register(self, name: str) -> Callable[[T], T]:
        """Decorator registering ``obj`` under ``name``; a duplicate name raises."""

        def deco(obj: T) -> T:
            if name in self._items and self._items[name] is not obj:
                raise RegistryError(f"{self.kind} {name!r} is already registered (by {self._items[name]!r})")
            self._items[name] = obj
            return obj

        return deco

    def register_lazy(self, name: str, module: str) -> None:
        """Name ``name`` as registered by ``module`` (a dotted path), imported on the first :meth:`get` of
        ``name``: it is listed by :meth:`names` before that. Naming it again with the same module is a no-op; a
        name already registered (or named lazily) elsewhere raises."""
        if self._lazy.get(name) == module or (name in self._items and name not in self._lazy
                                              and getattr(self._items[name], "__module__", None) == module):
            return
        if name in self._items or name in self._lazy:
            raise RegistryError(f"{self.kind} {name!r} is already registered "
                                f"(by {self._items.get(name, self._lazy.get(name))!r})")
        self._lazy[name] = module

    def get(self, name: str) -> T:
        """The plug-in registered as ``name``; unknown names raise with suggestions."""
        if name not in self._items and name in self._lazy:
            importlib.import_module(self._lazy[name])  # registers ``name``
            if name not in self._items:
                raise RegistryError(f"{self.kind} {name!r}: module {self._lazy[name]} did not register it")
        if name not in self._items:
            errors = load_plugins()  # third-party plug-ins register on import
        if name not in self._items:
            hint = did_you_mean(name, self.names())
            broken = f"; plug-ins that failed to import: {'; '.join(errors)}" if errors else ""
            raise RegistryError(
                f"unknown {self.kind} {name!r}{hint} (known: {', '.join(self.names()) or 'none'}){broken}"
            )
        return self._items[name]

    def names(self) -> list[str]:
        return sorted(set(self._items) | set(self._lazy))

    def __contains__(self, name: object) -> bool:
        return name in self._items or name in self._lazy

    def __iter__(self) -> Iterator[str]:
        return iter(self.names())

    def __len__(self) -> int:
        return len(self.names())
