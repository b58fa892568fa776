"""The recording options of a scenario: compression and the Foxglove scene channels
(:class:`fleet.recording.scene.SceneTap`, fed with the scenario's static geometry)."""

from __future__ import annotations

from dataclasses import asdict
from typing import Any

import numpy as np

from fleet.recording.scene import SceneSetup, SceneTap
from fleet.scenario import Scenario
from fleet.sim.plans import Plan
from robot.body import BodyParams

__all__ = ["recorder_options", "scene_setup"]


def _outline(sc: Scenario) -> np.ndarray:
    """The payload's outline (K, 2) in its own frame (m); a circle as a 40-gon."""
    pts = sc.payload.vertices()
    if pts:
        return np.asarray(pts, float)
    th = np.linspace(0.0, 2 * np.pi, 40, endpoint=False)
    return float(sc.payload.shape.radius) * np.column_stack([np.cos(th), np.sin(th)])


def _obstacles(sc: Scenario) -> tuple[tuple[str, np.ndarray], ...]:
    """World outlines of the static obstacles; a segment as the rectangle of its thickness."""
    from fleet.scenario import assembly

    out = []
    for ob in assembly.obstacles(sc):
        pts = np.asarray(ob.vertices, float)
        if ob.segment:
            a, b = pts
            u = (b - a) / max(float(np.linalg.norm(b - a)), 1e-12)
            n = np.array([-u[1], u[0]]) * max(ob.radius, 0.01)
            pts = np.array([a - n, b - n, b + n, a + n])
        out.append((ob.name, pts))
    return tuple(out)


def scene_setup(sc: Scenario, rate: float | None = None) -> SceneSetup:
    """The static scene of ``sc``, drawn at ``rate`` Hz (default ``recording.scene_rate``)."""
    plan = Plan(sc)
    plans, payload_plan = plan.paths(sc.duration)
    transport = sc.payload is not None
    return SceneSetup(
        names=tuple(r.name for r in sc.robots),
        body=BodyParams.from_params([asdict(r.plant_params()) for r in sc.robots]),
        rate=float(sc.recording.scene_rate if rate is None else rate),
        outline=_outline(sc) if transport else None,
        anchors=np.array([r.anchor for r in sc.robots], float) if transport else None,
        obstacles=_obstacles(sc) if transport else (),
        walls=tuple((w.name, tuple(w.point), tuple(w.normal)) for w in sc.environment.walls),
        payload_plan=payload_plan,
        plans={} if transport else plans,
    )


def recorder_options(sc: Scenario) -> dict[str, Any]:
    """Keyword arguments of :class:`fleet.recording.Recorder` from ``sc.recording``."""
    r = sc.recording
    opts: dict[str, Any] = {"compression": "" if r.compression == "none" else r.compression}
    if r.every > 1:
        opts["keep_every"] = r.every * sc.time.physics_dt * sc.control_every
    if r.scene_rate > 0:
        opts["tap"] = SceneTap(scene_setup(sc))
    return opts
