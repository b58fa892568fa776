"""The floor's pressure under a payload whose centre of mass is not its centroid, against
statics computed here: a rigid body resting on a rigid floor presses it with a pressure that is
linear over the contact (``p(x) = max(0, a + b . x)``) and whose resultant passes through the
centre of mass. So sliding without turning feels no moment about the centre of mass, three
feet carry the weight statics gives them, robots towing such a payload share the load as the
minimum-norm distribution of a force through its centre of mass, and a centre of mass the
support cannot carry is refused."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fleet.scenario import ScenarioError, from_dict
from payload.friction import Friction
from payload.shape import Box, Circle
from payload.world import PayloadBody, PayloadWorld
from robot.floor import SupportError, contact_shares

MU, G = 0.3, 9.81


# ------------------------------------------------------------------------- the pressure law
@settings(max_examples=200, deadline=None)
@given(st.floats(-0.95, 0.95), st.floats(-0.9, 0.9))
def test_the_pressure_is_linear_where_it_presses_and_its_resultant_is_the_centre_of_mass(u, v):
    shape = Box((2.0, 1.0))
    pts, w = shape.quadrature()
    P, w = np.array(pts), np.array(w) / sum(w)
    com = (0.85 * u, 0.38 * v)  # inside the hull of the cells' centroids
    s = np.array(contact_shares(pts, w, com))
    assert (s >= 0).all()
    assert s.sum() == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(s @ P, com, atol=1e-12)
    # a plane where it presses: p = s / w = a + b . x on the cells that press
    on = s > 0
    A = np.column_stack([np.ones(on.sum()), P[on]])
    coef, *_ = np.linalg.lstsq(A, s[on] / w[on], rcond=None)
    np.testing.assert_allclose(A @ coef, s[on] / w[on], rtol=1e-9, atol=1e-12)
    # and where it does not, the plane would be negative (the body lifts off there)
    assert (coef[0] + P[~on] @ coef[1:] <= 1e-9).all()


def test_at_the_centroid_the_pressure_is_uniform_exactly():
    pts, w = Box((1.6, 0.4)).quadrature()
    assert contact_shares(pts, w, (0.0, 0.0)) == tuple(w)


def test_three_feet_carry_what_statics_gives_them():
    feet = [(-0.5, -0.3), (0.6, -0.2), (0.1, 0.5)]
    com = (0.12, 0.05)
    # statics: sum p = 1, sum p x = com (three equations, three unknowns)
    A = np.array([[1.0, 1.0, 1.0], [f[0] for f in feet], [f[1] for f in feet]])
    want = np.linalg.solve(A, [1.0, *com])
    np.testing.assert_allclose(contact_shares(feet, (1.0, 1.0, 1.0), com), want, atol=1e-14)
    support = Friction(mu=MU, supports=tuple(feet)).support(Box((1.4, 1.2)), com)
    np.testing.assert_allclose(support.shares, want, atol=1e-14)


def test_a_centre_of_mass_outside_the_support_cannot_be_carried():
    with pytest.raises(SupportError, match="outside the support"):
        contact_shares([(-0.5, -0.3), (0.6, -0.2), (0.1, 0.5)], (1.0, 1.0, 1.0), (0.7, 0.5))


# ------------------------------------------------------------------------- in a scenario
def _passive(com, **payload) -> dict:
    return {"name": "p", "duration": 1.0, "metrics": {"settle_time": 0.5}, "robots": [],
            "plan": {"kind": "hold", "pose": [0.0, 0.0, 0.0]},
            "payload": {"shape": {"kind": "box", "size": [1.0, 0.5]}, "mass": 10.0,
                        "com": com, "initial_velocity": [0.3, 0.0, 0.0],
                        "friction": {"mu": MU, **payload}}}


def test_a_centre_of_mass_outside_the_footprint_is_refused_with_its_key():
    with pytest.raises(ScenarioError, match=r"payload\.com: the centre of mass \(0\.7, 0\.1\) is "
                       "outside the support"):
        from_dict(_passive([0.7, 0.1]))
    from_dict(_passive([0.3, 0.1]))  # inside: fine (part of the box lifts off)


def test_feet_whose_shares_miss_the_centre_of_mass_are_refused_with_their_key():
    feet = [[-0.4, -0.2, 1.0], [0.4, -0.2, 1.0], [0.0, 0.2, 2.0]]
    with pytest.raises(ScenarioError, match=r"payload\.friction\.supports: the supports' shares "
                       r"put the weight at \(0, 0\) m"):
        from_dict(_passive([0.1, 0.0], supports=feet))
    from_dict(_passive([0.0, 0.0], supports=feet))  # where they put it: fine
    # without shares the feet carry it as statics says
    sc = from_dict(_passive([0.1, 0.0], supports=[f[:2] for f in feet]))
    shares = sc.setup.belief.support[1]
    np.testing.assert_allclose(np.array(shares) @ np.array([f[:2] for f in feet]), [0.1, 0.0],
                               atol=1e-12)


# --------------------------------------------------------------- a disc sliding and spinning
def _disc_law(R: float, c: float, n_r: int = 60, n_t: int = 120):
    """Points (relative to the centre of mass) and shares of a fine polar grid of a disc of
    radius R whose centre of mass is at (c, 0) from its centre: the linear pressure through
    the centre of mass, p(x) = (1 + 4 c x / R^2) / (pi R^2) (its first moment is c, since the
    disc's second moment is pi R^4 / 4 per axis), independent of the code's quadrature."""
    r = (np.arange(n_r) + 0.5) / n_r * R
    t = (np.arange(n_t) + 0.5) / n_t * 2 * np.pi
    rr, tt = np.meshgrid(r, t, indexing="ij")
    x, y = rr * np.cos(tt), rr * np.sin(tt)
    area = rr * (R / n_r) * (2 * np.pi / n_t)
    p = area * (1.0 + 4.0 * c * x / R**2) / (np.pi * R**2)
    assert (p > 0).all()
    return np.column_stack([x.ravel() - c, y.ravel()]), p.ravel() / p.sum()


def _integrate(rel, p, m, I, v0, w0, h=5e-4, t_end=1.0):
    """The disc's twist (world frame) under Coulomb friction -mu m g p_k u_k / |u_k| at every
    point, by RK4, until it stops; returns the history of (t, x, y, theta) of its centre of
    mass."""
    def f(s):
        vx, vy, w, th = s[3], s[4], s[5], s[2]
        c, sn = math.cos(th), math.sin(th)
        wx, wy = c * rel[:, 0] - sn * rel[:, 1], sn * rel[:, 0] + c * rel[:, 1]
        ux, uy = vx - w * wy, vy + w * wx
        n = np.hypot(ux, uy) + 1e-300
        fx, fy = -(p * ux / n).sum(), -(p * uy / n).sum()
        tz = (wx * (-p * uy / n) - wy * (-p * ux / n)).sum()
        k = MU * m * G
        return np.array([vx, vy, w, k * fx / m, k * fy / m, k * tz / I])

    s = np.array([0.0, 0.0, 0.0, v0, 0.0, w0])
    out, t = [(0.0, 0.0, 0.0, 0.0)], 0.0
    while t < t_end:
        k1 = f(s)
        k2 = f(s + h / 2 * k1)
        k3 = f(s + h / 2 * k2)
        k4 = f(s + h * k3)
        s = s + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        t += h
        out.append((t, s[0], s[1], s[2]))
        if math.hypot(s[3], s[4]) < 1e-3 and abs(s[5]) < 1e-3:
            break
    return np.array(out)


def test_a_disc_with_its_centre_of_mass_off_its_centre_slides_and_turns_as_its_pressure_says():
    """A 10 kg disc (R 0.45 m) with its centre of mass 0.1 m off its centre, thrown at 1 m/s
    and 4 rad/s: its path and turn follow the linear pressure through the centre of mass (a fine
    polar integration here), not a uniform one (whose moment about the centre of mass would act
    even on a pure slide)."""
    R, c, m, I = 0.45, 0.1, 10.0, 0.7  # c within the core (R / 4): all of it presses
    v0, w0 = 1.0, 4.0
    body = PayloadBody(Circle(R), m, inertia=I, com=(c, 0.0), initial_velocity=(v0, 0.0, w0))
    pw = PayloadWorld(body, (0.0, 0.0, 0.0), [], Friction(mu=MU))
    h = 1e-3
    path = []
    for k in range(1000):
        pw.kick([], h / 2)
        pw.apply_friction(h)
        pw.drift(h)
        pw.kick([], h / 2)
        x, y = pw.body.local_to_world((c, 0.0))
        path.append(((k + 1) * h, x - c, y, pw.body.angle))
    path = np.array(path)
    want = _integrate(*_disc_law(R, c), m, I, v0, w0)
    stop_want = want[-1, 0]
    moving = np.nonzero(np.abs(np.diff(path[:, 3])) > 0)[0]
    stop_got = (moving[-1] + 1) * h
    assert stop_got == pytest.approx(stop_want, rel=0.01, abs=2 * h)
    end = path[-1]
    assert end[3] == pytest.approx(want[-1, 3], rel=0.01)  # the total turn
    assert math.hypot(end[1], end[2]) == pytest.approx(math.hypot(want[-1, 1], want[-1, 2]),
                                                       rel=0.01)  # how far it went
    assert math.atan2(end[2], end[1]) == pytest.approx(math.atan2(want[-1, 2], want[-1, 1]),
                                                       abs=0.01)  # and where to
    # a uniform pressure would have sent it elsewhere: the test tells the two laws apart
    rel_u, p_u = _disc_law(R, 0.0)
    uniform = _integrate(rel_u - np.array([c, 0.0]), p_u, m, I, v0, w0)
    assert abs(uniform[-1, 3] - want[-1, 3]) > 0.05 or math.hypot(
        uniform[-1, 1] - want[-1, 1], uniform[-1, 2] - want[-1, 2]) > 0.02


def test_the_passive_disc_reports_when_it_stopped_how_far_it_went_and_turned(tmp_path):
    """scenarios/transport/passive_disc.yaml (no robot): summary.json says when it stopped
    sliding and turning, the distance, the turn and the energy it lost, as an independent
    integration of the uniform pressure's Coulomb friction says (a fine polar grid, RK4)."""
    from pathlib import Path

    from fleet.scenario import load
    from fleet.sim.runner import run

    sc = load(Path(__file__).parents[1] / "scenarios" / "transport" / "passive_disc.yaml")
    res = run(sc, tmp_path, progress=False)
    pay = res.summary["payload"]
    R, m = 0.45, 10.0
    I = m * R * R / 2
    want = _integrate(*_disc_law(R, 0.0), m, I, 1.0, 4.0, h=2e-4)
    stop = want[-1, 0]
    # uniform friction stops a uniform disc's sliding and spinning at the same instant
    # (the code integrates over a quadrature of 128 cells: within 1 % of the continuum)
    assert pay["stop_time_translation"] == pytest.approx(stop, rel=1e-2)
    assert pay["stop_time_rotation"] == pytest.approx(stop, rel=1e-2)
    path = np.hypot(*np.diff(want[:, 1:3], axis=0).T).sum()
    assert pay["distance"] == pytest.approx(path, rel=5e-3)
    assert pay["turn"] == pytest.approx(want[-1, 3], rel=5e-3)
    assert pay["turn_total"] == pytest.approx(want[-1, 3], rel=5e-3)  # one way round
    assert pay["energy_dissipated"] == pytest.approx(0.5 * m * 1.0 + 0.5 * I * 16.0, rel=1e-12)
    assert "position_error_max" not in pay  # no plan to track: not reported as an error
    # and fleet run says so
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-m", "fleet.cli", "run", str(
        Path(__file__).parents[1] / "scenarios" / "transport" / "passive_disc.yaml"),
        "--headless", "-q", "--mode", "inprocess", "--out", str(tmp_path / "cli")],
        capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert (f"payload: slid {pay['distance']:.4g} m and turned {pay['turn']:.4g} rad (in all "
            f"{pay['turn_total']:.4g} rad); stopped sliding at "
            f"{pay['stop_time_translation']:.4g} s and turning at "
            f"{pay['stop_time_rotation']:.4g} s; {pay['energy_dissipated']:.4g} J "
            "dissipated") in r.stdout
