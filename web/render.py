"""A video or a still of a recorded run, offline: ``fleet render DIR --out run.mp4``.

The frames are the replay view itself, drawn by headless chromium (software WebGL, as in the
browser tests): the viewer moves the scene to each time, the page draws it, and its 3-D canvas
is captured with the run's time in the top-left corner and the main plot (the window that ends
at that time) in the bottom-right one. So a still is what ``fleet view`` shows at the same time
and camera. Encoders: ``.mp4`` through imageio with imageio-ffmpeg (whose wheel ships an ffmpeg
binary), ``.gif`` and ``.png`` through Pillow.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from fleet.sim.progress import Progress
from web.framing import PRESETS, Camera, parse_camera

__all__ = ["FORMATS", "frame_times", "render", "main"]

FORMATS = (".mp4", ".gif", ".png")


def frame_times(t0: float, t1: float, fps: float) -> np.ndarray:
    """The times (s) of the frames of ``[t0, t1]`` at ``fps``: ``t0 + k / fps`` for
    ``k = 0 .. round((t1 - t0) fps) - 1`` (at least one)."""
    n = max(1, int(round((t1 - t0) * fps)))
    return t0 + np.arange(n) / fps


def _wait_drawn(page: Any, marker: str, timeout: float = 60.0) -> None:
    """Wait until the page has handled every message sent before ``marker`` appeared, then
    for two animation frames, so that the canvas shows them."""
    page.get_by_text(marker, exact=True).wait_for(timeout=timeout * 1000)
    page.evaluate("() => new Promise(r => requestAnimationFrame(() => "
                  "requestAnimationFrame(() => r(null))))")


def _compose(canvas: Any, plot: Any | None, text: str) -> Any:
    from PIL import ImageDraw, ImageFont

    img = canvas.convert("RGB")
    if plot is not None:
        scale = min(1.0, 0.36 * img.width / plot.width)
        p = plot.convert("RGB").resize((int(plot.width * scale), int(plot.height * scale)))
        img.paste(p, (img.width - p.width - 8, img.height - p.height - 8))
    draw = ImageDraw.Draw(img)
    try:
        font: Any = ImageFont.load_default(size=22)
    except TypeError:  # Pillow < 10.1
        font = ImageFont.load_default()
    box = draw.textbbox((12, 10), text, font=font)
    draw.rectangle((box[0] - 6, box[1] - 4, box[2] + 6, box[3] + 4), fill=(255, 255, 255))
    draw.text((12, 10), text, fill=(20, 20, 20), font=font)
    return img


def render(run_dir: str | os.PathLike[str], out: str | os.PathLike[str],
           t0: float | None = None, t1: float | None = None, fps: float = 30.0,
           camera: str | Camera = PRESETS[0], plot: str | None = "force",
           width: int = 1280, height: int = 720,
           progress: Callable[[int, int], None] | None = None) -> int:
    """Draw the run in ``run_dir`` from ``t0`` to ``t1`` (s; default: the whole run; a
    ``.png`` is the one frame at ``t0``) at ``fps`` with ``camera`` (a preset of
    :data:`web.framing.PRESETS` or a :class:`~web.framing.Camera`), the plot ``plot`` (a
    series key; None: none) in the corner, into ``out`` (``.mp4``, ``.gif`` or ``.png``),
    in a page of ``width`` x ``height`` px; the number of frames written."""
    from PIL import Image

    from fleet.recording import load
    from web._browser import Browser, chromium_missing
    from web.replay import ReplayViewer
    from web.server import start_server, stop_server, url

    out = Path(out)
    if out.suffix.lower() not in FORMATS:
        raise ValueError(f"--out {out}: the format is told by the suffix, one of "
                         f"{', '.join(FORMATS)}")
    missing = chromium_missing()
    if missing:
        raise RuntimeError(f"fleet render draws with headless chromium: {missing}")
    recording = load(run_dir)
    server = start_server(0)
    browser = None
    try:
        viewer = ReplayViewer(server, recording)  # no draw thread: frames are drawn here
        f = viewer.frames
        a = f.t_start if t0 is None else float(np.clip(t0, f.t_start, f.t_end))
        b = f.t_end if t1 is None else float(np.clip(t1, a, f.t_end))
        times = np.array([a]) if out.suffix.lower() == ".png" else frame_times(a, b, fps)
        if plot is not None and plot not in viewer._plots:
            raise ValueError(f"--plot {plot!r}: one of {', '.join(viewer._plots)}")
        if isinstance(camera, str):
            if camera not in PRESETS:
                raise ValueError(f"--camera {camera!r}: a preset ({', '.join(PRESETS)}) or "
                                 "px,py,pz,lx,ly,lz")
            viewer.seek(a)
            viewer._last_frame = viewer.current_frame()
            cam = viewer.camera_preset(camera, _canvas_aspect(width, height))
        else:
            cam = camera
        marker = server.gui.add_html("render: ready")
        browser = Browser(width, height)
        page = browser.open(url(server) + cam.query())
        tmp = out.with_name(f".{out.name}.frame.png")
        images = []
        for k, t in enumerate(times):
            viewer.seek(float(t))
            viewer.draw_once(force=True)
            marker.content = f"render: frame {k}"
            _wait_drawn(page, f"render: frame {k}")
            browser.canvas(tmp)
            canvas = Image.open(tmp)
            canvas.load()
            plot_img = None
            if plot is not None:
                title = viewer._plots[plot].title
                el = page.locator(".uplot-container", has_text=title).first
                el.screenshot(path=str(tmp))
                plot_img = Image.open(tmp)
                plot_img.load()
            images.append(_compose(canvas, plot_img, f"t = {t:.2f} s"))
            if progress is not None:
                progress(k + 1, len(times))
        tmp.unlink(missing_ok=True)
        _write(out, images, fps)
        return len(images)
    finally:
        if browser is not None:
            browser.close()
        stop_server(server)


def _canvas_aspect(width: int, height: int) -> float:
    panel = 320  # px of the panel docked on the right
    return max(width - panel, 1) / max(height, 1)


def _write(out: Path, images: list[Any], fps: float) -> None:
    out.parent.mkdir(parents=True, exist_ok=True)
    suffix = out.suffix.lower()
    if suffix == ".png":
        images[0].save(out)
    elif suffix == ".gif":
        images[0].save(out, save_all=True, append_images=images[1:],
                       duration=int(round(1000 / fps)), loop=0)
    else:
        import imageio.v2 as iio

        # H.264 wants even sizes: crop a pixel rather than scale
        w, h = images[0].width // 2 * 2, images[0].height // 2 * 2
        with iio.get_writer(out, fps=fps, codec="libx264", quality=8, pixelformat="yuv420p",
                            macro_block_size=1) as writer:
            for im in images:
                writer.append_data(np.asarray(im)[:h, :w])  # type: ignore[attr-defined]


def main(run_dir: str, out: str, t0: float | None = None, t1: float | None = None,
         fps: float = 30.0, camera: str = PRESETS[0], plot: str | None = "force",
         quiet: bool = False) -> int:
    """``fleet render``: write the file, say where; 2 on bad input."""
    import sys

    try:
        cam = parse_camera(camera)
        if fps <= 0:
            raise ValueError(f"--fps must be > 0, got {fps}")

        bar: list[Progress] = []

        def tell(k: int, n: int) -> None:
            if not bar:
                bar.append(Progress(n, "render", "frames", enabled=not quiet))
            bar[0].update(k)

        try:
            n = render(run_dir, out, t0, t1, fps, cam, plot, progress=tell)
        finally:
            if bar:
                bar[0].close()
    except (ValueError, FileNotFoundError, RuntimeError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(f"{out}: {n} frame{'s' if n != 1 else ''}")
    return 0
