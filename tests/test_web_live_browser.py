"""The live view of a real distributed run in a real browser (headless Debian chromium).

``fleet run`` (lockstep: two controller processes; inprocess: one process) serves its live
view; the page connects,
its canvas shows the robots where the recording has them at the time the page shows, that
time advances; Pause stops the world's simulation time (the page's time holds still, and the
recording's ``paused``/``resumed`` events are at one simulation time), Resume goes on, a
second tab comes and goes without the run noticing, and Stop ends the run.
"""

from __future__ import annotations

import re
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

from fleet.recording import load
from web._browser import (
    Browser,
    TopCamera,
    body_points,
    chromium_missing,
    hue_matches,
    hue_of,
    live_run,
)
from web.scene import BODY_TOP, robot_colors

ROOT = Path(__file__).resolve().parents[1]
_missing = chromium_missing()
pytestmark = pytest.mark.skipif(_missing is not None, reason=f"no browser: {_missing}")

# Each robot goes round a circle (its base on a small one inside): in view of the camera
# however far the run has gone when the page pauses it (in process it runs many times faster
# than real time, and a loaded machine may take a minute to open the page).
SCENARIO = """
name: web-live-browser
duration: 3000.0
metrics: {settle_time: 1.0}
telemetry: {rate: 20.0}
robots:
  - name: r1
    controller: {gains: {kv: 10, kp: 25, kf: 0, k2: 5, xi: 2, kpv: 4, kpw: 8}}
    task:
      ee: {kind: circle, center: [-0.6, 0.3], radius: 0.6, angular_velocity: 0.05}
      base: {kind: circle, center: [-0.6, 0.3], radius: 0.1, angular_velocity: 0.05}
  - name: r2
    controller: {gains: {kv: 10, kp: 25, kf: 0, k2: 5, xi: 2, kpv: 4, kpw: 8}}
    task:
      ee: {kind: circle, center: [1.4, 1.3], radius: 0.6, angular_velocity: 0.05}
      base: {kind: circle, center: [1.4, 1.3], radius: 0.1, angular_velocity: 0.05}
"""
CAMERA = TopCamera(x=0.4, y=0.75, height=3.2, fov=0.9)
_SIM = re.compile(r"sim time ([0-9.]+) s")


def _sim_time(page) -> float | None:
    m = _SIM.search(page.locator("body").inner_text())
    return float(m.group(1)) if m else None


def _wait(pred, timeout: float, what: str):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        v = pred()
        if v:
            return v
        time.sleep(0.2)
    raise AssertionError(f"timed out waiting for {what}")


@pytest.mark.parametrize("mode", ["lockstep", "inprocess"])
def test_live_run_in_the_browser_pause_resume_stop(tmp_path, mode):
    sc = tmp_path / "live.yaml"
    sc.write_text(SCENARIO)
    out = tmp_path / "run"
    args = [str(sc), "--port", "0", "--out", str(out), "--mode", mode, "-q"]
    with live_run(args, ROOT, stderr=subprocess.PIPE) as (proc, url):
        assert url.startswith("http://127.0.0.1:"), url
        with Browser(width=960, height=640) as browser:
            page = browser.open(url + CAMERA.query(), timeout=90)
            t1 = _wait(lambda: _sim_time(page), 90, "the simulation time in the page")
            t2 = _wait(lambda: (t := _sim_time(page)) is not None and t > t1 + 0.2 and t, 90,
                       "the simulation time to advance")
            assert t2 > t1

            # a second tab comes and goes; the run does not notice
            other = browser.context.new_page()
            other.goto(url)
            other.get_by_text("sim time").first.wait_for(timeout=60_000)
            other.close()

            page.get_by_role("button", name="Pause").click()
            page.get_by_text("paused").first.wait_for(timeout=30_000)
            held = _sim_time(page)
            time.sleep(2.0)
            assert _sim_time(page) == held, "the simulation time moved while paused"
            # the canvas of the paused run: kept to the end, and checked below against the
            # recording (on a loaded machine the last scene update may be drawn a while after
            # the page says "paused": the drawing is taken again until it settles)
            frames = [browser.canvas(tmp_path / "live-paused.png")]
            for k in range(30):  # settled: the same drawing three times over 2 s
                time.sleep(1.0)
                frames.append(browser.canvas(tmp_path / f"live-paused-{k}.png"))
                if len(frames) >= 3 and all(np.array_equal(frames[-1], f) for f in frames[-3:]):
                    break
            img = frames[-1]

            page.get_by_role("button", name="Resume").click()
            _wait(lambda: (t := _sim_time(page)) is not None and t > held + 0.2, 60,
                  "the simulation time to go on after resume")
            browser.canvas(tmp_path / "live-running.png")
            page.get_by_role("button", name="Stop").click()
            proc.wait(timeout=120)
    stderr = proc.stderr.read()
    rec = load(out)
    kinds = [e["kind"] for e in rec.events]
    assert "paused" in kinds and "resumed" in kinds, (kinds, stderr)
    paused = next(e for e in rec.events if e["kind"] == "paused")
    resumed = next(e for e in rec.events if e["kind"] == "resumed")
    assert paused["t"] == resumed["t"] == pytest.approx(held, abs=2e-3)
    assert rec.robots["r1"].t[-1] > held + 0.2  # it went on after the resume
    assert rec.robots["r1"].t[-1] < 3000.0  # and Stop ended it early

    # the paused canvas shows each robot's body where the recording has it at that time
    hues = hue_of(robot_colors(2))[0]
    h, w = img.shape[:2]
    for i, name in enumerate(rec.robot_names):
        tr = rec.robots[name]
        k = int(np.searchsorted(tr.t, held, side="right") - 1)
        px = CAMERA.project(body_points(tr.q[k])[:2], BODY_TOP, w, h)
        drawn = hue_matches(img, px, hues[i])
        assert drawn.all(), f"{name} not drawn at {px.round()[~drawn]}; see {tmp_path}"
