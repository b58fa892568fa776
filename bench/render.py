"""Benchmark of ``fleet render``: frames per second of a 960 x 720 video on this machine.

Not a test. A recorded run (``box_corridor.yaml``, 4 robots and a payload, its first
``--seconds`` s) is rendered to an mp4 by :func:`web.render.render` (the page reads its canvas
back, the corner plot drawn in Python), and, as the baseline in the same command, by the way it
was drawn before: the viewer's full redraw (every plot sent to the page), a wait for a marker
text, two animation frames and a screenshot of the canvas and one of the plot per frame
(``--t0 1``, where the old path drew; with no plot data at t = 0 it timed out). The renderer
runs with two pages (its default on two cores) and with one. The three take turns in
``--rounds`` rounds (the order rotating); frames per second over the whole call (browser start
and encoding included: what a user waits for) and after the first frame (the steady rate),
medians over the rounds, and the ratio of the new to the old within each round. Since the
development machine is shared, each call's CPU time (this process and the browsers, their
driver and ffmpeg, all ended by the call's end) per frame is reported too, and the frame rate
that much CPU allows on the machine's cores when they are idle (an upper bound: it assumes the
work spreads over the cores).

    python bench/render.py [--frames 60] [--rounds 3] [--width 960] [--height 720]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# Run as a script, bench/ comes first on sys.path, and bench/payload.py would shadow the
# payload package: the project root instead.
sys.path[:] = [str(ROOT)] + [p for p in sys.path if Path(p or ".").resolve() != ROOT / "bench"]

import numpy as np  # noqa: E402 - after the sys.path fix above


def _cpu() -> float:
    """CPU seconds of this process and of its children that have ended (the browsers, their
    driver and ffmpeg end within each measured call)."""
    import resource

    me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(
        resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


def record(out: Path, seconds: float) -> Path:
    subprocess.run([sys.executable, "-m", "fleet.cli", "run",
                    str(ROOT / "scenarios" / "transport" / "box_corridor.yaml"), "--headless",
                    "--out", str(out), "--set", f"duration={seconds}",
                    "--set", f"metrics.settle_time={seconds / 2}", "--mode", "inprocess"],
                   cwd=ROOT, check=True, capture_output=True, timeout=600)
    return out


def new_path(run: Path, out: Path, frames: int, width: int, height: int, pages: int
             ) -> tuple[float, float]:
    from web.render import render

    stamps: list[float] = []
    t = time.perf_counter()
    n = render(run, out, t0=1.0, t1=1.0 + frames / 30.0, fps=30.0, width=width, height=height,
               pages=pages, progress=lambda k, n: stamps.append(time.perf_counter()))
    assert n == frames, n
    return n / (time.perf_counter() - t), (n - 1) / (stamps[-1] - stamps[0])


def screenshot_path(run: Path, out: Path, frames: int, width: int, height: int
                    ) -> tuple[float, float]:
    """The renderer as it was: a screenshot of the canvas and of the plot per frame."""
    import imageio.v2 as iio
    from PIL import Image

    from fleet.recording import load
    from web._browser import Browser
    from web.replay import ReplayViewer
    from web.server import start_server, stop_server, url

    t = time.perf_counter()
    server = start_server(0)
    browser = None
    try:
        viewer = ReplayViewer(server, load(run))
        viewer.seek(1.0)
        viewer._last_frame = viewer.current_frame()
        cam = viewer.camera_preset("frame robots", (width - 320) / height)
        marker = server.gui.add_html("render: ready")
        # the page of the old renderer: the panel beside the canvas, the canvas width x height
        browser = Browser(width + 320, height)
        page = browser.open(url(server) + cam.query())
        tmp = out.with_suffix(".png")
        title = viewer._plots["force"].title
        stamps: list[float] = []
        with iio.get_writer(out, fps=30, codec="libx264", quality=8, pixelformat="yuv420p",
                            macro_block_size=1) as writer:
            for k in range(frames):
                viewer.seek(1.0 + k / 30.0)
                viewer.draw_once(force=True)
                marker.content = f"render: frame {k}"
                page.get_by_text(f"render: frame {k}", exact=True).wait_for(timeout=60_000)
                page.evaluate("() => new Promise(r => requestAnimationFrame(() => "
                              "requestAnimationFrame(() => r(null))))")
                browser.canvas(tmp)
                with Image.open(tmp) as im:
                    img = im.convert("RGB")
                page.locator(".uplot-container", has_text=title).first.screenshot(path=str(tmp))
                with Image.open(tmp) as im:
                    p = im.convert("RGB")
                p = p.resize((int(p.width * 0.36 * img.width / p.width),
                              int(p.height * 0.36 * img.width / p.width)))
                img.paste(p, (img.width - p.width - 8, img.height - p.height - 8))
                writer.append_data(np.asarray(img)[: img.height // 2 * 2, : img.width // 2 * 2])
                stamps.append(time.perf_counter())
        return frames / (time.perf_counter() - t), (frames - 1) / (stamps[-1] - stamps[0])
    finally:
        if browser is not None:
            browser.close()
        stop_server(server)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=60)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--width", type=int, default=960)
    ap.add_argument("--height", type=int, default=720)
    args = ap.parse_args()
    kinds = {
        "render, 2 pages": lambda *a: new_path(*a, pages=2),
        "render, 1 page": lambda *a: new_path(*a, pages=1),
        "screenshot": screenshot_path,
    }
    fps: dict[str, list[tuple[float, float, float]]] = {k: [] for k in kinds}
    ratios: list[float] = []
    with tempfile.TemporaryDirectory(prefix="fleet-bench-render-") as tmp:
        run = record(Path(tmp) / "run", 1.0 + args.frames / 30.0 + 0.5)
        print(f"load average before: {os.getloadavg()[0]:.1f}", flush=True)
        for r in range(args.rounds):
            order = list(kinds)[r % len(kinds):] + list(kinds)[:r % len(kinds)]
            got = {}
            for k in order:
                before = _cpu()
                overall, steady = kinds[k](run, Path(tmp) / "out.mp4", args.frames,
                                           args.width, args.height)
                per_frame = (_cpu() - before) / args.frames
                got[k] = (overall, steady, per_frame)
                fps[k].append(got[k])
                print(f"round {r}: {k}: {overall:.2f} frames/s overall, {steady:.2f} after "
                      f"the first frame, {per_frame:.3f} CPU s a frame", flush=True)
            ratios.append(got["render, 2 pages"][0] / got["screenshot"][0])
        print(f"load average after: {os.getloadavg()[0]:.1f}")
    print(f"\n{args.width} x {args.height}, {args.frames} frames, median of {args.rounds} "
          "round(s)")
    print("| path | frames/s overall | frames/s after the first frame | CPU s a frame | "
          f"frames/s the CPU allows on {os.cpu_count()} idle cores |")
    print("|---|---:|---:|---:|---:|")
    for k in kinds:
        cpu = statistics.median(v[2] for v in fps[k])
        print(f"| {k} | {statistics.median(v[0] for v in fps[k]):.2f} | "
              f"{statistics.median(v[1] for v in fps[k]):.2f} | {cpu:.3f} | "
              f"{(os.cpu_count() or 1) / cpu:.1f} |")
    print(f"render (2 pages) / screenshot, overall: {statistics.median(ratios):.2f}x "
          "(median of the rounds' ratios)")


if __name__ == "__main__":
    main()
