"""Tables of a recorded run, for pandas, polars, MATLAB: one per robot and one for the payload.

A table has one row per recorded tick (or per sample at ``rate``: the first tick on or after
each multiple of ``1 / rate`` s, values as recorded, never interpolated) and one column per
component of a field, named ``field.component[unit]`` (SI units, world frame): ``t[s]``,
``q.x_c[m]`` ... ``q.theta_2[rad]``, ``tau.R[N m]``, ``F_pin.x[N]``, ``wall_force.<wall>_x[N]``,
``anchors.<robot>_y[m]``, ``msg_heard.<robot>[-]``, ``belief.mass[kg]``. CSV needs nothing
beyond the standard library; Parquet and :meth:`to_frame` (pandas) need the ``export`` extra
(``pip install 'fleet-wmm[export]'``). A Parquet file also carries each column's unit and the
run's scenario as metadata.
"""

from __future__ import annotations

import csv
import os
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from robot.comms import ESTIMATE_UNITS
from robot.kinds.wmm import WMMKind

__all__ = ["ExportError", "FORMATS", "columns", "export", "sample_rows", "to_frame", "unit_of"]

FORMATS = ("csv", "parquet")
# field -> (component names, one unit for all or one per component)
_LAYOUT: dict[str, tuple[Sequence[str], Any]] = {
    "q": (WMMKind.q_labels, WMMKind.q_units),  # the robot's kind's labels (the WMM's)
    "zd": (WMMKind.z_labels, WMMKind.z_units),
    "ee": (("x", "y"), "m"), "ee_des": (("x", "y"), "m"),
    "axle": (("x", "y"), "m"), "axle_des": (("x", "y"), "m"),
    "ee_vel": (("x", "y"), "m/s"), "ee_vel_des": (("x", "y"), "m/s"),
    "tau": (("R", "L", "1", "2"), "N m"),
    "F_meas": (("x", "y"), "N"), "F_dist": (("x", "y"), "N"), "F_des": (("x", "y"), "N"),
    "F_pin": (("x", "y"), "N"),
    "cmd_age": ((), "s"), "cmd_status": ((), "-"),
    "pose": (("x", "y", "theta"), ("m", "m", "rad")),
    "pose_des": (("x", "y", "theta"), ("m", "m", "rad")),
    "com": (("x", "y"), "m"),
    "vel": (("vx", "vy", "omega"), ("m/s", "m/s", "rad/s")),
    "pin_wrench": (("Fx", "Fy", "Mz"), ("N", "N", "N m")),
    "friction": (("Fx", "Fy", "Mz"), ("N", "N", "N m")),
    "contact": (("Fx", "Fy", "Mz"), ("N", "N", "N m")),
}


class ExportError(RuntimeError):
    """An export that cannot be made (e.g. a missing optional package)."""


def _need(module: str, what: str) -> Any:
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError:
        raise ExportError(f"{what} needs the {module.split('.')[0]!r} package: install the "
                          "export extra, pip install 'fleet-wmm[export]'") from None




def kind_layout(kind: Any) -> dict[str, tuple[Sequence[str], Any]]:
    """The components of a robot's ``q``, ``zd`` and ``tau`` from its kind
    (:class:`robot.kind.RobotKind`): its labels and units (a torque's label without its
    ``tau_``)."""
    return {"q": (kind.q_labels, kind.q_units), "zd": (kind.z_labels, kind.z_units),
            "tau": (tuple(u.removeprefix("tau_") for u in kind.u_labels), "N m")}


def _names(key: str, width: int, walls: Sequence[str], robots: Sequence[str],
           estimates: Sequence[str] = (), kind: Any = None) -> list[tuple[str, str]]:
    """``(component, unit)`` of each of the ``width`` columns of field ``key`` (``kind``: the
    robot's, None: the WMM's)."""
    if key in ("msg_sent", "msg_lost", "msg_heard") and len(robots) == width:
        return [(r, "-") for r in robots]
    if key == "belief" and len(estimates) == width:
        return [(e, ESTIMATE_UNITS.get(e, "-")) for e in estimates]
    if key in ("wall_force", "anchors"):
        owners = walls if key == "wall_force" else robots
        unit = "N" if key == "wall_force" else "m"
        if len(owners) * 2 != width:
            owners = [str(i) for i in range(width // 2)]
        return [(f"{o}_{c}", unit) for o in owners for c in "xy"]
    if key == "wall_pen":
        owners = walls if len(walls) == width else [str(i) for i in range(width)]
        return [(o, "m") for o in owners]
    comps, unit = (kind_layout(kind) if kind is not None and key in ("q", "zd", "tau")
                   else _LAYOUT).get(key, ((), "-"))
    if len(comps) != width:
        comps = tuple(str(i) for i in range(width)) if width != 1 else ()
    units = unit if isinstance(unit, tuple) and len(unit) == len(comps) else \
        [unit if isinstance(unit, str) else "-"] * max(len(comps), 1)
    if not comps:
        return [("", units[0])]
    return list(zip(comps, units))


def columns(track: Any, walls: Sequence[str] = (), robots: Sequence[str] = (),
            estimates: Sequence[str] = (), kind: Any = None) -> dict[str, np.ndarray]:
    """The columns of a :class:`fleet.recording.RobotTrack`: ``{"t[s]": t, "q.x_c[m]": ...}``,
    each (n,) float64, in field order; ``walls`` and ``robots`` name the per-wall and per-robot
    components (``wall_force``, ``wall_pen``, ``anchors``; the network's ``msg_sent``,
    ``msg_lost``, ``msg_heard``), ``estimates`` those of a robot's ``belief`` (its strategy's
    estimates: ``belief.mass[kg]``)."""
    n = len(track)
    out = {"t[s]": track.t}
    for key in track.keys():
        flat = track[key].reshape(n, -1)
        for j, (comp, unit) in enumerate(_names(key, flat.shape[1], walls, robots,
                                                estimates, kind)):
            out[f"{key}.{comp}[{unit}]" if comp else f"{key}[{unit}]"] = flat[:, j]
    return out


def robot_kinds(scenario: Any) -> dict[str, Any]:
    """Every robot's kind (:class:`robot.kind.RobotKind`) by name, from a recording's resolved
    scenario (a robot block without ``kind`` is a WMM; an unknown kind: None, its columns
    numbered)."""
    import robot.kinds  # noqa: F401 - registers the built-in kinds
    from robot.kind import KINDS

    out: dict[str, Any] = {}
    for r in (scenario or {}).get("robots", ()):
        if isinstance(r, dict) and "name" in r:
            k = r.get("kind", "wmm")
            out[r["name"]] = KINDS[k] if k in KINDS else None
    return out


def sample_rows(t: np.ndarray, rate: float | None) -> np.ndarray:
    """Indices of the rows kept at ``rate`` Hz: the first tick on or after each multiple of
    ``1 / rate`` s (every row when ``rate`` is None)."""
    if rate is None:
        return np.arange(len(t))
    if not rate > 0:
        raise ValueError(f"rate must be > 0 Hz, got {rate!r}")
    if not len(t):
        return np.arange(0)
    grid = np.arange(0.0, float(t[-1]) + 0.5 / rate, 1.0 / rate)
    idx = np.searchsorted(t, grid - 1e-9, side="left")
    return np.unique(idx[idx < len(t)])


def to_frame(cols: dict[str, np.ndarray]) -> Any:
    """A pandas DataFrame of ``cols`` (needs the ``export`` extra)."""
    pd = _need("pandas", "to_frame")
    return pd.DataFrame(cols)


def _write_csv(path: Path, cols: dict[str, np.ndarray]) -> None:
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(cols)
        # repr of a Python float round-trips: the file holds the recording's exact values
        for row in zip(*(c.tolist() for c in cols.values())):
            w.writerow([repr(v) for v in row])


def unit_of(column: str) -> str:
    """The unit of a column named ``field.component[unit]`` (``-``: dimensionless)."""
    return column.rsplit("[", 1)[1][:-1] if column.endswith("]") and "[" in column else "-"


def _write_csv_meta(path: Path, cols: dict[str, np.ndarray], meta: dict[str, str]) -> None:
    _write_csv(path, cols)


def _write_parquet(path: Path, cols: dict[str, np.ndarray], meta: dict[str, str]) -> None:
    """The table with its metadata: each column's ``unit`` (field metadata) and the file's
    ``meta`` (schema metadata: the run, the table, the scenario, the units as JSON)."""
    pa = _need("pyarrow", "Parquet export")
    pq = _need("pyarrow.parquet", "Parquet export")
    fields = [pa.field(k, pa.float64(), metadata={"unit": unit_of(k)}) for k in cols]
    schema = pa.schema(fields, metadata=meta)
    pq.write_table(pa.table([pa.array(v, pa.float64()) for v in cols.values()], schema=schema),
                   path)


def export(run_dir: str | os.PathLike[str], out_dir: str | os.PathLike[str],
           fmt: str = "csv", rate: float | None = None,
           progress: Callable[[int, int, Path], None] | None = None) -> list[Path]:
    """Write ``robot_<name>.<fmt>`` for every robot and ``payload.<fmt>`` (if any) of the run
    in ``run_dir`` into ``out_dir``; returns the files written. ``progress(k, n, path)`` is
    called after each of the ``n`` files. A Parquet file carries its metadata: each column's
    unit, and in the schema ``fleet.run`` (the run folder's name), ``fleet.table``,
    ``fleet.rate_hz``, ``fleet.units`` (JSON, by column) and ``fleet.scenario`` (the resolved
    scenario, YAML)."""
    import json

    import yaml

    from fleet.recording import load  # the package's: mcap_file itself imports this module

    if fmt not in FORMATS:
        raise ValueError(f"unknown format {fmt!r}; known: {', '.join(FORMATS)}")
    writer = _write_csv_meta if fmt == "csv" else _write_parquet
    if fmt == "parquet":
        _need("pyarrow.parquet", "Parquet export")
    rec = load(run_dir)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    estimates = (getattr(rec, "view", None) or {}).get("estimates") or {}
    kinds = robot_kinds(rec.scenario)
    streams = [(f"robot_{n}", tr, estimates.get(n, ()), kinds.get(n))
               for n, tr in rec.robots.items()]
    streams += [(name, tr, (), None) for name, tr in rec.tracks.items()]
    scenario = yaml.safe_dump(rec.scenario or {}, sort_keys=False)
    written = []
    for stem, tr, names, kind in streams:
        rows = sample_rows(tr.t, rate)
        cols = {k: v[rows] for k, v in columns(tr, rec.wall_names, rec.robot_names,
                                                names, kind).items()}
        path = out / f"{stem}.{fmt}"
        meta = {"fleet.run": Path(run_dir).resolve().name, "fleet.table": stem,
                "fleet.rate_hz": "every tick" if rate is None else repr(float(rate)),
                "fleet.units": json.dumps({k: unit_of(k) for k in cols}),
                "fleet.scenario": scenario}
        writer(path, cols, meta)
        written.append(path)
        if progress is not None:
            progress(len(written), len(streams), path)
    return written
