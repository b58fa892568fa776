"""payload.metrics.pin_metrics (what the Foxglove scene colours the pins by) against the
grasp-matrix decomposition done with an SVD pseudo-inverse, and against squeezes whose internal
force is known in closed form."""

from __future__ import annotations

import math

import numpy as np

from payload.metrics import pin_metrics
from robot.sharing import grasp_matrix


def test_internal_part_is_the_pseudo_inverse_decomposition():
    rng = np.random.default_rng(11)
    for _ in range(500):
        n = int(rng.integers(1, 9))
        forces = rng.normal(size=(n, 2)) * 10.0 ** rng.uniform(-2, 3)
        rel = rng.normal(size=(n, 2))
        if n > 1 and rng.random() < 0.1:
            rel[:] = rel[0]  # every anchor at one point: G G^T is singular
        G = grasp_matrix(rel)
        f = forces.reshape(-1)
        expected = np.linalg.norm(f - np.linalg.pinv(G) @ (G @ f))
        internal, shares = pin_metrics(forces, rel)
        assert abs(internal - expected) <= 1e-12 * max(1.0, np.linalg.norm(f))
        mag = np.hypot(forces[:, 0], forces[:, 1])
        np.testing.assert_allclose(shares, mag / mag.sum(), rtol=1e-15)


def test_a_pure_squeeze_is_all_internal_and_a_pure_push_has_none():
    rel = np.array([[-0.5, 0.0], [0.5, 0.0]])
    squeeze = np.array([[20.0, 0.0], [-20.0, 0.0]])  # the two pins press towards each other
    internal, shares = pin_metrics(squeeze, rel)
    assert math.isclose(internal, 20.0 * math.sqrt(2.0), rel_tol=1e-15)
    assert shares.tolist() == [0.5, 0.5]
    push = np.array([[3.0, 1.0], [3.0, 1.0]])  # equal forces: a net force, nothing internal
    assert pin_metrics(push, rel)[0] < 1e-14
    # three pins, a net force through the centre of mass plus a known squeeze along the beam
    rel3 = np.array([[-1.0, 0.0], [0.0, 0.0], [1.0, 0.0]])
    forces = np.array([[5.0 + 2.0, 1.0], [5.0, 1.0], [5.0 - 2.0, 1.0]])
    assert math.isclose(pin_metrics(forces, rel3)[0], 2.0 * math.sqrt(2.0), rel_tol=1e-14)


def test_no_force_gives_no_shares():
    internal, shares = pin_metrics(np.zeros((3, 2)), np.eye(3)[:, :2])
    assert internal == 0.0 and np.isnan(shares).all()
    internal, shares = pin_metrics(np.empty((0, 2)), np.empty((0, 2)))
    assert internal == 0.0 and shares.size == 0
