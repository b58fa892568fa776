"""The one payload shape type and the obstacle kinds: their outlines, mass properties and
collision shapes, which the payload world, the assembly checks, the view and the report all
use; and the recording's view data that carries them to the view and the report."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pymunk
import pytest

from fleet.recording import load as load_recording
from fleet.scenario import ScenarioError, load, loads
from fleet.sim.runner import run
from payload.obstacles import BoxObstacle, PolygonObstacle, SegmentObstacle
from payload.shape import OUTLINE_POINTS, Box, Circle, Compound, Polygon
from robot.spec import SpecError

ROOT = Path(__file__).resolve().parents[1]
TRI = ((0.0, 0.0), (1.0, 0.0), (0.0, 1.0))


def test_outlines_of_each_shape():
    np.testing.assert_allclose(Box((2.0, 1.0)).outline(),
                               [[-1, -0.5], [1, -0.5], [1, 0.5], [-1, 0.5]])
    disc = np.array(Circle(0.5).outline())
    assert disc.shape == (OUTLINE_POINTS, 2)
    np.testing.assert_allclose(np.hypot(*disc.T), 0.5)
    assert Circle(0.5).round and not Box((1.0, 1.0)).round
    assert Polygon(TRI).outline() == TRI


def test_a_polygon_must_be_convex_and_counter_clockwise():
    with pytest.raises(SpecError, match="counter-clockwise: these are clockwise"):
        Polygon(tuple(reversed(TRI)))
    # a dent: not convex, and the error points to the shape that takes it
    with pytest.raises(SpecError, match="non-convex outline.*kind: compound"):
        Polygon(((0, 0), (2, 0), (1, 0.2), (2, 2), (0, 2)))
    # and so does the scenario's error, at the polygon's key
    sc = (ROOT / "scenarios" / "transport" / "box_corridor.yaml").read_text()
    with pytest.raises(ScenarioError, match=r"payload\.shape\.vertices: .*kind: compound"):
        loads(sc, overrides=["payload.shape={kind: polygon, vertices: [[0, 0], [2, 0], "
                             "[1, 0.2], [2, 2], [0, 2]]}"])


@pytest.mark.parametrize("shape", [Box((1.6, 0.4)), Polygon(((-0.5, -0.2), (0.7, -0.3),
                                                            (0.4, 0.5), (-0.3, 0.4))),
                                   Circle(0.35)])
def test_moment_about_the_centroid_by_the_parallel_axis_theorem(shape):
    # pymunk's moment about the frame origin equals the moment about the centroid plus m d^2
    m = 3.0
    verts = shape.vertices()
    if verts:
        about_origin = pymunk.moment_for_poly(m, verts)
        a = cx = cy = 0.0
        for (x0, y0), (x1, y1) in zip(verts, verts[1:] + verts[:1]):
            cr = x0 * y1 - x1 * y0
            a, cx, cy = a + cr, cx + (x0 + x1) * cr, cy + (y0 + y1) * cr
        d2 = (cx / (3 * a)) ** 2 + (cy / (3 * a)) ** 2
    else:
        about_origin, d2 = 0.5 * m * shape.radius**2, 0.0
    assert shape.moment(m) == pytest.approx(about_origin - m * d2, rel=1e-12)


def test_obstacle_outlines_and_overlaps():
    box = BoxObstacle("b", center=(1.0, 2.0), size=(2.0, 1.0), angle=math.pi / 2)
    out = np.array(box.outline())
    np.testing.assert_allclose(np.ptp(out, axis=0), [1, 2], atol=1e-12)  # length along y now
    np.testing.assert_allclose(out.mean(axis=0), [1, 2], atol=1e-12)
    seg = SegmentObstacle("s", (0.0, 0.0), (2.0, 0.0), radius=0.1)
    np.testing.assert_allclose(np.ptp(np.array(seg.outline()), axis=0), [2.0, 0.2], atol=1e-12)
    assert PolygonObstacle("p", TRI).outline() == TRI
    square = [(0.9, -0.05), (1.1, -0.05), (1.1, 0.05), (0.9, 0.05)]
    assert seg.overlaps(square) and not seg.overlaps([(x, y + 0.3) for x, y in square])
    assert box.overlaps([(0.9, 2.9), (1.1, 2.9), (1.1, 3.1), (0.9, 3.1)])
    assert not box.overlaps([(0.9, 3.1), (1.1, 3.1), (1.1, 3.3), (0.9, 3.3)])


def test_the_recording_says_how_to_draw_its_payload_and_obstacles(tmp_path):
    sc = load(ROOT / "scenarios" / "transport" / "box_corridor.yaml",
              ["duration=0.05", "metrics.settle_time=0.0"])
    run(sc, tmp_path, progress=False)
    view = load_recording(tmp_path).view
    setup = sc.setup
    assert view["payload"]["outline"] == [list(p) for p in setup.payload.shape.outline()]
    assert [o["name"] for o in view["obstacles"]] == [o.name for o in setup.obstacles]
    assert view["obstacles"][0]["outline"] == [list(p) for p in setup.obstacles[0].outline()]
    # the planned paths: every robot's anchor on the planned payload, sampled over the run
    t = view["t"]
    assert t[0] == 0.0 and t[-1] == pytest.approx(sc.duration)
    k = len(t) // 2
    ee, axle, pose = setup.planned(t[k])
    for i, r in enumerate(setup.robots):
        assert view["plans"][r.name]["ee"][k] == list(ee[i])
        assert view["plans"][r.name]["axle"][k] == list(axle[i])
    assert view["payload"]["path"][k] == list(pose)


ELL = Compound((((-0.8, -0.1), (0.8, -0.1), (0.8, 0.1), (-0.8, 0.1)),
                ((0.6, 0.1), (0.8, 0.1), (0.8, 0.9), (0.6, 0.9))))


def test_a_compound_has_the_mass_properties_of_its_pieces_together():
    """An L as two rectangles: area, centroid and the moment about it by the parallel-axis
    theorem, from the rectangles' closed forms; one pymunk body with a shape per piece."""
    m = 12.0
    a1, a2 = 1.6 * 0.2, 0.2 * 0.8
    c1, c2 = np.array([0.0, 0.0]), np.array([0.7, 0.5])
    assert ELL.area() == pytest.approx(a1 + a2, rel=1e-12)
    c = (a1 * c1 + a2 * c2) / (a1 + a2)
    np.testing.assert_allclose(ELL.centroid(), c, rtol=0, atol=1e-12)
    m1, m2 = m * a1 / (a1 + a2), m * a2 / (a1 + a2)
    inertia = (m1 * (1.6**2 + 0.2**2) / 12 + m1 * np.sum((c1 - c) ** 2)
               + m2 * (0.2**2 + 0.8**2) / 12 + m2 * np.sum((c2 - c) ** 2))
    assert ELL.moment(m) == pytest.approx(inertia, rel=1e-12)
    body = pymunk.Body(m, ELL.moment(m))
    assert len(ELL.pymunk_shapes(body)) == 2
    # the quadrature's cells cover the L with its area and centroid
    pts, w = ELL.quadrature()
    assert sum(w) == pytest.approx(ELL.area(), rel=1e-12)
    np.testing.assert_allclose(np.average(pts, axis=0, weights=w), c, atol=1e-12)
    with pytest.raises(SpecError, match="convex polygon"):
        Compound((((0, 0), (1, 0), (0, 1)), ((0, 0), (0, 1), (1, 0))))


def test_a_compound_payload_is_drawn_piece_by_piece_and_old_views_still_read(tmp_path):
    from fleet.output.report import _payload_outlines
    from web.frame import payload_outlines

    sc = load(ROOT / "scenarios" / "transport" / "l_shape.yaml",
              ["duration=0.05", "metrics.settle_time=0.0"])
    run(sc, tmp_path, progress=False)
    view = load_recording(tmp_path).view
    assert view["payload"]["outlines"] == [[list(p) for p in piece] for piece in ELL.pieces()]
    assert view["payload"]["outline"] == [list(p) for p in ELL.vertices()]  # the hull
    for read in (payload_outlines, _payload_outlines):
        assert [o.tolist() for o in read(view)] == view["payload"]["outlines"]
        old = {"payload": {k: v for k, v in view["payload"].items() if k != "outlines"}}
        assert [o.tolist() for o in read(old)] == [view["payload"]["outline"]]
    from fleet.sim.scene_setup import scene_setup

    s = scene_setup(sc)
    assert len(s.outlines) == 2
