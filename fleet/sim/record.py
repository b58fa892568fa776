"""The record layout: which fields every robot's record of a tick has, and how they are built.

Per robot and control tick, in this order (m, m/s, N, N m, rad; world frame)::

    q (n_q), zd (n_z)        joint state (extended coordinates, independent velocities)
    ee, ee_vel               end-effector position and velocity
    ee_des, ee_vel_des       desired end-effector position and velocity
    axle, axle_des           axle midpoint and its desired position
    tau (4)                  motor torques applied over the period that starts at the tick
    F_meas, F_dist, F_des    measured wrist force, unmeasured force, desired force
    wall_force, wall_pen     per wall: force (Fx, Fy) and penetration (m)
    ... the coupling's fields (F_pin with a payload), then the loop's ``extra``

Any field given in the loop's ``extra`` for a robot is taken from there rather than computed.
The references (``ee_des``, ``ee_vel_des``, ``F_des``, ``axle_des``) come only from there: they
are what the robot's controller reported it tracked that tick (:class:`fleet.sim.loop.Answer`),
and NaN where no controller command is applied. The tracks (the payload's) are the coupling's
fields as they are.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from fleet.sim.loop import STATUS_OK, STATUS_SATURATED
from fleet.sim.sensors import TrueState
from robot.kernel import REFERENCE

__all__ = ["REFERENCE_FIELDS", "ROWS_FROM", "RecordLayout"]

REFERENCE_FIELDS = ("ee_des", "ee_vel_des", "F_des", "axle_des")
_NO_REFERENCE = (float("nan"), float("nan"))
# From this many robots write_batch hands the recorder one array of rows a tick. Filled from a
# template and the bank's and the law's arrays (about ten numpy calls), it costs no more than
# packing 3 robots' dicts (in process, 6 alternating runs at load 7: 78 against 81 us a tick)
# and half as much at 64 (bench/runtime.py --phases, the record: 73 against 151 us).
ROWS_FROM = 1
# where write_batch's reference fields are in robot.kernel.pack_reference's numbers
_REF_FIELDS = {"ee_des": REFERENCE.x_d, "ee_vel_des": REFERENCE.xd_d, "F_des": REFERENCE.F_d,
               "axle_des": REFERENCE.base_xy}
_REF_COLUMNS = {k: (s.start, s.stop) for k, s in _REF_FIELDS.items()}
# the pairs of fields next to each other in a row that one array fills at once (the desired
# end-effector position and velocity only where they are next to each other in the reference)
_MERGED = (("ee", "ee_vel"),) + ((("ee_des", "ee_vel_des"),)
                                 if _REF_COLUMNS["ee_des"][1] == _REF_COLUMNS["ee_vel_des"][0]
                                 else ())
_EE_DES_VEL = (_REF_COLUMNS["ee_des"][0], _REF_COLUMNS["ee_vel_des"][1])

Vec = tuple[float, float]
# where the bank's end-effector rows (robot.kernel.PlantArrays.ee_rows) have a field
_EE_COLUMNS = {"ee": (0, 2), "ee_vel": (2, 4), "axle": (4, 6)}
# the fields that are zero at every tick when nothing can act on an end-effector
_FORCE_FIELDS = frozenset({"F_meas", "F_dist", "wall_force", "wall_pen"})


class RecordLayout:
    """Writes the records of robots ``names`` (robot order)."""

    def __init__(self, names: Sequence[str]) -> None:
        self.names = list(names)
        # the row layout of write_batch's records, learnt from its first: (key, first column,
        # end) per nonempty field, and the row width with t
        self._plan: list[tuple[str, int, int]] = []
        self._width = 0
        # the plan's fills a tick and the row every tick starts as (write_batch's rows)
        self._fills: list[tuple[str, int, int]] = []
        self._template: np.ndarray | None = None
        self._no_forces = False

    def write(self, rec: Any, truth: TrueState, ee_states: tuple[list[Vec], list[Vec]],
              axles: Sequence[Vec], commands: Mapping[str, Sequence[float]],
              coupled: Sequence[Mapping[str, Any]], tracks: Mapping[str, Mapping[str, Any]],
              extra: Mapping[str, Mapping[str, Any]] | None = None) -> None:
        """One tick into ``rec``: every robot's record from ``truth``, its end-effector state
        ``ee_states`` (positions, velocities), its axle midpoint, its command (motor torques,
        N m), the coupling's fields ``coupled[i]`` and ``extra[name]``; then every track."""
        t = truth.t
        ees, vels = ee_states
        nan = _NO_REFERENCE
        for i, name in enumerate(self.names):
            q, zd, f = truth.q[i], truth.zd[i], truth.forces[i]
            ee, ee_vel = ees[i], vels[i]
            x = extra.get(name) if extra is not None else None
            # Python floats as they are: the recorder packs them with one precompiled struct
            # per field, several times cheaper than making numpy arrays of them first.
            fields = {
                "q": q,
                "zd": zd,
                "ee": ee,
                "ee_vel": ee_vel,
                "ee_des": nan,
                "ee_vel_des": nan,
                "axle": axles[i],
                "axle_des": nan,
                "tau": commands[name],
                "F_meas": f.measured,
                "F_dist": f.unmeasured,
                "F_des": nan,
                "wall_force": [c for w in f.walls for c in w],
                "wall_pen": f.penetration,
            }
            fields.update(coupled[i])
            if x is not None:
                fields.update(x)  # a field given here replaces the computed one, in its place
            rec.robot_tick(name, t, fields)
        for track, values in tracks.items():
            rec.track_tick(track, t, values)

    def write_batch(self, rec: Any, truth: TrueState,
                    ee_states: Callable[[], tuple[list[Vec], list[Vec]]],
                    axle_rows: Callable[[], Sequence[Vec]], taus: Sequence[Sequence[float]],
                    saturated: np.ndarray,
                    refs: np.ndarray, coupled: Sequence[Mapping[str, Any]],
                    tracks: Mapping[str, Mapping[str, Any]], q_array: Any = None,
                    zd_array: Any = None, ee_rows: Any = None, tau_array: Any = None,
                    no_forces: bool = False) -> None:
        """:meth:`write` of a tick where every robot applies the command its controller
        computed from this tick's reading: torques ``taus`` (n rows of 4, N m), ``saturated``
        (n,),
        the references ``refs`` (n, 13, as :func:`robot.kernel.pack_reference`: ``x_d``,
        ``xd_d``, ``xdd_d``, ``F_d``, base ``x, y, phi, v, w``). The same records as
        :meth:`write` with the loop's ``extra`` of such a tick (``cmd_age`` 0, ``cmd_status``
        OK or saturated, the references), field for field, in the same order.

        Once the recorder has every robot's channel (the first such tick goes as dicts, which
        fix its layout) and where it takes rows (:meth:`fleet.recording.Recorder.takes_rows`:
        the column layout), the tick goes as one array of every
        robot's rows instead: the same bits, without a dict and a pack per field and robot.
        ``q_array``, ``zd_array``: the bank's state as arrays (n, 7), (n, 4), when it has them;
        ``ee_rows`` its end-effector states and axle midpoints (n, 6:
        :meth:`robot.kernel.PlantArrays.ee_rows`), ``tau_array`` the torques (n, 4), and
        ``no_forces`` whether nothing can act on any end-effector (no payload, wall or
        disturbance: every force field is zero), so that the row is filled from arrays.
        """
        t = truth.t
        width = (rec.takes_rows(t) if self._plan and len(self.names) >= ROWS_FROM
                 and hasattr(rec, "takes_rows") else 0)
        if width == self._width and width:
            if no_forces != self._no_forces or self._template is None:
                self._fills = self._fill_plan(no_forces)
            assert self._template is not None
            rows = self._template.copy()
            rows[:, 0] = t
            ee = None if ee_rows is None else np.asarray(ee_rows, dtype=np.float64)
            ees: list[Vec] = []
            vels: list[Vec] = []
            axles: Sequence[Vec] = []
            if ee is None:  # else from ee
                ees, vels = ee_states()
                axles = axle_rows()
            for key, a, b in self._fills:
                if key == "ee+ee_vel" and ee is not None:
                    rows[:, a:b] = ee[:, 0:4]
                elif key == "ee+ee_vel":
                    rows[:, a:a + 2] = ees
                    rows[:, a + 2:b] = vels
                elif key in _EE_COLUMNS and ee is not None:
                    c0, c1 = _EE_COLUMNS[key]
                    rows[:, a:b] = ee[:, c0:c1]
                elif key == "ee_des+ee_vel_des":
                    rows[:, a:b] = refs[:, _EE_DES_VEL[0]:_EE_DES_VEL[1]]
                elif key == "tau" and tau_array is not None:
                    rows[:, a:b] = tau_array
                else:
                    rows[:, a:b] = self._column(key, truth, ees, vels, axles, taus, saturated,
                                                refs, coupled, q_array, zd_array)
            rec.robot_rows(t, rows)
            for track, values in tracks.items():
                rec.track_tick(track, t, values)
            return
        ees, vels = ee_states()
        axles = axle_rows()
        ok, sat = STATUS_OK, STATUS_SATURATED
        x_d, xd_d, F_d, base = (_REF_FIELDS[k].start for k in ("ee_des", "ee_vel_des", "F_des",
                                                                "axle_des"))
        for i, (name, q, zd, f, tau, s, r) in enumerate(zip(
                self.names, truth.q, truth.zd, truth.forces, taus,
                saturated.tolist(), refs.tolist())):
            fields = {
                "q": q,
                "zd": zd,
                "ee": ees[i],
                "ee_vel": vels[i],
                "ee_des": (r[x_d], r[x_d + 1]),
                "ee_vel_des": (r[xd_d], r[xd_d + 1]),
                "axle": axles[i],
                "axle_des": (r[base], r[base + 1]),
                "tau": tau,
                "F_meas": f.measured,
                "F_dist": f.unmeasured,
                "F_des": (r[F_d], r[F_d + 1]),
                "wall_force": [c for w in f.walls for c in w],
                "wall_pen": f.penetration,
            }
            fields.update(coupled[i])
            fields["cmd_age"] = 0.0
            fields["cmd_status"] = sat if s else ok
            rec.robot_tick(name, t, fields)
            if not self._plan:
                self._learn(fields)
        for track, values in tracks.items():
            rec.track_tick(track, t, values)

    def _learn(self, fields: Mapping[str, Any]) -> None:
        """The columns of a row (``t`` at 0, then each nonempty field), from a record as
        :meth:`write_batch` builds it: what :meth:`_column` fills in the same order."""
        plan, at = [], 1
        for key, value in fields.items():
            size = int(np.asarray(value, dtype=np.float64).size)
            if size:
                plan.append((key, at, at + size))
                at += size
        self._plan, self._width = plan, at
        self._template = None

    def _fill_plan(self, no_forces: bool) -> list[tuple[str, int, int]]:
        """What a row takes each tick (:meth:`write_batch`): the plan's fields, those next to
        each other from one array merged (``ee`` and ``ee_vel``; ``ee_des`` and ``ee_vel_des``),
        those that cannot change left to the template the row starts as (``cmd_age`` 0; with
        ``no_forces`` the force fields, zero)."""
        constant = {"cmd_age"} | (_FORCE_FIELDS if no_forces else set())
        self._template = np.zeros((len(self.names), self._width))
        self._no_forces = no_forces
        fills: list[tuple[str, int, int]] = []
        for key, a, b in self._plan:
            if key in constant:
                continue
            if fills and (fills[-1][0], key) in _MERGED and fills[-1][2] == a:
                fills[-1] = (f"{fills[-1][0]}+{key}", fills[-1][1], b)
            else:
                fills.append((key, a, b))
        return fills

    def _column(self, key: str, truth: TrueState, ees: list[Vec], vels: list[Vec],
                axles: Sequence[Vec], taus: Any, saturated: np.ndarray, refs: np.ndarray,
                coupled: Sequence[Mapping[str, Any]], q_array: Any, zd_array: Any) -> Any:
        """Field ``key`` of every robot's record (n rows), the values :meth:`write_batch`
        puts in its records."""
        if key == "q":
            return truth.q if q_array is None else q_array
        if key == "zd":
            return truth.zd if zd_array is None else zd_array
        if key in _REF_COLUMNS:
            a, b = _REF_COLUMNS[key]
            return refs[:, a:b]
        if key == "ee":
            return ees
        if key == "ee_vel":
            return vels
        if key == "axle":
            return axles
        if key == "tau":
            return taus
        if key == "F_meas":
            return [f.measured for f in truth.forces]
        if key == "F_dist":
            return [f.unmeasured for f in truth.forces]
        if key == "wall_force":
            return [[c for w in f.walls for c in w] for f in truth.forces]
        if key == "wall_pen":
            return [f.penetration for f in truth.forces]
        if key == "cmd_age":
            return 0.0
        if key == "cmd_status":
            return np.where(saturated, STATUS_SATURATED, STATUS_OK)[:, None]
        return [np.asarray(c[key], dtype=np.float64).reshape(-1) for c in coupled]
