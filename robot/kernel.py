"""The compiled robot kernel: the plant's RK4 step and the controller's law in C, one robot or
many per call, bit for bit the Python path's results.

The C (``robot/csrc/``) is generated from the same program as :mod:`robot._terms` (see
:mod:`robot.codegen_c`) and built with the package (``pip install -e .``, through cffi) into
``robot._kernel_c``. :class:`robot.plant.Plant` and :class:`robot.controller.RedundancyController`
use it by themselves when it is there; the batch entry points below serve callers that hold
many robots (a robot bank, a controller host).

Which path runs is chosen by the environment variable ``FLEET_KERNEL`` (read when a plant or
controller is made): ``c`` (the compiled kernel; an error if it is not built), ``python`` (the
generated Python, the reference), or unset / ``auto``: ``c`` when built, else ``python`` with a
one-line notice on stderr. Both give the same bits; ``python`` is there for comparison.

What stays in Python whatever the switch: a plant with a wall or a disturbance of a kind other
than :class:`~robot.plant.Wall`, :class:`~robot.plant.ConstantForce`,
:class:`~robot.plant.TimeSineForce`, :class:`~robot.plant.PositionSineForce` (the C knows no
other), a controller with point stabilisation on (``k5`` or ``k6`` nonzero: Python's
``math.hypot`` is CPython's own algorithm, not the C library's), and any call whose C result
raised a floating-point exception or is not finite (repeated in Python, which then raises or
returns exactly what it always did).
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Sequence
from functools import cache
from pathlib import Path

import numpy as np

from robot.kind import Field, Layout
from robot.model import N_Q, N_U, N_Z

__all__ = ["ENV", "mode", "available", "status", "PlantKernel", "ControllerKernel",
           "PlantBatch", "ControllerBatch", "PlantArrays", "ControllerArrays", "step_batch",
           "control_batch", "pack_reference",
           "REFERENCE", "OUTPUT", "REF_SIZE", "OUT_SIZE"]

ENV = "FLEET_KERNEL"
REFERENCE = Layout("reference", (
    Field("x_d", 2, "m", ("x_d", "y_d"), "desired end-effector position"),
    Field("xd_d", 2, "m/s", ("xd_d", "yd_d"), "desired end-effector velocity"),
    Field("xdd_d", 2, "m/s^2", ("xdd_d", "ydd_d"), "desired end-effector acceleration"),
    Field("F_d", 2, "N", ("Fx_d", "Fy_d"), "desired end-effector force"),
    Field("base_xy", 2, "m", ("base_x", "base_y"), "the base unicycle's position (axle midpoint)"),
    Field("base_phi", 1, "rad", ("base_phi",), "the base unicycle's heading"),
    Field("base_v", 1, "m/s", ("base_v",), "the base unicycle's speed"),
    Field("base_w", 1, "rad/s", ("base_w",), "the base unicycle's turn rate"),
), groups={"base": ("base_xy", "base_phi", "base_v", "base_w")})
"""The WMM's packed reference (:func:`pack_reference`; ``ref[]`` of ``csrc/fk_kernel.c``): a
:class:`robot.controller.Reference`, its base a :class:`robot.trajectory.Unicycle`."""
OUTPUT = Layout("control output", (
    Field("tau_m", 4, "N m", ("tau_R", "tau_L", "tau_1", "tau_2"), "motor torques"),
    Field("u", 2, "m/s^2", ("u_x", "u_y"), "task-space acceleration"),
    Field("v", 2, "rad/s^2", ("v_R", "v_L"), "null-space wheel accelerations"),
    Field("saturated", 1, "", ("saturated",), "nonzero if a torque was clipped"),
))
"""The compiled law's output row per robot (``out[]`` of ``csrc/fk_kernel.c``)."""
REF_SIZE = REFERENCE.size
OUT_SIZE = OUTPUT.size
_CSRC = Path(__file__).with_name("csrc")


@cache
def _load():
    """``(module, None)`` or ``(None, why the compiled kernel cannot be used)``."""
    try:
        from robot import _kernel_c  # type: ignore[attr-defined]  # built at install
    except ImportError as e:
        return None, f"not built ({e})"
    if (_CSRC / "fk_kernel.c").exists():  # a working tree: the build must match the sources
        from robot._kernel_build import source_hash

        built = _kernel_c.ffi.string(_kernel_c.lib.fk_source_hash()).decode()
        if built != source_hash(_CSRC):
            return None, "built from other sources than robot/csrc (reinstall: pip install -e .)"
    return _kernel_c, None


def available() -> bool:
    """Whether the compiled kernel is built (and current)."""
    return _load()[0] is not None


def status() -> str:
    """One line: which path runs and why."""
    m = mode()
    why = _load()[1]
    return f"robot kernel: {m}" + (f" ({why})" if m == "python" and why else "")


_noticed = False


def mode() -> str:
    """``"c"`` or ``"python"``: the path that plants and controllers made now will take."""
    global _noticed
    want = os.environ.get(ENV, "auto").strip().lower() or "auto"
    if want not in ("auto", "c", "python"):
        raise ValueError(f"{ENV}={want!r}: expected 'c', 'python' or 'auto'")
    if want == "python":
        return "python"
    mod, why = _load()
    if mod is not None:
        return "c"
    if want == "c":
        raise RuntimeError(f"{ENV}=c but the compiled robot kernel is unavailable: {why}")
    if not _noticed:
        _noticed = True
        print(f"fleet: compiled robot kernel unavailable, using the Python path: {why}",
              file=sys.stderr)
    return "python"


def _lib():
    mod = _load()[0]
    return mod.ffi, mod.lib


# ---------------------------------------------------------------- one robot
class PlantKernel:
    """One plant's C step, used by :meth:`Plant.step_lists`.

    ``params``: the plant's parameters in the order of ``robot.codegen.PARAMS``; ``walls``:
    per wall ``(px, py, nx, ny, stiffness, damping)`` (unit normal); ``disturbances``: per
    disturbance ``(kind, axis, has_stop, start, stop, a0, a1, frequency, phase)`` as the C's
    ``fk_dist`` (``robot/csrc/fk_kernel.cdef``)."""

    def __init__(self, params: Sequence[float], walls: Sequence[Sequence[float]] = (),
                 disturbances: Sequence[Sequence[float]] = ()) -> None:
        ffi, lib = _lib()
        self._walls = ffi.new("fk_wall[]", max(1, len(walls)))
        for i, w in enumerate(walls):
            self._walls[i] = [float(x) for x in w]
        self._dist = ffi.new("fk_dist[]", max(1, len(disturbances)))
        for i, d in enumerate(disturbances):
            self._dist[i] = [int(x) for x in d[:3]] + [float(x) for x in d[3:]]
        self.ptr = ffi.new("fk_plant *")
        lib.fk_plant_init(self.ptr, ffi.new("double[]", [float(x) for x in params]),
                          len(walls), self._walls, len(disturbances), self._dist)
        self._out = ffi.new("double[11]")
        self._values = memoryview(ffi.buffer(self._out)).cast("d").tolist
        self._step1 = lib.fk_step1

    def stepper(self, python):
        """:meth:`Plant.step_lists` on this kernel, as one function: ``python`` (the same
        signature) is called where the C reports the step."""
        ptr, step1, out, values = self.ptr, self._step1, self._out, self._values

        def step_lists(t0, q0, z0, tau_m, dt, F_ext=(0.0, 0.0)):
            if step1(ptr, t0, dt, *q0, *z0, *tau_m, F_ext[0], F_ext[1], out):
                return python(t0, q0, z0, tau_m, dt, F_ext)
            o = values()
            return o[:N_Q], o[N_Q:]

        step_lists.__doc__ = python.__doc__
        return step_lists

    def kicker(self, python):
        """:meth:`Plant.kick` on this kernel (``fk_kick_rate``, robot/csrc/fk_payload.c), as
        one function; ``python`` (the same signature) where the C reports the call."""
        ffi, lib = _lib()
        ptr, rate, out = self.ptr, lib.fk_kick_rate, ffi.new("double[4]")
        values = memoryview(ffi.buffer(out)).cast("d").tolist

        def kick(q, zd, F, dt):
            if rate(ptr, q[2], q[5], q[6], F[0], F[1], out):
                return python(q, zd, F, dt)
            d0, d1, d2, d3 = values()
            return [zd[0] + dt * d0, zd[1] + dt * d1, zd[2] + dt * d2, zd[3] + dt * d3]

        kick.__doc__ = python.__doc__
        return kick

    def ee_stater(self, python):
        """:meth:`Plant.ee_state` on this kernel (``fk_ee_state``), as one function;
        ``python`` where the C reports the call."""
        ffi, lib = _lib()
        ptr, state, out = self.ptr, lib.fk_ee_state, ffi.new("double[4]")
        values = memoryview(ffi.buffer(out)).cast("d").tolist

        def ee_state(q, zd):
            if state(ptr, q[0], q[1], q[2], q[5], q[6], zd[0], zd[1], zd[2], zd[3], out):
                return python(q, zd)
            x, y, vx, vy = values()
            return (x, y), (vx, vy)

        ee_state.__doc__ = python.__doc__
        return ee_state


class ControllerKernel:
    """One controller's C law, used by :meth:`RedundancyController.compute`.

    ``params``: its model's parameters (order of ``robot.codegen.PARAMS``); ``gains``:
    ``kv, kp, kf, k2, xi, kpv, kpw`` (point stabilisation off); ``torque_limits``: 4 or None;
    ``output``: the class of the result, made as ``output(tau_m, u, v, saturated)``."""

    def __init__(self, params: Sequence[float], gains: Sequence[float],
                 torque_limits: Sequence[float] | None, output) -> None:
        ffi, lib = _lib()
        self.ptr = ffi.new("fk_ctrl *")
        lim = torque_limits
        lib.fk_ctrl_init(self.ptr, ffi.new("double[]", [float(x) for x in params]),
                         ffi.new("double[]", [float(x) for x in gains]), int(lim is not None),
                         ffi.new(f"double[{N_U}]", [float(x) for x in lim] if lim else [0.0] * N_U))
        self._out = ffi.new(f"double[{OUT_SIZE}]")
        self._values = memoryview(ffi.buffer(self._out)).cast("d").tolist
        self._control1 = lib.fk_control1
        self._output = output

    def computer(self, python):
        """:meth:`RedundancyController.compute` on this kernel, as one function: ``python``
        (the same signature) is called where the C reports the call."""
        ptr, control1, out, values, output = (self.ptr, self._control1, self._out,
                                               self._values, self._output)
        # a NamedTuple made from its tuple directly, without its Python-level __new__
        make = tuple.__new__

        def compute(t, q, zd, ref, F=(0.0, 0.0)):
            (a, b), (c, d), (e, f), (g, h), u = ref.x_d, ref.xd_d, ref.xdd_d, ref.F_d, ref.base
            if control1(ptr, t, *q, *zd, a, b, c, d, e, f, g, h, u.x, u.y, u.phi, u.v, u.w,
                        F[0], F[1], out):
                return python(t, q, zd, ref, F)
            o = values()
            return make(output, ((o[0], o[1], o[2], o[3]), (o[4], o[5]), (o[6], o[7], 0.0, 0.0),
                                 o[8] != 0.0))

        compute.__doc__ = python.__doc__
        return compute


def pack_reference(ref) -> tuple[float, ...]:
    """A :class:`robot.controller.Reference` as the kernel's 13 numbers: ``x_d, xd_d, xdd_d,
    F_d`` (2 each), then the base unicycle's ``x, y, phi, v, w``."""
    (a, b), (c, d), (e, f), (g, h), u = ref.x_d, ref.xd_d, ref.xdd_d, ref.F_d, ref.base
    return (a, b, c, d, e, f, g, h, u.x, u.y, u.phi, u.v, u.w)


# ---------------------------------------------------------------- many robots
def _rows(x, n: int, m: int) -> np.ndarray:
    if type(x) is np.ndarray and x.dtype == np.float64 and x.flags.c_contiguous \
            and x.shape == (n, m):
        return x
    a = np.ascontiguousarray(x, dtype=np.float64)
    if a.shape != (n, m):
        raise ValueError(f"expected an array of shape ({n}, {m}), got {a.shape}")
    return a


class PlantBatch:
    """Many plants (different parameters, walls, disturbances) stepped in one C call.

    Plants without a kernel (``FLEET_KERNEL=python``, an unsupported environment) and calls that
    the C reports are stepped by their own Python path, so the result is always robot for robot
    what ``Plant.step_lists`` gives."""

    def __init__(self, plants: Sequence) -> None:
        self.plants = list(plants)
        self._c = [i for i, p in enumerate(self.plants) if p._kernel is not None]
        self._py = [i for i, p in enumerate(self.plants) if p._kernel is None]
        if self._c:
            ffi, lib = _lib()
            self._ptrs = ffi.new("fk_plant *[]", [self.plants[i]._kernel.ptr for i in self._c])
            self._flags = ffi.new("int[]", len(self._c))
            self._ffi, self._lib = ffi, lib
        self._idx = np.array(self._c, dtype=np.intp)

    def step(self, t0: float, q, z, tau_m, dt: float, F=None, substeps: int = 1
             ) -> tuple[np.ndarray, np.ndarray]:
        """``substeps`` RK4 steps of ``dt`` (s) of every robot from ``q`` (n, 7), ``z`` (n, 4)
        at ``t0`` (the k-th at ``t0 + k dt``) with ``tau_m`` (n, 4, N m) and the end-effector
        force ``F`` (n, 2, N, world frame; zero if None) held; returns the new ``q``, ``z``."""
        n = len(self.plants)
        q, z, tau_m = _rows(q, n, N_Q), _rows(z, n, N_Z), _rows(tau_m, n, N_U)
        F = np.zeros((n, 2)) if F is None else _rows(F, n, 2)
        q_out, z_out = np.empty((n, N_Q)), np.empty((n, N_Z))
        python = self._py
        if self._c:
            idx = self._idx
            sel = len(idx) != n
            qc, zc, tc, Fc = ((a[idx] if sel else a) for a in (q, z, tau_m, F))
            qo, zo = (np.empty_like(qc), np.empty_like(zc)) if sel else (q_out, z_out)
            ffi = self._ffi
            if self._lib.fk_step_batch(len(idx), self._ptrs, t0, dt, substeps,
                                       ffi.from_buffer("double[]", qc),
                                       ffi.from_buffer("double[]", zc),
                                       ffi.from_buffer("double[]", tc),
                                       ffi.from_buffer("double[]", Fc),
                                       ffi.from_buffer("double[]", qo),
                                       ffi.from_buffer("double[]", zo), self._flags):
                python = python + [i for j, i in enumerate(self._c) if self._flags[j]]
            if sel:
                q_out[idx], z_out[idx] = qo, zo
        for i in python:
            plant, qi, zi = self.plants[i], q[i].tolist(), z[i].tolist()
            ti, Fi = tau_m[i].tolist(), (float(F[i, 0]), float(F[i, 1]))
            for k in range(substeps):
                qi, zi = plant._step_python(t0 if k == 0 else t0 + k * dt, qi, zi, ti, dt, Fi)
            q_out[i], z_out[i] = qi, zi
        return q_out, z_out


class ControllerBatch:
    """Many controllers (different models, gains, limits) computed in one C call; as
    :class:`PlantBatch`, those without a kernel and the calls the C reports run in Python."""

    def __init__(self, controllers: Sequence) -> None:
        self.controllers = list(controllers)
        self._c = [i for i, c in enumerate(self.controllers) if c._kernel is not None]
        self._py = [i for i, c in enumerate(self.controllers) if c._kernel is None]
        if self._c:
            ffi, lib = _lib()
            self._ptrs = ffi.new("fk_ctrl *[]",
                                 [self.controllers[i]._kernel.ptr for i in self._c])
            self._flags = ffi.new("int[]", len(self._c))
            self._ffi, self._lib = ffi, lib
        self._idx = np.array(self._c, dtype=np.intp)

    def compute(self, t: float, q, z, refs, F=None
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Every robot's law at time ``t`` (s) for ``q`` (n, 7), ``z`` (n, 4), references
        ``refs`` (n, 13, as :func:`pack_reference`) and measured forces ``F`` (n, 2, N, on the
        robot; zero if None): motor torques ``tau_m`` (n, 4), task accelerations ``u`` (n, 2),
        null-space accelerations ``v`` (n, 4) and ``saturated`` (n,) booleans."""
        n = len(self.controllers)
        q, z, refs = _rows(q, n, N_Q), _rows(z, n, N_Z), _rows(refs, n, REF_SIZE)
        F = np.zeros((n, 2)) if F is None else _rows(F, n, 2)
        out = np.zeros((n, OUT_SIZE))
        python = self._py
        if self._c:
            idx = self._idx
            sel = len(idx) != n
            qc, zc, rc, Fc = ((a[idx] if sel else a) for a in (q, z, refs, F))
            oc = np.empty((len(idx), OUT_SIZE)) if sel else out
            ffi = self._ffi
            if self._lib.fk_control_batch(len(idx), self._ptrs, t,
                                          ffi.from_buffer("double[]", qc),
                                          ffi.from_buffer("double[]", zc),
                                          ffi.from_buffer("double[]", rc),
                                          ffi.from_buffer("double[]", Fc),
                                          ffi.from_buffer("double[]", oc), self._flags):
                python = python + [i for j, i in enumerate(self._c) if self._flags[j]]
            if sel:
                out[idx] = oc
        _python_rows(self.controllers, python, t, q, z, refs, F, out)
        v = np.zeros((n, N_Z))
        v[:, :2] = out[:, OUTPUT.v]
        return (out[:, OUTPUT.tau_m].copy(), out[:, OUTPUT.u].copy(), v,
                out[:, OUTPUT.offset("saturated")] != 0.0)


class PlantArrays:
    """A :class:`PlantBatch` bound to arrays of its own, stepped in place: the state ``q``
    (n, 7), ``z`` (n, 4), the motor torques ``tau`` (n, 4, N m) and the end-effector force
    ``F`` (n, 2, N, world frame) are preallocated, and the C's pointers to them made once, so
    a call costs one C call and no array set-up. Robot for robot the same bits as
    :meth:`PlantBatch.step` (the plants without a kernel and the calls the C reports are
    stepped by their Python path)."""

    def __init__(self, plants: Sequence) -> None:
        self.batch = b = PlantBatch(plants)
        n = len(b.plants)
        self.q, self.z = np.zeros((n, N_Q)), np.zeros((n, N_Z))
        self.tau, self.F = np.zeros((n, N_U)), np.zeros((n, 2))
        self._qo, self._zo = np.zeros((n, N_Q)), np.zeros((n, N_Z))
        self._call = None
        # the end-effector states' C call and its output's reader (robots all compiled)
        self._ee: tuple[Callable[[], int], Callable[[], list]] | None = None
        if b._c:
            ffi, lib = b._ffi, b._lib
            whole = len(b._c) == n
            # robots with a kernel are stepped from the whole arrays when they are all of
            # them; else from compact copies of their rows (a bank mixing both is rare)
            m = len(b._c)
            sub = None if whole else (np.zeros((m, N_Q)), np.zeros((m, N_Z)), np.zeros((m, N_U)),
                                      np.zeros((m, 2)), np.zeros((m, N_Q)), np.zeros((m, N_Z)))
            self._sub = sub
            arrays = (self.q, self.z, self.tau, self.F, self._qo, self._zo) if sub is None \
                else sub
            ptrs = [ffi.from_buffer("double[]", a) for a in arrays]
            self._ptrs = ptrs  # kept alive with the arrays
            step, plants_c, flags = lib.fk_step_batch, b._ptrs, b._flags

            def call(t0: float, dt: float, substeps: int) -> int:
                return step(m, plants_c, t0, dt, substeps, *ptrs, flags)

            self._call = call
            if whole:  # the end-effector states from the state arrays themselves
                out = self._ee_out = np.zeros((n, 6))
                out_ptr = ffi.from_buffer("double[]", out)
                ee_flags = self._ee_flags = ffi.new("int[]", m)
                ee, q_ptr, z_ptr = lib.fk_ee_batch, ptrs[0], ptrs[1]

                def ee_call() -> int:
                    return ee(m, plants_c, q_ptr, z_ptr, out_ptr, ee_flags)

                self._ee = (ee_call, out.tolist)

    def ee_rows(self) -> list[list[float]]:
        """Every robot's end-effector position and velocity and its axle midpoint at the state
        :attr:`q`, :attr:`z`: rows ``[x, y, vx, vy, axle_x, axle_y]`` (m, m/s, world frame),
        robot for robot the bits of :meth:`Plant.ee_state` and :meth:`Plant.axle_midpoint`
        (one C call when every robot has a kernel, each plant's own calls for the robots the C
        reports; each plant's own calls for all in a bank that mixes both)."""
        b = self.batch
        python: Sequence[int]
        rows: list[list[float]]
        if self._ee is not None:
            ee_call, values = self._ee
            python = [i for j, i in enumerate(b._c) if self._ee_flags[j]] if ee_call() else ()
            rows = values()
        else:
            python = range(len(b.plants))
            rows = [[0.0] * 6 for _ in b.plants]
        for i in python:
            plant, qi, zi = b.plants[i], self.q[i].tolist(), self.z[i].tolist()
            (x, y), (vx, vy) = plant.ee_state(qi, zi)
            ax, ay = plant.axle_midpoint(qi)
            rows[i] = [x, y, vx, vy, ax, ay]
        return rows

    def step(self, t0: float, dt: float, substeps: int = 1) -> None:
        """``substeps`` RK4 steps of ``dt`` (s) from ``t0`` (s) of every robot, from and into
        :attr:`q`, :attr:`z`, with :attr:`tau` and :attr:`F` held."""
        b = self.batch
        q, z, qo, zo = self.q, self.z, self._qo, self._zo
        python = b._py
        if self._call is not None:
            sub = self._sub
            if sub is not None:
                idx = b._idx
                sub[0][:], sub[1][:], sub[2][:], sub[3][:] = q[idx], z[idx], self.tau[idx], \
                    self.F[idx]
            if self._call(t0, dt, substeps):
                python = python + [i for j, i in enumerate(b._c) if b._flags[j]]
            if sub is not None:
                qo[b._idx], zo[b._idx] = sub[4], sub[5]
        for i in python:
            plant, qi, zi = b.plants[i], q[i].tolist(), z[i].tolist()
            ti, Fi = self.tau[i].tolist(), (float(self.F[i, 0]), float(self.F[i, 1]))
            for k in range(substeps):
                qi, zi = plant._step_python(t0 if k == 0 else t0 + k * dt, qi, zi, ti, dt, Fi)
            qo[i], zo[i] = qi, zi
        q[:] = qo
        z[:] = zo


class ControllerArrays:
    """A :class:`ControllerBatch` bound to arrays of its own: the readings ``q`` (n, 7),
    ``z`` (n, 4), ``F`` (n, 2, N, on the robot), the references ``ref`` (n, 13, as
    :func:`pack_reference`) in, and ``out`` (n, 9: ``tau_m`` (4, N m), ``u`` (2), ``v_R``,
    ``v_L``, saturated as 0 or 1) out; the C's pointers are made once. Robot for robot the
    same bits as :meth:`ControllerBatch.compute`."""

    def __init__(self, controllers: Sequence) -> None:
        self.batch = b = ControllerBatch(controllers)
        n = len(b.controllers)
        self.q, self.z = np.zeros((n, N_Q)), np.zeros((n, N_Z))
        self.ref, self.F = np.zeros((n, REF_SIZE)), np.zeros((n, 2))
        self.out = np.zeros((n, OUT_SIZE))
        self._call = None
        if b._c:
            ffi, lib = b._ffi, b._lib
            m = len(b._c)
            whole = m == n
            csub = None if whole else (np.zeros((m, N_Q)), np.zeros((m, N_Z)),
                                       np.zeros((m, REF_SIZE)), np.zeros((m, 2)),
                                       np.zeros((m, OUT_SIZE)))
            self._sub = csub
            arrays = (self.q, self.z, self.ref, self.F, self.out) if csub is None else csub
            ptrs = [ffi.from_buffer("double[]", a) for a in arrays]
            self._ptrs = ptrs
            control, ctrls, flags = lib.fk_control_batch, b._ptrs, b._flags

            def call(t: float) -> int:
                return control(m, ctrls, t, *ptrs, flags)

            self._call = call

    def compute(self, t: float) -> None:
        """Every robot's law at time ``t`` (s) from :attr:`q`, :attr:`z`, :attr:`ref`,
        :attr:`F` into :attr:`out` (a Python path that raises raises here, the rows of the
        other robots then undefined)."""
        b = self.batch
        q, z, ref, F, out = self.q, self.z, self.ref, self.F, self.out
        python = b._py
        if self._call is not None:
            sub = self._sub
            if sub is not None:
                idx = b._idx
                sub[0][:], sub[1][:], sub[2][:], sub[3][:] = q[idx], z[idx], ref[idx], F[idx]
            if self._call(t):
                python = python + [i for j, i in enumerate(b._c) if b._flags[j]]
            if sub is not None:
                out[b._idx] = sub[4]
        _python_rows(b.controllers, python, t, q, z, ref, F, out)


def _python_rows(controllers: Sequence, rows: Sequence[int], t: float, q: np.ndarray,
                 z: np.ndarray, refs: np.ndarray, F: np.ndarray, out: np.ndarray) -> None:
    """The laws of the robots ``rows`` on the Python path (where the C is not used or declined
    the call), written into ``out``'s rows as the C writes them: ``tau_m``, ``u``, ``v[:2]``,
    ``saturated``."""
    for i in rows:
        o = controllers[i]._compute_packed(t, q[i].tolist(), z[i].tolist(), refs[i].tolist(),
                                           (float(F[i, 0]), float(F[i, 1])))
        out[i, OUTPUT.tau_m] = o.tau_m
        out[i, OUTPUT.u] = o.u
        out[i, OUTPUT.v] = o.v[:2]
        out[i, OUTPUT.offset("saturated")] = float(o.saturated)


def step_batch(plants: Sequence, t0: float, q, z, tau_m, dt: float, F=None,
               substeps: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """:meth:`PlantBatch.step` of ``plants`` (make a :class:`PlantBatch` once to call it
    often)."""
    return PlantBatch(plants).step(t0, q, z, tau_m, dt, F, substeps)


def control_batch(controllers: Sequence, t: float, q, z, refs, F=None):
    """:meth:`ControllerBatch.compute` of ``controllers`` (make a :class:`ControllerBatch`
    once to call it often)."""
    return ControllerBatch(controllers).compute(t, q, z, refs, F)
