"""The world's and the metrics' edges against their stated contracts and closed forms, for
one-line bugs bench/mutate.py found unnoticed: a physics step that blows up is a divergence
at the next tick (the world is then at that tick), and the internal part of pin forces with a
known squeeze and a known net force."""

from __future__ import annotations

import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from fleet.scenario import load
from fleet.sim.guard import DivergenceError
from fleet.sim.world import World
from payload.metrics import TransportMetrics, pin_metrics, transport_metrics, transport_summary
from robot.base_tracking import unicycle_setpoints
from robot.trajectory import Unicycle

ROOT = Path(__file__).resolve().parent.parent


def test_physics_blowing_up_mid_step_is_a_divergence_at_the_next_tick():
    sc = load(ROOT / "scenarios" / "multi" / "three_lines.yaml",
              ("duration=0.6", "metrics.settle_time=0.3"))
    world = World(sc)
    rest: dict[str, tuple[float, ...]] = {name: (0.0, 0.0, 0.0, 0.0) for name in world.names}
    for _ in range(3):
        world.advance(rest)
    tick = world.tick

    def blow_up(*args, **kwargs):
        raise FloatingPointError("overflow in the middle of a step")

    world.coupling.advance = blow_up  # type: ignore[method-assign]
    with pytest.raises(DivergenceError) as err:
        world.advance(rest)
    assert err.value.tick == tick + 1 == world.tick
    assert err.value.robot == "world" and "FloatingPointError" in err.value.quantity
    assert math.isnan(err.value.value)


@pytest.mark.parametrize("net", [(0.0, 0.0), (3.0, -1.0), (-7.5, 2.0)])
def test_pin_metrics_split_a_known_squeeze_from_a_known_net_force(net):
    """Anchors at (+-L, 0): forces ``(-S, 0)`` and ``(S, 0)`` pull the payload apart (internal,
    norm ``S sqrt 2``); a net force ``F`` shared evenly on top of it is all manipulating."""
    L, S = 0.7, 12.0
    rel = np.array([(L, 0.0), (-L, 0.0)])
    forces = np.array([(S + net[0] / 2, net[1] / 2), (-S + net[0] / 2, net[1] / 2)])
    internal, share = pin_metrics(forces, rel)
    assert internal == pytest.approx(S * math.sqrt(2.0))
    mags = np.hypot(forces[:, 0], forces[:, 1])
    assert share == pytest.approx(mags / mags.sum())


def test_pin_metrics_of_no_force_and_of_no_pins():
    internal, share = pin_metrics(np.zeros((2, 2)), np.array([(0.5, 0.0), (-0.5, 0.0)]))
    assert internal == 0.0 and np.isnan(share).all()
    assert pin_metrics(np.empty((0, 2)), np.empty((0, 2)))[0] == 0.0


def test_the_transport_summary_by_hand():
    """rms, max and mean over a five-tick record, and over ``t >= settle_time``; with no
    settle time the settled figures are the whole run's."""
    t = np.array([0.0, 0.5, 1.0, 1.5, 2.0])
    forces = np.zeros((5, 2, 2))
    forces[:, 0, 0] = [3.0, 4.0, 0.0, 0.0, 5.0]  # robot a pushes along x
    forces[:, 1, 1] = [4.0, 3.0, 0.0, 0.0, 0.0]  # robot b along y
    pos = np.array([0.0, 0.1, 0.2, 0.1, 0.0])
    share = np.array([[3 / 7, 4 / 7], [4 / 7, 3 / 7], [np.nan, np.nan], [np.nan, np.nan],
                      [1.0, 0.0]])
    fe = np.array([[1.0, np.nan], [2.0, np.nan], [2.0, np.nan], [1.0, np.nan], [0.0, 3.0]])
    tm = TransportMetrics(t=t, names=["a", "b"], forces=forces, net_wrench=np.zeros((5, 3)),
                          manipulating=forces, internal=np.zeros_like(forces),
                          internal_norm=np.array([0.0, 1.0, 2.0, 1.0, 0.0]), load_share=share,
                          force_error=fe, position_error=pos, heading_error=np.zeros(5))
    whole = transport_summary(tm)
    late = transport_summary(tm, settle_time=1.0)
    assert whole["payload"]["position_error_max"] == whole["payload"][
        "position_error_max_settled"] == pytest.approx(0.2)
    assert whole["payload"]["position_error_rms"] == pytest.approx(math.sqrt(0.06 / 5))
    assert late["payload"]["position_error_rms_settled"] == pytest.approx(math.sqrt(0.05 / 3))
    assert late["internal_force_max_settled"] == 2.0
    a, b = whole["robots"]["a"], late["robots"]["b"]
    assert a["wrist_force_rms"] == a["wrist_force_rms_settled"] == pytest.approx(
        math.sqrt(50 / 5))
    assert a["load_share_mean"] == pytest.approx((3 / 7 + 4 / 7 + 1.0) / 3)
    assert a["force_error_rms"] == pytest.approx(math.sqrt(10 / 5))
    assert b["force_error_rms"] == b["force_error_rms_settled"] == pytest.approx(3.0)
    assert b["wrist_force_max_settled"] == 0.0 and b["load_share_mean_settled"] == 0.0


def test_a_blow_up_that_left_a_robot_s_state_not_finite_names_that_robot():
    sc = load(ROOT / "scenarios" / "multi" / "three_lines.yaml",
              ("duration=0.6", "metrics.settle_time=0.3"))
    world = World(sc)
    rest: dict[str, tuple[float, ...]] = {name: (0.0, 0.0, 0.0, 0.0) for name in world.names}
    world.advance(rest)
    tick = world.tick

    def blow_up(*args, **kwargs):
        world.bank.zd[1][2] = math.inf  # the second robot's first link rate overflowed
        raise FloatingPointError("overflow")

    world.coupling.advance = blow_up  # type: ignore[method-assign]
    with pytest.raises(DivergenceError) as err:
        world.advance(rest)
    assert (err.value.robot, err.value.quantity) == (world.names[1], "zd")
    assert err.value.tick == tick + 1 and err.value.value == math.inf


def test_transport_metrics_of_a_hand_made_record():
    """Two ticks of two robots: pin forces on the payload are minus the recorded ``F_pin``,
    the position error is the distance to the plan, the heading error wraps to (0, pi]."""
    anchors = np.array([[0.5, 0.0, -0.5, 0.0]] * 2)
    payload = SimpleNamespace(
        t=np.array([0.0, 0.1]), anchors=anchors, com=np.zeros((2, 2)),
        pose=np.array([[0.0, 0.0, 0.1], [0.3, 0.4, 3.0]]),
        pose_des=np.array([[0.0, 0.0, 0.1], [0.0, 0.0, -3.0]]))
    robots = {"a": SimpleNamespace(t=payload.t, F_pin=np.array([[-3.0, 0.0], [-1.0, 0.0]]),
                                   F_des=np.array([[3.0, 0.0], [0.0, 0.0]])),
              "b": SimpleNamespace(t=payload.t, F_pin=np.array([[3.0, 0.0], [-1.0, 0.0]]),
                                   F_des=np.array([[-3.0, 0.0], [1.0, 0.0]]))}
    rec = SimpleNamespace(tracks={"payload": payload}, robot_names=["a", "b"], robots=robots)
    tm = transport_metrics(rec)
    assert tm.forces[0] == pytest.approx(np.array([[3.0, 0.0], [-3.0, 0.0]]))
    assert tm.position_error == pytest.approx((0.0, 0.5))
    assert tm.heading_error == pytest.approx((0.0, 2 * math.pi - 6.0))
    assert tm.internal_norm == pytest.approx((3.0 * math.sqrt(2.0), 0.0), abs=1e-12)
    assert tm.load_share[1] == pytest.approx((0.5, 0.5))
    assert tm.force_error == pytest.approx(np.array([[0.0, 0.0], [1.0, 0.0]]))


def test_the_unicycle_set_points_are_eq_21_of_the_paper():
    """Eq. 21 of the paper at a known error, with ``k1 = 2 xi sqrt(w_r^2 + b v_r^2)``."""
    ref = Unicycle(0.1, 0.05, 0.2, 0.3, 0.1)
    e1, e2, e3 = 0.1, 0.05, 0.2  # the robot at the origin, heading 0
    k2, xi = 5.0, 2.0
    k1 = 2 * xi * math.sqrt(0.1**2 + k2 * 0.3**2)
    v_s, w_s = unicycle_setpoints(0.0, 0.0, 0.0, ref, 1.0, k2, xi)
    assert v_s == pytest.approx(0.3 * math.cos(e3) + k1 * e1)
    assert w_s == pytest.approx(0.1 + k2 * 0.3 * math.sin(e3) / e3 * e2 + k1 * e3)
