"""Bounds that the physics, the integrator and memory need, beyond each key's own range.

A scenario can be valid key by key and still ask for the impossible: a subnormal physics step
(a ratio of periods that overflows), a run of 10^15 ticks (arrays of petabytes), a control
period longer than the run (no tick at all), a payload 1e300 m wide (Chipmunk aborts the
process) or with an inertia of 1e-300 (the angular rate overflows). :func:`check_limits` refuses
those with the key path and the bound, before anything is built.

Every number of the scenario is also bounded in magnitude by :data:`MAX_MAGNITUDE`: squares of
larger values overflow float64, so nothing physical is lost and a typo (``1e300`` for ``1e3``)
is named instead of turning into NaN mid-run. Values that are large but finite (a gain of
1e9) are allowed: a run that diverges with them stops with a ``diverged`` event
(:mod:`fleet.sim.guard`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

from fleet.scenario.base import PathError

if TYPE_CHECKING:
    from fleet.scenario.schema import Scenario

__all__ = ["MAX_EXTENT", "MAX_MAGNITUDE", "MAX_TICKS", "MIN_DT", "MIN_INERTIA", "MIN_MASS",
           "check_limits", "find_huge"]

MIN_DT = 1e-6  # s: the smallest physics step (a million steps per simulated second)
MAX_TICKS = 10_000_000  # control ticks of one run (2.8 h at 1 kHz; the loop keeps 8 B a tick)
MAX_PHYSICS_STEPS = 100_000_000  # physics steps of one run
MAX_MAGNITUDE = 1e12  # of any number in the scenario (SI units)
MAX_EXTENT = 1e3  # m: the largest payload (Chipmunk's spatial hash and moments stay finite)
MIN_MASS = 1e-6  # kg: the lightest payload
MIN_INERTIA = 1e-9  # kg m^2: the smallest payload inertia


def check_limits(sc: Scenario) -> None:
    """Raise :class:`fleet.scenario.base.PathError` (key path, what and the bound) if ``sc``
    is beyond a bound of this module."""
    _check_magnitudes(sc.model_dump(mode="python"), ())
    t = sc.time
    if t.physics_dt < MIN_DT:
        raise PathError(("time", "physics_dt"),
                        f"must be >= {MIN_DT:g} s, got {t.physics_dt!r}")
    if t.control_period > sc.duration:
        raise PathError(("time", "control_period"),
                        f"must be <= duration ({sc.duration!r} s): the run would have no control "
                        f"tick; got {t.control_period!r}")
    ticks = sc.duration / t.control_period
    if ticks > MAX_TICKS:
        raise PathError(("duration",),
                        f"{sc.duration!r} s at a control period of {t.control_period!r} s is "
                        f"{ticks:.3g} ticks, more than the limit of {MAX_TICKS:g}; shorten the "
                        "run or lengthen time.control_period")
    steps = sc.duration / t.physics_dt
    if steps > MAX_PHYSICS_STEPS:
        raise PathError(("duration",),
                        f"{sc.duration!r} s at a physics step of {t.physics_dt!r} s is "
                        f"{steps:.3g} steps, more than the limit of {MAX_PHYSICS_STEPS:g}")
    if t.deadline > 86400.0:
        raise PathError(("time", "deadline"), f"must be <= 86400 s, got {t.deadline!r}")
    p = sc.payload
    if p is not None:
        _check_payload(p)
    names = [r.name for r in sc.robots]
    for i, f in enumerate(sc.faults.inject):
        if f.robot not in names:
            raise PathError(("faults", "inject", i, "robot"),
                            f"no robot {f.robot!r}; robots: {', '.join(names)}")
        if f.t >= sc.duration:
            raise PathError(("faults", "inject", i, "t"),
                            f"must be < duration ({sc.duration!r} s), got {f.t!r}")
        if f.motor is not None and f.kind != "motor_failure":
            raise PathError(("faults", "inject", i, "motor"), "only for kind motor_failure")
        if f.motor is not None:  # a motor of the robot's kind
            from robot.kind import KINDS

            kind = next(r.kind for r in sc.robots if r.name == f.robot)
            try:
                KINDS[kind].motor_index(f.motor)
            except (ValueError, KeyError) as e:
                raise PathError(("faults", "inject", i, "motor"),
                                f"robot {f.robot}: {e}") from None


def _check_payload(p: Any) -> None:
    extent = max(_numbers(p.shape.model_dump(mode="python")), default=0.0)
    if extent > MAX_EXTENT:
        raise PathError(("payload", "shape"),
                        f"has a size or coordinate of {extent:.3g} m, more than the limit of "
                        f"{MAX_EXTENT:g} m")
    if p.mass < MIN_MASS:
        raise PathError(("payload", "mass"), f"must be >= {MIN_MASS:g} kg, got {p.mass!r}")
    inertia = getattr(p, "inertia", None)
    if inertia is not None and inertia < MIN_INERTIA:
        raise PathError(("payload", "inertia"),
                        f"must be >= {MIN_INERTIA:g} kg m^2, got {inertia!r}")


def _numbers(value: Any) -> list[float]:
    """The magnitudes of every number in plain data."""
    if isinstance(value, bool):
        return []
    if isinstance(value, float | int):
        return [abs(float(value))]
    if isinstance(value, Mapping):
        return [x for v in value.values() for x in _numbers(v)]
    if isinstance(value, list | tuple):
        return [x for v in value for x in _numbers(v)]
    return []


def find_huge(data: Any, path: tuple[str | int, ...] = ()
              ) -> tuple[tuple[str | int, ...], Any] | None:
    """The first number in plain scenario data (``seed`` aside) that is not finite or beyond
    :data:`MAX_MAGNITUDE`, with its key path; None if there is none. Iterative: the data may be
    nested deeply."""
    stack: list[tuple[tuple[str | int, ...], Any]] = [(path, data)]
    while stack:
        p, value = stack.pop()
        if isinstance(value, bool):
            continue
        if isinstance(value, float | int):
            if p != ("seed",) and (abs(value) > MAX_MAGNITUDE or value != value):
                return p, value
        elif isinstance(value, Mapping):
            stack.extend((p + (k,), v) for k, v in reversed(list(value.items())))
        elif isinstance(value, list | tuple):
            stack.extend((p + (i,), v) for i, v in reversed(list(enumerate(value))))
    return None


def _check_magnitudes(value: Any, path: tuple[str | int, ...]) -> None:
    if isinstance(value, bool):
        return
    if isinstance(value, float | int):
        if path == ("seed",):
            return
        if not math.isfinite(value) or abs(value) > MAX_MAGNITUDE:
            raise PathError(path, f"must be at most {MAX_MAGNITUDE:g} in magnitude, got "
                            f"{value!r}")
        return
    if isinstance(value, Mapping):
        for k, v in value.items():
            _check_magnitudes(v, path + (k,))
    elif isinstance(value, list | tuple):
        for i, v in enumerate(value):
            _check_magnitudes(v, path + (i,))
    elif hasattr(value, "__dataclass_fields__"):
        for k in value.__dataclass_fields__:
            _check_magnitudes(getattr(value, k), path + (k,))
