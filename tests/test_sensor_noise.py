"""The sensor noise models against their settings: over a long run each one's mean, standard
deviation and bandwidth are what the scenario says, and a seed gives the same noise in every
time mode (another seed, other noise)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from test_runtime import run_memory, same_bits

from fleet.recording import differences
from fleet.recording import load as load_recording
from fleet.scenario import load
from fleet.sim.runner import run
from fleet.sim.sensors import SensorModel, TrueState
from fleet.sim.world import World
from robot.plant import EEForces
from robot.sensors import BasePoseNoise, JointEncoders, WristNoise, lowpass_gain

ROOT = Path(__file__).resolve().parents[1]
TEST4 = ROOT / "scenarios" / "paper" / "test4.yaml"
TRIANGLE = ROOT / "scenarios" / "transport" / "triangle_arc.yaml"
N = 40_000  # samples of a long run: the mean within 5 standard errors is 2.5 % of a sigma
PERIOD = 1e-3


def series(model, values, part="F"):
    """The readings of ``part`` of one robot with ``model`` for the true ``values`` (one per
    tick, ``PERIOD`` apart), through the world's sensor model."""
    sensors = SensorModel(["a"], seed=3, noise=[(model,)])
    q0, zd0 = (0.0,) * 7, (0.0,) * 4
    out = []
    for k, v in enumerate(values):
        q = tuple(v) if part == "q" else q0
        f = tuple(v) if part == "F" else (0.0, 0.0)
        truth = TrueState(k, k * PERIOD, [q], [zd0], [EEForces(f, (0.0, 0.0))])
        out.append(getattr(sensors.measure(truth)["a"], part))
    return np.array(out)


def check_moments(err, mean, std):
    """Sample mean within 5 standard errors, sample standard deviation within 5 of its own
    (sigma / sqrt(2 N)) of the settings, per column."""
    n = len(err)
    std = np.asarray(std, float)
    assert np.all(np.abs(err.mean(axis=0) - mean) <= 5 * std / math.sqrt(n) + 1e-12)
    assert np.all(np.abs(err.std(axis=0) - std) <= 5 * std / math.sqrt(2 * n) + 1e-12)


def test_the_wrist_sensor_reads_the_truth_plus_its_bias_and_white_noise():
    truth = np.tile([3.0, -1.5], (N, 1))
    got = series(WristNoise(std=(0.5, 0.25), bias=(0.1, -0.2)), truth)
    err = got - truth
    check_moments(err, [0.1, -0.2], [0.5, 0.25])
    # white: no correlation from one tick to the next (within 5 / sqrt(N))
    e = err - err.mean(axis=0)
    lag1 = np.sum(e[1:] * e[:-1], axis=0) / np.sum(e * e, axis=0)
    assert np.all(np.abs(lag1) < 5 / math.sqrt(N))


def test_the_wrist_sensor_bandwidth_is_a_first_order_low_pass_at_its_cut_off():
    fc = 20.0
    tau = 1 / (2 * math.pi * fc)
    # a step: the exact response of tau y' = x - y sampled at the ticks, 63.2 % at t = tau
    step = np.tile([0.0, 0.0], (2000, 1))
    step[1:] = [10.0, -4.0]
    y = series(WristNoise(bandwidth=fc), step)
    t = np.arange(1, 2000) * PERIOD
    np.testing.assert_allclose(y[1:], np.outer(1 - np.exp(-t / tau), [10.0, -4.0]),
                               rtol=1e-9, atol=1e-9)
    # a sine at the cut-off frequency: gain 1/sqrt(2), phase -45 degrees, after the transient
    k = np.arange(N)
    x = np.sin(2 * math.pi * fc * k * PERIOD)
    y = series(WristNoise(bandwidth=fc), np.column_stack([x, 2 * x]))[:, 0]
    late = k > 2000
    basis = np.column_stack([np.sin(2 * math.pi * fc * k * PERIOD),
                             np.cos(2 * math.pi * fc * k * PERIOD)])[late]
    (s, c), *_ = np.linalg.lstsq(basis, y[late], rcond=None)
    # the discrete filter's own response (the tick's force goes in at once: half a tick of
    # lead over the continuous filter), and the continuous filter's -3 dB within 1 %
    a = lowpass_gain(fc, PERIOD)
    h = a / (1 - (1 - a) * np.exp(-2j * math.pi * fc * PERIOD))
    assert math.hypot(s, c) == pytest.approx(abs(h), rel=1e-3)
    assert math.atan2(c, s) == pytest.approx(np.angle(h), abs=1e-3)
    assert abs(h) == pytest.approx(1 / math.sqrt(2), rel=0.01)
    assert math.degrees(np.angle(h)) == pytest.approx(-45 + math.degrees(math.pi * fc * PERIOD),
                                                      abs=0.2)


def test_the_wrist_noise_is_white_after_the_filter_and_keeps_its_settings():
    truth = np.tile([1.0, 2.0], (N, 1))
    err = series(WristNoise(std=(0.3, 0.3), bias=(0.5, 0.0), bandwidth=5.0), truth) - truth
    check_moments(err, [0.5, 0.0], [0.3, 0.3])


def test_joint_encoders_round_to_their_resolution_and_add_their_noise():
    res = 2 * math.pi / 4096
    # slowly turning joints sweep many counts: the rounding error is uniform over one count
    k = np.arange(N)
    q = np.zeros((N, 7))
    q[:, :3] = [1.0, 2.0, 0.3]
    q[:, 3:] = np.outer(k * 1.7e-5, [1.0, -1.3, 0.7, 2.1]) + [0.1, 0.2, 0.3, 0.4]
    got = series(JointEncoders(resolution=res), q, "q")
    err = got[:, 3:] - q[:, 3:]
    assert np.all(np.abs(err) <= res / 2 + 1e-15)
    check_moments(err, 0.0, [res / math.sqrt(12)] * 4)
    counts = got[:, 3:] / res  # whole counts (to the float error of one multiplication)
    np.testing.assert_allclose(counts, np.round(counts), rtol=0, atol=1e-9)
    np.testing.assert_array_equal(got[:, :3], q[:, :3])  # the base pose is not an encoder's
    err = series(JointEncoders(std=2e-3), q, "q")[:, 3:] - q[:, 3:]
    check_moments(err, 0.0, [2e-3] * 4)


def test_base_pose_noise_has_its_standard_deviation_per_component():
    q = np.tile([1.0, 2.0, 0.3, 0.1, 0.2, 0.3, 0.4], (N, 1))
    got = series(BasePoseNoise(std=(0.02, 0.01, 0.005)), q, "q")
    check_moments(got[:, :3] - q[:, :3], 0.0, [0.02, 0.01, 0.005])
    np.testing.assert_array_equal(got[:, 3:], q[:, 3:])


NOISE = ["robots.*.sensors=[{kind: wrist_noise, std: [0.2, 0.2], bias: [0.05, 0.0], "
         "bandwidth: 50}, {kind: joint_encoders, std: 1e-5, resolution: 1e-4}, "
         "{kind: base_pose_noise, std: [1e-4, 1e-4, 1e-4]}]"]
SHORT = ["duration=0.3", "metrics.settle_time=0.1", "time.deadline=30"]


def test_in_a_world_the_readings_are_the_truth_through_the_scenarios_models(tmp_path):
    sc = load(TEST4, ["duration=3", "metrics.settle_time=1",
                      "robots.wmm.sensors=[{kind: wrist_noise, std: [0.4, 0.1], "
                      "bias: [0.2, -0.3]}]"])
    world = World(sc)
    err = []
    for _ in range(world.n_ticks):
        truth = world.true_state().forces[0].measured
        err.append(np.subtract(world.readings()["wmm"].F, truth))
        world.advance({"wmm": (0.0, 0.0, 0.0, 0.0)})
    check_moments(np.array(err), [0.2, -0.3], [0.4, 0.1])


def test_a_filter_state_is_part_of_the_world_checkpoint():
    sc = load(TRIANGLE, [*SHORT, *NOISE])  # pins: forces for the filter to work on
    world = World(sc)
    first = world.names[0]
    push = {n: (0.5, 0.4, 0.1, 0.0) for n in world.names}
    for _ in range(50):
        world.readings()
        world.advance(push)
    snap = world.checkpoint()

    def go_on():
        out = []
        for _ in range(20):
            out.append(world.readings()[first])
            world.advance(push)
        return out

    ahead = go_on()
    world.restore(snap)
    assert go_on() == ahead
    world.restore(snap)
    world.sensors.states[0][0] = ()  # the filter forgotten: the readings differ
    assert go_on()[0].F != ahead[0].F


@pytest.mark.parametrize("path", [TEST4, TRIANGLE])
def test_the_same_seed_gives_the_same_bits_in_lockstep_and_inprocess(tmp_path, path):
    sc = load(path, [*SHORT, *NOISE, "seed=7"])
    rc, codes, _ = run_memory(sc, tmp_path / "lock")
    assert rc == 0 and set(codes.values()) == {0}
    assert run(sc, tmp_path / "inp", progress=False).complete
    a, b = load_recording(tmp_path / "lock"), load_recording(tmp_path / "inp")
    same_bits(a, b)
    assert run(sc, tmp_path / "again", progress=False).complete
    same_bits(a, load_recording(tmp_path / "again"))
    other = load(path, [*SHORT, *NOISE, "seed=8"])
    assert run(other, tmp_path / "other", progress=False).complete
    assert differences(a, load_recording(tmp_path / "other"))  # other noise, other run
    quiet = load(path, SHORT)
    assert run(quiet, tmp_path / "quiet", progress=False).complete
    assert differences(a, load_recording(tmp_path / "quiet"))
