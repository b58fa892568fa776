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


def scene_setup(sc: Scenario, rate: float | None = None) -> SceneSetup:
    """The static scene of ``sc``, drawn at ``rate`` Hz (default ``recording.scene_rate``),
    from its setup and the setup's view data."""
    setup = sc.setup
    view = setup.view()
    plans, payload_plan = Plan.paths(view)
    transport = setup.transport
    return SceneSetup(
        names=tuple(setup.names),
        body=BodyParams.from_params([asdict(r.params) for r in setup.robots],
                                    [r.robot_kind for r in setup.robots]),
        rate=float(sc.recording.scene_rate if rate is None else rate),
        outline=np.asarray(view["payload"]["outline"], float) if transport else None,
        outlines=tuple(np.asarray(p, float) for p in view["payload"]["outlines"])
        if transport else (),
        anchors=(np.array([r.pin.anchor for r in setup.robots], float)  # type: ignore[union-attr]
                 if transport else None),
        obstacles=tuple((o["name"], np.asarray(o["outline"], float))
                        for o in view["obstacles"]) if transport else (),
        walls=tuple((w.name, (w.point[0], w.point[1]), (w.normal[0], w.normal[1]))
                    for w in setup.walls),
        payload_plan=payload_plan,
        plans={} if transport else plans,
    )


def recorder_options(sc: Scenario) -> dict[str, Any]:
    """Keyword arguments of :class:`fleet.recording.Recorder` from ``sc.recording``."""
    r = sc.recording
    opts: dict[str, Any] = {"compression": "" if r.compression == "none" else r.compression,
                            "layout": r.layout}
    if r.every > 1:
        opts["keep_every"] = r.every * sc.time.physics_dt * sc.control_every
    if r.scene_rate > 0:
        opts["tap"] = SceneTap(scene_setup(sc))
    return opts
