"""Numerical properties of the reference WMM model (:mod:`robot.model`), numpy only.

Properties checked at random states and parameter sets: the nonholonomic constraints are
satisfied by ``S``; ``H`` is symmetric positive definite; forward and inverse dynamics invert
each other; the reduced equations agree with the constrained extended equations (Eq. 8) solved
with Lagrange multipliers; kinetic energy and power balance; finite-difference derivatives of
``S``, ``J``, the end-effector and the axle midpoint along the motion; the structure of ``S^T E``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from sampling import random_params

from robot.model import WMM, WMMParams

N_STATES = 30
FD_STEP = 1e-5


# --------------------------------------------------------------------------- sampling
_rng = np.random.default_rng(7)
PARAM_SETS = [WMMParams()] + [random_params(_rng) for _ in range(6)]
PARAM_IDS = ["default"] + [f"random{i}" for i in range(6)]


def states(seed: int, n: int = N_STATES):
    """(q, zdot, tau_m, F) tuples."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        q = rng.uniform(-math.pi, math.pi, 7)
        q[:2] = rng.uniform(-5.0, 5.0, 2)
        q[3:5] = rng.uniform(-50.0, 50.0, 2)
        zd = rng.uniform(-3.0, 3.0, 4)
        tau = rng.uniform(-5.0, 5.0, 4)
        F = rng.uniform(-20.0, 20.0, 2)
        out.append((q, zd, tau, F))
    return out


def assert_close(actual, desired, rtol: float, what: str = "") -> None:
    actual = np.asarray(actual, float)
    desired = np.asarray(desired, float)
    scale = max(1.0, float(np.max(np.abs(desired))))
    np.testing.assert_allclose(actual, desired, rtol=rtol, atol=rtol * scale, err_msg=what)


def along(f, q: np.ndarray, qd: np.ndarray, h: float = FD_STEP):
    """Central finite difference of ``f(q)`` along ``qdot``: d/dt f(q(t))."""
    return (np.asarray(f(q + h * qd)) - np.asarray(f(q - h * qd))) / (2.0 * h)


parametrize_params = pytest.mark.parametrize("params", PARAM_SETS, ids=PARAM_IDS)


# --------------------------------------------------------------------------- kinematics
angle = st.floats(-10.0, 10.0, allow_nan=False, allow_infinity=False)
position = st.floats(-100.0, 100.0, allow_nan=False, allow_infinity=False)
length = st.floats(0.01, 2.0, allow_nan=False, allow_infinity=False)
offset = st.floats(0.0, 1.0, allow_nan=False, allow_infinity=False)


@settings(max_examples=200, deadline=None)
@given(
    q=st.tuples(position, position, angle, angle, angle, angle, angle),
    b=length,
    r=length,
    d=offset,
    L_a=offset,
)
def test_A_S_is_zero(q, b, r, d, L_a) -> None:
    """Every admissible velocity ``S zdot`` satisfies the three constraints: ``A S = 0``."""
    model = WMM(WMMParams(b=b, r=r, d=d, L_a=L_a))
    qa = np.array(q)
    AS = model.A(qa) @ model.S(qa)
    assert np.max(np.abs(AS)) <= 1e-13 * max(1.0, b, r, d)
    # and S has full column rank with the identity in its lower block
    np.testing.assert_array_equal(model.S(qa)[3:], np.eye(4))


@parametrize_params
def test_Sdot_is_derivative_of_S(params: WMMParams) -> None:
    model = WMM(params)
    for q, zd, _, _ in states(1):
        qd = model.S(q) @ zd
        assert_close(model.Sdot(q, zd), along(model.S, q, qd), 1e-8, "Sdot")


@parametrize_params
def test_ee_velocity_is_J_zdot(params: WMMParams) -> None:
    model = WMM(params)
    for q, zd, _, _ in states(2):
        qd = model.S(q) @ zd
        assert_close(model.J(q) @ zd, along(model.ee_position, q, qd), 1e-8, "J zd")
        assert_close(model.ee_velocity(q, zd), model.J(q) @ zd, 1e-14, "ee_velocity")
        assert_close(model.arm_points(q)[2], model.ee_position(q), 1e-14, "arm_points")


@parametrize_params
def test_Jdot_zdot_is_derivative_of_J(params: WMMParams) -> None:
    model = WMM(params)
    for q, zd, _, _ in states(3):
        qd = model.S(q) @ zd
        assert_close(model.Jdot_zdot(q, zd), along(model.J, q, qd) @ zd, 1e-7, "Jdot zd")


@parametrize_params
def test_axle_midpoint_has_no_lateral_velocity(params: WMMParams) -> None:
    model = WMM(params)
    p = params
    for q, zd, _, _ in states(4):
        qd = model.S(q) @ zd
        vM = along(model.axle_midpoint, q, qd)
        phi = q[2]
        lateral = vM @ np.array([-math.sin(phi), math.cos(phi)])
        forward = vM @ np.array([math.cos(phi), math.sin(phi)])
        assert abs(lateral) <= 1e-8 * max(1.0, np.linalg.norm(vM))
        # forward speed of M is the mean wheel rim speed
        assert forward == pytest.approx(p.r * (zd[0] + zd[1]) / 2.0, rel=1e-8, abs=1e-10)


def test_StE_structure() -> None:
    for params in PARAM_SETS:
        model = WMM(params)
        c = params.c
        expected = np.array(
            [[1.0, 0.0, -c, 0.0], [0.0, 1.0, c, 0.0], [0.0, 0.0, 1.0, -1.0], [0.0, 0.0, 0.0, 1.0]]
        )
        assert_close(model.StE(), expected, 1e-15, "StE")
        for q, _, _, _ in states(5, 5):
            assert_close(model.S(q).T @ model.E(), expected, 1e-15, "S(q)^T E")
        assert_close(model.E2(np.ones(7)), model.Jq(np.ones(7)).T, 0.0, "E2 = Jq^T")


# --------------------------------------------------------------------------- dynamics
@parametrize_params
def test_H_symmetric_positive_definite(params: WMMParams) -> None:
    model = WMM(params)
    for q, zd, _, _ in states(6):
        H, _, _ = model.reduced(q, zd)
        assert_close(H, H.T, 1e-14, "H symmetric")
        assert np.linalg.eigvalsh(H).min() > 0.0
        Hu = model.Hu(q)
        assert_close(Hu, Hu.T, 1e-14, "Hu symmetric")
        assert np.linalg.eigvalsh(Hu).min() > 0.0


@parametrize_params
@pytest.mark.parametrize("with_force", [False, True])
def test_forward_inverse_round_trip(params: WMMParams, with_force: bool) -> None:
    model = WMM(params)
    for q, zd, tau, F in states(7):
        Fe = F if with_force else None
        zdd = model.forward_dynamics(q, zd, tau, Fe)
        assert_close(model.inverse_dynamics(q, zd, zdd, Fe), tau, 1e-10, "tau -> zdd -> tau")
        tau2 = model.inverse_dynamics(q, zd, zdd + 1.0, Fe)
        assert_close(model.forward_dynamics(q, zd, tau2, Fe), zdd + 1.0, 1e-10, "zdd round trip")


@parametrize_params
def test_reduced_matches_constrained_extended_dynamics(params: WMMParams) -> None:
    """Eq. 8 solved with multipliers, ``[Hu A^T; A 0] [qdd; lam] = [E tau + E2 F - V; -Adot qd]``,
    gives ``qdd = S zdd + Sdot zdot`` with ``zdd`` from ``forward_dynamics``."""
    model = WMM(params)
    for q, zd, tau, F in states(8):
        S = model.S(q)
        qd = S @ zd
        A = model.A(q)
        Adot = along(model.A, q, qd)
        K = np.block([[model.Hu(q), A.T], [A, np.zeros((3, 3))]])
        rhs = np.concatenate([model.E() @ tau + model.E2(q) @ F - model.V(q, qd), -Adot @ qd])
        qdd = np.linalg.solve(K, rhs)[:7]
        zdd = model.forward_dynamics(q, zd, tau, F)
        assert_close(qdd, S @ zdd + model.Sdot(q, zd) @ zd, 1e-7, "qdd")


@parametrize_params
def test_kinetic_energy(params: WMMParams) -> None:
    model = WMM(params)
    for q, zd, _, _ in states(9):
        H, _, _ = model.reduced(q, zd)
        ke = model.kinetic_energy(q, zd)
        assert ke == pytest.approx(0.5 * zd @ H @ zd, rel=1e-12)
        assert ke > 0.0
        assert model.dissipation(q, zd) >= 0.0


@parametrize_params
@pytest.mark.parametrize("with_force", [False, True])
def test_power_balance(params: WMMParams, with_force: bool) -> None:
    """d/dt KE = zd . (S^T E tau_m + J^T F) - dissipation along the forward dynamics.

    ``d/dt KE = zd^T H zdd + 1/2 zd^T Hdot zd``, ``Hdot`` by central differences along
    ``qdot = S zd``.
    """
    model = WMM(params)

    def H_of(q, zd):
        return model.reduced(q, zd)[0]

    for q, zd, tau, F in states(10):
        Fe = F if with_force else None
        zdd = model.forward_dynamics(q, zd, tau, Fe)
        qd = model.S(q) @ zd
        Hdot = along(lambda qq, zd=zd: H_of(qq, zd), q, qd)
        dke = zd @ H_of(q, zd) @ zdd + 0.5 * zd @ Hdot @ zd
        power = zd @ (model.StE() @ tau) - model.dissipation(q, zd)
        if with_force:
            power += zd @ (model.J(q).T @ F)
        scale = max(1.0, abs(zd @ (model.StE() @ tau)), model.dissipation(q, zd))
        assert abs(dke - power) <= 1e-6 * scale, (dke, power)


@parametrize_params
def test_dissipation_is_damping_power(params: WMMParams) -> None:
    """``dissipation`` equals ``qd . V_damping``, the damping part of V being V minus V of the
    same robot with all dampers removed."""
    model = WMM(params)
    undamped = WMM(params.with_(c_R=0.0, c_L=0.0, c1=0.0, c2=0.0))
    for q, zd, _, _ in states(11):
        qd = model.S(q) @ zd
        damping = model.V(q, qd) - undamped.V(q, qd)
        assert model.dissipation(q, zd) == pytest.approx(qd @ damping, rel=1e-12, abs=1e-14)
