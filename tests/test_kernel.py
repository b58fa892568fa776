"""The compiled robot kernel (robot/kernel.py, robot/csrc/) against the generated Python path it
replaces: the same bits for single calls, batches, closed loops and whole recorded runs."""

from __future__ import annotations

import math
import shutil
import struct
import sysconfig
from pathlib import Path

import numpy as np
import pytest
from sampling import random_params

import robot.trajectory as tr
from robot import kernel
from robot.controller import Gains, RedundancyController, Reference
from robot.ik import initial_q
from robot.model import WMMParams
from robot.plant import Disturbance, Plant, Wall, make_disturbance

ROOT = Path(__file__).resolve().parents[1]
needs_c = pytest.mark.skipif(not kernel.available(), reason="compiled kernel not built")


def bits(x) -> bytes:
    """The exact bits of a (nested) sequence of floats."""
    flat = np.asarray(x, dtype=float).ravel().tolist()
    return struct.pack(f"{len(flat)}d", *flat)


def pair(mode_env, make):
    """``make()`` under FLEET_KERNEL=python and =c."""
    out = []
    for mode in ("python", "c"):
        mode_env.setenv(kernel.ENV, mode)
        out.append(make())
    return out


def environment(rng):
    """Walls and disturbances of every kind the kernel knows, with random numbers."""
    walls = [Wall((rng.uniform(-1, 1), rng.uniform(-1, 1)), tuple(rng.normal(0, 1, 2)),
                  stiffness=rng.uniform(100, 2000), damping=rng.uniform(0, 20), name="w")]
    dist = [
        make_disturbance("constant", force=[rng.normal(), rng.normal()], start=0.001),
        make_disturbance("time_sine", amplitude=[rng.normal(), 2.0], frequency=3.0,
                         phase=0.3, start=0.0, stop=0.002),
        make_disturbance("position_sine", amplitude=[0.0, 10.0], wavenumber=4.0,
                         axis="y" if rng.uniform() < 0.5 else "x"),
    ]
    return walls, dist


def test_committed_c_header_is_the_translation_of_the_committed_terms():
    from robot.codegen_c import TARGET, generate_c

    assert TARGET.read_text() == generate_c((ROOT / "robot" / "_terms.py").read_text()), (
        "robot/csrc/fk_terms.h is stale: run python -m robot.codegen")


def test_the_kernel_is_built_where_there_is_a_c_compiler():
    cc = (sysconfig.get_config_var("CC") or "cc").split()[0]
    if shutil.which(cc) is None:
        pytest.skip(f"no C compiler ({cc}): the Python path is the one tested")
    assert kernel.available(), kernel._load()[1]


@needs_c
@pytest.mark.parametrize("seed", range(6))
def test_a_compiled_step_is_the_python_step_bit_for_bit(monkeypatch, seed):
    rng = np.random.default_rng(seed)
    p = random_params(rng)
    walls, dist = environment(rng) if seed % 2 else ((), ())
    py, c = pair(monkeypatch, lambda: Plant(p, walls, dist))
    assert py._kernel is None and c._kernel is not None
    for _ in range(50):
        q = rng.uniform(-3, 3, 7).tolist()
        zd = rng.normal(0, 2, 4).tolist()
        tau = rng.normal(0, 2, 4).tolist()
        F = tuple(rng.normal(0, 10, 2).tolist())
        t0 = float(rng.uniform(0, 0.003))
        a = py.step_lists(t0, q, zd, tau, 1e-3, F)
        b = c.step_lists(t0, q, zd, tau, 1e-3, F)
        assert bits(a[0]) == bits(b[0]) and bits(a[1]) == bits(b[1])
        assert type(b[0]) is list and type(b[1]) is list


@needs_c
@pytest.mark.parametrize("seed", range(6))
def test_a_compiled_control_law_is_the_python_law_bit_for_bit(monkeypatch, seed):
    rng = np.random.default_rng(seed)
    p = random_params(rng)
    gains = Gains(kv=rng.uniform(5, 40), kp=rng.uniform(10, 400), kf=rng.uniform(0, 10))
    limits = [1.0, 2.0, 0.5, 0.2] if seed % 2 else None
    py, c = pair(monkeypatch, lambda: RedundancyController(p, gains, limits))
    assert py._kernel is None and c._kernel is not None
    saturated = 0
    for _ in range(50):
        q = rng.uniform(-3, 3, 7)
        zd = rng.normal(0, 2, 4)
        # near-zero heading errors reach the sinc series of the tracking law
        base = tr.Unicycle(*rng.normal(0, 1, 2), q[2] + rng.choice([0.0, 1e-12, 2.5]),
                           rng.normal(), rng.normal())
        ref = Reference(tuple(rng.normal(0, 1, 2)), tuple(rng.normal(0, 1, 2)),
                        tuple(rng.normal(0, 1, 2)), tuple(rng.normal(0, 5, 2)), base)
        F = tuple(rng.normal(0, 10, 2).tolist())
        t = float(rng.uniform(0, 10))
        a = py.compute(t, q, zd, ref, F)  # numpy state, as a node may pass it
        b = c.compute(t, q.tolist(), zd.tolist(), ref, F)
        assert bits(a.tau_m + a.u + a.v) == bits(b.tau_m + b.u + b.v)
        assert a.saturated is b.saturated
        saturated += a.saturated
    assert not limits or saturated > 0


@needs_c
def test_closed_loop_of_2000_ticks_is_the_same_in_c_and_in_python(monkeypatch):
    """The paper's test 1 with a wall, all three disturbance kinds and torque limits: every
    command and state of 2 s, compared bit for bit."""
    p = WMMParams()
    walls = [Wall((0.0, 0.125), (0.0, -1.0), 1000.0, 5.0)]
    dist = [make_disturbance("position_sine", amplitude=[0.0, 10.0], wavenumber=4.0),
            make_disturbance("time_sine", amplitude=[1.0, 2.0], frequency=3.0, start=0.5,
                             stop=1.5),
            make_disturbance("constant", force=[1, -2], start=0.2)]
    ee, base = tr.Sine((0.0, 0.0), 1.0, 0.25, 1.0), tr.Line((0.0, 0.0), (1.0, 0.0))

    def run():
        plant = Plant(p, walls, dist)
        ctrl = RedundancyController(p, torque_limits=[5.0, 5.0, 3.0, 2.0])
        q, zd = initial_q(p, (0.0, 0.0), 0.0, (0.0, 0.0)).tolist(), [0.0] * 4
        log = []
        for k in range(2000):
            t = k * 1e-3
            x, v, a = ee.sample(t)
            out = ctrl.compute(t, q, zd, Reference(x, v, a, (0.0, 0.0), base.unicycle(t)))
            q, zd = plant.step_lists(t, q, zd, out.tau_m, 1e-3)
            log.append((*out.tau_m, *out.u, *out.v, float(out.saturated), *q, *zd))
        return log

    a, b = pair(monkeypatch, run)
    assert bits(a) == bits(b)
    assert any(row[10] for row in a)  # the limits clipped


@needs_c
def test_a_batch_step_is_n_single_steps_bit_for_bit(monkeypatch):
    monkeypatch.setenv(kernel.ENV, "c")
    rng = np.random.default_rng(11)
    plants = []
    for i in range(7):
        walls, dist = environment(rng) if i % 2 else ((), ())
        plants.append(Plant(random_params(rng), walls, dist))
    # one plant whose disturbance the C does not know: stepped in Python inside the batch
    plants.append(Plant(WMMParams(), disturbances=[_Custom()]))
    assert plants[-1]._kernel is None
    n = len(plants)
    q, z = rng.uniform(-2, 2, (n, 7)), rng.normal(0, 1, (n, 4))
    tau, F = rng.normal(0, 1, (n, 4)), rng.normal(0, 5, (n, 2))
    t0, dt, sub = 0.0005, 2.5e-4, 4
    qb, zb = kernel.step_batch(plants, t0, q, z, tau, dt, F, substeps=sub)
    for i, plant in enumerate(plants):
        qi, zi = q[i].tolist(), z[i].tolist()
        for k in range(sub):  # as fleet.sim.World.advance substeps
            qi, zi = plant.step_lists(t0 + k * dt, qi, zi, tau[i].tolist(), dt,
                                      tuple(F[i].tolist()))
        assert bits(qb[i]) == bits(qi) and bits(zb[i]) == bits(zi), i


@needs_c
def test_a_batch_control_is_n_single_laws_bit_for_bit(monkeypatch):
    monkeypatch.setenv(kernel.ENV, "c")
    rng = np.random.default_rng(12)
    ctrls = [RedundancyController(random_params(rng), Gains(kv=rng.uniform(5, 40)),
                                  [1.0, 1.0, 0.5, 0.5] if i % 2 else None) for i in range(6)]
    ctrls.append(RedundancyController(WMMParams(), Gains(k5=0.5)))  # point stabilisation
    assert ctrls[-1]._kernel is None
    n = len(ctrls)
    q, z = rng.uniform(-2, 2, (n, 7)), rng.normal(0, 1, (n, 4))
    refs = [Reference(tuple(rng.normal(0, 1, 2)), tuple(rng.normal(0, 1, 2)),
                      tuple(rng.normal(0, 1, 2)), tuple(rng.normal(0, 1, 2)),
                      tr.Unicycle(*rng.normal(0, 1, 5))) for _ in range(n)]
    F = rng.normal(0, 5, (n, 2))
    packed = np.array([kernel.pack_reference(r) for r in refs])
    tau, u, v, sat = kernel.control_batch(ctrls, 0.25, q, z, packed, F)
    for i, c in enumerate(ctrls):
        o = c.compute(0.25, q[i].tolist(), z[i].tolist(), refs[i], tuple(F[i].tolist()))
        assert bits(tau[i]) == bits(o.tau_m) and bits(u[i]) == bits(o.u), i
        assert bits(v[i]) == bits(o.v) and sat[i] == o.saturated, i
    assert sat.any() and not sat.all()


class _Custom(Disturbance):
    """A disturbance kind that the C does not know."""

    def at(self, t, ee, ee_vel):
        return (0.1 * ee[0], -0.2 * ee_vel[1])


@needs_c
def test_where_python_raises_the_compiled_path_raises_the_same(monkeypatch):
    """A call whose C result raised a floating-point exception is repeated in Python."""
    py, c = pair(monkeypatch, lambda: (Plant(WMMParams()), RedundancyController()))
    q, zd = [0.0, 0.0, math.inf, 0.0, 0.0, 0.3, 0.6], [0.0] * 4
    for plant in (py[0], c[0]):
        with pytest.raises(ValueError, match="math domain error"):
            plant.step_lists(0.0, q, zd, [0.0] * 4, 1e-3)
    ref = Reference((0.0, 0.0), (0.0, 0.0), (0.0, 0.0), (0.0, 0.0), tr.Unicycle(0, 0, 0, 0, 0))
    for ctrl in (py[1], c[1]):
        with pytest.raises(ValueError, match="math domain error"):
            ctrl.compute(0.0, q, zd, ref)
    nan = [0.0, 0.0, 0.0, 0.0, 0.0, 0.3, 0.6], [math.nan, 0.0, 0.0, 0.0]
    a, b = (p.step_lists(0.0, *nan, [0.0] * 4, 1e-3) for p in (py[0], c[0]))
    assert bits(a[0] + a[1]) == bits(b[0] + b[1])


def test_the_switch_selects_the_path(monkeypatch):
    monkeypatch.setenv(kernel.ENV, "python")
    assert kernel.mode() == "python"
    assert Plant()._kernel is None and RedundancyController()._kernel is None
    monkeypatch.setenv(kernel.ENV, "fortran")
    with pytest.raises(ValueError, match="FLEET_KERNEL"):
        Plant()


def test_without_a_build_the_python_path_runs_with_a_notice(monkeypatch, capsys):
    monkeypatch.setattr(kernel, "_load", lambda: (None, "not built (test)"))
    monkeypatch.setattr(kernel, "_noticed", False)
    monkeypatch.delenv(kernel.ENV, raising=False)
    assert Plant()._kernel is None and RedundancyController()._kernel is None
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "using the Python path" in err[0]
    monkeypatch.setenv(kernel.ENV, "c")
    with pytest.raises(RuntimeError, match="unavailable"):
        Plant()
    # the batch entry points still work, on the Python path
    monkeypatch.setenv(kernel.ENV, "python")
    plants = [Plant(), Plant(walls=[Wall((0.0, 0.2), (0.0, -1.0))])]
    q = np.tile(initial_q(WMMParams(), (0.0, 0.0), 0.0, (0.0, 0.0)), (2, 1))
    qb, zb = kernel.step_batch(plants, 0.0, q, np.ones((2, 4)), np.zeros((2, 4)), 1e-3)
    for i, p in enumerate(plants):
        qi, zi = p.step_lists(0.0, q[i].tolist(), [1.0] * 4, [0.0] * 4, 1e-3)
        assert bits(qb[i]) == bits(qi) and bits(zb[i]) == bits(zi)


@needs_c
@pytest.mark.parametrize("name", ["paper/test3.yaml", "paper/test4.yaml",
                                  "transport/beam_line.yaml"])
def test_a_whole_run_records_the_same_bits_on_either_kernel(monkeypatch, tmp_path, name):
    """Whole scenarios (not the golden tests' first 1.5 s): a disturbance, a wall, a payload."""
    from fleet.recording import differences
    from fleet.recording import load as load_recording
    from fleet.scenario import load
    from fleet.sim.runner import run

    recs = []
    for mode in ("python", "c"):
        monkeypatch.setenv(kernel.ENV, mode)
        run(load(ROOT / "scenarios" / name), tmp_path / mode, progress=False)
        recs.append(load_recording(tmp_path / mode))
    assert recs[0].complete and not differences(*recs)
