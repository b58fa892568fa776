"""The simulated plant against conservation laws and its own constraints."""

from __future__ import annotations

import numpy as np
import pytest

from robot.ik import UnreachableError, arm_ik, initial_q, mount_point
from robot.model import WMM, WMMParams
from robot.plant import (
    DISTURBANCES,
    Plant,
    PlantState,
    PositionSineForce,
    Wall,
    make_disturbance,
)
from robot.registry import UnknownNameError

UNDAMPED = WMMParams(c_R=0.0, c_L=0.0, c1=0.0, c2=0.0)


def spinning_state(p: WMMParams) -> PlantState:
    q = initial_q(p, (0.0, 0.0), 0.3, (0.6, 0.4))
    return PlantState(0.0, q, np.array([6.0, -2.0, 1.5, -3.0]))


def test_kinetic_energy_conserved_without_damping_or_torque():
    """Passive, undamped robot: relative energy drift below 1e-6 over 10 s at 1 ms (RK4)."""
    plant = Plant(UNDAMPED)
    s = spinning_state(UNDAMPED)
    e0 = plant.energy(s)
    worst = 0.0
    for _ in range(10_000):
        s = plant.step(s, (0.0, 0.0, 0.0, 0.0), 1e-3)
        worst = max(worst, abs(plant.energy(s) - e0) / e0)
    assert worst < 1e-6, worst
    assert s.t == pytest.approx(10.0)


def test_energy_balance_with_damping_and_torques():
    """E(T) - E(0) = integral of (motor power - dissipated power), trapezoid rule."""
    p = WMMParams()
    plant = Plant(p)
    m = WMM(p)
    s = spinning_state(p)
    tau = (0.3, -0.2, 0.5, -0.1)
    stE = m.StE()
    e0 = plant.energy(s)

    def power(st: PlantState) -> float:
        return float(st.zd @ (stE @ np.array(tau))) - m.dissipation(st.q, st.zd)

    work = 0.0
    dt = 1e-3
    p_prev = power(s)
    for _ in range(3000):
        s = plant.step(s, tau, dt)
        p_now = power(s)
        work += 0.5 * dt * (p_prev + p_now)
        p_prev = p_now
    de = plant.energy(s) - e0
    assert abs(de - work) < 1e-5 * max(abs(de), abs(work), 1.0)
    assert abs(de) > 0.1  # something happened


def test_nonholonomic_constraints_hold_along_trajectory():
    """A(q) qdot = 0 along the integrated motion, with qdot from finite differences of q."""
    p = WMMParams()
    plant = Plant(p)
    m = WMM(p)
    s = spinning_state(p)
    worst = 0.0
    dt = 1e-3
    for _ in range(2000):
        n = plant.step(s, (0.4, -0.3, 0.2, 0.1), dt)
        qmid = 0.5 * (s.q + n.q)
        worst = max(worst, np.abs(m.A(qmid) @ ((n.q - s.q) / dt)).max())
        s = n
    assert worst < 1e-6, worst


def test_undamped_wall_contact_conserves_energy():
    """A spring wall with no damping stores and returns energy: robot + wall energy bounded."""
    plant = Plant(UNDAMPED, walls=[Wall((0.0, 0.0), (-1.0, 0.0), 1000.0, name="w")])
    q = initial_q(UNDAMPED, (-1.0, 0.0), 0.0, (-0.1, 0.0))
    s = PlantState(0.0, q, np.array([8.0, 8.0, 0.0, 0.0]))  # driving straight at the wall
    e0 = plant.energy(s)
    touched = False
    worst = 0.0
    for _ in range(2000):
        s = plant.step(s, (0.0, 0.0, 0.0, 0.0), 1e-3)
        f = plant.ee_forces(s)
        touched |= f.penetration[0] > 0
        worst = max(worst, abs(plant.energy(s) - e0) / e0)
    assert touched
    assert worst < 1e-4, worst


def test_wall_force_is_measured_or_not():
    wall = Wall((0.0, 0.125), (0.0, -2.0), 1000.0, damping=5.0, measured=False)
    assert wall.normal == (0.0, -1.0)
    fx, fy, pen = wall.force(0.0, 0.135, 0.0, 0.2)
    assert pen == pytest.approx(0.01)
    assert fy == pytest.approx(-(1000.0 * 0.01 + 5.0 * 0.2))
    assert wall.force(0.0, 0.1, 0.0, 0.0) == (0.0, 0.0, 0.0)
    # moving out fast: damping would pull; the wall only pushes
    assert wall.force(0.0, 0.126, 0.0, -10.0)[1] == 0.0
    p = WMMParams()
    q = initial_q(p, (0.0, 0.0), 0.0, (0.3, 0.135))
    plant = Plant(p, walls=[wall])
    f = plant.ee_forces(PlantState.at_rest(q))
    assert f.measured == (0.0, 0.0)
    assert f.unmeasured[1] == pytest.approx(-10.0)
    with pytest.raises(ValueError):
        Wall((0.0, 0.0), (0.0, 0.0))


def test_disturbances_registry_and_forces():
    d = make_disturbance("position_sine", amplitude=[0.0, 10.0], wavenumber=4.0, axis="x")
    assert isinstance(d, PositionSineForce)
    assert d.at(0.0, (0.3, 0.0), (0.0, 0.0))[1] == pytest.approx(10 * np.sin(1.2))
    c = make_disturbance("constant", force=[1.0, 2.0], start=1.0, stop=2.0)
    assert c.at(0.5, (0, 0), (0, 0)) == (0.0, 0.0)
    assert c.at(1.5, (0, 0), (0, 0)) == (1.0, 2.0)
    ts = make_disturbance("time_sine", amplitude=[2.0, 0.0], frequency=3.0)
    assert ts.at(0.5, (0, 0), (0, 0))[0] == pytest.approx(2 * np.sin(1.5))
    with pytest.raises(UnknownNameError, match="did you mean 'constant'"):
        DISTURBANCES["constnt"]
    with pytest.raises(ValueError, match="already registered"):
        DISTURBANCES.register("constant")(object)


def test_disturbance_enters_the_dynamics_through_J_transpose():
    p = WMMParams()
    m = WMM(p)
    plant = Plant(p, disturbances=[make_disturbance("constant", force=[3.0, -4.0])])
    s = spinning_state(p)
    _, zdd = plant.derivatives(0.0, s.q.tolist(), s.zd.tolist(), (0.0, 0.0, 0.0, 0.0))
    np.testing.assert_allclose(zdd, m.forward_dynamics(s.q, s.zd, np.zeros(4), [3.0, -4.0]),
                               atol=1e-10)


@pytest.mark.parametrize("elbow", [1, -1])
def test_arm_ik_places_the_end_effector(elbow):
    p = WMMParams()
    m = WMM(p)
    q = initial_q(p, (0.2, -0.1), 0.7, (0.5, 0.6), elbow)
    np.testing.assert_allclose(m.ee_position(q), [0.5, 0.6], atol=1e-12)
    np.testing.assert_allclose(m.axle_midpoint(q), [0.2, -0.1], atol=1e-12)
    rel = (q[6] - q[5] + np.pi) % (2 * np.pi) - np.pi
    assert np.sign(rel) == elbow


def test_arm_ik_rejects_unreachable():
    p = WMMParams()
    mount = mount_point(p, (0.0, 0.0), 0.0)
    with pytest.raises(UnreachableError, match="reaches only"):
        arm_ik(p, mount, (5.0, 0.0))
    with pytest.raises(UnreachableError):
        arm_ik(p, mount, (mount[0] + 0.01, mount[1]))
