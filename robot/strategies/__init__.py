"""The force-sharing strategies, one file each; importing this package imports every module in
it, which registers its kind in :data:`robot.sharing.STRATEGIES`. A new strategy is one new file
here: a registered dataclass of its parameters, subclassing :class:`robot.sharing.Strategy`."""

from __future__ import annotations

import importlib
import pkgutil

from robot.sharing import STRATEGIES, SharingContext, Strategy

__all__ = ["STRATEGIES", "make_strategy"]

for _mod in sorted(m.name for m in pkgutil.iter_modules(__path__)):
    importlib.import_module(f"{__name__}.{_mod}")


def make_strategy(kind: str, ctx: SharingContext, **params: object) -> Strategy:
    """A strategy of a registered kind with ``params``, bound to the robot of ``ctx``."""
    return STRATEGIES[kind](**params).bind(ctx)
