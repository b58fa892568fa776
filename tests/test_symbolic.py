"""Independent symbolic check of the WMM model (Section 3 and Appendix A of the paper).

Nothing here comes from :mod:`robot.model` or :mod:`robot.codegen`: the kinematics of every
body are written from the geometry (module docstring of ``robot/model.py`` and Fig. 3 of the
paper), the Lagrangian is differentiated with sympy, and the result is lambdified and compared
numerically with the reference ``WMM`` at random states and random parameter sets.

Geometry (``e(a) = (cos a, sin a)``, ``n(phi) = (-sin phi, cos phi)``):

- base: centre of mass C = (x_c, y_c), heading phi;
- axle midpoint M = C - d e(phi); wheels at M + b n (left) and M - b n (right);
- arm mount P_a = C + L_a e(phi);
- link 1: centre of mass P_a + Lcm1 e(theta_1), elbow P_1 = P_a + L1 e(theta_1);
- link 2: centre of mass P_1 + Lcm2 e(theta_2), end effector P_1 + L2 e(theta_2).

Two wheel models are derived:

(a) the paper's: each wheel contributes ``1/2 (m_w r^2 + I_w) thetadot^2`` and no mass to the
    translating base.  This must reproduce ``Hu`` and ``V`` exactly.
(b) physically placed wheels: each wheel is a point mass ``m_w`` at its axle position plus a
    spin inertia ``I_w`` (no yaw inertia).  ``Hu`` then differs (the wheel masses translate with
    the base), but the reduced dynamics ``H``, ``C zdot + g`` are the same; see
    :func:`test_physical_wheels_reduced_dynamics_agree` for why.
"""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp
from sampling import random_params

from robot.model import WMM, WMMParams

PARAM_NAMES = (
    "b", "d", "r", "L_a", "L1", "L2", "Lcm1", "Lcm2", "m_c", "I_c", "m_w", "I_w",
    "m1", "m2", "I1", "I2", "c_R", "c_L", "c1", "c2",
)
Q_NAMES = ("x_c", "y_c", "phi", "theta_R", "theta_L", "theta_1", "theta_2")

RTOL = 1e-12
N_STATES = 40
N_PARAM_SETS = 12


# --------------------------------------------------------------------------- derivation
class Derivation:
    """Every symbolic object needed by the tests, derived once."""

    def __init__(self) -> None:
        t = sp.Symbol("t", real=True)
        P = {n: sp.Symbol(n, real=True) for n in PARAM_NAMES}
        self.P = P
        qt = [sp.Function(n, real=True)(t) for n in Q_NAMES]
        q = sp.symbols("q0:7", real=True)
        qd = sp.symbols("qd0:7", real=True)
        qdd = sp.symbols("qdd0:7", real=True)
        zd = sp.symbols("zd0:4", real=True)
        self.q, self.qd, self.zd = q, qd, zd

        # functions of time -> plain symbols (derivatives first, then the functions)
        to_sym = {sp.Derivative(qt[i], t): qd[i] for i in range(7)}
        to_sym_q = {qt[i]: q[i] for i in range(7)}

        def plain(expr):
            return sp.sympify(expr).subs(to_sym).subs(to_sym_q)

        x, y, phi, thR, thL, th1, th2 = qt

        def e(a):
            return sp.Matrix([sp.cos(a), sp.sin(a)])

        n = sp.Matrix([-sp.sin(phi), sp.cos(phi)])
        C = sp.Matrix([x, y])
        M = C - P["d"] * e(phi)
        W_L = M + P["b"] * n
        W_R = M - P["b"] * n
        P_a = C + P["L_a"] * e(phi)
        G1 = P_a + P["Lcm1"] * e(th1)
        P_1 = P_a + P["L1"] * e(th1)
        G2 = P_1 + P["Lcm2"] * e(th2)
        EE = P_1 + P["L2"] * e(th2)

        def vel(pt):
            return pt.diff(t)

        def sq(v):
            return (v.T * v)[0, 0]

        # --- kinetic energy of the five bodies
        T_base = sp.Rational(1, 2) * (P["m_c"] * sq(vel(C)) + P["I_c"] * phi.diff(t) ** 2)
        T_link1 = sp.Rational(1, 2) * (P["m1"] * sq(vel(G1)) + P["I1"] * th1.diff(t) ** 2)
        T_link2 = sp.Rational(1, 2) * (P["m2"] * sq(vel(G2)) + P["I2"] * th2.diff(t) ** 2)
        # (a) the paper's wheel model: translation written through rolling, v = r thetadot
        T_wheels_paper = sp.Rational(1, 2) * (P["m_w"] * P["r"] ** 2 + P["I_w"]) * (
            thR.diff(t) ** 2 + thL.diff(t) ** 2
        )
        # (b) physically placed wheels: point masses at the wheel centres plus spin inertia
        T_wheels_phys = sp.Rational(1, 2) * (
            P["m_w"] * (sq(vel(W_R)) + sq(vel(W_L)))
            + P["I_w"] * (thR.diff(t) ** 2 + thL.diff(t) ** 2)
        )
        T_arm_base = plain(T_base + T_link1 + T_link2)
        T_paper = sp.expand(T_arm_base + plain(T_wheels_paper))
        T_phys = sp.expand(T_arm_base + plain(T_wheels_phys))

        # --- Rayleigh dissipation: wheel spin, joint 1 (theta1 - phi), joint 2 (theta2 - theta1)
        D = sp.Rational(1, 2) * (
            P["c_R"] * qd[3] ** 2
            + P["c_L"] * qd[4] ** 2
            + P["c1"] * (qd[5] - qd[2]) ** 2
            + P["c2"] * (qd[6] - qd[5]) ** 2
        )

        def lagrange(T):
            """(Hu, V) with d/dt dT/dqd - dT/dq + dD/dqd = Hu qdd + V."""
            dT_dqd = [T.diff(v) for v in qd]
            eom = []
            for i in range(7):
                ddt = sum(dT_dqd[i].diff(q[j]) * qd[j] + dT_dqd[i].diff(qd[j]) * qdd[j]
                          for j in range(7))
                eom.append(sp.expand(ddt - T.diff(q[i]) + D.diff(qd[i])))
            Hu = sp.Matrix(7, 7, lambda i, j: sp.expand(T.diff(qd[i]).diff(qd[j])))
            V = sp.Matrix([sp.expand(eom[i] - sum(Hu[i, j] * qdd[j] for j in range(7)))
                           for i in range(7)])
            assert all(not (V[i].free_symbols & set(qdd)) for i in range(7))
            assert all(not (Hu[i, j].free_symbols & set(qd)) for i in range(7) for j in range(7))
            return Hu, V

        self.Hu_paper, self.V_paper = lagrange(T_paper)
        self.Hu_phys, self.V_phys = lagrange(T_phys)
        self.T_paper, self.T_phys = T_paper, T_phys

        # --- constraints from the geometry: no lateral slip of M, rolling of each wheel
        fwd = e(phi)
        lateral_M = plain((vel(M).T * n)[0, 0])
        roll_R = plain(P["r"] * thR.diff(t) - (vel(W_R).T * fwd)[0, 0])
        roll_L = plain(P["r"] * thL.diff(t) - (vel(W_L).T * fwd)[0, 0])
        self.A = sp.Matrix(
            [[sp.expand(c).coeff(qd[j]) for j in range(7)] for c in (lateral_M, roll_R, roll_L)]
        )
        # S: solve the constraints for the base rates in terms of zdot = (thR, thL, th1, th2)
        base_rates = sp.solve(
            [c.subs({qd[3]: zd[0], qd[4]: zd[1]}) for c in (lateral_M, roll_R, roll_L)],
            [qd[0], qd[1], qd[2]],
            dict=True,
        )[0]
        qd_of_zd = [sp.trigsimp(sp.factor(base_rates[qd[i]])) for i in range(3)]
        qd_of_zd += [zd[0], zd[1], zd[2], zd[3]]
        self.S = sp.Matrix(7, 4, lambda i, j: sp.expand(qd_of_zd[i].diff(zd[j])))
        Szd = self.S * sp.Matrix(zd)
        along = {qd[i]: Szd[i] for i in range(7)}

        def ddt_along(expr):
            """Total time derivative along qdot = S zdot with zddot = 0."""
            return sum(expr.diff(q[k]) * Szd[k] for k in range(7))

        self.Sdot_zd = sp.Matrix(
            7, 4, lambda i, j: sp.expand(ddt_along(self.S[i, j]))
        )

        # --- end effector
        self.ee = plain(EE)
        Jq = self.ee.jacobian(sp.Matrix(q))
        self.J = (Jq * self.S).applyfunc(sp.expand)
        self.Jdot_zd = sp.Matrix([sp.expand(ddt_along((self.J * sp.Matrix(zd))[i]))
                                  for i in range(2)])

        # --- reduced dynamics of the physical-wheel model, projected with the derived S
        St = self.S.T
        self.H_phys = St * self.Hu_phys * self.S
        self.Cg_phys = St * (self.Hu_phys * self.Sdot_zd * sp.Matrix(zd)
                             + self.V_phys.subs(along))

        # --- lambdify: f(q, qd or zd, params)
        Pv = [P[nm] for nm in PARAM_NAMES]

        def lam(args, expr):
            return sp.lambdify(args, expr, modules="numpy", cse=True)

        self.f_Hu_paper = lam([q, Pv], self.Hu_paper)
        self.f_V_paper = lam([q, qd, Pv], self.V_paper)
        self.f_Hu_phys = lam([q, Pv], self.Hu_phys)
        self.f_A = lam([q, Pv], self.A)
        self.f_S = lam([q, Pv], self.S)
        self.f_Sdot = lam([q, zd, Pv], self.Sdot_zd)
        self.f_J = lam([q, Pv], self.J)
        self.f_Jdot_zd = lam([q, zd, Pv], self.Jdot_zd)
        self.f_ee = lam([q, Pv], self.ee)
        self.f_H_phys = lam([q, zd, Pv], self.H_phys)
        self.f_Cg_phys = lam([q, zd, Pv], self.Cg_phys)
        self.f_T_phys = lam([q, qd, Pv], T_phys)
        self.f_T_paper = lam([q, qd, Pv], T_paper)


@pytest.fixture(scope="module")
def deriv() -> Derivation:
    return Derivation()


# --------------------------------------------------------------------------- sampling
def param_vector(p: WMMParams) -> list[float]:
    return [getattr(p, n) for n in PARAM_NAMES]


def random_state(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    q = rng.uniform(-np.pi, np.pi, 7)
    q[:2] = rng.uniform(-5.0, 5.0, 2)
    q[3:5] = rng.uniform(-50.0, 50.0, 2)
    qd = rng.uniform(-3.0, 3.0, 7)
    zd = rng.uniform(-3.0, 3.0, 4)
    return q, qd, zd


def param_sets() -> list[WMMParams]:
    rng = np.random.default_rng(2024)
    return [WMMParams()] + [random_params(rng) for _ in range(N_PARAM_SETS)]


PARAM_SETS = param_sets()
PARAM_IDS = ["default"] + [f"random{i}" for i in range(N_PARAM_SETS)]


def assert_close(actual, desired, rtol: float = RTOL, what: str = "") -> None:
    """Relative comparison, scaled by the size of the whole array (entries can cancel to 0)."""
    actual = np.asarray(actual, float)
    desired = np.asarray(desired, float)
    scale = max(1.0, float(np.max(np.abs(desired))))
    np.testing.assert_allclose(actual, desired, rtol=rtol, atol=rtol * scale, err_msg=what)


def states(seed: int, n: int = N_STATES):
    rng = np.random.default_rng(seed)
    return [random_state(rng) for _ in range(n)]


# --------------------------------------------------------------------------- (a) paper model
@pytest.mark.parametrize("params", PARAM_SETS, ids=PARAM_IDS)
def test_Hu_matches_lagrangian(deriv: Derivation, params: WMMParams) -> None:
    """Hu is the Hessian in qdot of the paper-wheel kinetic energy, entry by entry."""
    model, pv = WMM(params), param_vector(params)
    for q, _, _ in states(1):
        assert_close(model.Hu(q), deriv.f_Hu_paper(q, pv), what=f"Hu at q={q}")


@pytest.mark.parametrize("params", PARAM_SETS, ids=PARAM_IDS)
def test_V_matches_lagrangian(deriv: Derivation, params: WMMParams) -> None:
    """V = d/dt dT/dqd - dT/dq - Hu qdd + dD/dqd (Coriolis, centrifugal and damping)."""
    model, pv = WMM(params), param_vector(params)
    for q, qd, _ in states(2):
        sym = np.asarray(deriv.f_V_paper(q, qd, pv), float).ravel()
        assert_close(model.V(q, qd), sym, what=f"V at q={q}, qd={qd}")


def test_symbolic_Hu_is_paper_appendix_structure(deriv: Derivation) -> None:
    """Sanity of the derivation itself: wheel block diagonal p7, no wheel mass in p1."""
    P = deriv.P
    Hu = deriv.Hu_paper
    assert sp.simplify(Hu[0, 0] - (P["m_c"] + P["m1"] + P["m2"])) == 0
    assert sp.simplify(Hu[3, 3] - (P["m_w"] * P["r"] ** 2 + P["I_w"])) == 0
    for j in range(7):
        if j != 3:
            assert Hu[3, j] == 0
        if j != 4:
            assert Hu[4, j] == 0
    assert Hu == Hu.T


# --------------------------------------------------------------------------- kinematics
@pytest.mark.parametrize("params", PARAM_SETS, ids=PARAM_IDS)
def test_constraints_S_and_Sdot(deriv: Derivation, params: WMMParams) -> None:
    """A from the geometry equals Eq. 4; S solved from it equals Eq. 5; Sdot along the motion."""
    model, pv = WMM(params), param_vector(params)
    for q, _, zd in states(3):
        A_sym = np.asarray(deriv.f_A(q, pv), float)
        S_sym = np.asarray(deriv.f_S(q, pv), float)
        assert_close(model.A(q), A_sym, what="A")
        assert_close(model.S(q), S_sym, what="S")
        assert_close(A_sym @ S_sym, np.zeros((3, 4)), what="A S")
        assert_close(model.Sdot(q, zd), deriv.f_Sdot(q, zd, pv), what="Sdot")


@pytest.mark.parametrize("params", PARAM_SETS, ids=PARAM_IDS)
def test_ee_jacobian_and_Jdot_zdot(deriv: Derivation, params: WMMParams) -> None:
    """EE position, J = d(EE)/dq S, and Jdot zdot = d/dt (J zdot) at zddot = 0."""
    model, pv = WMM(params), param_vector(params)
    for q, _, zd in states(4):
        assert_close(model.ee_position(q), np.ravel(deriv.f_ee(q, pv)), what="ee")
        assert_close(model.J(q), deriv.f_J(q, pv), what="J")
        assert_close(model.Jdot_zdot(q, zd), np.ravel(deriv.f_Jdot_zd(q, zd, pv)),
                     what="Jdot zdot")


# --------------------------------------------------------------------------- (b) physical wheels
def test_physical_wheels_change_Hu(deriv: Derivation) -> None:
    """With the wheel masses placed at the wheels, Hu is NOT the paper's (p1 gains 2 m_w ...)."""
    P = deriv.P
    diff = sp.simplify(deriv.Hu_phys - deriv.Hu_paper)
    assert sp.simplify(diff[0, 0] - 2 * P["m_w"]) == 0
    assert sp.simplify(diff[3, 3] + P["m_w"] * P["r"] ** 2) == 0
    assert diff != sp.zeros(7, 7)


@pytest.mark.parametrize("params", PARAM_SETS, ids=PARAM_IDS)
def test_physical_wheels_reduced_dynamics_agree(deriv: Derivation, params: WMMParams) -> None:
    """The reduced dynamics of physically placed wheels equal ``WMM().reduced``.

    Why the paper's wheel model is exact.  Per wheel, with ``v_w`` the velocity of its centre,
    ``omega_lat(qdot)`` its lateral velocity (= the lateral velocity of M, row 1 of A) and
    ``omega_roll(qdot) = u_w - r thetadot`` (minus rows 2-3 of A, ``u_w`` the forward velocity)::

        1/2 m_w |v_w|^2 - 1/2 m_w r^2 thetadot^2
            = 1/2 m_w (omega_lat^2 + omega_roll^2) + m_w r thetadot omega_roll.

    So ``T_phys = T_paper + dL`` with ``dL`` a sum of terms quadratic in the constraint forms
    plus ``f(q, qdot) alpha(qdot)`` with ``alpha = omega_roll`` and ``f = m_w r thetadot``.
    Projected with S (Lagrange-d'Alembert, ``S^T alpha = 0``, ``alpha(qdot) = 0`` on the motion):

    - the quadratic terms contribute nothing (each derivative keeps a factor that vanishes);
    - ``f alpha`` contributes ``f dalpha(qdot, S .)``, i.e. ``f (d_j alpha_i - d_i alpha_j)
      qdot_j S_ik``, the exterior derivative of the one-form evaluated on two vectors of the
      constraint distribution.

    For the rolling forms ``dalpha = dphi ^ (-sin phi dx + cos phi dy)``; on the distribution
    ``-sin phi xdot + cos phi ydot = d phidot`` so ``dalpha(u, v) = d (phid_u phid_v - phid_v
    phid_u) = 0``: the forms are closed on the constraint distribution, and writing the wheel
    translation through rolling (``|v_w| = r thetadot``) before differentiating changes no
    reduced equation.  ``Hu`` itself (unreduced) does change, as the previous test shows.
    """
    model, pv = WMM(params), param_vector(params)
    for q, _, zd in states(5):
        H, C, g = model.reduced(q, zd)
        assert_close(H, deriv.f_H_phys(q, zd, pv), what="H = S^T Hu_phys S")
        assert_close(C @ zd + g, np.ravel(deriv.f_Cg_phys(q, zd, pv)),
                     what="C zd + g = S^T (Hu_phys Sdot zd + V_phys)")


@pytest.mark.parametrize("params", PARAM_SETS[:4], ids=PARAM_IDS[:4])
def test_physical_and_paper_kinetic_energy_agree_on_constraints(
    deriv: Derivation, params: WMMParams
) -> None:
    """On admissible velocities both kinetic energies equal ``WMM().kinetic_energy``."""
    model, pv = WMM(params), param_vector(params)
    for q, _, zd in states(6):
        qd = model.S(q) @ zd
        ke = model.kinetic_energy(q, zd)
        assert_close(deriv.f_T_phys(q, qd, pv), ke, what="T_phys")
        assert_close(deriv.f_T_paper(q, qd, pv), ke, what="T_paper")
