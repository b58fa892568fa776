"""How a runtime dataclass declares its own scenario schema: one definition per concept.

A trajectory kind, a disturbance, a strategy, a payload shape... is one frozen dataclass whose
fields carry their description, unit and bounds through :func:`param`. The scenario loader
(:mod:`fleet.scenario.models`) turns such a class into its strict schema, so the defaults, the
bounds and the words a user reads live in one place, beside the code that uses them.

Checks across fields stay in the dataclass's ``__post_init__``: raise :class:`SpecError` with
the key path of the offending field (relative to the object) so that the scenario error names
it; a plain ``ValueError`` is reported at the object itself.

Pure: no pydantic here (``robot/`` imports numpy and scipy only); the metadata is plain data.
"""

from __future__ import annotations

import dataclasses
from typing import Any

__all__ = ["SpecError", "param", "NO_SCHEMA"]

NO_SCHEMA = {"schema": False}
"""Field metadata of a dataclass field that is not a scenario key (derived, or runtime state)."""


class SpecError(ValueError):
    """An invalid value of one field (``path``: the key path below the object, e.g.
    ``("stop",)``), with the message a user reads."""

    def __init__(self, path: tuple[str | int, ...] | str, message: str) -> None:
        self.path = (path,) if isinstance(path, str) else tuple(path)
        self.message = message
        super().__init__(f"{'.'.join(map(str, self.path))}: {message}")


def param(default: Any = dataclasses.MISSING, *, doc: str, ge: float | None = None,
          gt: float | None = None, le: float | None = None, lt: float | None = None,
          min_length: int | None = None, pattern: str | None = None, required: bool = False,
          key: str | None = None, default_factory: Any = dataclasses.MISSING) -> Any:
    """A dataclass field that is also a scenario key: ``doc`` is its description (units in
    it, SI), ``ge``/``gt``/``le``/``lt`` its bounds, ``min_length`` for a variable-length
    tuple, ``pattern`` for a string. No default: the key is required. ``required``: the key
    is required in a scenario file although Python code may leave it out (a convenience
    default for tests and notebooks). ``key``: the scenario key when it is not the field's
    name (a field that would shadow a method of the same name)."""
    meta = {"doc": doc, "ge": ge, "gt": gt, "le": le, "lt": lt, "min_length": min_length,
            "pattern": pattern, "required": required, "key": key}
    meta = {k: v for k, v in meta.items() if v is not None and v is not False}
    if default_factory is not dataclasses.MISSING:
        return dataclasses.field(default_factory=default_factory, metadata=meta)
    return dataclasses.field(default=default, metadata=meta)
