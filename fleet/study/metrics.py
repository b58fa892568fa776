"""The metrics a sweep collects: key paths into a run's ``summary.json``.

A metric is a dotted path to a number of the summary (``internal_force_rms``,
``payload.position_error_max``, ``robots.rear.tau_max.2``); ``robots.*.x`` is one column per
robot (``robots.rear.x``, ``robots.front.x``), and ``max(...)``, ``min(...)``, ``mean(...)``
or ``sum(...)`` of such a path is one column over the robots. A value the summary does not
have (a metric of a transport in a run without a payload, a non-finite value) is empty.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Mapping, Sequence
from typing import Any

__all__ = ["DEFAULT_METRICS", "DEFAULT_TRANSPORT_METRICS", "columns", "extract"]

DEFAULT_METRICS = ("max(robots.*.ee_error_rms)", "max(robots.*.axle_error_rms)")
DEFAULT_TRANSPORT_METRICS = ("internal_force_rms", "internal_force_max",
                             "payload.position_error_max", "payload.heading_error_max",
                             "max(robots.*.force_error_rms)")

_REDUCE = re.compile(r"^(max|min|mean|sum)\((.+)\)$")
_PATH = re.compile(r"^[A-Za-z0-9_*-]+(\.[A-Za-z0-9_*-]+)*$")
_REDUCERS: dict[str, Callable[[list[float]], float]] = {
    "max": max, "min": min, "sum": math.fsum, "mean": lambda v: math.fsum(v) / len(v)}


def _check(metric: str) -> tuple[str | None, str]:
    m = _REDUCE.match(metric.strip())
    reducer, path = (m.group(1), m.group(2).strip()) if m else (None, metric.strip())
    if not _PATH.match(path):
        raise ValueError(f"metric {metric!r}: expected a dotted key path of summary.json, e.g. "
                         "internal_force_rms or max(robots.*.force_error_rms)")
    if reducer is not None and "*" not in path:
        raise ValueError(f"metric {metric!r}: {reducer}(...) needs a * in its path")
    return reducer, path


def columns(metrics: Sequence[str], robots: Sequence[str]) -> list[str]:
    """The result columns of ``metrics`` for runs with these robot names (``*`` expanded
    where not reduced). ValueError for a malformed metric."""
    out: list[str] = []
    for metric in metrics:
        reducer, path = _check(metric)
        if reducer is None and "*" in path:
            out += [path.replace("*", name, 1) for name in robots]
        else:
            out.append(metric.strip())
    return list(dict.fromkeys(out))


def _get(summary: Any, parts: Sequence[str]) -> list[Any]:
    """Every value at ``parts`` (a ``*`` takes every key or item)."""
    if not parts:
        return [summary]
    head, rest = parts[0], parts[1:]
    if head == "*":
        items = summary.values() if isinstance(summary, Mapping) else (
            summary if isinstance(summary, list) else [])
        return [v for item in items for v in _get(item, rest)]
    if isinstance(summary, Mapping):
        return _get(summary[head], rest) if head in summary else []
    if isinstance(summary, list) and head.isdigit() and int(head) < len(summary):
        return _get(summary[int(head)], rest)
    return []


def _number(v: Any) -> float | None:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return None
    return float(v) if math.isfinite(v) else None


def extract(summary: Mapping[str, Any], column: str) -> float | None:
    """The value of result ``column`` (from :func:`columns`) in ``summary``; None where the
    summary has none."""
    reducer, path = _check(column)
    values = [_number(v) for v in _get(summary, path.split("."))]
    if reducer is None:
        return values[0] if len(values) == 1 else None
    if not values or any(v is None for v in values):
        return None
    return float(_REDUCERS[reducer]([v for v in values if v is not None]))
