"""Metrics of a recorded run, written to ``summary.json`` in the run folder.

:func:`compute_summary` reduces a :class:`fleet.recording.Recording` with numpy, without a loop
over ticks. SI units throughout (m, N, N m, s). A metric with no samples (a robot with no ticks,
no tick after the settle time) is ``None``, written as ``null``; so is a non-finite value (a run
that diverged), since JSON has no NaN.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from fleet.recording import Recording, RobotTrack

__all__ = ["compute_summary", "write_summary", "SUMMARY_FILE"]

SUMMARY_FILE = "summary.json"


def _float(x: Any) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


def _rms_max(norms: np.ndarray) -> tuple[float | None, float | None]:
    if norms.size == 0:
        return None, None
    return _float(np.sqrt(np.mean(norms**2))), _float(np.max(norms))


def _error_norms(track: RobotTrack, actual: str, desired: str
                 ) -> tuple[np.ndarray, np.ndarray] | None:
    """``|actual - desired|`` per tick, over the ticks that have a reference, and which ticks
    those are: a NaN reference means no controller command (faulted, or before the first),
    not a diverged run."""
    if actual not in track or desired not in track:
        return None
    want = track[desired]
    has = np.all(np.isfinite(want.reshape(len(want), -1)), axis=1)
    return _row_norms(track[actual][has] - want[has]), has


def _row_norms(a: np.ndarray) -> np.ndarray:
    """Euclidean norm of each row (tick) of an (n, ...) array; (n,)."""
    return np.sqrt(np.sum(a * a, axis=tuple(range(1, a.ndim))))


def _robot_summary(track: RobotTrack, settle_time: float) -> dict[str, Any]:
    out: dict[str, Any] = {"ticks": len(track)}
    settled = track.t >= settle_time
    for label, actual, desired in (("ee", "ee", "ee_des"), ("axle", "axle", "axle_des")):
        found = _error_norms(track, actual, desired)
        norms, ticks = found if found is not None else (np.empty(0), np.zeros(0, bool))
        rms, peak = _rms_max(norms)
        rms_s, peak_s = _rms_max(norms[settled[ticks]] if norms.size else norms)
        out[f"{label}_error_rms"] = rms
        out[f"{label}_error_max"] = peak
        out[f"{label}_error_rms_settled"] = rms_s
        out[f"{label}_error_max_settled"] = peak_s
    if "tau" in track and len(track):
        out["tau_max"] = [_float(v) for v in np.max(np.abs(track.tau), axis=0)]
    else:
        out["tau_max"] = None
    # the channel's losses (fleet.sim.channel), where the run had a channel
    for field, key in (("sensor_lost", "sensor_lost"), ("cmd_lost", "command_lost")):
        if field in track:
            out[key] = int(np.sum(track[field]))
    if "F_meas" in track and len(track):
        out["ee_force_max"] = _float(np.max(_row_norms(track.F_meas)))
    else:
        out["ee_force_max"] = None
    return out


def _wall_summary(rec: Recording) -> dict[str, dict[str, float | None]]:
    n_walls = len(rec.wall_names)
    pen = np.zeros(n_walls)
    force = np.zeros(n_walls)
    seen = False
    for track in rec.robots.values():
        if not len(track):
            continue
        if "wall_pen" in track and track.wall_pen.shape[1:] == (n_walls,):
            pen = np.maximum(pen, np.max(track.wall_pen, axis=0))
            seen = True
        if "wall_force" in track and track.wall_force.shape[1:] == (2 * n_walls,):
            per_wall = track.wall_force.reshape(len(track), n_walls, 2)
            force = np.maximum(force, np.max(np.sqrt(np.sum(per_wall**2, axis=2)), axis=0))
            seen = True
    return {
        name: {
            "max_penetration": _float(pen[i]) if seen else None,
            "peak_force": _float(force[i]) if seen else None,
        }
        for i, name in enumerate(rec.wall_names)
    }


def compute_summary(rec: Recording, settle_time: float) -> dict[str, Any]:
    """Metrics of a recorded run.

    Per robot (``robots: {name: {...}}``): the Euclidean norms of ``ee - ee_des`` and
    ``axle - axle_des`` (m) as ``*_error_rms`` and ``*_error_max`` over the whole run and
    ``*_settled`` over ``t >= settle_time`` (s), both over the ticks with a reference (it is
    NaN where no controller command was applied); ``tau_max``, per motor the largest ``|tau|``
    (N m, ``[tau_R, tau_L, tau_1, tau_2]``); ``ee_force_max``, the largest ``|F_meas|`` (N).
    Per wall (``walls: {name: {...}}``): ``max_penetration`` (m) and ``peak_force`` (N, the
    largest norm of the wall's force on an end-effector), over all robots. Top level:
    ``duration_s`` (the last simulated time), ``ticks`` (of the robot or track with the most),
    ``complete``, ``events`` (``[{t, kind}]``), ``faults`` (the ``fault`` events in full).
    With a payload (:mod:`payload.metrics`): ``payload`` tracking errors, ``internal_force_rms``
    and ``_max`` (N), ``collisions``, and per robot ``wrist_force_rms``/``_max``,
    ``load_share_mean``, ``force_error_rms``; each transport metric also ``_settled``, over
    ``t >= settle_time``, as ``fleet compare`` names them.
    """
    robots = {name: _robot_summary(track, settle_time) for name, track in rec.robots.items()}
    last_times = [float(track.t[-1]) for track in rec.robots.values() if len(track)]
    last_times += [float(track.t[-1]) for track in rec.tracks.values() if len(track)]
    last_times += [float(e["t"]) for e in rec.events if "t" in e]
    transport: dict[str, Any] = {}
    if "payload" in rec.tracks and len(rec.tracks["payload"]):
        from payload.metrics import transport_metrics, transport_summary

        transport = transport_summary(transport_metrics(rec), settle_time)
        for name, extra in transport.pop("robots").items():
            robots[name].update(extra)
        transport["collisions"] = [dict(e) for e in rec.events if e.get("kind") == "collision"]
    return {
        "duration_s": max(last_times, default=0.0),
        "ticks": max([len(track) for track in rec.robots.values()]
                     + [len(track) for track in rec.tracks.values()], default=0),
        "complete": bool(rec.complete),
        "settle_time_s": float(settle_time),
        "robots": robots,
        "walls": _wall_summary(rec),
        "events": [{"t": e.get("t"), "kind": e.get("kind")} for e in rec.events],
        "faults": [dict(e) for e in rec.events if e.get("kind") == "fault"],
        **transport,
    }


def _finite(obj: Any) -> Any:
    """``obj`` with numpy values made plain and non-finite floats made ``None``."""
    if isinstance(obj, Mapping):
        return {str(k): _finite(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_finite(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _finite(obj.tolist())
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def write_summary(
    out_dir: str | os.PathLike[str],
    summary: Mapping[str, Any],
    extra: Mapping[str, Any] | None = None,
) -> Path:
    """Write ``summary`` with the keys of ``extra`` merged in (e.g. ``wall_time_s``,
    ``real_time_factor``, ``mode``; they win over same-named keys) to ``out_dir/summary.json``.
    Returns the path."""
    merged = {**summary, **(extra or {})}
    path = Path(out_dir) / SUMMARY_FILE
    path.write_text(json.dumps(_finite(merged), indent=2, allow_nan=False) + "\n")
    return path
