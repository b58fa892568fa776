"""The 3-D scene of a run in viser: robots, walls, plans, traces, force arrows, payload.

Everything is created once; a frame only moves what exists. Parts of one shape are batched
across all robots into one instanced mesh (boxes, spheres, cylinders, cones), so a frame is a
handful of messages whatever the number of robots, and unchanged arrays are not sent at all.

World frame, metres; the floor is z = 0.
"""

from __future__ import annotations

import colorsys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from robot.body import (
    ARM_Z,
    BODY_H,
    BODY_TOP,
    BODY_Z,
    EE_RADIUS,
    LINK_H,
    LINK_W,
    PALETTE,
    WHEEL_W,
    BodyParams,
    poses,
    yaw_quaternions,
)
from web import _meshes
from web.frame import Frame, PayloadFrame

__all__ = ["FleetScene", "robot_colors", "WALL_FORCE_COLOR"]

# Heights (m) of the drawn parts above the floor: robot.body's.
MATERIAL = "toon3"

# Lines in pixels: world-thickness lines cost a software renderer about 4x more per segment.
_TRACE = {"thickness": 2.5, "thickness_units": "screen"}
_PLAN = {"thickness": 1.5, "thickness_units": "screen"}

WALL_FORCE_COLOR = (170, 20, 20)
_WHEEL_COLOR = (45, 45, 45)
_SPOKE_COLOR = (235, 235, 235)
_JOINT_COLOR = (60, 60, 60)
_MARK_COLOR = (255, 255, 255)
_WALL_COLOR = (150, 150, 160)
_OBSTACLE_COLOR = (120, 120, 130)
_PAYLOAD_COLOR = (205, 170, 110)
_PAYLOAD_PLAN_COLOR = (150, 150, 150)
_PAYLOAD_TRACE_COLOR = (110, 80, 40)
_LINK_COLORS = {1.0: (40, 170, 60), 2.0: (220, 40, 40)}  # delivered, lost (web.frame)
_LINK_Z = BODY_TOP + 0.25  # above the robots: the network's links
_LINK_SIDE = 0.04  # m: each direction of a link to its own side, so both show


def robot_colors(n: int) -> np.ndarray:
    """``n`` distinct RGB colours (uint8, (n, 3)), the same for the same ``n``."""
    out = list(PALETTE[:n])
    k = 0
    while len(out) < n:
        h = (0.61 + 0.618034 * k) % 1.0
        k += 1
        r, g, b = colorsys.hsv_to_rgb(h, 0.75, 0.85)
        out.append((round(255 * r), round(255 * g), round(255 * b)))
    return np.array(out, dtype=np.uint8)


def _lighter(colors: np.ndarray, amount: float) -> np.ndarray:
    c = colors.astype(float)
    return np.round(c + (255.0 - c) * amount).astype(np.uint8)


def _wire(colors: np.ndarray) -> np.ndarray:
    """sRGB colours as viser's instanced meshes and lines take them (linear): so that a robot
    looks the colour it is given, whatever the renderer's sRGB output conversion."""
    c = np.asarray(colors, float) / 255.0
    return np.round(255.0 * c**2.2).astype(np.uint8)


def _share_colors(shares: np.ndarray) -> np.ndarray:
    """Colours (uint8, (N, 3)) of N load shares: none blue, an equal share (1/N) yellow,
    twice that or more red."""
    shares = np.asarray(shares, float).reshape(-1)
    s = np.clip(np.nan_to_num(shares) * len(shares) / 2.0, 0.0, 1.0)
    r = np.clip(2.0 * s, 0, 1)
    b = np.clip(1.0 - 2.0 * s, 0, 1)
    g = 1.0 - np.abs(2.0 * s - 1.0)
    return np.round(255 * np.column_stack([r, 0.8 * g, b])).astype(np.uint8)


class _Batch:
    """One instanced mesh: per-instance position, orientation, scale and colour arrays that
    are sent only when they changed."""

    def __init__(self, scene: Any, name: str, mesh: tuple[np.ndarray, np.ndarray], n: int,
                 colors: np.ndarray, scales: np.ndarray | None = None,
                 opacity: float | None = None) -> None:
        self.n = n
        self.pos = np.zeros((n, 3), np.float32)
        self.quat = np.tile(np.array([1, 0, 0, 0], np.float32), (n, 1))
        self.scale = (np.ones((n, 3), np.float32) if scales is None
                      else np.asarray(scales, np.float32).reshape(n, 3).copy())
        self.colors = np.asarray(colors, np.uint8).reshape(n, 3).copy()  # sRGB
        self._sent_colors = self.colors.copy()
        self._sent = {"batched_positions": self.pos.copy(), "batched_wxyzs": self.quat.copy(),
                      "batched_scales": self.scale.copy()}
        v, f = mesh
        self.handle = scene.add_batched_meshes_simple(
            name, v, f, batched_wxyzs=self.quat, batched_positions=self.pos,
            batched_scales=self.scale, batched_colors=_wire(self.colors), lod="off",
            cast_shadow=False, receive_shadow=False, opacity=opacity, material=MATERIAL,
        )

    def send(self) -> None:
        """Send the arrays that changed since the last send (compared here: cheaper than
        viser's own check, which casts and inspects types first)."""
        h = self.handle
        sent = self._sent
        for name, arr in (("batched_positions", self.pos), ("batched_wxyzs", self.quat),
                          ("batched_scales", self.scale)):
            if not np.array_equal(arr, sent[name]):
                sent[name] = arr.copy()
                setattr(h, name, arr)
        if not np.array_equal(self.colors, self._sent_colors):
            self._sent_colors = self.colors.copy()
            h.batched_colors = _wire(self.colors)


@dataclass
class _Slots:
    """Instance ranges of one kind of part in a batch."""

    start: int
    count: int

    @property
    def sl(self) -> slice:
        return slice(self.start, self.start + self.count)


class _Allocator:
    def __init__(self) -> None:
        self.n = 0
        self.colors: list[np.ndarray] = []
        self.scales: list[np.ndarray] = []

    def take(self, colors: Any, scales: Any) -> _Slots:
        """Slots for ``colors`` (K, 3) or one colour, each of ``scales`` (K, 3), one scale
        or one number."""
        colors = np.asarray(colors, np.uint8).reshape(-1, 3)
        scales = np.broadcast_to(np.asarray(scales, np.float32), (len(colors), 3))
        s = _Slots(self.n, len(colors))
        self.n += len(colors)
        self.colors.append(colors)
        self.scales.append(scales)
        return s

    def batch(self, scene: Any, name: str, mesh: tuple[np.ndarray, np.ndarray],
              opacity: float | None = None) -> _Batch:
        return _Batch(scene, name, mesh, self.n, np.concatenate(self.colors),
                      np.concatenate(self.scales), opacity=opacity)


def _segments(paths: Sequence[np.ndarray], colors: Any, z: float
              ) -> tuple[np.ndarray, np.ndarray]:
    """Line segments (S, 2, 3) and their colours (S, 2, 3) joining each path's points."""
    pts, cols = [], []
    for xy, c in zip(paths, colors):
        xy = np.asarray(xy, float).reshape(-1, 2)
        if len(xy) < 2:
            continue
        p = np.column_stack([xy, np.full(len(xy), z)])
        pts.append(np.stack([p[:-1], p[1:]], axis=1))
        cols.append(np.broadcast_to(_wire(c), (len(xy) - 1, 2, 3)))
    if not pts:  # viser needs at least one segment: a degenerate one, invisible
        return np.zeros((1, 2, 3), np.float32), np.zeros((1, 2, 3), np.uint8)
    return np.concatenate(pts).astype(np.float32), np.concatenate(cols)


class FleetScene:
    """The scene of one run on a viser server.

    ``names`` and ``params`` (each robot's ``params`` mapping of the resolved scenario) fix
    the robots and their order; ``walls`` are the scenario's wall mappings (``point``,
    ``normal``, ``name``); ``plans`` maps each robot to its desired ``(ee, base)`` paths as
    (K, 2) arrays. ``root`` prefixes every node name.
    """

    def __init__(self, server: Any, names: Sequence[str], params: Sequence[Mapping[str, Any]],
                 walls: Sequence[Mapping[str, Any]] = (),
                 plans: Mapping[str, tuple[np.ndarray, np.ndarray]] | None = None,
                 root: str = "/fleet",
                 payload: np.ndarray | Sequence[np.ndarray] | None = None,
                 payload_plan: np.ndarray | None = None,
                 obstacles: Sequence[tuple[str, np.ndarray]] = (),
                 colors: np.ndarray | None = None,
                 payload_color: tuple[int, int, int] = _PAYLOAD_COLOR,
                 floor: bool = True) -> None:
        self.server = server
        self.scene = server.scene
        self.names = list(names)
        self.n = n = len(self.names)
        self.body = BodyParams.from_params(params)
        self.colors = (robot_colors(n) if colors is None
                       else np.asarray(colors, np.uint8).reshape(n, 3))
        self.payload_color = payload_color
        self._floor = floor
        self.walls = [dict(w) for w in walls]
        self.root = root
        self.force_scale = 0.02  # m of arrow per N
        self.plans = plans or {}
        self.obstacles = [(name, np.asarray(pts, float)) for name, pts in obstacles]
        self.payload_plan = (np.empty((0, 2)) if payload_plan is None
                             else np.asarray(payload_plan, float).reshape(-1, 2))
        self._extent = self._compute_extent()

        b = self.body
        box = b.boxes()  # each robot's base box of its kind: rear, front, width about C
        rear, front = box[:, 0], box[:, 1]
        body_len = front - rear
        body_w = box[:, 2]
        self._body_offset = (front + rear) / 2  # along the heading, from C
        # every wheel of every robot (a WMM's right and left; its kind's), robot after robot
        wheels = b.wheels()
        r = np.array([w[3] for ws in wheels for w in ws], float)  # each wheel's radius
        self._wheel_r = r
        nw = len(r)

        boxes = _Allocator()
        self.s_body = boxes.take(self.colors, np.column_stack(
            [body_len, body_w, np.full(n, BODY_H)]))
        self.s_spoke = boxes.take(np.tile(_SPOKE_COLOR, (2 * nw, 1)), np.column_stack(
            [np.repeat(1.7 * r, 2), np.full(2 * nw, WHEEL_W + 0.004), np.full(2 * nw, 0.012)]))
        link_colors = np.repeat(_lighter(self.colors, 0.25), 2, axis=0)
        lengths = np.column_stack([b.L1, b.L2]).reshape(-1)
        self.s_link = boxes.take(link_colors, np.column_stack(
            [lengths, np.full(2 * n, LINK_W), np.full(2 * n, LINK_H)]))
        self.boxes = boxes.batch(self.scene, f"{root}/robots/boxes", _meshes.box())

        cones = _Allocator()  # the heading marks, then the arrow heads
        self.s_mark = cones.take(np.tile(_MARK_COLOR, (n, 1)), (0.12, 0.16, 0.004))
        n_walls = len(self.walls)
        self._n_arrows = n * (1 + n_walls)
        arrow_colors = np.concatenate([
            (self.colors * 0.6).astype(np.uint8),  # wrist forces: a darker robot colour
            np.tile(WALL_FORCE_COLOR, (n * n_walls, 1)),
        ]).astype(np.uint8)
        self.s_head = cones.take(arrow_colors, 0.0)
        self.cones = cones.batch(self.scene, f"{root}/robots/cones", _meshes.cone())

        cyl_x = _Allocator()  # arrow shafts, along x
        self.s_shaft = cyl_x.take(arrow_colors, 0.0)
        self.shafts = cyl_x.batch(self.scene, f"{root}/forces/shafts", _meshes.cylinder(axis=0))

        cyl_y = _Allocator()  # wheels, axle along y
        self.s_wheel = cyl_y.take(np.tile(_WHEEL_COLOR, (nw, 1)), np.column_stack(
            [2 * r, np.full(nw, WHEEL_W), 2 * r]))
        self.wheels = cyl_y.batch(self.scene, f"{root}/robots/wheels", _meshes.cylinder(axis=1))

        cyl_z = _Allocator()  # the arm's mount posts
        self.s_post = cyl_z.take(np.tile(_JOINT_COLOR, (n, 1)),
                                 (0.06, 0.06, ARM_Z - BODY_TOP))
        self.posts = cyl_z.batch(self.scene, f"{root}/robots/posts", _meshes.cylinder(axis=2))

        spheres = _Allocator()
        self.s_joint = spheres.take(np.tile(_JOINT_COLOR, (2 * n, 1)), 0.06)
        self.s_ee = spheres.take(self.colors, 2 * EE_RADIUS)
        self.spheres = spheres.batch(self.scene, f"{root}/robots/spheres", _meshes.sphere())

        self._add_static()
        self.plan_visible = True
        self.traces_visible = True
        self._trace_ee = self.scene.add_line_segments(
            f"{root}/traces/ee", *_segments([], self.colors, ARM_Z), **_TRACE)
        self._trace_base = self.scene.add_line_segments(
            f"{root}/traces/base", *_segments([], self.colors, 0.005), **_TRACE)
        # the network's links, drawn from a frame that has them (comms)
        self._links = self.scene.add_line_segments(
            f"{root}/links", *_segments([], self.colors, _LINK_Z), thickness=3.0,
            thickness_units="screen")
        self._payload: _PayloadLayer | None = None
        self._trace_payload = None
        if payload is not None:
            self._payload = _PayloadLayer(self.scene, f"{root}/payload", payload, n,
                                          payload_color)
            self._trace_payload = self.scene.add_line_segments(
                f"{root}/traces/payload", *_segments([], _PAYLOAD_TRACE_COLOR, 0.004),
                **_TRACE)

    # -- static parts -----------------------------------------------------------------------

    def _compute_extent(self) -> tuple[float, float, float, float]:
        pts = [np.zeros((1, 2))]
        for ee, base in self.plans.values():
            pts += [np.asarray(ee).reshape(-1, 2), np.asarray(base).reshape(-1, 2)]
        for w in self.walls:
            pts.append(np.asarray(w["point"], float).reshape(1, 2))
        pts += [o for _, o in self.obstacles] + [self.payload_plan]
        p = np.concatenate(pts)
        lo, hi = p.min(axis=0) - 1.0, p.max(axis=0) + 1.0
        return float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1])

    def plan_points(self) -> np.ndarray:
        """Floor points (M, 2) (m) of the whole plan: every robot's planned paths, the
        payload's, and the obstacles."""
        pts = [np.zeros((0, 2))]
        for ee, base in self.plans.values():
            pts += [np.asarray(ee).reshape(-1, 2), np.asarray(base).reshape(-1, 2)]
        pts += [o for _, o in self.obstacles] + [self.payload_plan]
        p = np.concatenate(pts)
        return p if len(p) else np.zeros((1, 2))

    def floor_points(self, frame: Frame) -> np.ndarray:
        """Floor points (M, 2) (m) of every robot (body centre, wheels, end-effector) and of
        the payload's outline in ``frame``."""
        p = poses(frame.q, self.body)
        pts = [p.centre, p.ee, p.wheels, p.axle]
        if frame.payload is not None and self._payload is not None:
            pts.append(self._payload.outline_at(frame.payload.pose))
        return np.concatenate([np.asarray(x, float).reshape(-1, 2) for x in pts])

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """``(x_min, x_max, y_min, y_max)`` (m) of the plans and walls, with a 1 m margin."""
        return self._extent

    def _add_static(self) -> None:
        x0, x1, y0, y1 = self._extent
        cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
        size = max(x1 - x0, y1 - y0)
        if self._floor:
            self.scene.add_grid(f"{self.root}/floor", width=x1 - x0 + 2,
                                height=y1 - y0 + 2,
                                position=(round(cx), round(cy), 0.0), cell_size=0.5,
                                section_size=1.0, plane="xy")
        for w in self.walls:
            p = np.asarray(w["point"], float)
            nrm = np.asarray(w["normal"], float)
            nrm = nrm / np.linalg.norm(nrm)
            along = np.array([-nrm[1], nrm[0]])
            # The wall is the half-plane behind its surface (against the normal).
            c = p - 0.03 * nrm + along * float(np.dot(np.array([cx, cy]) - p, along))
            yaw = float(np.arctan2(along[1], along[0]))
            self.scene.add_box(
                f"{self.root}/walls/{w.get('name', 'wall')}", color=_WALL_COLOR,
                dimensions=(2 * size, 0.06, 0.3), position=(c[0], c[1], 0.15),
                wxyz=tuple(yaw_quaternions(np.array([yaw]))[0]), opacity=0.7,
                cast_shadow=False, receive_shadow=False,
            )
        for name, outline in self.obstacles:
            v, f = _meshes.prism(_ccw(outline), 0.25)
            self.scene.add_mesh_simple(
                f"{self.root}/obstacles/{name}", v, f, color=_OBSTACLE_COLOR,
                material=MATERIAL, flat_shading=True, position=(0.0, 0.0, 0.125),
                cast_shadow=False, receive_shadow=False)
        self._plan_payload = self.scene.add_line_segments(
            f"{self.root}/plan/payload",
            *_segments([self.payload_plan], np.array([_PAYLOAD_PLAN_COLOR]), 0.002),
            **_PLAN)
        ee_paths = [self.plans.get(nm, (np.empty((0, 2)),) * 2)[0] for nm in self.names]
        base_paths = [self.plans.get(nm, (np.empty((0, 2)),) * 2)[1] for nm in self.names]
        pale = _lighter(self.colors, 0.55)
        self._plan_ee = self.scene.add_line_segments(
            f"{self.root}/plan/ee", *_segments(ee_paths, pale, ARM_Z - 0.01), **_PLAN)
        self._plan_base = self.scene.add_line_segments(
            f"{self.root}/plan/base", *_segments(base_paths, pale, 0.003), **_PLAN)

    def set_plan_visible(self, visible: bool) -> None:
        v = bool(visible)
        self._plan_ee.visible = self._plan_base.visible = self._plan_payload.visible = v

    def set_traces_visible(self, visible: bool) -> None:
        self.traces_visible = v = bool(visible)
        self._trace_ee.visible = self._trace_base.visible = v
        if self._trace_payload is not None:
            self._trace_payload.visible = v

    def set_traces(self, ee: Sequence[np.ndarray], base: Sequence[np.ndarray],
                   payload: np.ndarray | None = None) -> None:
        """The travelled end-effector and axle paths, (K, 2) per robot, and the payload's."""
        self._trace_ee.points, self._trace_ee.colors = _segments(ee, self.colors, ARM_Z)
        self._trace_base.points, self._trace_base.colors = _segments(base, self.colors, 0.006)
        if payload is not None and self._trace_payload is not None:
            tp = self._trace_payload
            tp.points, tp.colors = _segments([payload], np.array([_PAYLOAD_TRACE_COLOR]), 0.004)

    # -- one frame ---------------------------------------------------------------------------

    def update(self, frame: Frame) -> None:
        """Move every part to ``frame``; nothing is created or removed."""
        n = self.n
        p = poses(frame.q, self.body)
        phi = p.phi
        h = np.column_stack([np.cos(phi), np.sin(phi)])
        q_yaw = yaw_quaternions(phi)

        B = self.boxes
        sl = self.s_body.sl
        B.pos[sl, :2] = p.centre + self._body_offset[:, None] * h
        B.pos[sl, 2] = BODY_Z
        B.quat[sl] = q_yaw
        # Two crossed spokes per wheel (every wheel of every robot, a WMM's right then left),
        # each at theta and theta + 90 deg, on the wheel's outside face.
        r = self._wheel_r
        assert p.wheels is not None and p.wheel_angle is not None and p.wheel_robot is not None
        wheel_xy, wheel_th, owner = p.wheels, p.wheel_angle, p.wheel_robot
        nw = len(r)
        wheel_phi = phi[owner]
        sl = self.s_spoke.sl
        spoke_xy = np.repeat(wheel_xy, 2, axis=0)
        nrm = np.column_stack([-np.sin(phi), np.cos(phi)])[owner]
        c = p.centre[owner]
        side = np.sign(np.einsum("ij,ij->i", wheel_xy - c, nrm))  # which side of the base
        side[side == 0] = 1.0
        B.pos[sl, :2] = spoke_xy + (np.repeat(side, 2) * 0.002)[:, None] * np.repeat(nrm, 2,
                                                                                   axis=0)
        B.pos[sl, 2] = np.repeat(r, 2)
        spoke_th = np.repeat(wheel_th, 2) + np.tile([0, np.pi / 2], nw)
        B.quat[sl] = yaw_quaternions(np.repeat(wheel_phi, 2), spoke_th)
        sl = self.s_link.sl
        mids = np.stack([(p.mount + p.elbow) / 2, (p.elbow + p.ee) / 2], axis=1).reshape(-1, 2)
        B.pos[sl, :2] = mids
        B.pos[sl, 2] = np.tile([ARM_Z, ARM_Z + LINK_H], n)
        B.quat[sl] = yaw_quaternions(np.column_stack([p.theta1, p.theta2]).reshape(-1))
        B.send()

        W = self.wheels
        sl = self.s_wheel.sl
        W.pos[sl, :2] = wheel_xy
        W.pos[sl, 2] = r
        W.quat[sl] = yaw_quaternions(wheel_phi, wheel_th)
        W.send()

        P = self.posts
        P.pos[:, :2] = p.mount
        P.pos[:, 2] = (BODY_TOP + ARM_Z) / 2
        P.send()

        S = self.spheres
        sl = self.s_joint.sl
        S.pos[sl, :2] = np.stack([p.mount, p.elbow], axis=1).reshape(-1, 2)
        S.pos[sl, 2] = np.tile([ARM_Z, ARM_Z + LINK_H / 2], n)
        sl = self.s_ee.sl
        S.pos[sl, :2] = p.ee
        S.pos[sl, 2] = ARM_Z + LINK_H
        S.send()

        C = self.cones
        sl = self.s_mark.sl
        C.pos[sl, :2] = p.centre - 0.10 * h  # a flat white arrow on the body, pointing ahead
        C.pos[sl, 2] = BODY_TOP + 0.003
        C.quat[sl] = q_yaw
        self._update_arrows(p.ee, frame)
        C.send()
        self.shafts.send()

        if frame.payload is not None and self._payload is not None:
            self._payload.update(frame.payload, self.force_scale)
        if frame.links is not None:
            self._links.points, self._links.colors = _link_segments(p.centre, frame.links)

    def _update_arrows(self, ee: np.ndarray, frame: Frame) -> None:
        n = self.n
        starts = np.repeat(ee, 1 + len(self.walls), axis=0).reshape(n, -1, 2)
        vec = np.zeros_like(starts)
        if frame.wrist is not None and self._payload is None:
            # with a payload the pin arrows (on the payload, by load share) tell the same
            vec[:, 0] = frame.wrist
        if frame.wall is not None and len(self.walls):
            vec[:, 1:] = np.asarray(frame.wall).reshape(n, len(self.walls), 2)
        # Order: all wrist arrows, then all wall arrows (as the colours were allocated).
        starts = np.concatenate([starts[:, 0], starts[:, 1:].reshape(-1, 2)])
        vec = np.concatenate([vec[:, 0], vec[:, 1:].reshape(-1, 2)])
        _place_arrows(self.shafts, self.s_shaft.sl, self.cones, self.s_head.sl,
                      starts, vec * self.force_scale, ARM_Z + LINK_H)


def _link_segments(centres: np.ndarray, links: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Line segments (S, 2, 3) and colours from each link's sender to its receiver (their
    base centres, above the robots), each direction shifted to its right."""
    pts, cols = [], []
    for a, b, state in np.asarray(links, float).reshape(-1, 3):
        p0, p1 = centres[int(a)], centres[int(b)]
        d = p1 - p0
        norm = float(np.hypot(d[0], d[1]))
        if norm < 1e-9:
            continue
        side = np.array([d[1], -d[0]]) / norm * _LINK_SIDE
        pts.append([[*(p0 + side), _LINK_Z], [*(p1 + side), _LINK_Z]])
        cols.append([_LINK_COLORS.get(float(state), (120, 120, 120))] * 2)
    if not pts:
        return np.zeros((1, 2, 3), np.float32), np.zeros((1, 2, 3), np.uint8)
    return np.array(pts, np.float32), np.array(cols, np.uint8)


def _ccw(outline: np.ndarray) -> np.ndarray:
    xy = np.asarray(outline, float).reshape(-1, 2)
    x, y = xy[:, 0], xy[:, 1]
    area = 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))
    return xy if area >= 0 else xy[::-1]


def _place_arrows(shafts: _Batch, s_sl: slice, heads: _Batch, h_sl: slice,
                  starts: np.ndarray, vec: np.ndarray, z: float) -> None:
    """Arrows from ``starts`` (M, 2) along ``vec`` (M, 2) (m) at height ``z``; a zero arrow
    gets zero scale and so disappears."""
    length = np.hypot(vec[:, 0], vec[:, 1])
    yaw = np.arctan2(vec[:, 1], vec[:, 0])
    head = np.minimum(0.35 * length, 0.1)
    shaft = length - head
    u = np.column_stack([np.cos(yaw), np.sin(yaw)])
    q = yaw_quaternions(yaw)
    radius = np.where(length > 1e-4, 0.018, 0.0)
    shafts.pos[s_sl, :2] = starts + u * (shaft / 2)[:, None]
    shafts.pos[s_sl, 2] = z
    shafts.quat[s_sl] = q
    shafts.scale[s_sl] = np.column_stack([shaft, 2 * radius, 2 * radius])
    heads.pos[h_sl, :2] = starts + u * shaft[:, None]
    heads.pos[h_sl, 2] = z
    heads.quat[h_sl] = q
    heads.scale[h_sl] = np.column_stack([head, 4 * radius, 4 * radius])


class _PayloadLayer:
    """The payload: a slab of its shape at arm height (one node, moved as a whole), the
    anchors, the pin joints (short vertical pins) and the pin forces on the payload, coloured
    by load share (blue: none, yellow: an equal share of two, red: all of it)."""

    THICKNESS = 0.03

    def __init__(self, scene: Any, root: str, outline: np.ndarray | Sequence[np.ndarray],
                 n: int, color: tuple[int, int, int] = _PAYLOAD_COLOR) -> None:
        self.z = ARM_Z + LINK_H - 0.01
        # one slab per convex piece (a compound payload), in one mesh
        pieces = [outline] if isinstance(outline, np.ndarray) else list(outline)
        self.outline = np.concatenate([np.asarray(p, float).reshape(-1, 2) for p in pieces])
        vs, fs, off = [], [], 0
        for piece in pieces:
            pv, pf = _meshes.prism(_ccw(piece), self.THICKNESS)
            vs.append(pv)
            fs.append(pf + off)
            off += len(pv)
        v, f = np.concatenate(vs), np.concatenate(fs)
        self.slab = scene.add_mesh_simple(
            f"{root}/body", v, f, color=color, material=MATERIAL, opacity=0.85,
            flat_shading=True, cast_shadow=False, receive_shadow=False,
            position=(0.0, 0.0, self.z),
        )
        self.n = n
        spheres = _Allocator()
        self.s_anchor = spheres.take(np.tile(_JOINT_COLOR, (n, 1)), 0.035)
        self.anchors = spheres.batch(scene, f"{root}/anchors", _meshes.sphere())
        pins = _Allocator()
        self.s_pin = pins.take(np.tile((25, 25, 25), (n, 1)), (0.025, 0.025, 0.09))
        self.pins = pins.batch(scene, f"{root}/pins", _meshes.cylinder(axis=2))
        cyl = _Allocator()
        self.s_shaft = cyl.take(np.tile((0, 0, 0), (n, 1)), 0.0)
        self.shafts = cyl.batch(scene, f"{root}/force_shafts", _meshes.cylinder(axis=0))
        cones = _Allocator()
        self.s_head = cones.take(np.tile((0, 0, 0), (n, 1)), 0.0)
        self.heads = cones.batch(scene, f"{root}/force_heads", _meshes.cone())

    def outline_at(self, pose: np.ndarray) -> np.ndarray:
        """The outline (K, 2) in the world frame at ``pose`` ``(x, y, theta)``."""
        x, y, th = (float(v) for v in np.asarray(pose, float).reshape(3))
        c, s = np.cos(th), np.sin(th)
        return self.outline @ np.array([[c, s], [-s, c]]) + np.array([x, y])

    def update(self, pf: PayloadFrame, force_scale: float) -> None:
        x, y, th = (float(v) for v in np.asarray(pf.pose, float).reshape(3))
        self.slab.position = (x, y, self.z)
        self.slab.wxyz = tuple(float(v) for v in yaw_quaternions(np.array([th]))[0])
        anchors = np.asarray(pf.anchors, float).reshape(-1, 2)
        self.anchors.pos[:, :2] = anchors
        self.anchors.pos[:, 2] = self.z + self.THICKNESS / 2 + 0.01
        self.anchors.send()
        self.pins.pos[:, :2] = anchors
        self.pins.pos[:, 2] = self.z
        self.pins.send()
        colors = _share_colors(pf.shares)
        self.shafts.colors[:] = colors
        self.heads.colors[:] = colors
        _place_arrows(self.shafts, slice(None), self.heads, slice(None), anchors,
                      np.asarray(pf.forces, float).reshape(-1, 2) * force_scale,
                      self.z + self.THICKNESS / 2 + 0.03)
        self.shafts.send()
        self.heads.send()
