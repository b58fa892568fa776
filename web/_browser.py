"""Headless Chromium driven by Playwright, for the browser tests and the benchmark.

Debian's chromium (``/usr/bin/chromium``) with software WebGL (SwiftShader), never a browser
that Playwright downloads. Each :class:`Browser` has a fresh profile folder, and closing it
checks that no process of that profile is left (and kills any straggler, by pid).

Also the camera arithmetic of a straight-down view, so that a test knows which pixel shows a
given floor point, the colour checks of the pixels there, and ``fleet run`` with its live view
in a process of its own (:func:`live_run`).
"""

from __future__ import annotations

import contextlib
import math
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from urllib.parse import urlencode

import numpy as np

__all__ = ["CHROMIUM", "Browser", "TopCamera", "body_points", "chromium_missing", "hue_distance",
           "hue_matches", "hue_of", "live_run", "wait_for"]

CHROMIUM = "/usr/bin/chromium"
ARGS = [
    "--headless", "--no-sandbox", "--disable-gpu", "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader", "--no-first-run", "--disable-background-networking",
    "--disable-component-update", "--disable-sync",
]


def chromium_missing() -> str | None:
    """Why the browser tests cannot run here, or None when they can."""
    if not os.access(CHROMIUM, os.X_OK):
        return f"{CHROMIUM} is not installed (apt-get install chromium; .ci/run does)"
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        return "the playwright package is not installed (pip install -e '.[test]')"
    return None


def _profile_pids(profile: str) -> list[int]:
    """Processes whose command line names the profile folder (this browser's, and only it)."""
    pids = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            cmd = (d / "cmdline").read_bytes()
        except OSError:
            continue
        if profile.encode() in cmd:
            pids.append(int(d.name))
    return pids


@dataclass(frozen=True)
class TopCamera:
    """A camera straight above ``(x, y)`` at ``height`` (m), image up = world +y, vertical
    field of view ``fov`` (rad)."""

    x: float
    y: float
    height: float
    fov: float = 0.9

    def query(self) -> str:
        """The URL query that puts a fresh viser page at this camera."""
        return "?" + urlencode({
            "initialCameraPosition": f"{self.x},{self.y},{self.height}",
            "initialCameraLookAt": f"{self.x},{self.y},0",
            "initialCameraUp": "0,1,0",
            "initialCameraFov": f"{self.fov}",
        }, safe=",")

    def project(self, xy: np.ndarray, z: float, width: int, height: int) -> np.ndarray:
        """Pixel (column, row) of floor-plane points ``xy`` (M, 2) at height ``z`` in a
        ``width`` x ``height`` canvas."""
        xy = np.asarray(xy, float).reshape(-1, 2)
        f = (height / 2) / math.tan(self.fov / 2)
        k = f / (self.height - z)
        col = width / 2 + k * (xy[:, 0] - self.x)
        row = height / 2 - k * (xy[:, 1] - self.y)
        return np.column_stack([col, row])


def hue_of(rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Hue (degrees) and saturation of RGB pixels (..., 3) in 0..255."""
    c = np.asarray(rgb, float) / 255.0
    mx, mn = c.max(axis=-1), c.min(axis=-1)
    delta = mx - mn
    sat = np.where(mx > 0, delta / np.maximum(mx, 1e-9), 0.0)
    r, g, b = c[..., 0], c[..., 1], c[..., 2]
    d = np.maximum(delta, 1e-9)
    h = np.where(mx == r, ((g - b) / d) % 6, np.where(mx == g, (b - r) / d + 2, (r - g) / d + 4))
    return 60.0 * h, sat


def hue_distance(a: np.ndarray, b: float) -> np.ndarray:
    d = np.abs(np.asarray(a, float) - b) % 360.0
    return np.minimum(d, 360.0 - d)


def hue_matches(img: np.ndarray, px: np.ndarray, hue: float, tol: float = 25.0,
                sat: float = 0.3) -> np.ndarray:
    """For each pixel position (column, row) of ``px`` in ``img`` (H, W, 3), whether most of
    its 5x5 patch has hue ``hue`` (degrees, within ``tol``) and a saturation over ``sat``;
    False for a position too near the edge for its patch."""
    out = []
    h, w = img.shape[:2]
    for col, row in np.round(px).astype(int):
        if not (2 <= col < w - 2 and 2 <= row < h - 2):
            out.append(False)
            continue
        hh, ss = hue_of(img[row - 2: row + 3, col - 2: col + 3].reshape(-1, 3))
        out.append(((hue_distance(hh, hue) < tol) & (ss > sat)).mean() > 0.5)
    return np.array(out)


def body_points(q: np.ndarray) -> np.ndarray:
    """Three floor points (3, 2; m) on the top of the body of a robot at joint state ``q``
    (base pose first), clear of the arm and the heading mark: two behind the axle on either
    side, and one to the left."""
    c, phi = np.asarray(q[:2], float), q[2]
    h = np.array([np.cos(phi), np.sin(phi)])
    n = np.array([-h[1], h[0]])
    return np.array([c - 0.19 * h + 0.07 * n, c - 0.19 * h - 0.07 * n, c - 0.15 * h + 0.1 * n])


def wait_for(check: Callable[[], list[str]], timeout: float = 30.0) -> list[str]:
    """Call ``check`` (what does not match yet, empty if all does) until it finds nothing or
    ``timeout`` s have passed; what it found last."""
    deadline = time.monotonic() + timeout
    while True:
        problems = check()
        if not problems or time.monotonic() > deadline:
            return problems
        time.sleep(0.3)


@contextlib.contextmanager
def live_run(args: Sequence[str], cwd: str | os.PathLike[str], stderr: int | None = None
             ) -> Iterator[tuple[subprocess.Popen[str], str]]:
    """``python -m fleet.cli run ARGS`` (with ``--port 0`` among ARGS) in a process group of
    its own, and the address of its live view (the first line it prints); on leaving, its
    group is killed (by the run's pid) if the run is still going."""
    proc = subprocess.Popen([sys.executable, "-m", "fleet.cli", "run", *args], cwd=cwd,
                            stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=stderr,
                            text=True, start_new_session=True)
    try:
        assert proc.stdout is not None
        line = proc.stdout.readline()
        if not line.startswith("live view: "):
            raise RuntimeError(f"fleet run printed {line!r}, not its live view's address")
        yield proc, line.split()[2]
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


# Keep what WebGL draws until the next draw, so that the page can read a frame back
# (``toDataURL``) after it was shown; three.js asks for a buffer cleared after compositing.
_PRESERVE_DRAWING = """(() => {
  const get = HTMLCanvasElement.prototype.getContext;
  HTMLCanvasElement.prototype.getContext = function (type, attrs) {
    if (type === 'webgl2' || type === 'webgl') {
      attrs = Object.assign({}, attrs || {}, {preserveDrawingBuffer: true});
    }
    return get.call(this, type, attrs);
  };
})();"""

# The 3-D canvas: the one three.js marks as its own. The page has another canvas of the same
# size (viser's selection overlay, no drawing buffer until used) before it, and the plots'
# canvases: picking the largest by its drawing buffer picked the overlay when the 3-D canvas
# had not been sized yet (a loaded machine), and then hid the 3-D canvas for good.
_THREE_CANVAS = "document.querySelector('canvas[data-engine^=\"three.js\"]')"

# The viewer's 3-D canvas as window.__fleetCanvas, and every part of the page beside it hidden,
# so that the canvas takes the whole page.
_CANVAS_ONLY = r"""() => {
  const canvas = """ + _THREE_CANVAS + r""";
  window.__fleetCanvas = canvas;
  let bg = 'rgb(255, 255, 255)';  // what shows through the canvas: the nearest background
  for (let a = canvas; a; a = a.parentElement) {
    const c = getComputedStyle(a).backgroundColor;
    if (c && c !== 'transparent' && !/rgba\(.*, 0\)$/.test(c)) { bg = c; break; }
  }
  window.__fleetBackground = bg;
  let e = canvas;
  while (e.parentElement && e.parentElement !== document.body) {
    for (const s of e.parentElement.children) {
      if (s !== e && s.tagName !== 'STYLE' && s.tagName !== 'SCRIPT') s.style.display = 'none';
    }
    e = e.parentElement;
  }
  for (let a = canvas.parentElement; a && a !== document.body; a = a.parentElement) {
    a.style.width = '100vw';
    a.style.height = '100vh';
  }
}"""


class Browser:
    """One headless Chromium with a fresh profile and one page; ``preserve_drawing`` keeps
    each WebGL frame readable by the page until the next (for :meth:`capture`)."""

    def __init__(self, width: int = 960, height: int = 640,
                 preserve_drawing: bool = False) -> None:
        from playwright.sync_api import sync_playwright

        self.profile = tempfile.mkdtemp(prefix="fleet-chromium-")
        self._pw = sync_playwright().start()
        try:
            self.context = self._pw.chromium.launch_persistent_context(
                self.profile, executable_path=CHROMIUM, headless=True, args=ARGS,
                viewport={"width": width, "height": height},
            )
        except BaseException:
            self._pw.stop()
            shutil.rmtree(self.profile, ignore_errors=True)
            raise
        if preserve_drawing:
            self.context.add_init_script(_PRESERVE_DRAWING)
        self.page = self.context.pages[0] if self.context.pages else self.context.new_page()
        self.errors: list[str] = []
        self.page.on("pageerror", lambda e: self.errors.append(str(e)))

    def open(self, url: str, timeout: float = 60.0) -> Any:
        """Load the viser page at ``url``, wait for its canvas and its panel, and close the
        "software WebGL" notice that would cover the canvas."""
        page = self.page
        page.goto(url, timeout=timeout * 1000)
        page.wait_for_selector("canvas", timeout=timeout * 1000)
        # The notice may come at any time after the first frame: hide notices for good.
        page.add_style_tag(content=".mantine-Notifications-root { display: none !important; }")
        page.get_by_text("Plots").first.wait_for(timeout=timeout * 1000)
        return page

    def canvas(self, path: str | os.PathLike[str]) -> np.ndarray:
        """Screenshot of the 3-D canvas to ``path`` (PNG); its pixels (H, W, 3) uint8."""
        from PIL import Image

        # A page screenshot clipped to the canvas: an element screenshot waits for the element
        # to hold still, which a canvas redrawn by a software renderer can take long to do.
        box = self.page.evaluate("""() => {
          const c = """ + _THREE_CANVAS + """;
          if (!c || !c.getClientRects().length) return null;
          const r = c.getBoundingClientRect();
          return {x: r.x, y: r.y, width: r.width, height: r.height}; }""")
        assert box is not None, "no canvas on the page"
        self.page.screenshot(path=str(path), clip=box)
        with Image.open(path) as im:
            return np.asarray(im.convert("RGB"))

    def canvas_only(self, timeout: float = 60.0) -> tuple[int, int]:
        """Hide the panel and everything else beside the 3-D canvas, so that the canvas
        fills the page; its size (px) once it does."""
        page = self.page
        size = page.viewport_size or {"width": 0, "height": 0}
        page.wait_for_function(f"() => {{ const c = {_THREE_CANVAS}; "
                               "return c !== null && c.clientWidth > 0; }",
                               polling="raf", timeout=timeout * 1000)
        page.evaluate(_CANVAS_ONLY)
        page.wait_for_function(
            "([w, h]) => window.__fleetCanvas.clientWidth === w && "
            "window.__fleetCanvas.clientHeight === h", arg=[size["width"], size["height"]],
            polling="raf", timeout=timeout * 1000)
        return size["width"], size["height"]

    def slider(self, label: str) -> Any:
        """The thumb (role=slider) of the viser slider labelled ``label``."""
        target = self.page.locator("label", has_text=label).first.get_attribute("for")
        return self.page.locator(f"[id='{target}'] [role=slider]")

    def drag_slider_to(self, label: str, fraction: float) -> float:
        """Click the slider ``label``'s track at ``fraction`` of its length, as a user would;
        the value it then shows."""
        target = self.page.locator("label", has_text=label).first.get_attribute("for")
        track = self.page.locator(f"[id='{target}'] .mantine-Slider-track")
        box = track.bounding_box()
        assert box is not None
        self.page.mouse.click(box["x"] + fraction * box["width"], box["y"] + box["height"] / 2)
        return float(self.slider(label).get_attribute("aria-valuenow"))

    def close(self) -> None:
        """Close the browser and make sure none of its processes is left."""
        try:
            self.context.close()
        finally:
            self._pw.stop()
            deadline = time.monotonic() + 10
            while _profile_pids(self.profile) and time.monotonic() < deadline:
                time.sleep(0.1)
            left = _profile_pids(self.profile)
            for pid in left:
                try:
                    os.kill(pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
            shutil.rmtree(self.profile, ignore_errors=True)
        if left:
            raise RuntimeError(f"chromium processes {left} outlived the browser; killed")

    def __enter__(self) -> Browser:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()
