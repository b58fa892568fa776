"""Name registries that refuse duplicates and unknown names (with a suggestion).

A registry is open: the built-in kinds register when their modules are imported, a user's
plugin (:mod:`fleet.plugins`) registers its own later, and whatever reads a registry (the
scenario schema, its error messages) reads it when it needs it, never a copy frozen at import.
Each name remembers the source file that registered it, so a name registered twice names both
files."""

from __future__ import annotations

import difflib
import os
import sys
import traceback
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Generic, TypeVar

T = TypeVar("T")

__all__ = ["Registry", "UnknownNameError", "DuplicateNameError", "all_registries", "is_builtin",
           "user_frame"]

_ALL: list[Registry] = []  # registries are module globals: they live as long as the process


def all_registries() -> list[Registry]:
    """Every registry made so far, in the order they were made."""
    return list(_ALL)


class UnknownNameError(KeyError):
    """An unknown name was asked of a registry; the message lists the known names."""

    def __str__(self) -> str:  # KeyError quotes its argument; show the message as it is
        return str(self.args[0])


class DuplicateNameError(ValueError):
    """A name registered a second time: ``first`` and ``second`` are the source files (or
    modules) of the two registrations."""

    def __init__(self, message: str, what: str, name: str, first: str, second: str) -> None:
        super().__init__(message)
        self.what, self.name, self.first, self.second = what, name, first, second


# the project's own packages: what registers from there is built in
_OWN = tuple(str(Path(__file__).resolve().parents[1] / p) + "/"
             for p in ("robot", "payload", "fleet", "web"))


def is_builtin(origin: str) -> bool:
    """Whether a registration's ``origin`` (:meth:`Registry.origin`) is fleet's own code."""
    return origin.startswith(_OWN)


def user_frame(exc: BaseException, fallback: bool = True) -> traceback.FrameSummary | None:
    """The innermost frame of ``exc``'s traceback in code that is not fleet's own (a plugin's:
    where to look), else (``fallback``) its innermost frame; None if there is none."""
    frames = traceback.extract_tb(exc.__traceback__)
    mine = [f for f in frames if not is_builtin(os.path.abspath(f.filename))]
    if mine:
        return mine[-1]
    return frames[-1] if fallback and frames else None


def _origin(obj: object) -> str:
    """The source file of ``obj`` (its module's file), else its module's name."""
    module = getattr(obj, "__module__", None) or "?"
    mod = sys.modules.get(module)
    file = getattr(mod, "__file__", None)
    return str(Path(file)) if file else module


class Registry(Generic[T]):
    """A mapping from names to implementations of one concept (a trajectory kind, a strategy)."""

    def __init__(self, what: str) -> None:
        self.what = what
        self._items: dict[str, T] = {}
        self._origins: dict[str, str] = {}
        self._labels: dict[str, str] = {}
        _ALL.append(self)

    def register(self, name: str) -> Callable[[T], T]:
        """Decorator: register ``obj`` under ``name``; a name registered before raises
        :class:`DuplicateNameError` naming both source files."""

        def deco(obj: T) -> T:
            origin = _origin(obj)
            if name in self._items:
                first = self._origins[name]
                raise DuplicateNameError(
                    f"{self.what} {name!r} is already registered by {first}; {origin} registers "
                    "it again (rename one of them)",
                    self.what, name, first, origin)
            self._items[name] = obj
            self._origins[name] = origin
            if isinstance(obj, type):
                obj.kind = name  # type: ignore[attr-defined]  # what a scenario calls it
            return obj

        return deco

    def unregister(self, name: str) -> None:
        """Forget ``name`` (a plugin unloaded or replaced by a new version of its file)."""
        self._items.pop(name, None)
        self._origins.pop(name, None)
        self._labels.pop(name, None)

    def set_plugin(self, name: str, label: str) -> None:
        """Say that the plugin ``label`` (its file's name, its module) registered ``name``."""
        self._labels[name] = label

    def plugin(self, name: str) -> str | None:
        """The plugin that registered ``name`` (its label; for a kind registered outside the
        plugin loader, its source file's name), or None for a built-in kind."""
        if name in self._labels:
            return self._labels[name]
        origin = self._origins.get(name, "")
        if is_builtin(origin) or not origin.endswith(".py"):
            return None
        return Path(origin).name

    def origin(self, name: str) -> str:
        """The source file (or module) that registered ``name``."""
        if name not in self._items:
            raise UnknownNameError(self.unknown_message(name))
        return self._origins[name]

    def __getitem__(self, name: str) -> T:
        try:
            return self._items[name]
        except KeyError:
            raise UnknownNameError(self.unknown_message(name)) from None

    def unknown_message(self, name: str) -> str:
        known = sorted(self._items)
        close = difflib.get_close_matches(name, known, n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        return f"unknown {self.what} {name!r} (known: {', '.join(known)}){hint}"

    def __contains__(self, name: object) -> bool:
        return name in self._items

    def __iter__(self) -> Iterator[str]:
        return iter(sorted(self._items))

    def __len__(self) -> int:
        return len(self._items)

    def names(self) -> list[str]:
        return sorted(self._items)

    def items(self) -> list[tuple[str, T]]:
        """``(name, implementation)`` in registration order."""
        return list(self._items.items())

    def snapshot(self) -> tuple[dict[str, T], dict[str, str], dict[str, str]]:
        """The registrations as they are now, for :meth:`restore`."""
        return dict(self._items), dict(self._origins), dict(self._labels)

    def restore(self, snap: tuple[dict[str, T], dict[str, str], dict[str, str]]) -> None:
        """Back to the registrations of :meth:`snapshot` (a plugin that failed half-way)."""
        self._items, self._origins, self._labels = dict(snap[0]), dict(snap[1]), dict(snap[2])
