"""Name → class registries for plug-ins (backends, robots, policies, strategies, tasks).

A plug-in is one class plus one ``@REGISTRY.register("name")`` line. A duplicate name raises;
an unknown name raises with a "did you mean" suggestion.

Plug-ins of other packages register where they live too: a package names the module(s) holding its
``@REGISTRY.register`` lines as entry points of the group ``lime_sim.plugins``::

    [project.entry-points."lime_sim.plugins"]
    my_policy = "my_package.policy"

The first lookup of a name no registry knows imports them (once per process), so
``--policies my_policy`` works without lime_sim importing anything by name.
"""

from __future__ import annotations

import difflib
from collections.abc import Callable, Iterator
from typing import Generic, TypeVar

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

    def register(self, name: str) -> Callable[[T], T]:
        """Decorator registering ``obj`` under ``name``; a duplicate name raises."""

        def deco(obj: T) -> T:
            if name in self._items and self._items[name] is not obj:
                raise RegistryError(f"{self.kind} {name!r} is already registered (by {self._items[name]!r})")
            self._items[name] = obj
            return obj

        return deco

    def get(self, name: str) -> T:
        """The plug-in registered as ``name``; unknown names raise with suggestions."""
        if name not in self._items:
            errors = load_plugins()  # third-party plug-ins register on import
        if name not in self._items:
            hint = did_you_mean(name, self._items)
            broken = f"; plug-ins that failed to import: {'; '.join(errors)}" if errors else ""
            raise RegistryError(
                f"unknown {self.kind} {name!r}{hint} (known: {', '.join(sorted(self._items)) or 'none'}){broken}"
            )
        return self._items[name]

    def names(self) -> list[str]:
        return sorted(self._items)

    def __contains__(self, name: object) -> bool:
        return name in self._items

    def __iter__(self) -> Iterator[str]:
        return iter(self.names())

    def __len__(self) -> int:
        return len(self._items)
