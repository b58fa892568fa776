"""The generated fast forms (robot/_terms.py) against their generator and the reference model."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from robot.model import WMM, WMMParams
from robot.plant import Plant, PlantState, make_disturbance

ROOT = Path(__file__).resolve().parents[1]


def test_committed_terms_are_what_codegen_generates():
    pytest.importorskip("sympy")
    from robot.codegen import generate

    assert (ROOT / "robot" / "_terms.py").read_text() == generate(), (
        "robot/_terms.py is stale: run python -m robot.codegen")


def _reference_rk4(m: WMM, q, zd, tau_m, F, dt):
    """Classic RK4 on the numpy reference model (forward_dynamics, qdot = S zdot)."""
    def f(y):
        qq, zz = y[:7], y[7:]
        return np.concatenate([m.S(qq) @ zz, m.forward_dynamics(qq, zz, tau_m, F)])

    y = np.concatenate([q, zd])
    k1 = f(y)
    k2 = f(y + dt / 2 * k1)
    k3 = f(y + dt / 2 * k2)
    k4 = f(y + dt * k3)
    y = y + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return y[:7], y[7:]


@pytest.mark.parametrize("seed", range(5))
def test_generated_rk4_step_equals_rk4_on_the_reference_model(seed):
    rng = np.random.default_rng(seed)
    p = WMMParams(m1=rng.uniform(1, 4), L_a=rng.uniform(0, 0.3), d=rng.uniform(0, 0.2))
    m, plant = WMM(p), Plant(p)
    q = rng.uniform(-3, 3, 7)
    zd = rng.normal(0, 2, 4)
    tau = rng.normal(0, 2, 4)
    F = rng.normal(0, 10, 2)
    qn, zn = plant.step_lists(0.0, q.tolist(), zd.tolist(), tau.tolist(), 1e-3, tuple(F))
    qr, zr = _reference_rk4(m, q, zd, tau, F, 1e-3)
    np.testing.assert_allclose(qn, qr, rtol=0, atol=1e-12)
    np.testing.assert_allclose(zn, zr, rtol=0, atol=1e-11)


def test_environment_path_equals_the_plain_path_when_its_force_is_constant():
    """rk4_step_env (walls, disturbances evaluated per stage) with a constant disturbance is
    the plain rk4_step with that force."""
    p = WMMParams()
    plain = Plant(p)
    env = Plant(p, disturbances=[make_disturbance("constant", force=[3.0, -2.0])])
    rng = np.random.default_rng(9)
    q, zd = rng.uniform(-2, 2, 7).tolist(), rng.normal(0, 1, 4).tolist()
    tau = [0.2, -0.1, 0.3, 0.05]
    a = plain.step_lists(0.0, q, zd, tau, 1e-3, (3.0, -2.0))
    b = env.step_lists(0.0, q, zd, tau, 1e-3)
    np.testing.assert_allclose(a[0], b[0], rtol=0, atol=1e-15)
    np.testing.assert_allclose(a[1], b[1], rtol=0, atol=1e-13)


def test_numpy_and_list_states_step_alike():
    p = WMMParams()
    plant = Plant(p)
    rng = np.random.default_rng(4)
    q, zd = rng.uniform(-2, 2, 7), rng.normal(0, 1, 4)
    s = plant.step(PlantState(0.0, q, zd), np.array([0.1, 0.2, 0.3, 0.4]), 1e-3)
    qn, zn = plant.step_lists(0.0, q.tolist(), zd.tolist(), [0.1, 0.2, 0.3, 0.4], 1e-3)
    assert s.q.tolist() == qn and s.zd.tolist() == zn
