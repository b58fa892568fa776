"""What a process that only listens to a run (the live view :mod:`web.live`, the Foxglove
bridge :mod:`fleet.runtime.foxglove_bridge`) reads from it: the world's telemetry and events,
decoded, and the robots of a telemetry sample in scenario order.

A message that does not decode is dropped: only the world publishes on these keys, and a
listener draws what it can rather than stop the run's picture for one bad sample.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping
from typing import Any, TypeVar

import numpy as np

from fleet.runtime.messages import Event, MessageError, Telemetry
from robot.kinds.wmm import WMMKind
from robot.model import N_X

__all__ = ["RUN_OVER", "robot_rows", "start_listening", "subscribe"]

_M = TypeVar("_M", Telemetry, Event)

RUN_OVER = ("finished", "interrupted", "stopped")  # the event kinds that end a run


def start_listening(scenario: str) -> Any:
    """In a listener process started beside a run: die with the process that started it,
    run below the world and the controllers (on a busy machine a listener skips samples
    rather than take CPU time from the run), and read the run's scenario from file
    ``scenario`` (``-``: the resolved scenario as YAML on standard input)."""
    import sys

    from fleet.runtime import proc
    from fleet.scenario import load, loads

    proc.adopt_parent()
    try:
        os.nice(10)
    except OSError:
        pass
    if scenario == "-":
        return loads(sys.stdin.read(), source="<stdin>")
    return load(scenario)


def subscribe(bus: Any, keys: Any, on_telemetry: Callable[[Telemetry], None],
              on_event: Callable[[Event], None]) -> list[Any]:
    """Subscribe to run ``keys``' telemetry and events on ``bus``: ``on_telemetry`` and
    ``on_event`` get each decoded message (on a bus thread); the subscriptions (undeclare
    them to stop)."""
    return [bus.subscribe_callback(keys.telemetry, _decoded(Telemetry, on_telemetry)),
            bus.subscribe_callback(keys.events, _decoded(Event, on_event))]


def _decoded(cls: type[_M], fn: Callable[[_M], None]) -> Callable[[str, bytes], None]:
    """A bus callback handing ``fn`` each payload decoded as a ``cls``, dropping the others."""

    def on(key: str, payload: bytes) -> None:
        try:
            msg = cls.decode(payload)
        except MessageError:
            return
        fn(msg)

    return on


def robot_rows(msg: Telemetry, index: Mapping[str, int]
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """The joint states ``q`` (n, the largest ``n_q``: each robot's own, NaN after it),
    end-effectors ``ee`` (n, 2; m, world frame) and whether each controller is faulted (n,) of
    telemetry ``msg``, robot ``index[name]`` in row
    ``index[name]`` (n = ``len(index)``); None unless every robot of ``index`` is in it (another
    scenario on the key, or a partial sample). A robot not in ``index`` is passed over."""
    n = len(index)
    width = max([WMMKind.n_q, *(len(r.q) for r in msg.robots)])
    q, ee = np.zeros((n, width)), np.zeros((n, N_X))
    seen, faulted = np.zeros(n, bool), np.zeros(n, bool)
    for r in msg.robots:
        i = index.get(r.name)
        if i is None:
            continue
        if len(r.q) < width:  # a robot of a kind with fewer coordinates: NaN after its own
            q[i, len(r.q):] = np.nan
        q[i, :len(r.q)], ee[i], seen[i] = r.q, r.ee, True
        if r.faulted:
            faulted[i] = True
    if not seen.all():
        return None
    return q, ee, faulted
