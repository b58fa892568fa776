"""The live view of a real distributed run in a real browser (headless Debian chromium).

``fleet run`` (lockstep: two controller processes; inprocess: one process) serves its live
view; the page connects,
its canvas shows the robots where the recording has them at the time the page shows, that
time advances; Pause stops the world's simulation time (the page's time holds still, and the
recording's ``paused``/``resumed`` events are at one simulation time), Resume goes on, a
second tab comes and goes without the run noticing, and Stop ends the run.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from fleet.recording import load
from web._browser import Browser, TopCamera, chromium_missing, hue_distance, hue_of
from web.scene import BODY_TOP, robot_colors

ROOT = Path(__file__).resolve().parents[1]
_missing = chromium_missing()
pytestmark = pytest.mark.skipif(_missing is not None, reason=f"no browser: {_missing}")

SCENARIO = """
name: web-live-browser
duration: 300.0
metrics: {settle_time: 1.0}
telemetry: {rate: 20.0}
robots:
  - name: r1
    controller: {gains: {kv: 10, kp: 25, kf: 0, k2: 5, xi: 2, kpv: 4, kpw: 8}}
    task:
      ee: {kind: line, start: [0.5, 0.3], velocity: [0.01, 0.0]}
      base: {kind: line, start: [0.0, 0.0], velocity: [0.01, 0.0]}
  - name: r2
    controller: {gains: {kv: 10, kp: 25, kf: 0, k2: 5, xi: 2, kpv: 4, kpw: 8}}
    task:
      ee: {kind: line, start: [0.5, 1.8], velocity: [0.01, 0.0]}
      base: {kind: line, start: [0.0, 1.5], velocity: [0.01, 0.0]}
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
    proc = subprocess.Popen(
        [sys.executable, "-m", "fleet.cli", "run", str(sc), "--port", "0", "--out", str(out),
         "--mode", mode, "-q"], cwd=ROOT, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
        stderr=subprocess.PIPE, text=True, start_new_session=True)
    browser = None
    try:
        line = _wait(proc.stdout.readline, 90, "the live view's address")
        assert line.startswith("live view: http://127.0.0.1:"), line
        url = line.split()[2]
        browser = Browser(width=960, height=640)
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
        img = browser.canvas(tmp_path / "live-paused.png")

        page.get_by_role("button", name="Resume").click()
        _wait(lambda: (t := _sim_time(page)) is not None and t > held + 0.2, 60,
              "the simulation time to go on after resume")
        browser.canvas(tmp_path / "live-running.png")
        page.get_by_role("button", name="Stop").click()
        proc.wait(timeout=120)
        browser.close()
        browser = None
    finally:
        if browser is not None:
            browser.close()
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    stderr = proc.stderr.read()
    rec = load(out)
    kinds = [e["kind"] for e in rec.events]
    assert "paused" in kinds and "resumed" in kinds, (kinds, stderr)
    paused = next(e for e in rec.events if e["kind"] == "paused")
    resumed = next(e for e in rec.events if e["kind"] == "resumed")
    assert paused["t"] == resumed["t"] == pytest.approx(held, abs=2e-3)
    assert rec.robots["r1"].t[-1] > held + 0.2  # it went on after the resume
    assert rec.robots["r1"].t[-1] < 300.0  # and Stop ended it early

    # the paused canvas shows each robot's body where the recording has it at that time
    hues = hue_of(robot_colors(2))[0]
    h, w = img.shape[:2]
    for i, name in enumerate(rec.robot_names):
        tr = rec.robots[name]
        k = int(np.searchsorted(tr.t, held, side="right") - 1)
        c, phi = tr.q[k, :2], tr.q[k, 2]
        hd = np.array([np.cos(phi), np.sin(phi)])
        n = np.array([-hd[1], hd[0]])
        pts = np.array([c - 0.19 * hd + 0.07 * n, c - 0.19 * hd - 0.07 * n])
        for col, row in np.round(CAMERA.project(pts, BODY_TOP, w, h)).astype(int):
            patch = img[row - 2: row + 3, col - 2: col + 3].reshape(-1, 3)
            hh, ss = hue_of(patch)
            ok = ((hue_distance(hh, hues[i]) < 25) & (ss > 0.3)).mean()
            assert ok > 0.5, f"{name} not drawn at ({col}, {row}); see {tmp_path}"
    assert not (browser and browser.errors)
