"""The run as a 3-D scene and plots in Foxglove's well-known schemas, beside the compact channels.

:class:`SceneEncoder` turns a :class:`SceneSetup` (the static geometry of a scenario) and
:class:`Sample` s (the state at one instant) into Foxglove messages, encoded with the official
``foxglove-sdk`` (protobuf, schemas ``foxglove.FrameTransforms`` and ``foxglove.SceneUpdate``)
and JSON for the plots. :class:`SceneTap` feeds it from the recorder's own per-tick fields at
``SceneSetup.rate`` (Hz of simulation time) and writes the messages into the recording; the live
Foxglove bridge (``fleet.runtime.foxglove_bridge``) feeds the same encoder from telemetry.

Topics (world frame, metres, N, floor z = 0, z up):

- ``/tf`` (``foxglove.FrameTransforms``): per robot ``<name>/base`` (at the base centre of mass
  C, yawed by phi), its wheels (a WMM's ``<name>/wheel_right`` and ``<name>/wheel_left``, on the
  axle, pitched by the wheel angles; another kind's as its :class:`robot.kind.Drawing` says),
  ``<name>/link1`` (at the arm mount, yawed by theta_1), ``<name>/link2`` (at the elbow),
  ``<name>/ee`` (the end-effector); and ``payload`` (the payload frame), all under
  ``world``;
- ``/scene/robots`` and ``/scene/static`` (``foxglove.SceneUpdate``, once at the start): the
  robots' parts locked to their frames, the payload outline and anchors in the payload frame;
  obstacles, walls and the plan in the world frame;
- ``/scene/forces`` (every sample): force arrows (pin forces on the payload at the anchors,
  coloured by load share, or the wrist forces at the end-effectors) and wall contact forces,
  and the pins as lines from end-effector to anchor;
- ``/scene/traces`` (once a second): the travelled paths so far;
- ``/plot`` (JSON): per robot the wrist force, load share, end-effector and axle errors; the
  internal force and the payload's position error.
"""

from __future__ import annotations

import colorsys
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from fleet.recording import foxglove_pb as pb
from robot.body import (
    ARM_Z,
    BODY_H,
    BODY_Z,
    EE_RADIUS,
    LINK_H,
    LINK_W,
    PALETTE,
    WHEEL_W,
    BodyParams,
    poses,
)

__all__ = ["SceneEncoder", "SceneSetup", "SceneTap", "Sample", "TOPICS"]

TF_TOPIC = "/tf"
TOPICS = (TF_TOPIC, "/scene/robots", "/scene/static", "/scene/forces", "/scene/traces", "/plot")
WORLD = "world"
PAYLOAD_FRAME = "payload"
TRACE_EVERY = 1.0  # s of simulation time between trace updates
TRACE_STEP = 0.2  # s of simulation time between the points of a trace
TRACE_POINTS = 400  # at most, per trace: older points are thinned out beyond that

# Heights and sizes (m) of the drawn parts: the robot's (robot.body), and the payload's.
EE_D = 2 * EE_RADIUS
PAYLOAD_Z, PAYLOAD_H = 0.20, 0.04

_PLOT_SCHEMA = {
    "title": "fleet.Plot",
    "description": "Plot-friendly values of one instant; SI units.",
    "type": "object",
    "properties": {
        "t": {"type": "number", "description": "simulation time (s)"},
        "robots": {"type": "object", "description": "per robot: force_x, force_y, force (N, "
                   "wrist force on the robot), load_share (-), ee_error, axle_error (m)"},
        "internal_force": {"type": "number", "description": "internal (squeeze) force (N)"},
        "payload_error": {"type": "number", "description": "payload position error (m)"},
    },
}


def robot_colors(n: int) -> list[tuple[float, float, float]]:
    """``n`` distinct RGB colours in [0, 1], the browser view's palette first."""
    out: list[tuple[float, float, float]] = [(r / 255, g / 255, b / 255)
                                             for r, g, b in PALETTE[:n]]
    k = 0
    while len(out) < n:
        out.append(colorsys.hsv_to_rgb((0.61 + 0.618034 * k) % 1.0, 0.75, 0.85))
        k += 1
    return out


def share_color(share: float, n: int) -> tuple[float, float, float]:
    """Blue for no load, yellow for an equal share (1/n), red for twice that or more."""
    if not math.isfinite(share):
        return (0.6, 0.6, 0.6)
    x = min(max(share * n / 2.0, 0.0), 1.0)
    if x < 0.5:
        u = x / 0.5
        return (u, u, 1.0 - u)
    u = (x - 0.5) / 0.5
    return (1.0, 1.0 - u, 0.0)


@dataclass(frozen=True)
class SceneSetup:
    """What does not move: the robots (``names``, kinematic ``body`` parameters), the payload
    ``outline`` (K, 2) (and the ``outlines`` of its convex pieces, a compound's) and each
    robot's ``anchors`` (N, 2), both in the payload frame, the
    ``obstacles`` as world outlines, the plant ``walls`` (name, point, normal), the planned
    paths (``payload_plan`` (K, 2) of the payload frame origin; ``plans`` per robot ``(ee, base)``
    (K, 2) each), ``rate`` (Hz of simulation time) and ``force_scale`` (m of arrow per N)."""

    names: tuple[str, ...]
    body: BodyParams
    rate: float = 30.0
    outline: np.ndarray | None = None
    outlines: tuple[np.ndarray, ...] = ()  # the convex pieces (a compound); (): the outline
    anchors: np.ndarray | None = None
    obstacles: tuple[tuple[str, np.ndarray], ...] = ()
    walls: tuple[tuple[str, tuple[float, float], tuple[float, float]], ...] = ()
    payload_plan: np.ndarray | None = None
    plans: Mapping[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    force_scale: float = 0.02


@dataclass
class Sample:
    """The state at time ``t`` (s), robots in setup order: joint states ``q`` (N, 7; each robot's
    own size in a fleet of several kinds), wrist
    forces ``force`` (N, 2) (N, on the robot), wall contact forces ``wall_force`` (N, W, 2);
    optionally the errors (N,) (m), the payload ``pose`` ``(x, y, theta)``, the world
    ``anchors`` (N, 2), each pin's load ``shares`` (N,), the ``internal`` force (N) and the
    payload's position error (m)."""

    t: float
    q: Any  # arrays, or sequences the encoder turns into arrays
    force: Any
    wall_force: Any = None
    ee_error: Any = None
    axle_error: Any = None
    pose: np.ndarray | None = None
    anchors: np.ndarray | None = None
    shares: np.ndarray | None = None
    internal: float | None = None
    payload_error: float | None = None


class SceneEncoder:
    """Foxglove messages of one run: :meth:`static` once, :meth:`sample` per instant; both give
    ``[(topic, bytes)]``. :meth:`schemas` gives each topic's ``(schema name, schema encoding,
    schema data, message encoding)``."""

    def __init__(self, setup: SceneSetup) -> None:
        import foxglove.messages as fm

        self.fm = fm
        self.setup = setup
        self.n = len(setup.names)
        self.rgb = robot_colors(self.n)
        self.colors = [fm.Color(r=r, g=g, b=b, a=1.0) for r, g, b in self.rgb]
        # every robot's frames: its base, its wheels (a WMM's right and left; its kind's
        # Drawing's), its links and end-effector
        self._wheels = setup.body.wheels()
        self._frames = [(f"{n}/base", *(f"{n}/{w[0]}" for w in wheels), f"{n}/link1",
                         f"{n}/link2", f"{n}/ee") for n, wheels in zip(setup.names, self._wheels)]
        self._tf_heads = [pb.transform_head(parent, child) for f in self._frames
                          for parent, child in zip((WORLD, *(f[0],) * (len(f) - 3), f[-3],
                                                    f[-2]), f)]
        self._tf_heads.append(pb.transform_head(WORLD, PAYLOAD_FRAME))
        b = setup.body
        self._dims = [tuple(float(v) for v in row) for row in zip(b.d, b.b, b.r, b.L_a, b.L1,
                                                                   b.L2)]
        self._pin_rgba = pb.color(6, (0.3, 0.3, 0.3, 1.0))
        self._wall_rgba = pb.color(6, (0.67, 0.08, 0.08, 1.0))
        self._dark_rgba = [pb.color(6, (*(0.6 * c for c in rgb), 1.0)) for rgb in self.rgb]
        brown = pb.color(6, (0.43, 0.31, 0.16, 1.0))
        self._trace_rgba = [pb.color(6, (*rgb, 1.0)) for rgb in self.rgb] * 2 + [brown]
        self._traces: list[list[bytes]] = [[] for _ in range(2 * self.n + 1)]
        self._trace_due = 0.0
        self._point_due = 0.0

    # -- schemas -------------------------------------------------------------------------

    def schemas(self) -> dict[str, tuple[str, str, bytes, str]]:
        fm = self.fm
        out = {}
        for topic in TOPICS:
            if topic == "/plot":
                out[topic] = ("fleet.Plot", "jsonschema", json.dumps(_PLOT_SCHEMA).encode(),
                              "json")
                continue
            cls = fm.FrameTransforms if topic == TF_TOPIC else fm.SceneUpdate
            s = cls.get_schema()
            out[topic] = (s.name, s.encoding, bytes(s.data), "protobuf")
        return out

    # -- helpers -------------------------------------------------------------------------

    def _stamp(self, t: float):
        ns = round(t * 1e9)
        return self.fm.Timestamp(ns // 1_000_000_000, ns % 1_000_000_000)

    def _pose(self, x=0.0, y=0.0, z=0.0, yaw=0.0, roll=0.0):
        fm = self.fm
        if roll:
            q = fm.Quaternion(x=math.sin(roll / 2), y=0.0, z=0.0, w=math.cos(roll / 2))
        else:
            q = fm.Quaternion(x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2))
        return fm.Pose(position=fm.Vector3(x=x, y=y, z=z), orientation=q)

    def _cube(self, size, color, **pose):
        fm = self.fm
        return fm.CubePrimitive(pose=self._pose(**pose), size=fm.Vector3(x=size[0], y=size[1],
                                z=size[2]), color=color)

    def _rgba(self, rgb, a=1.0):
        return self.fm.Color(r=rgb[0], g=rgb[1], b=rgb[2], a=a)

    def _line(self, pts, z, color, kind="strip", thickness=0.01):
        fm = self.fm
        t = fm.LinePrimitiveLineType.LineLoop if kind == "loop" else \
            fm.LinePrimitiveLineType.LineStrip
        return fm.LinePrimitive(type=t, thickness=thickness, color=color, pose=self._pose(),
                                points=[fm.Point3(x=float(p[0]), y=float(p[1]), z=z)
                                        for p in pts])

    def _entity(self, t, frame, eid, locked=False, **prims):
        return self.fm.SceneEntity(timestamp=self._stamp(t), frame_id=frame, id=eid,
                                   frame_locked=locked, **prims)

    # -- once ----------------------------------------------------------------------------

    def static(self, t: float = 0.0) -> list[tuple[str, bytes]]:
        """The robots' parts in their own frames, and everything fixed in the world."""
        fm, s = self.fm, self.setup
        b = s.body
        robots = []
        grey, dark, white = (self._rgba((0.24, 0.24, 0.24)), self._rgba((0.18, 0.18, 0.18)),
                             self._rgba((0.92, 0.92, 0.92)))
        for i, name in enumerate(s.names):
            f = self._frames[i]
            d, La, r = float(b.d[i]), float(b.L_a[i]), float(b.r[i])
            if b.drawings:  # a fleet of several kinds: each robot's box of its kind
                rear, front, width = b.drawings[i].box
            else:
                rear, front = -(d + 0.10), La + 0.06
                width = max(2 * float(b.b[i]) - 2 * WHEEL_W, 0.1)
            col = self.colors[i]
            robots.append(self._entity(t, f[0], f"{name}/base", True, cubes=[
                self._cube((front - rear, width, BODY_H), col, x=(front + rear) / 2, z=BODY_Z),
                self._cube((0.12, 0.03, 0.004), white, x=front - 0.08, z=BODY_Z + BODY_H / 2),
            ], cylinders=[fm.CylinderPrimitive(
                pose=self._pose(x=La, z=(BODY_Z + BODY_H / 2 + ARM_Z) / 2),
                size=fm.Vector3(x=0.06, y=0.06, z=ARM_Z - BODY_Z - BODY_H / 2),
                bottom_scale=1.0, top_scale=1.0, color=grey)]))
            for k, wheel in enumerate(self._wheels[i], 1):
                r = wheel[3]
                robots.append(self._entity(t, f[k], f"{f[k]}", True, cylinders=[
                    fm.CylinderPrimitive(pose=self._pose(roll=math.pi / 2),
                                         size=fm.Vector3(x=2 * r, y=2 * r, z=WHEEL_W),
                                         bottom_scale=1.0, top_scale=1.0, color=dark)],
                    cubes=[self._cube((1.7 * r, WHEEL_W + 0.004, 0.012), white)]))
            for k, length in ((len(f) - 3, float(b.L1[i])), (len(f) - 2, float(b.L2[i]))):
                link_col = self._rgba(tuple(0.75 * c + 0.25 for c in self.rgb[i]))
                robots.append(self._entity(
                    t, f[k], f[k], True,
                    cubes=[self._cube((length, LINK_W, LINK_H), link_col, x=length / 2)],
                    spheres=[fm.SpherePrimitive(pose=self._pose(),
                                                size=fm.Vector3(x=0.06, y=0.06, z=0.06),
                                                color=grey)]))
            robots.append(self._entity(t, f[-1], f[-1], True, spheres=[fm.SpherePrimitive(
                pose=self._pose(), size=fm.Vector3(x=EE_D, y=EE_D, z=EE_D), color=col)]))
        if s.outline is not None:
            robots.append(self._payload_entity(t))
        world = []
        obstacle = self._rgba((0.47, 0.47, 0.51))
        for name, pts in s.obstacles:
            world.append(self._entity(t, WORLD, f"obstacle/{name}",
                                      triangles=[self._prism(pts, 0.0, 0.5, obstacle)],
                                      lines=[self._line(pts, 0.5, dark, "loop")]))
        for name, p, nrm in s.walls:
            n = np.asarray(nrm, float) / np.linalg.norm(nrm)
            c = np.asarray(p, float) - 0.03 * n
            yaw = math.atan2(n[0], -n[1])  # along the wall surface
            world.append(self._entity(t, WORLD, f"wall/{name}", cubes=[self._cube(
                (8.0, 0.06, 0.4), self._rgba((0.59, 0.59, 0.63), 0.8), x=float(c[0]),
                y=float(c[1]), z=0.2, yaw=yaw)]))
        plan = self._rgba((0.6, 0.6, 0.6), 0.8)
        if s.payload_plan is not None and len(s.payload_plan):
            world.append(self._entity(t, WORLD, "plan/payload",
                                      lines=[self._line(s.payload_plan, 0.004, plan)]))
        for i, name in enumerate(s.names):
            if name in s.plans:
                ee, base = s.plans[name]
                pale = self._rgba(tuple(0.5 * c + 0.5 for c in self.rgb[i]), 0.8)
                world.append(self._entity(t, WORLD, f"plan/{name}", lines=[
                    self._line(ee, ARM_Z, pale), self._line(base, 0.005, pale)]))
        return [("/scene/robots", fm.SceneUpdate(entities=robots).encode()),
                ("/scene/static", fm.SceneUpdate(entities=world).encode())]

    def _prism(self, pts, z0, z1, color):
        """Triangles of the convex hull-ordered outline ``pts`` extruded from ``z0`` to ``z1``:
        top cap as a fan, and the sides."""
        fm = self.fm
        pts = [(float(x), float(y)) for x, y in pts]
        tri = []
        for k in range(1, len(pts) - 1):
            tri += [(pts[0], z1), (pts[k], z1), (pts[k + 1], z1)]
        for k in range(len(pts)):
            a, b = pts[k], pts[(k + 1) % len(pts)]
            tri += [(a, z0), (b, z0), (b, z1), (a, z0), (b, z1), (a, z1)]
        return fm.TriangleListPrimitive(pose=self._pose(), color=color, points=[
            fm.Point3(x=p[0], y=p[1], z=z) for p, z in tri])

    def _payload_entity(self, t):
        fm, s = self.fm, self.setup
        wood = self._rgba((0.80, 0.67, 0.43), 0.9)
        spheres = [fm.SpherePrimitive(pose=self._pose(x=float(a[0]), y=float(a[1]), z=ARM_Z),
                                      size=fm.Vector3(x=0.05, y=0.05, z=0.05), color=c)
                   for a, c in zip(s.anchors if s.anchors is not None else (), self.colors)]
        pieces = s.outlines or (s.outline,)
        edge = self._rgba((0.43, 0.31, 0.16))
        return self._entity(t, PAYLOAD_FRAME, "payload", True,
                            triangles=[self._prism(p, PAYLOAD_Z - PAYLOAD_H / 2,
                                                   PAYLOAD_Z + PAYLOAD_H / 2, wood)
                                       for p in pieces],
                            lines=[self._line(p, PAYLOAD_Z + PAYLOAD_H / 2, edge, "loop")
                                   for p in pieces],
                            spheres=spheres)

    # -- every sample --------------------------------------------------------------------

    def frames(self, sample: Sample) -> bytes:
        """``/tf`` at ``sample.t``: every robot's frames and the payload's."""
        sin, cos = math.sin, math.cos
        vals = []
        if self.setup.body.drawings:
            return self._mixed_frames(sample)
        # plain floats: with a handful of robots, numpy's per-call overhead costs more
        for (d, bb, r, la, l1, l2), q in zip(self._dims, np.asarray(sample.q, float).tolist()):
            x, y, phi, th_r, th_l, th1, th2 = q
            h1, h2 = 0.5 * (th1 - phi), 0.5 * (th2 - th1)
            vals += [
                (x, y, 0.0, 0.0, 0.0, sin(0.5 * phi), cos(0.5 * phi)),
                (-d, -bb, r, 0.0, sin(0.5 * th_r), 0.0, cos(0.5 * th_r)),
                (-d, bb, r, 0.0, sin(0.5 * th_l), 0.0, cos(0.5 * th_l)),
                (la, 0.0, ARM_Z, 0.0, 0.0, sin(h1), cos(h1)),
                (l1, 0.0, 0.0, 0.0, 0.0, sin(h2), cos(h2)),
                (l2, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0),
            ]
        if sample.pose is not None:
            px, py, th = (float(v) for v in sample.pose)
            vals.append((px, py, 0.0, 0.0, 0.0, sin(th / 2), cos(th / 2)))
        return pb.frame_transforms(round(sample.t * 1e9), self._tf_heads, vals)

    def _mixed_frames(self, sample: Sample) -> bytes:
        """:meth:`frames` of a fleet of several kinds: each robot's frames from its
        :class:`robot.kind.Drawing` (its wheels where its kind has them)."""
        sin, cos = math.sin, math.cos
        vals = []
        for dr, q in zip(self.setup.body.drawings, sample.q):
            q = [float(v) for v in q]
            x, y, phi, th1, th2 = (q[i] for i in dr.qi)
            h1, h2 = 0.5 * (th1 - phi), 0.5 * (th2 - th1)
            vals.append((x, y, 0.0, 0.0, 0.0, sin(0.5 * phi), cos(0.5 * phi)))
            for _, wx, wy, wr, spin in dr.wheels:
                th = q[spin] if spin >= 0 else 0.0
                vals.append((wx, wy, wr, 0.0, sin(0.5 * th), 0.0, cos(0.5 * th)))
            vals += [(dr.L_a, 0.0, ARM_Z, 0.0, 0.0, sin(h1), cos(h1)),
                     (dr.L1, 0.0, 0.0, 0.0, 0.0, sin(h2), cos(h2)),
                     (dr.L2, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)]
        if sample.pose is not None:
            px, py, th = (float(v) for v in sample.pose)
            vals.append((px, py, 0.0, 0.0, 0.0, sin(th / 2), cos(th / 2)))
        return pb.frame_transforms(round(sample.t * 1e9), self._tf_heads, vals)

    def _arrow(self, start, vec, z, rgba: bytes) -> bytes:
        fx, fy = float(vec[0]), float(vec[1])
        length = math.hypot(fx, fy) * self.setup.force_scale
        head = min(0.05, 0.4 * length)
        yaw = 0.5 * math.atan2(fy, fx)
        return pb.arrow(float(start[0]), float(start[1]), z, math.sin(yaw), math.cos(yaw),
                        max(length - head, 0.0), 0.015, head, 0.04, rgba)

    def forces(self, sample: Sample, ee: np.ndarray) -> bytes:
        """``/scene/forces``: pin forces on the payload at the anchors (or wrist forces at the
        end-effectors without a payload), wall contact forces, and the pins."""
        arrows, lines = [], []
        n = self.n
        ee = np.asarray(ee, float).tolist()
        if sample.anchors is not None:
            shares = sample.shares if sample.shares is not None else np.full(n, np.nan)
            anchors = np.asarray(sample.anchors, float).tolist()
            for i in range(n):
                a = anchors[i]
                rgba = pb.color(6, (*share_color(float(shares[i]), n), 1.0))
                arrows.append(self._arrow(a, -sample.force[i], ARM_Z, rgba))
                pts = pb.point(5, ee[i][0], ee[i][1], ARM_Z) + pb.point(5, a[0], a[1], ARM_Z)
                lines.append(pb.line(2, 0.012, pts, self._pin_rgba))
        else:
            for i in range(n):
                arrows.append(self._arrow(ee[i], sample.force[i], ARM_Z, self._dark_rgba[i]))
        if sample.wall_force is not None:
            for i in range(n):
                for fw in np.asarray(sample.wall_force[i]).reshape(-1, 2):
                    arrows.append(self._arrow(ee[i], fw, ARM_Z + 0.02, self._wall_rgba))
        ent = pb.entity(round(sample.t * 1e9), WORLD, "forces", arrows, lines)
        return pb.scene_update([ent])

    def traces(self, sample: Sample, ee: np.ndarray, axle: np.ndarray) -> bytes | None:
        """``/scene/traces`` once every :data:`TRACE_EVERY` s: every travelled path so far
        (end-effectors, axles, payload), a point every :data:`TRACE_STEP` s, thinned to at
        most :data:`TRACE_POINTS` points."""
        t = sample.t
        if t + 1e-9 >= self._point_due:
            self._point_due = t + TRACE_STEP
            new = [(float(p[0]), float(p[1]), ARM_Z) for p in ee]
            new += [(float(p[0]), float(p[1]), 0.005) for p in axle]
            if sample.pose is not None:
                new.append((float(sample.pose[0]), float(sample.pose[1]), 0.004))
            for tr, p in zip(self._traces, new):
                tr.append(pb.point(5, *p))
                if len(tr) > TRACE_POINTS:
                    del tr[1::2]
        if t + 1e-9 < self._trace_due:
            return None
        self._trace_due = t + TRACE_EVERY
        lines = [pb.line(0, 0.01, b"".join(tr), rgba)
                 for tr, rgba in zip(self._traces, self._trace_rgba) if tr]
        return pb.scene_update([pb.entity(round(t * 1e9), WORLD, "traces", lines=lines)])

    def plot(self, sample: Sample) -> bytes:
        """``/plot``: plot-friendly values, one JSON object."""
        f = [(float(x), float(y)) for x, y in sample.force]
        cols: list[list[float | None]] = [[x for x, _ in f], [y for _, y in f],
                                          [math.hypot(x, y) for x, y in f]]
        keys = ["force_x", "force_y", "force"]
        for key, v in (("load_share", sample.shares), ("ee_error", sample.ee_error),
                       ("axle_error", sample.axle_error)):
            if v is not None:
                keys.append(key)
                cols.append([_finite(x) for x in v])
        robots = {name: dict(zip(keys, vals)) for name, vals in zip(self.setup.names,
                                                                   zip(*cols))}
        out: dict[str, Any] = {"t": sample.t, "robots": robots}
        if sample.internal is not None:
            out["internal_force"] = _finite(sample.internal)
        if sample.payload_error is not None:
            out["payload_error"] = _finite(sample.payload_error)
        return json.dumps(out).encode()

    def sample(self, sample: Sample, ee: Any = None,
               axle: Any = None) -> list[tuple[str, bytes]]:
        """Every per-instant message of ``sample``; ``ee`` and ``axle`` (N, 2), the
        end-effectors and axle midpoints, are computed from ``q`` unless given."""
        if ee is None or axle is None:
            pts = poses(sample.q, self.setup.body)
            ee, axle = pts.ee, pts.axle
        out = [(TF_TOPIC, self.frames(sample)), ("/scene/forces", self.forces(sample, ee)),
               ("/plot", self.plot(sample))]
        tr = self.traces(sample, ee, axle)
        if tr is not None:
            out.append(("/scene/traces", tr))
        return out


def _finite(x: Any) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


class SceneTap:
    """Writes the scene channels of a recording: the recorder hands it every stream's fields of
    one tick at :attr:`rate` (Hz of simulation time) and it writes the encoded messages back
    through :meth:`fleet.recording.Recorder.message`."""

    def __init__(self, setup: SceneSetup) -> None:
        self.setup = setup
        self.rate = float(setup.rate)
        self.encoder = SceneEncoder(setup)
        self._ids: dict[str, int] = {}
        self._rec: Any = None

    def open(self, rec: Any) -> None:
        """Register the channels with ``rec`` and write the static scene at t = 0."""
        self._rec = rec
        for topic, (name, enc, data, msg_enc) in self.encoder.schemas().items():
            self._ids[topic] = rec.channel(topic, name, enc, data, msg_enc)
        for topic, data in self.encoder.static(0.0):
            rec.message(self._ids[topic], 0.0, data)

    def sample(self, t: float, robots: Mapping[str, Mapping[str, Any]],
               tracks: Mapping[str, Mapping[str, Any]]) -> None:
        """One instant from the recorder's per-tick fields (see ``World.record``)."""
        names = self.setup.names
        s = sample_from_fields(t, names, robots, tracks.get("payload"))
        ee = [robots[n]["ee"] for n in names]
        axle = [robots[n]["axle"] for n in names]
        rec, ids = self._rec, self._ids
        for topic, data in self.encoder.sample(s, ee, axle):
            rec.message(ids[topic], t, data)


def sample_from_fields(t: float, names: Sequence[str], robots: Mapping[str, Mapping[str, Any]],
                       payload: Mapping[str, Any] | None) -> Sample:
    """A :class:`Sample` from one tick's recorded fields (robots by name; the payload track)."""
    from payload.metrics import pin_metrics

    rows = [robots[n] for n in names]
    walls = [r.get("wall_force") for r in rows]
    wall_force = None
    if any(w is not None and len(w) for w in walls):
        wall_force = [np.asarray(w, dtype=float).reshape(-1, 2) for w in walls]

    def dist(a: Any, b: Any) -> float:
        return math.hypot(float(a[0]) - float(b[0]), float(a[1]) - float(b[1]))

    s = Sample(t=t, q=[r["q"] for r in rows], force=[r["F_meas"] for r in rows],
               wall_force=wall_force, ee_error=[dist(r["ee"], r["ee_des"]) for r in rows],
               axle_error=[dist(r["axle"], r["axle_des"]) for r in rows])
    if payload is not None:
        s.force = np.array([r["F_pin"] for r in rows], dtype=float).reshape(-1, 2)
        s.pose = np.asarray(payload["pose"], float)
        s.anchors = np.asarray(payload["anchors"], float).reshape(-1, 2)
        # on the payload: the opposite of the pin forces on the robots
        s.internal, s.shares = pin_metrics(-s.force, s.anchors - np.asarray(payload["com"]))
        s.payload_error = float(np.hypot(*(s.pose[:2] - np.asarray(payload["pose_des"])[:2])))
    return s
