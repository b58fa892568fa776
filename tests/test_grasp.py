"""robot.sharing's grasp matrix, as property tests: the pseudoinverse inverts it, internal
forces move nothing, the minimum-norm distribution makes the wrench, and none of it depends on
the point the moments are taken about."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from robot.pose_path import HoldPose
from robot.sharing import PayloadBelief, SharingContext, distribute, grasp_matrix

coordinate = st.floats(-2.0, 2.0, allow_nan=False)
point = st.tuples(coordinate, coordinate)
force = st.floats(-100.0, 100.0, allow_nan=False)
wrench = st.tuples(force, force, force)


def spread(anchors: np.ndarray) -> float:
    """The largest distance between two anchors (m)."""
    d = anchors[:, None, :] - anchors[None, :, :]
    return float(np.sqrt((d**2).sum(axis=2)).max())


@st.composite
def grasps(draw, min_size: int = 2, max_size: int = 8) -> np.ndarray:
    """N anchors (N, 2), m, at least two of them 5 cm apart or more."""
    a = np.array(draw(st.lists(point, min_size=min_size, max_size=max_size)))
    assume(spread(a) >= 0.05)
    return a


@st.composite
def forces_for(draw, n: int) -> np.ndarray:
    return np.array(draw(st.lists(force, min_size=2 * n, max_size=2 * n)))


@settings(max_examples=200, deadline=None)
@given(grasps())
def test_grasp_matrix_shape_and_its_pseudoinverse_is_a_right_inverse(a):
    n = len(a)
    G = grasp_matrix(a)
    assert G.shape == (3, 2 * n)
    np.testing.assert_allclose(G @ np.linalg.pinv(G), np.eye(3), atol=1e-9)
    # each column is a unit force at an anchor: its force and its moment r x f
    for i, (x, y) in enumerate(a):
        np.testing.assert_array_equal(G[:, 2 * i], [1.0, 0.0, -y])
        np.testing.assert_array_equal(G[:, 2 * i + 1], [0.0, 1.0, x])


@settings(max_examples=200, deadline=None)
@given(grasps().flatmap(lambda a: st.tuples(st.just(a), forces_for(len(a)))))
def test_internal_forces_make_no_net_wrench(case):
    a, f = case
    G = grasp_matrix(a)
    Gp = np.linalg.pinv(G)
    internal = (np.eye(2 * len(a)) - Gp @ G) @ f
    scale = 1.0 + np.abs(f).max() * (1.0 + np.abs(a).max())
    np.testing.assert_allclose(G @ internal, 0.0, atol=1e-9 * scale)
    # and the manipulating part carries the whole wrench
    np.testing.assert_allclose(G @ (Gp @ G @ f), G @ f, atol=1e-9 * scale)


@settings(max_examples=200, deadline=None)
@given(grasps().flatmap(lambda a: st.tuples(st.just(a), forces_for(len(a)))), wrench)
def test_minimum_norm_distribution_reproduces_the_wrench(case, w):
    a, other = case
    G = grasp_matrix(a)
    f = distribute(a, w)
    assert f.shape == (len(a), 2)
    scale = 1.0 + np.abs(w).max()
    np.testing.assert_allclose(G @ f.reshape(-1), w, atol=1e-8 * scale)
    # minimum norm: adding any internal force only makes it larger
    internal = (np.eye(2 * len(a)) - np.linalg.pinv(G) @ G) @ other
    assert np.linalg.norm(f.reshape(-1) + internal) >= np.linalg.norm(f) - 1e-9 * scale
    np.testing.assert_allclose(f.reshape(-1) @ internal, 0.0, atol=1e-7 * scale * (
        1.0 + np.abs(other).max()))


@settings(max_examples=200, deadline=None)
@given(grasps().flatmap(lambda a: st.tuples(st.just(a), forces_for(len(a)))), point)
def test_internal_part_does_not_depend_on_the_reference_point(case, c):
    """Moments about another point add multiples of the force rows to the moment row: the row
    space of G, hence its null space and the internal part of any forces, stay the same (the
    manipulating part too, though the wrench it is read as changes)."""
    a, f = case
    n = 2 * len(a)
    P = np.eye(n) - np.linalg.pinv(grasp_matrix(a)) @ grasp_matrix(a)
    Pc = np.eye(n) - np.linalg.pinv(grasp_matrix(a - np.array(c))) @ grasp_matrix(a - np.array(c))
    np.testing.assert_allclose(P, Pc, atol=1e-9)
    np.testing.assert_allclose(P @ f, Pc @ f, atol=1e-9 * (1.0 + np.abs(f).max()))


def test_grasp_matrix_is_vectorized_over_leading_axes():
    rng = np.random.default_rng(4)
    a = rng.uniform(-1, 1, size=(5, 3, 4, 2))
    G = grasp_matrix(a)
    assert G.shape == (5, 3, 3, 8)
    np.testing.assert_array_equal(G[2, 1], grasp_matrix(a[2, 1]))


def test_two_coincident_anchors_cannot_resist_a_moment():
    G = grasp_matrix(np.array([[0.3, 0.2], [0.3, 0.2]]))
    assert np.linalg.matrix_rank(G) == 2
    f = distribute([[0.3, 0.2], [0.3, 0.2]], (0.0, 0.0, 1.0))
    assert not np.allclose(G @ f.reshape(-1), (0.0, 0.0, 1.0))


def context(anchors: np.ndarray, index: int, com=(0.0, 0.0)) -> SharingContext:
    return SharingContext(
        index=index, plan=HoldPose((0.0, 0.0, 0.0)),
        belief=PayloadBelief(mass=10.0, inertia=1.0, com=com),
        anchors=tuple(map(tuple, anchors)), slot=(0.0, -0.5, 0.0),
    )


@settings(max_examples=200, deadline=None)
@given(grasps(), point, st.integers(0, 7))
def test_internal_direction_is_a_unit_vector_in_the_null_space(a, com, index):
    index %= len(a)
    # anchors apart from their centroid, so that each has a direction to push along
    assume(np.linalg.norm(a - a.mean(axis=0), axis=1).min() > 1e-3)
    ctx = context(a, index, com)
    try:
        d = ctx.internal_direction()
    except ValueError:
        # only where pushing toward the centroid has no internal part at all
        G = grasp_matrix(a - np.array(com))
        c = a.mean(axis=0) - a
        c = (c / np.linalg.norm(c, axis=1, keepdims=True)).reshape(-1)
        assert np.linalg.norm((np.eye(len(c)) - np.linalg.pinv(G) @ G) @ c) < 1e-6
        return
    assert d.shape == (2 * len(a),)
    assert math.isclose(np.linalg.norm(d), 1.0, rel_tol=1e-12)
    np.testing.assert_allclose(grasp_matrix(a - np.array(com)) @ d, 0.0, atol=1e-9)
    # it squeezes: on the whole the anchors are pushed toward their centroid
    c = (a.mean(axis=0) - a).reshape(-1)
    assert d @ c > 0.0


def test_internal_direction_of_a_beam_squeezes_along_it():
    a = np.array([[-0.7, 0.0], [0.7, 0.0]])
    d = context(a, 0).internal_direction()
    np.testing.assert_allclose(d, np.array([1.0, 0.0, -1.0, 0.0]) / math.sqrt(2), atol=1e-12)


def test_share_matrix_rows_are_the_robots_rows_of_the_pseudoinverse():
    a = np.array([[-0.5, -0.3], [0.6, -0.2], [0.0, 0.7]])
    com = (0.05, 0.1)
    Gp = np.linalg.pinv(grasp_matrix(a - np.array(com)))
    for i in range(3):
        np.testing.assert_allclose(context(a, i, com).share_matrix(), Gp[2 * i: 2 * i + 2])


@settings(max_examples=300, deadline=None)
@given(st.lists(point, min_size=1, max_size=8))
def test_the_closed_form_pseudoinverse_is_lapacks_and_a_moore_penrose_inverse(anchors):
    """robot.sharing.grasp_pinv (Python floats in a fixed order, the same bits on any CPU)
    against numpy's SVD-based pinv and the four Penrose conditions."""
    from robot.sharing import grasp_pinv

    a = np.array(anchors, float)
    assume(len(a) == 1 or spread(a) >= 1e-6)  # anchors a micrometre apart at least
    G = grasp_matrix(a)
    P = grasp_pinv(a)
    np.testing.assert_allclose(P, np.linalg.pinv(G), rtol=1e-8, atol=1e-9)
    np.testing.assert_allclose(G @ P @ G, G, atol=1e-9)
    np.testing.assert_allclose(P @ G @ P, P, atol=1e-9)
    np.testing.assert_allclose((G @ P).T, G @ P, atol=1e-9)
    np.testing.assert_allclose((P @ G).T, P @ G, atol=1e-9)


def test_anchors_at_one_point_give_numpys_rank_2_pseudoinverse():
    from robot.sharing import grasp_pinv

    for a in ([(0.0, 0.0), (0.0, 1e-126)], [(0.3, -0.2), (0.3, -0.2), (0.3, -0.2)]):
        np.testing.assert_allclose(grasp_pinv(np.array(a)), np.linalg.pinv(grasp_matrix(
            np.array(a))), rtol=1e-12, atol=1e-12)
