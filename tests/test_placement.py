"""Automatic placement (``slot: auto``): the base pose it picks holds the anchor exactly at the
stated reach and heading, is clear of the payload, the other bases and the obstacles by the
margin (measured here with pymunk's own point queries, not the placement's geometry), and the
resolved scenario carries the slots so that it reloads to the same setup bit for bit."""

from __future__ import annotations

import copy
import math

import numpy as np
import pymunk
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from fleet.scenario import ScenarioError, from_dict, loads
from fleet.scenario.placement import outline_distance
from fleet.scenario.setup import on_body
from robot.model import WMM

BASE = {
    "name": "auto",
    "duration": 2.0,
    "metrics": {"settle_time": 0.5},
    "payload": {"shape": {"kind": "box", "size": [1.6, 0.2]}, "mass": 10.0},
    "plan": {"kind": "line", "start": [0.0, 0.0, 0.0], "velocity": [0.3, 0.0], "ramp": 1.0},
    "robots": [{"name": "left", "anchor": [-0.7, 0.0]},
               {"name": "right", "slot": "auto", "anchor": [0.7, 0.0]}],
}


def scenario(**changes):
    d = copy.deepcopy(BASE)
    d.update(changes)
    return d


def _poly(vertices):
    body = pymunk.Body(body_type=pymunk.Body.STATIC)
    shape = pymunk.Poly(body, [tuple(v) for v in vertices])
    shape.cache_bb()  # a shape outside a space: its world vertices are computed here
    return shape


def _gap(foot, shape, pose, outline):
    """Distance (m) between a base footprint and the payload at ``pose``, by pymunk queries:
    for convex shapes the nearest points include a vertex of one of them."""
    if shape["kind"] == "circle":
        c = (pose[0], pose[1])
        return _poly(foot).point_query(c).distance - shape["radius"]
    world = [on_body(pose, v) for v in outline]
    a, b = _poly(foot), _poly(world)
    return min(min(b.point_query(v).distance for v in foot),
               min(a.point_query(v).distance for v in world))


def _feet_gap(f1, f2):
    a, b = _poly(f1), _poly(f2)
    return min(min(b.point_query(v).distance for v in f1),
               min(a.point_query(v).distance for v in f2))


def check_placed(sc, margin, reach=None, heading=None):
    """Every auto-placed robot of ``sc`` holds its anchor exactly, at the reach and heading,
    with its base ``margin`` clear of the payload and every other base."""
    setup = sc.setup
    pose = setup.pose0
    outline = setup.payload_outline()
    shape = sc.to_dict()["payload"]["shape"]
    feet = [r.footprint.vertices(r.q0) for r in setup.robots]
    for i, (spec, r) in enumerate(zip(sc.robots, setup.robots, strict=True)):
        if spec.slot is not None:
            continue
        q = np.array(r.q0)
        ee = WMM(r.params).ee_position(q)
        anchor = on_body(pose, spec.anchor)
        assert np.allclose(ee, anchor, atol=1e-12, rtol=0), (ee, anchor)
        p = r.params
        mount = (q[0] + p.L_a * math.cos(q[2]), q[1] + p.L_a * math.sin(q[2]))
        lo, hi = p.reach
        want = reach if reach is not None else 0.5 * (lo + hi)
        assert math.hypot(anchor[0] - mount[0], anchor[1] - mount[1]) == pytest.approx(
            want, abs=2e-9)
        if heading is not None:
            assert r.context.slot[2] == heading
        assert _gap(feet[i], shape, pose, outline) >= margin - 2e-9
        for j in range(len(feet)):
            if j != i:
                assert _feet_gap(feet[i], feet[j]) >= margin - 2e-9


def test_auto_slots_hold_their_anchors_clear_of_the_beam():
    sc = from_dict(scenario())
    check_placed(sc, 0.05)
    # the default heading is the plan's direction of travel (+x)
    assert [r.context.slot[2] for r in sc.setup.robots] == [0.0, 0.0]


def test_heading_reach_and_margin_are_followed():
    d = scenario()
    for r in d["robots"]:
        r["placement"] = {"reach": 0.6, "heading": 0.4, "margin": 0.1}
    check_placed(from_dict(d), 0.1, reach=0.6, heading=0.4)


def test_default_heading_follows_an_arc_plan():
    d = scenario(plan={"kind": "arc", "center": [0.0, 3.0], "radius": 3.0,
                       "start_angle": -1.0, "angular_speed": 0.1, "heading": 0.3})
    sc = from_dict(d)
    tangent = -1.0 + math.pi / 2  # counter-clockwise on the circle
    for r in sc.setup.robots:
        assert r.context.slot[2] == pytest.approx(tangent - 0.3, abs=1e-12)
        assert r.q0[2] == pytest.approx(tangent, abs=1e-12)
    check_placed(sc, 0.05)


def test_initial_phi_fixes_the_base_heading():
    d = scenario()
    d["robots"][1]["initial"] = {"phi": 0.5}
    sc = from_dict(d)
    assert sc.setup.robots[1].q0[2] == 0.5
    check_placed(sc, 0.05)


def test_obstacles_are_kept_clear():
    free = from_dict(scenario()).setup.robots[0].footprint
    q0 = from_dict(scenario()).setup.robots[0].q0
    # an obstacle where the left robot would go: it must go elsewhere
    foot = free.vertices(q0)
    cx = sum(v[0] for v in foot) / 4
    cy = sum(v[1] for v in foot) / 4
    d = scenario(environment={"obstacles": [
        {"kind": "box", "name": "block", "center": [cx, cy], "size": [0.3, 0.3]}]})
    sc = from_dict(d)
    ob = sc.setup.obstacles[0]
    for r in sc.setup.robots:
        verts = r.footprint.vertices(r.q0)
        assert _feet_gap(verts, ob.vertices) >= 0.05 - 2e-9
    check_placed(sc, 0.05)


def test_resolved_scenario_carries_the_slots_and_reloads_bit_for_bit():
    sc = from_dict(scenario())
    d = sc.to_dict()
    assert all(isinstance(r["slot"], list) and len(r["slot"]) == 3 for r in d["robots"])
    text = yaml.safe_dump(d, sort_keys=False)
    again = loads(text)
    assert again.to_dict() == d
    for a, b in zip(sc.setup.robots, again.setup.robots, strict=True):
        assert a.q0 == b.q0 and a.context.slot == b.context.slot
    # given slots are kept as they are
    fixed = scenario()
    fixed["robots"][0]["slot"] = [-0.9, -0.55, 0.0]
    assert from_dict(fixed).to_dict()["robots"][0]["slot"] == [-0.9, -0.55, 0.0]


@pytest.mark.parametrize(("change", "path", "words"), [
    ({"reach": 0.9}, "robots[1].placement.reach", "reach annulus"),
    ({"margin": 2.0}, "robots[1].slot", "auto placement failed"),
])
def test_impossible_placements_say_which_constraint_fails(change, path, words):
    d = scenario()
    d["robots"][1]["placement"] = change
    with pytest.raises(ScenarioError) as e:
        from_dict(d)
    issue = e.value.issues[0]
    assert issue.path == path and words in issue.message


def test_a_crowded_placement_names_what_is_too_close():
    d = scenario(payload={"shape": {"kind": "circle", "radius": 0.3}, "mass": 5.0})
    d["robots"] = [{"name": f"r{k}", "anchor": [0.2 * math.cos(k), 0.2 * math.sin(k)]}
                   for k in range(6)]
    with pytest.raises(ScenarioError) as e:
        from_dict(d)
    msg = str(e.value)
    assert "auto placement failed" in msg and "too close to" in msg
    assert "robot 'r" in msg or "payload's outline" in msg


def test_a_misspelled_auto_is_an_error():
    d = scenario()
    d["robots"][1]["slot"] = "atuo"
    with pytest.raises(ScenarioError, match=r"expected \[x, y, heading\] or auto"):
        from_dict(d)


def test_outline_distance_of_non_convex_polygons():
    # an L-shaped outline and a square in its notch: 0.1 m from both inner edges
    ell = [(0, 0), (2, 0), (2, 1), (1, 1), (1, 2), (0, 2)]
    sq = [(1.1, 1.1), (1.5, 1.1), (1.5, 1.5), (1.1, 1.5)]
    assert outline_distance(sq, ell) == pytest.approx(0.1)
    inside = [(0.2, 0.2), (0.4, 0.2), (0.4, 0.4), (0.2, 0.4)]
    assert outline_distance(inside, ell) == 0.0
    assert outline_distance(ell, inside) == 0.0
    assert outline_distance(sq, [(3.0, 0.0), (3.0, 2.0)]) == pytest.approx(1.5)


# --------------------------------------------------------------------- property: random shapes
shapes = st.one_of(
    st.builds(lambda a, b: {"kind": "box", "size": [a, b]},
              st.floats(0.3, 2.0), st.floats(0.15, 1.2)),
    st.builds(lambda r: {"kind": "circle", "radius": r}, st.floats(0.2, 0.9)),
    st.builds(lambda n, r, rot: {"kind": "polygon", "vertices": [
        [r * math.cos(rot + 2 * math.pi * k / n), r * math.sin(rot + 2 * math.pi * k / n)]
        for k in range(n)]}, st.integers(3, 7), st.floats(0.25, 0.9), st.floats(0, math.pi)),
)


@settings(max_examples=100, deadline=None)
@given(shape=shapes, n=st.integers(1, 4), start=st.floats(0, 2 * math.pi),
       depth=st.floats(0.02, 0.07), reach=st.none() | st.floats(0.3, 0.8),
       heading=st.none() | st.floats(-math.pi, math.pi), margin=st.floats(0.0, 0.1),
       elbow=st.sampled_from(["positive", "negative"]))
def test_random_payloads_and_anchors_are_placed_exactly_or_refused(
        shape, n, start, depth, reach, heading, margin, elbow):
    # anchors evenly around the payload, ``depth`` inside its outline (a ring formation)
    d = scenario(payload={"shape": shape, "mass": 10.0})
    d["robots"] = [{"formation": {"kind": "ring", "count": n, "offset": depth, "start": start},
                    "placement": {"reach": reach, "heading": heading, "margin": margin},
                    "initial": {"elbow": elbow}}]
    try:
        sc = from_dict(d)
    except ScenarioError as e:
        assert any("auto placement failed" in i.message and "too close to" in i.message
                   and i.path == "robots[0].slot" and "member" in i.message
                   for i in e.issues), str(e)
        return
    check_placed(sc, margin, reach=reach, heading=heading)
    for spec, r in zip(sc.robots, sc.setup.robots, strict=True):
        beta = math.remainder(r.q0[6] - r.q0[5], 2 * math.pi)
        assert (beta > 0) == (spec.initial.elbow == "positive")
