"""The view's plots, framing, side-by-side runs and the offline renderer in a real browser
(headless Debian chromium driven by Playwright).

Tick labels from 1e-6 to 1e3 are distinct and carry units (read from the page's uPlot charts);
the start camera shows every robot and the payload of the first frame (their colours are on
the canvas where the camera puts them); two runs in a grid each show their robots, and the one
slider moves both; ``fleet render`` writes the stated number of frames, and its still is the
replay's canvas at the same time and camera.
"""

from __future__ import annotations

import subprocess
import sys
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
from web.compare import CompareViewer
from web.frame import Frame
from web.framing import parse_camera
from web.replay import ReplayViewer
from web.scene import ARM_Z, BODY_TOP, LINK_H
from web.server import start_server, url
from web.viewer import Viewer

_missing = chromium_missing()
pytestmark = pytest.mark.skipif(_missing is not None, reason=f"no browser: {_missing}")

ROOT = Path(__file__).resolve().parents[1]
STRATEGIES = ROOT / "scenarios" / "transport" / "strategies"
GRASP_ERROR = ["robots.0.anchor=[-0.71,0.0]", "robots.0.anchor_belief=[-0.70,0.0]",
               "duration=3.0", "metrics.settle_time=1.0"]


@pytest.fixture(scope="module")
def browser():
    b = Browser(width=1100, height=700)
    yield b
    b.close()


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    base = tmp_path_factory.mktemp("strategies")
    out = {}
    for s in ("equal_share", "motion"):
        run(load_scenario(STRATEGIES / f"{s}.yaml", GRASP_ERROR), base / s, progress=False)
        out[s] = base / s
    return out


class _Magnitudes(Viewer):
    """A view whose plots show sines at 1e-6 .. 1e3 of their units."""

    EXPONENTS = (-6, -4, -3, -1, 0, 2, 3)

    def __init__(self, server):
        series = {f"e{e}": (f"magnitude 1e{e}", "m" if e % 2 else "N")
                  for e in self.EXPONENTS}
        super().__init__(server, ["r1"], [{}], series=series,
                         series_labels=dict.fromkeys(series, ["r1"]))
        self._frame = Frame(t=1.0, q=np.zeros((1, 7)))

    def current_frame(self):
        return self._frame

    def plot_window(self, key, span):
        e = int(key[1:])
        t = np.linspace(0.0, 2.0, 100)
        return t, [10.0**e * (2.0 + np.sin(3 * t))]


def _chart_labels(page) -> dict[str, list[str]]:
    return page.evaluate("""() => {
        const out = {};
        for (const x of Object.values((window.__viserTestpoints || {}).uplots || {})) {
            const c = x.chart;
            const title = c.root.querySelector('.u-title');
            out[title ? title.textContent : '?'] = (c.axes[1]._values || []).map(String);
        }
        return out; }""")


def test_tick_labels_from_micro_to_kilo_are_distinct_and_carry_units(browser):
    server = start_server(0)
    viewer = _Magnitudes(server).start()
    try:
        page = browser.open(url(server))
        want = {f"magnitude 1e{e} ({'m' if e % 2 else 'N'})" for e in viewer.EXPONENTS}

        def check():
            got = _chart_labels(page)
            return [t for t in want if len(got.get(t, [])) < 3]

        assert not wait_for(check), _chart_labels(page)
        for title, labels in _chart_labels(page).items():
            unit = title[-2]
            assert len(set(labels)) == len(labels), (title, labels)
            assert all(s.endswith(unit) for s in labels), (title, labels)
            # the values on the axis are those the labels say
            e = int(title.split("1e")[1].split(" ")[0])
            assert any(s[0] in "123" for s in labels), (e, labels)
        assert not browser.errors, browser.errors
    finally:
        viewer.stop()


def test_the_start_camera_shows_every_robot_and_the_payload(browser, tmp_path):
    out = tmp_path / "box"
    run(load_scenario(ROOT / "scenarios" / "transport" / "box_corridor.yaml",
                      ["duration=0.5", "metrics.settle_time=0.2"]), out, progress=False)
    server = start_server(0)
    viewer = ReplayViewer(server, load(out)).start()
    try:
        browser.open(url(server))  # no camera in the address: the view's own
        first = viewer.frames.frame(viewer.frames.t_start)
        hues = hue_of(viewer.scene.colors)[0]
        pay_hue = hue_of(np.array(viewer.scene.payload_color))[0]
        shot = tmp_path / "first.png"

        def check():
            img = browser.canvas(shot)
            h, w = img.shape[:2]
            cam = viewer.camera_preset("frame robots", w / h)
            problems = []
            for i, name in enumerate(viewer.names):
                px = cam.project(np.column_stack([body_points(first.q[i])[:2],
                                                  np.full(2, BODY_TOP)]), w, h)
                if not hue_matches(img, px, hues[i]).all():
                    problems.append(f"{name} at {px.round()}")
            # the payload: its centre, clear of the arms (the slab's top at arm height)
            c = np.asarray(first.payload.pose[:2])[None]
            px = cam.project(np.column_stack([c, [ARM_Z + LINK_H + 0.01]]), w, h)
            if not hue_matches(img, px, pay_hue, tol=20, sat=0.2).all():
                problems.append(f"payload at {px.round()}")
            # everything inside the frame, with a margin
            pts = viewer.floor_points(first)
            px = cam.project(np.column_stack([pts, np.zeros(len(pts))]), w, h)
            if not ((px > 0.03 * np.array([w, h])) & (px < 0.97 * np.array([w, h]))).all():
                problems.append("a robot point outside the frame")
            return problems

        problems = wait_for(check)
        assert not problems, f"{problems}; see {shot}"
    finally:
        viewer.stop()


def test_two_runs_side_by_side_each_show_their_robots_and_one_slider_moves_both(
        browser, runs, tmp_path):
    server = start_server(0)
    viewer = CompareViewer(server, [load(runs["equal_share"]), load(runs["motion"])],
                           ["equal_share", "motion"], layout="grid").start()
    try:
        pts = viewer.group.plan_points()
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        cam = TopCamera(x=float(lo[0] + hi[0]) / 2, y=float(lo[1] + hi[1]) / 2,
                        height=float(max(hi[0] - lo[0], hi[1] - lo[1])) * 0.75 + 1.5)
        page = browser.open(url(server) + cam.query())
        assert "equal_share" in page.content() and "motion" in page.content()
        previous = None
        for fraction in (0.25, 0.9):
            t = browser.drag_slider_to("time (s)", fraction)
            deadline = time.monotonic() + 10
            while abs(viewer.t - t) > 1e-9 and time.monotonic() < deadline:
                time.sleep(0.05)
            assert viewer.t == pytest.approx(t)
            frame = viewer.frames.frame(t)
            runs_fr = frame.extra["runs"]

            def check(runs_fr=runs_fr, fraction=fraction):
                img = browser.canvas(tmp_path / f"grid-{fraction}.png")
                h, w = img.shape[:2]
                problems = []
                for k, (scene, fr) in enumerate(zip(viewer.group.scenes, runs_fr)):
                    hues = hue_of(scene.colors)[0]
                    for i in range(len(fr.q)):
                        xy = body_points(fr.q[i])[:2] + viewer.group.offsets[k]
                        if not hue_matches(img, cam.project(xy, BODY_TOP, w, h), hues[i]).all():
                            problems.append(f"run {k} robot {i} at t={fr.t:.2f}")
                return problems

            problems = wait_for(check)
            assert not problems, problems
            if previous is not None:  # both runs moved on
                for a, b in zip(previous, runs_fr):
                    assert (np.hypot(*(a.q[:, :2] - b.q[:, :2]).T) > 0.3).all()
            previous = runs_fr
        assert not browser.errors, browser.errors
    finally:
        viewer.stop()


def test_fleet_render_with_its_defaults_draws_the_whole_run_from_t0(tmp_path):
    """``fleet render DIR --out run.mp4``, nothing else: every frame of the run at 30 fps,
    960 x 720, the corner plot drawn (empty at t = 0: a white box, no line in it; lines in
    it later)."""
    import imageio.v2 as iio

    d = tmp_path / "short"
    run(load_scenario(STRATEGIES / "motion.yaml", [*GRASP_ERROR[:2], "duration=0.4",
                                                    "metrics.settle_time=0.2"]), d,
        progress=False)
    video = tmp_path / "run.mp4"
    r = subprocess.run([sys.executable, "-m", "fleet.cli", "render", str(d), "--out",
                        str(video)], cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    # what it says is on standard output (two pages starting their servers at once once left
    # sys.stdout redirected for good)
    assert r.stdout.strip() == f"{video}: 12 frames", (r.stdout, r.stderr)
    with iio.get_reader(video) as reader:
        frames = [np.asarray(f) for f in reader]
    assert len(frames) == 12  # 0.4 s at 30 fps: t = 0 .. 11/30 s
    assert frames[0].shape == (720, 960, 3)
    first = frames[0].astype(float)
    # the plot's box in the bottom-right corner: 36 % x 24 % of the frame, 8 px in
    pw, ph = int(0.36 * 960), int(0.24 * 720)
    box = first[720 - 8 - ph + 40: 720 - 8 - 30, 960 - 8 - pw + 60: 960 - 8 - 20]
    assert (box.min(axis=-1) > 200).mean() > 0.97, "an empty plot is a white box at t = 0"
    last = frames[-1].astype(float)[720 - 8 - ph + 40: 720 - 8 - 30, 960 - 8 - pw + 60: 960 - 28]
    _, sat = hue_of(last)
    assert (sat > 0.4).sum() > 50, "by the last frame the plot has its robots' lines"


def test_fleet_render_writes_the_frames_and_its_still_is_the_replay(browser, runs, tmp_path):
    import imageio.v2 as iio
    from PIL import Image

    video = tmp_path / "run.mp4"
    r = subprocess.run([sys.executable, "-m", "fleet.cli", "render", str(runs["motion"]),
                        "--out", str(video), "--t0", "1.0", "--t1", "1.6", "--fps", "10",
                        "-q"], cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    with iio.get_reader(video) as reader:
        assert reader.count_frames() == 6
    gif = tmp_path / "run.gif"
    r = subprocess.run([sys.executable, "-m", "fleet.cli", "render", str(runs["motion"]),
                        "--out", str(gif), "--t0", "0.5", "--t1", "0.9", "--fps", "10", "-q"],
                       cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    with Image.open(gif) as im:
        assert im.n_frames == 4

    camera = "1.4,-2.6,2.4,1.4,0.3,0"
    still = tmp_path / "frame.png"
    r = subprocess.run([sys.executable, "-m", "fleet.cli", "render", str(runs["motion"]),
                        "--out", str(still), "--t0", "2.0", "--camera", camera, "--plot",
                        "none", "-q"], cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    # the replay, its canvas alone in a page of the render's size, at the same time and
    # camera, by a screenshot of the page
    server = start_server(0)
    viewer = ReplayViewer(server, load(runs["motion"])).start()
    browser.page.set_viewport_size({"width": 960, "height": 720})
    try:
        viewer.seek(2.0)
        browser.open(url(server) + parse_camera(camera).query())
        browser.canvas_only()
        time.sleep(2.0)
        ref = browser.canvas(tmp_path / "replay.png").astype(float)
    finally:
        browser.page.set_viewport_size({"width": 1100, "height": 700})
        viewer.stop()
    with Image.open(still) as im:
        got = np.asarray(im.convert("RGB"), float)
    assert got.shape == ref.shape
    # away from the time label in the corner: the same picture, to a renderer's noise
    region = (slice(60, None), slice(None))
    diff = np.abs(got[region] - ref[region]).mean(axis=-1)
    assert diff.mean() < 3.0 and (diff > 40).mean() < 0.01, (diff.mean(), (diff > 40).mean())
    # and a different time is a different picture (the test can fail)
    other = tmp_path / "other.png"
    subprocess.run([sys.executable, "-m", "fleet.cli", "render", str(runs["motion"]),
                    "--out", str(other), "--t0", "0.2", "--camera", camera, "--plot", "none",
                    "-q"], cwd=ROOT, check=True, capture_output=True, timeout=600)
    with Image.open(other) as im:
        far = np.abs(np.asarray(im.convert("RGB"), float)[region] - ref[region]).mean()
    assert far > 2 * diff.mean()
