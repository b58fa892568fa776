"""The replay view in a real browser: headless Debian chromium driven by Playwright.

Moving the timeline slider in the page shows the poses recorded at the time it shows: the
robots' colours are on the canvas where the recording puts their bodies and end-effectors,
seen by a fixed camera straight above, and gone from where they were before.
Screenshots are kept in the test's temporary folder.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest

from fleet.recording import load
from fleet.scenario import load as load_scenario
from fleet.sim.runner import run
from web._browser import (
    Browser,
    TopCamera,
    body_points,
    chromium_missing,
    hue_matches,
    hue_of,
    wait_for,
)
from web.replay import ReplayViewer
from web.scene import ARM_Z, BODY_TOP, EE_RADIUS, LINK_H
from web.server import start_server, url

_missing = chromium_missing()
pytestmark = pytest.mark.skipif(_missing is not None, reason=f"no browser: {_missing}")

SCENARIO = Path(__file__).resolve().parents[1] / "scenarios" / "multi" / "two_robots.yaml"
SCENARIO_SETS = ["name=web-replay"]
CAMERA = TopCamera(x=1.0, y=0.8, height=3.5, fov=0.9)


@pytest.fixture(scope="module")
def browser():
    b = Browser(width=960, height=640)
    yield b
    b.close()  # raises if a chromium process outlived it


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    out = tmp_path_factory.mktemp("replay") / "run"
    run(load_scenario(SCENARIO, SCENARIO_SETS), out, progress=False)
    return load(out)


def _robot_hues(viewer) -> np.ndarray:
    return hue_of(viewer.scene.colors)[0]


def _shown(img, viewer, frame, i: int) -> np.ndarray:
    """Whether robot i's body colour is on the canvas at its body points in ``frame``."""
    h, w = img.shape[:2]
    body = body_points(frame.q[i])
    return hue_matches(img, CAMERA.project(body, BODY_TOP, w, h), _robot_hues(viewer)[i])


def _check_poses(img, viewer, frame) -> list[str]:
    """What does not match at the frame's poses (empty if all does)."""
    hues = _robot_hues(viewer)
    h, w = img.shape[:2]
    problems = []
    for i, name in enumerate(viewer.names):
        tr = viewer.recording.robots[name]  # the recorded end-effector, not recomputed
        k = int(np.clip(np.searchsorted(tr.t, frame.t, side="right") - 1, 0, len(tr) - 1))
        ee = tr.ee[k].reshape(1, 2)
        got_body = _shown(img, viewer, frame, i)
        got_ee = hue_matches(img, CAMERA.project(ee, ARM_Z + LINK_H + EE_RADIUS, w, h),
                             hues[i])
        if not got_body.all():
            problems.append(f"{name} body at t={frame.t:.3f}: {got_body}")
        if not got_ee.all():
            problems.append(f"{name} end-effector at t={frame.t:.3f}")
    return problems


def _absent(img, viewer, frame) -> list[str]:
    """The robots' body colours are gone from where the frame had them."""
    problems = []
    for i, name in enumerate(viewer.names):
        got = _shown(img, viewer, frame, i)
        if got.any():
            problems.append(f"{name} still shown at its t={frame.t:.3f} pose: {got}")
    return problems


def test_timeline_slider_shows_the_recorded_poses(browser, recording, tmp_path):
    server = start_server(0)
    viewer = ReplayViewer(server, recording).start()
    try:
        page = browser.open(url(server) + CAMERA.query())
        assert "replay" in page.content()
        shots = []

        def shot_and(check, frame):
            def run_check():
                path = tmp_path / f"replay-{len(shots):02d}.png"
                img = browser.canvas(path)
                shots.append(path)
                return check(img, viewer, frame)
            return run_check

        previous = None
        for fraction in (0.2, 0.85):
            t = browser.drag_slider_to("time (s)", fraction)
            assert abs(t - (viewer.frames.t_start + fraction * viewer.frames.duration)) < 0.3
            deadline = time.monotonic() + 10
            while abs(viewer.t - t) > 1e-9 and time.monotonic() < deadline:
                time.sleep(0.05)
            assert viewer.t == pytest.approx(t), "the server never heard the slider"
            frame = viewer.frames.frame(t)
            problems = wait_for(shot_and(_check_poses, frame))
            assert not problems, f"{problems}; see {shots[-1]}"
            page.get_by_text(f"t = {t:.3f} s").wait_for(timeout=10_000)
            if previous is not None:
                moved = np.hypot(*(frame.q[:, :2] - previous.q[:, :2]).T)
                assert (moved > 0.5).all()
                problems = _absent(browser.canvas(tmp_path / "replay-after.png"), viewer,
                                   previous)
                assert not problems, problems
            previous = frame
        assert not browser.errors, browser.errors
    finally:
        viewer.stop()
    # the server is gone: nothing listens on its port any more
    import socket

    with socket.socket() as s:
        assert s.connect_ex(("127.0.0.1", int(url(server).rsplit(":", 1)[1].strip("/")))) != 0
    assert viewer.server is None
