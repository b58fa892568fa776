"""What to draw of a run, from its recording: the view data its world wrote
(:meth:`fleet.scenario.Setup.view`), or, for a recording made before that, the view of its
scenario compiled again."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from fleet.scenario.loader import from_dict

__all__ = ["view_of"]


def view_of(scenario: Mapping[str, Any] | None, view: Mapping[str, Any] | None = None
            ) -> dict[str, Any] | None:
    """``view`` if the recording has it, else the view of ``scenario`` (a resolved scenario
    as plain data); None if there is neither (or the scenario no longer loads)."""
    if view is not None:
        return dict(view)
    if not scenario:
        return None
    try:
        return from_dict(scenario).setup.view()
    except Exception:  # a scenario this version cannot read: draw without the view data
        return None
