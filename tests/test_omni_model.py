"""The omnidirectional kind's model (robot.kinds.omni) against an independent derivation.

The test's own geometry (the bodies' centres of mass, the wheel centres and their rollers)
gives, by finite differences of positions, the body velocities; from them the kinetic energy
and the inertia matrix; the Coriolis terms follow from the Christoffel symbols of the numeric
inertia matrix, the Jacobian from finite differences of the forward kinematics, and a
Newton-Euler balance of each body checks the forward dynamics. The plant conserves energy
without friction and loses exactly the dissipated power with it. The generated terms are the
hand-written model's (two derivations), and their C twin gives the Python's bits.
"""

from __future__ import annotations

import importlib.util
import math
import struct
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from robot.ik import UnreachableError
from robot.kinds.omni import _terms
from robot.kinds.omni.codegen import C_TARGET, PARAMS, TARGET, generate_c
from robot.kinds.omni.model import Omni, OmniParams, initial_q
from robot.kinds.omni.plant import OmniPlant, OmniState
from robot.plant import Wall
from robot.spec import SpecError

P = OmniParams()
ROLLER = (1.0, -1.0, -1.0, 1.0)  # fl, fr, rl, rr: the sign of the roller's slip direction


def random_state(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    q = rng.uniform(-np.pi, np.pi, 5)
    q[:2] = rng.uniform(-2, 2, 2)
    return q, rng.normal(0, 1.5, 5)


# ------------------------------------------------------------ the test's own geometry
def e(a: float) -> np.ndarray:
    return np.array([math.cos(a), math.sin(a)])


def bodies(q: np.ndarray, p: OmniParams = P) -> dict[str, tuple[np.ndarray, float]]:
    """Each body's centre of mass and orientation angle."""
    C = np.array(q[:2])
    mount = C + p.L_a * e(q[2])
    elbow = mount + p.L1 * e(q[3])
    return {"base": (C, q[2]), "link1": (mount + p.Lcm1 * e(q[3]), q[3]),
            "link2": (elbow + p.Lcm2 * e(q[4]), q[4])}


def tip(q: np.ndarray, p: OmniParams = P) -> np.ndarray:
    return np.array(q[:2]) + p.L_a * e(q[2]) + p.L1 * e(q[3]) + p.L2 * e(q[4])


def wheel_centres(q: np.ndarray, p: OmniParams = P) -> list[np.ndarray]:
    c, s = math.cos(q[2]), math.sin(q[2])
    out = []
    for x, y in ((p.a, p.b), (p.a, -p.b), (-p.a, p.b), (-p.a, -p.b)):
        out.append(np.array([q[0] + c * x - s * y, q[1] + s * x + c * y]))
    return out


def fd_velocity(f, q: np.ndarray, qd: np.ndarray, h: float = 1e-5) -> np.ndarray:
    return (np.asarray(f(q + h * qd)) - np.asarray(f(q - h * qd))) / (2 * h)


def wheel_rates_fd(q: np.ndarray, qd: np.ndarray, p: OmniParams = P) -> np.ndarray:
    """A Mecanum wheel rolls along its heading and slips freely along its roller axis (45
    degrees): its rate is ``(v_x - s v_y) / r`` of its centre's base-frame velocity."""
    c, s = math.cos(q[2]), math.sin(q[2])
    rates = []
    for i, sign in enumerate(ROLLER):
        v = fd_velocity(lambda qq, i=i: wheel_centres(qq, p)[i], q, qd)
        vx, vy = c * v[0] + s * v[1], -s * v[0] + c * v[1]
        rates.append((vx - sign * vy) / p.r)
    return np.array(rates)


def kinetic_energy_fd(q: np.ndarray, qd: np.ndarray, p: OmniParams = P) -> float:
    mass = {"base": p.m_c, "link1": p.m1, "link2": p.m2}
    inertia = {"base": p.I_c, "link1": p.I1, "link2": p.I2}
    T = 0.0
    for name in mass:
        v = fd_velocity(lambda qq, name=name: bodies(qq, p)[name][0], q, qd)
        w = fd_velocity(lambda qq, name=name: [bodies(qq, p)[name][1]], q, qd)[0]
        T += 0.5 * mass[name] * v @ v + 0.5 * inertia[name] * w * w
    w = wheel_rates_fd(q, qd, p)
    return T + 0.5 * p.I_w * float(w @ w)


def mass_matrix_fd(q: np.ndarray) -> np.ndarray:
    """``M`` from the kinetic energy by polarisation: ``T(e_i + e_j) - T(e_i) - T(e_j)``."""
    E = np.eye(5)
    M = np.zeros((5, 5))
    for i in range(5):
        M[i, i] = 2 * kinetic_energy_fd(q, E[i])
        for j in range(i):
            M[i, j] = M[j, i] = (kinetic_energy_fd(q, E[i] + E[j])
                                 - kinetic_energy_fd(q, E[i]) - kinetic_energy_fd(q, E[j]))
    return M


# ------------------------------------------------------------------------- tests
def test_mass_matrix_is_the_kinetic_energy_of_the_bodies_and_wheels():
    m = Omni()
    rng = np.random.default_rng(0)
    for _ in range(10):
        q, qd = random_state(rng)
        M = m.M(q)
        assert np.allclose(M, M.T)
        assert np.linalg.eigvalsh(M).min() > 0
        np.testing.assert_allclose(M, mass_matrix_fd(q), rtol=0, atol=1e-7)
        assert m.kinetic_energy(q, qd) == pytest.approx(kinetic_energy_fd(q, qd), rel=1e-8)


def test_wheel_jacobian_is_the_rollers_kinematics():
    m = Omni()
    rng = np.random.default_rng(1)
    for _ in range(10):
        q, qd = random_state(rng)
        np.testing.assert_allclose(m.wheel_rates(q, qd), wheel_rates_fd(q, qd), atol=1e-7)


def wheel_map_fd(q: np.ndarray) -> np.ndarray:
    """``S_w`` (4x5): the wheel rates of each unit rate, from the rollers' kinematics."""
    return np.stack([wheel_rates_fd(q, ei) for ei in np.eye(5)], axis=1)


def test_coriolis_from_christoffel_symbols():
    """The Christoffel forces of ``M``, plus the wheels' term of the nonholonomic reduction:
    the wheel angles' rates ``S_w(phi) qdot`` do not integrate, so the reduced dynamics carry
    ``I_w S_w^T Sdot_w qdot`` (the WMM's ``S^T Hu Sdot zdot``), here from finite differences
    of the test's own wheel kinematics."""
    m = Omni()
    rng = np.random.default_rng(2)
    h = 1e-6
    for _ in range(10):
        q, qd = random_state(rng)
        dM = [(m.M(q + h * np.eye(5)[k]) - m.M(q - h * np.eye(5)[k])) / (2 * h)
              for k in range(5)]
        c = np.array([sum(0.5 * (dM[k][i, j] + dM[j][i, k] - dM[i][j, k]) * qd[j] * qd[k]
                          for j in range(5) for k in range(5)) for i in range(5)])
        hs = 1e-4
        Sw = wheel_map_fd(q)
        Swdot = (wheel_map_fd(q + hs * qd) - wheel_map_fd(q - hs * qd)) / (2 * hs)
        c += P.I_w * Sw.T @ Swdot @ qd
        np.testing.assert_allclose(m.coriolis(q, qd), c, atol=1e-7)
        # and the skew-symmetry that energy conservation rests on: qd . c = qd . Mdot qd / 2
        Mdot = sum(dM[k] * qd[k] for k in range(5))
        assert qd @ m.coriolis(q, qd) == pytest.approx(0.5 * qd @ Mdot @ qd, abs=1e-7)


def test_jacobian_and_its_derivative_by_finite_differences():
    m = Omni()
    rng = np.random.default_rng(3)
    h = 1e-6
    for _ in range(10):
        q, qd = random_state(rng)
        Jfd = np.stack([(tip(q + h * ei) - tip(q - h * ei)) / (2 * h) for ei in np.eye(5)],
                       axis=1)
        np.testing.assert_allclose(m.Jq(q), Jfd, atol=1e-8)
        np.testing.assert_allclose(m.ee_position(q), tip(q), atol=1e-15)
        # d/dt (J qd) along the motion with qd held: the second difference of the tip
        h2 = 1e-4
        xdd = (tip(q + h2 * qd) - 2 * tip(q) + tip(q - h2 * qd)) / h2**2
        np.testing.assert_allclose(m.Jdot_qdot(q, qd), xdd, atol=1e-5)


def test_friction_is_the_gradient_of_the_dissipation():
    m = Omni()
    rng = np.random.default_rng(4)
    for _ in range(10):
        q, qd = random_state(rng)
        # Rayleigh: D qd . qd = the dissipated power, from the test's own wheel rates
        w = wheel_rates_fd(q, qd)
        power = P.c_w * w @ w + P.c1 * (qd[3] - qd[2]) ** 2 + P.c2 * (qd[4] - qd[3]) ** 2
        assert qd @ m.damping(q, qd) == pytest.approx(power, rel=1e-7)
        assert m.dissipation(q, qd) == pytest.approx(power, rel=1e-7)
        # linear in qd (viscous)
        np.testing.assert_allclose(m.damping(q, 2 * qd), 2 * m.damping(q, qd), atol=1e-12)


def test_input_map_is_the_motors_virtual_power():
    m = Omni()
    rng = np.random.default_rng(5)
    for _ in range(10):
        q, qd = random_state(rng)
        tau_m = rng.normal(0, 3, 6)
        w = wheel_rates_fd(q, qd)
        power = tau_m[:4] @ w + tau_m[4] * (qd[3] - qd[2]) + tau_m[5] * (qd[4] - qd[3])
        assert (m.B(q) @ tau_m) @ qd == pytest.approx(power, rel=1e-7)
        tau = rng.normal(0, 3, 5)
        tm = m.B_solve(q, tau)
        np.testing.assert_allclose(m.B(q) @ tm, tau, atol=1e-12)


def test_newton_euler_balance_of_every_body():
    """The forward dynamics' accelerations satisfy each body's Newton and Euler equations with
    the joint forces they imply: the links' translations give the joint forces, and then the
    links' rotations and the base's three equations must balance (five residuals, the rank of
    the system). The wheels act on the base with the traction ``Jw^T (tau_w - c_w w - I_w
    wdot)``, each wheel's torque net of its friction and spin inertia."""
    m = Omni()
    p = m.params
    rng = np.random.default_rng(6)
    cross = lambda a, b: a[0] * b[1] - a[1] * b[0]  # noqa: E731
    for _ in range(10):
        q, qd = random_state(rng)
        tau_m = rng.normal(0, 5, 6)
        F = rng.normal(0, 10, 2)
        qdd = m.forward_dynamics(q, qd, tau_m, F)

        def at(t: float, name: str, q=q, qd=qd, qdd=qdd) -> np.ndarray:
            return bodies(q + qd * t + 0.5 * qdd * t * t)[name][0]

        h = 1e-4
        acc = {n: (at(h, n) - 2 * at(0.0, n) + at(-h, n)) / h**2 for n in ("base", "link1",
                                                                          "link2")}
        C, _ = bodies(q)["base"]
        c1, _ = bodies(q)["link1"]
        c2, _ = bodies(q)["link2"]
        mount = C + p.L_a * e(q[2])
        elbow = mount + p.L1 * e(q[3])
        ee = tip(q)
        tau1 = tau_m[4] - p.c1 * (qd[3] - qd[2])  # joint torques net of their dampers
        tau2 = tau_m[5] - p.c2 * (qd[4] - qd[3])
        # link 2: elbow force f2 (from link 1) and F at the tip
        f2 = p.m2 * acc["link2"] - F
        r2 = p.I2 * qdd[4] - (tau2 + cross(elbow - c2, f2) + cross(ee - c2, F))
        # link 1: mount force f1 (from the base), -f2 at the elbow
        f1 = p.m1 * acc["link1"] + f2
        r1 = p.I1 * qdd[3] - (tau1 - tau2 + cross(mount - c1, f1) + cross(elbow - c1, -f2))
        # the base: the wheels' traction, -f1 at the mount, -tau1 of the joint motor
        w = m.wheel_rates(q, qd)
        wdot = (m.wheel_rates(q + h * qd, qd + h * qdd) - m.wheel_rates(q - h * qd, qd - h * qdd)
                ) / (2 * h)
        traction_b = m.Jw().T @ (tau_m[:4] - p.c_w * w - p.I_w * wdot)
        c, s = math.cos(q[2]), math.sin(q[2])
        traction = np.array([c * traction_b[0] - s * traction_b[1],
                             s * traction_b[0] + c * traction_b[1]])
        rb = p.m_c * acc["base"] - (traction - f1)
        rm = p.I_c * qdd[2] - (traction_b[2] - tau1 + cross(mount - C, -f1))
        scale = 1 + np.abs(tau_m).max() + np.abs(F).max()
        assert max(abs(r1), abs(r2), abs(rm), *np.abs(rb)) < 1e-5 * scale


def test_generated_terms_equal_the_model():
    """The symbolic derivation (codegen: Lagrange from the bodies' kinetic energy) and the
    hand-written model agree."""
    m = Omni()
    fns = _terms.bind(tuple(getattr(P, n) for n in PARAMS))
    rng = np.random.default_rng(7)
    iu = np.triu_indices(5)
    for _ in range(20):
        q, qd = random_state(rng)
        M, h, J, Jdz, (ex, ey, vx, vy), W = fns.control_terms(q[2], q[3], q[4], *qd)
        np.testing.assert_allclose(M, m.M(q)[iu], atol=1e-12)
        np.testing.assert_allclose(h, m.coriolis(q, qd) + m.damping(q, qd), atol=1e-12)
        np.testing.assert_allclose(np.reshape(J, (2, 5)), m.Jq(q), atol=1e-14)
        np.testing.assert_allclose(Jdz, m.Jdot_qdot(q, qd), atol=1e-12)
        np.testing.assert_allclose(q[:2] + (ex, ey), m.ee_position(q), atol=1e-14)
        np.testing.assert_allclose((vx, vy), m.ee_velocity(q, qd), atol=1e-14)
        Wref = np.linalg.inv(m.Jq(q) @ np.linalg.solve(m.M(q), m.Jq(q).T))
        np.testing.assert_allclose(W, Wref[np.triu_indices(2)], rtol=1e-10)
        tau_m, F = rng.normal(0, 5, 6), rng.normal(0, 10, 2)
        zdd = fns.plant_accel(q[2], q[3], q[4], *qd, *tau_m, *F)
        np.testing.assert_allclose(zdd, m.forward_dynamics(q, qd, tau_m, F), atol=1e-10)
        tau = rng.normal(0, 5, 5)
        np.testing.assert_allclose(fns.motors(q[2], *tau), m.B_solve(q, tau), atol=1e-12)


def _energy_run(params: OmniParams, T: float, dt: float) -> tuple[list[float], list[float]]:
    plant = OmniPlant(params)
    m = Omni(params)
    s = OmniState(0.0, np.array([0.3, -0.2, 0.4, 1.2, -0.5]), np.array([0.4, -0.3, 1.0, -2.0,
                                                                        3.0]))
    energy, power = [], []
    for _ in range(int(round(T / dt))):
        energy.append(plant.energy(s))
        power.append(m.dissipation(s.q, s.zd))
        s = plant.step(s, (0.0,) * 6, dt)
    energy.append(plant.energy(s))
    power.append(m.dissipation(s.q, s.zd))
    return energy, power


def test_unforced_undamped_plant_conserves_energy():
    params = replace(P, c_w=0.0, c1=0.0, c2=0.0)
    energy, _ = _energy_run(params, 2.0, 1e-3)
    assert energy[0] > 1.0
    assert max(abs(x - energy[0]) for x in energy) < 1e-9 * energy[0]


def test_energy_lost_is_the_dissipated_power():
    dt = 1e-3
    energy, power = _energy_run(P, 2.0, dt)
    lost = energy[0] - energy[-1]
    assert len(power) % 2 == 1  # Simpson's rule over an even number of steps
    dissipated = dt / 3 * (power[0] + power[-1] + 4 * sum(power[1:-1:2])
                           + 2 * sum(power[2:-1:2]))
    assert lost > 0.05 * energy[0]  # the friction does something
    assert lost == pytest.approx(dissipated, rel=1e-7)


def test_plant_against_a_wall_keeps_its_energy_in_the_spring():
    """Undamped robot, undamped wall: the end-effector bounces off it; kinetic plus elastic
    energy is kept (to the integrator's error across the contact's kink)."""
    params = replace(P, c_w=0.0, c1=0.0, c2=0.0)
    q = np.array([0.0, 0.0, 0.0, 0.3, -0.3])
    x = Omni(params).ee_position(q)[0]
    wall = Wall(point=(x + 0.01, 0.0), normal=(-1.0, 0.0), stiffness=2000.0)
    plant = OmniPlant(params, walls=[wall])
    s = OmniState(0.0, q, np.array([0.5, 0.0, 0.0, 0.0, 0.0]))
    e0 = plant.energy(s)
    pen_max, back, worst = 0.0, 0.0, 0.0
    for _ in range(1000):
        s = plant.step(s, (0.0,) * 6, 5e-4)
        (ex, _), (evx, _) = plant.ee_state(s.q, s.zd)
        pen_max = max(pen_max, ex - (x + 0.01))
        back = min(back, evx)
        worst = max(worst, abs(plant.energy(s) - e0))
    assert pen_max > 0.005  # it did press into the wall
    assert back < -0.1  # and was pushed back
    assert worst < 1e-5 * e0


def test_params_are_checked_with_the_key():
    with pytest.raises(SpecError, match="m_c: must be > 0"):
        OmniParams(m_c=0.0)
    with pytest.raises(SpecError, match="length: must hold the wheels"):
        OmniParams(length=0.3)
    with pytest.raises(SpecError, match="c_w: must be >= 0"):
        OmniParams(c_w=-1.0)


def test_initial_q_puts_the_end_effector_on_its_target():
    for elbow in (1, -1):
        q = initial_q(P, (0.3, -0.2, 0.7), (0.9, 0.4), elbow)
        np.testing.assert_allclose(tip(q), (0.9, 0.4), atol=1e-12)
        assert tuple(q[:3]) == (0.3, -0.2, 0.7)
        assert 0 < elbow * math.remainder(q[4] - q[3], 2 * math.pi) < math.pi
    with pytest.raises(UnreachableError):
        initial_q(P, (0.0, 0.0, 0.0), (3.0, 0.0))


# ------------------------------------------------------------------ generated files
ROOT = Path(__file__).resolve().parents[1]


def test_committed_header_is_the_translation_of_the_terms():
    assert C_TARGET.read_text() == generate_c(TARGET.read_text()), (
        "csrc/omni_terms.h is stale: run python -m robot.kinds.omni.codegen")


def test_committed_terms_are_what_codegen_generates():
    pytest.importorskip("sympy")
    from robot.kinds.omni.codegen import generate

    assert TARGET.read_text() == generate(), (
        "robot/kinds/omni/_terms.py is stale: run python -m robot.kinds.omni.codegen")


def _bits(xs) -> list[int]:
    return [struct.unpack("<q", struct.pack("<d", float(x)))[0] for x in xs]


def test_c_terms_give_the_python_bits(tmp_path):
    """The C twin, compiled with the kernel's flags (no fused multiply-add), gives the same
    doubles as the generated Python, over states far and near."""
    pytest.importorskip("cffi")
    from robot.kinds.omni._build import make_ffi

    name = "omni_c_under_test"
    path = make_ffi(name).compile(tmpdir=str(tmp_path), verbose=False)
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    ffi, lib = mod.ffi, mod.lib
    rng = np.random.default_rng(8)
    params = [P, replace(P, L_a=0.0, c_w=0.0, I_w=1e-3, a=0.31, b=0.17, length=0.7)]
    for par in params:
        Pv = [float(getattr(par, n)) for n in PARAMS]
        fns = _terms.bind(tuple(Pv))
        cP = ffi.new("double[]", Pv)
        for k in range(300):
            q, qd = random_state(rng)
            if k % 3 == 0:
                qd *= 1e-3 * 10.0 ** rng.uniform(-6, 6)
            s = [float(x) for x in (q[2], q[3], q[4], *qd)]
            out = ffi.new("double[39]")  # 15 + 5 + 10 + 2 + 4 + 3
            lib.omni_eval_control_terms(cP, s, out)
            py = [x for g in fns.control_terms(*s) for x in g]
            assert len(py) == 39
            assert _bits(out) == _bits(py)
            extra = [float(x) for x in (*rng.normal(0, 5, 6), *rng.normal(0, 10, 2))]
            out = ffi.new("double[5]")
            lib.omni_eval_plant_accel(cP, s + extra, out)
            assert _bits(out) == _bits(fns.plant_accel(*s, *extra))
            tau = [float(x) for x in rng.normal(0, 5, 5)]
            out = ffi.new("double[6]")
            lib.omni_eval_motors(cP, [s[0], *tau], out)
            assert _bits(out) == _bits(fns.motors(s[0], *tau))
    sys.modules.pop(name, None)
