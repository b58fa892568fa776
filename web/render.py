"""A video or a still of a recorded run, offline: ``fleet render DIR --out run.mp4``.

The frames are the replay view itself, drawn by headless chromium (software WebGL, as in the
browser tests): the viewer moves the scene to each time, the page draws it and reads its 3-D
canvas back (one round trip a frame, no screenshot; two browsers, each with a viewer of its
own, draw alternate frames side by side). The run's time goes in the top-left corner and the
main plot (the window that ends at that time, drawn here with the view's ticks; empty at the
run's start) in the bottom-right one, which the start camera keeps clear of the robots. So a
still is what ``fleet view`` shows at the same time and camera, the panel aside. Encoders:
``.mp4`` through imageio with imageio-ffmpeg (whose wheel ships an ffmpeg binary), written as
the frames come; ``.gif`` and ``.png`` through Pillow.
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


# Frame k is in the canvas once the page shows marker k (sent after the scene's messages of
# frame k, in the same batch) and two animation frames have passed; the page then reads the
# canvas back itself (its drawing kept by Browser(preserve_drawing=True)): one round trip per
# frame, no screenshot of the page.
_CAPTURE = """([k, type, quality, timeout]) => new Promise((resolve, reject) => {
  const start = performance.now();
  const check = () => {
    const e = document.getElementById('fleet-render-marker');
    if (e && e.textContent === String(k)) {
      requestAnimationFrame(() => requestAnimationFrame(() => {
        // the WebGL canvas is transparent where nothing is drawn: over the page's background
        const c = window.__fleetCanvas;
        const out = window.__fleetFlat || (window.__fleetFlat = document.createElement('canvas'));
        out.width = c.width;
        out.height = c.height;
        const g = out.getContext('2d');
        g.fillStyle = window.__fleetBackground;
        g.fillRect(0, 0, out.width, out.height);
        g.drawImage(c, 0, 0);
        resolve(out.toDataURL(type, quality));
      }));
    } else if (performance.now() - start > timeout) {
      reject(new Error('frame ' + k + ' was not drawn in ' + timeout / 1000 + ' s'));
    } else {
      requestAnimationFrame(check);
    }
  };
  check();
})"""

PLOT_SIZE = (0.36, 0.24)  # of the image's width and height: the corner plot
TRACE_EVERY = 0.1  # s of the run between redraws of the travelled paths


def _marker(k: int) -> str:
    return f'<span id="fleet-render-marker">{k}</span>'


def _font(size: int) -> Any:
    from PIL import ImageFont

    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1
        return ImageFont.load_default()


class CornerPlot:
    """The plot of series ``key`` of ``viewer``'s recording drawn for the corner of a frame
    (Pillow): the window of the viewer's ``plot_span`` s that ends at the frame's time, one
    line per robot in its colour, the title with the unit, y ticks that read at any magnitude
    (:mod:`web.ticks`, as the view's plots) and held while they fit, so frames are drawn in
    time order. A window without data (t = 0) is the empty axes."""

    def __init__(self, viewer: Any, key: str, size: tuple[int, int]) -> None:
        from web.plots import Plot

        plot: Plot = viewer._plots[key]
        self.frames, self.span, self.key = viewer.frames, float(viewer.plot_span), key
        self.title, self.unit, self.lines = plot.title, plot.unit, plot.lines
        self.size = size
        self.ticks: Any = None

    def draw(self, t: float) -> Any:
        from PIL import Image, ImageDraw

        from web.ticks import format_ticks, keep_range, nice_ticks

        w, h = self.size
        img = Image.new("RGB", (w, h), (255, 255, 255))
        d = ImageDraw.Draw(img)
        small_px, big_px = max(9, h // 14), max(10, h // 11)
        small, big = _font(small_px), _font(big_px)
        d.rectangle((0, 0, w - 1, h - 1), outline=(170, 170, 170))
        d.text((8, 4), self.title, fill=(20, 20, 20), font=big)
        f = self.frames
        x0 = max(f.t_start, t - self.span)
        x1 = x0 + self.span
        times, ys = f.window(self.key, t, self.span)
        if len(times) < 2 or not times[-1] > times[0]:  # no time span yet: no line
            ys = []
        self.ticks = keep_range(self.ticks, ys, self.unit)
        labels = self.ticks.labels if self.ticks is not None else ()
        label_w = max((d.textlength(s, font=small) for s in labels), default=0.0)
        left, top = int(14 + label_w), int(8 + 1.6 * big_px)
        right, bottom = w - 10, h - int(8 + 1.6 * small_px)
        d.rectangle((left, top, right, bottom), outline=(120, 120, 120))

        def col(x: np.ndarray) -> np.ndarray:
            return left + (np.asarray(x, float) - x0) / (x1 - x0) * (right - left)

        _, _, xs = nice_ticks(x0, x1, 4)
        for x, s in zip(xs, format_ticks(xs, "s")):
            if x0 - 1e-9 <= x <= x1 + 1e-9:
                c = float(col(np.array([x]))[0])
                d.line((c, bottom, c, bottom + 3), fill=(120, 120, 120))
                d.text((c, bottom + 4), s, fill=(60, 60, 60), font=small, anchor="ma")
        if self.ticks is None:
            return img
        lo, hi = self.ticks.lo, self.ticks.hi

        def row(y: np.ndarray) -> np.ndarray:
            return bottom - (np.asarray(y, float) - lo) / max(hi - lo, 1e-300) * (bottom - top)

        for v, s in zip(self.ticks.splits, labels):
            r = float(row(np.array([v]))[0])
            d.line((left - 3, r, left, r), fill=(120, 120, 120))
            d.line((left + 1, r, right - 1, r), fill=(232, 232, 232))
            d.text((left - 5, r), s, fill=(60, 60, 60), font=small, anchor="rm")
        cs = col(times)
        for line, y in zip(self.lines, ys):
            rs = row(y)
            ok = np.isfinite(rs)
            # a line breaks where the values stop (a track cut short)
            for seg in np.split(np.arange(len(rs)), np.flatnonzero(~ok)):
                seg = seg[ok[seg]]
                if len(seg) >= 2:
                    d.line(list(zip(cs[seg], rs[seg])), fill=tuple(line.color), width=2)
        return img


def _compose(canvas: Any, plot: Any | None, text: str) -> Any:
    from PIL import ImageDraw

    img = canvas.convert("RGB")
    if plot is not None:
        img.paste(plot, (img.width - plot.width - 8, img.height - plot.height - 8))
    draw = ImageDraw.Draw(img)
    font = _font(22)
    box = draw.textbbox((12, 10), text, font=font)
    draw.rectangle((box[0] - 6, box[1] - 4, box[2] + 6, box[3] + 4), fill=(255, 255, 255))
    draw.text((12, 10), text, fill=(20, 20, 20), font=font)
    return img


def render(run_dir: str | os.PathLike[str], out: str | os.PathLike[str],
           t0: float | None = None, t1: float | None = None, fps: float = 30.0,
           camera: str | Camera = PRESETS[0], plot: str | None = "force",
           width: int = 960, height: int = 720,
           progress: Callable[[int, int], None] | None = None, pages: int | None = None) -> int:
    """Draw the run in ``run_dir`` from ``t0`` to ``t1`` (s; default: the whole run; a
    ``.png`` is the one frame at ``t0``) at ``fps`` with ``camera`` (a preset of
    :data:`web.framing.PRESETS` or a :class:`~web.framing.Camera`; a preset keeps the robots
    clear of the corner plot), the plot ``plot`` (a series key; None: none) in the corner,
    into ``out`` (``.mp4``, ``.gif`` or ``.png``) of ``width`` x ``height`` px; the number of
    frames written. ``pages`` browsers draw every ``pages``-th frame each, side by side
    (default: one per CPU, at most 2); the frames go to the encoder in order as they come."""
    import queue
    import threading

    from fleet.recording import load
    from web._browser import chromium_missing
    from web.replay import ReplayViewer
    from web.server import start_server, stop_server

    out = Path(out)
    suffix = out.suffix.lower()
    if suffix not in FORMATS:
        raise ValueError(f"--out {out}: the format is told by the suffix, one of "
                         f"{', '.join(FORMATS)}")
    missing = chromium_missing()
    if missing:
        raise RuntimeError(f"fleet render draws with headless chromium: {missing}")
    recording = load(run_dir)
    server = start_server(0)
    try:
        viewer = ReplayViewer(server, recording)  # the setup: times, camera, plot
        f = viewer.frames
        a = f.t_start if t0 is None else float(np.clip(t0, f.t_start, f.t_end))
        b = f.t_end if t1 is None else float(np.clip(t1, a, f.t_end))
        times = np.array([a]) if suffix == ".png" else frame_times(a, b, fps)
        if plot is not None and plot not in viewer._plots:
            raise ValueError(f"--plot {plot!r}: one of {', '.join(viewer._plots)}")
        corner = None if plot is None else CornerPlot(
            viewer, plot, (int(PLOT_SIZE[0] * width), int(PLOT_SIZE[1] * height)))
        if isinstance(camera, str):
            if camera not in PRESETS:
                raise ValueError(f"--camera {camera!r}: a preset ({', '.join(PRESETS)}) or "
                                 "px,py,pz,lx,ly,lz")
            viewer.seek(a)
            viewer._last_frame = viewer.current_frame()
            keep_out = None if corner is None else (
                (corner.size[0] + 8) / width, (corner.size[1] + 8) / height)
            cam = viewer.camera_preset(camera, width / height, keep_out=keep_out)
        else:
            cam = camera
    finally:
        stop_server(server)
    n_pages = max(1, min(pages or min(os.cpu_count() or 1, 2), len(times)))
    kind, quality = ("image/png", 1.0) if suffix == ".png" else ("image/jpeg", 0.92)
    done: queue.Queue[tuple[int, Any]] = queue.Queue()
    stop = threading.Event()
    workers = [threading.Thread(target=_draw_frames, name=f"fleet-render-{i}", daemon=True,
                                args=(recording, times, range(i, len(times), n_pages), cam,
                                      (width, height), (kind, quality), done, stop))
               for i in range(n_pages)]
    for w in workers:
        w.start()
    try:
        waiting: dict[int, bytes] = {}
        with _Sink(out, fps) as sink:
            for k, t in enumerate(times):
                while k not in waiting:
                    got, data = done.get()
                    if isinstance(data, BaseException):
                        raise data
                    waiting[got] = data
                canvas = _decoded(waiting.pop(k), (width, height))
                sink.add(_compose(canvas, None if corner is None else corner.draw(float(t)),
                                  f"t = {t:.2f} s"))
                if progress is not None:
                    progress(k + 1, len(times))
        return len(times)
    finally:
        stop.set()
        for w in workers:
            w.join(timeout=60)


def _decoded(data: bytes, size: tuple[int, int]) -> Any:
    import io

    from PIL import Image

    with Image.open(io.BytesIO(data)) as im:
        canvas = im.convert("RGB")
    if canvas.size != size:  # the viewer lowered its resolution while the page was slow
        canvas = canvas.resize(size)
    return canvas


def _draw_frames(recording: Any, times: np.ndarray, ks: range, cam: Camera,
                 size: tuple[int, int], encoding: tuple[str, float],
                 done: Any, stop: Any) -> None:
    """In a thread of its own (a Playwright per thread): a viewer of ``recording`` on its own
    server and a browser on it, drawing frames ``ks`` of ``times``; each frame's image
    (bytes) goes to ``done`` as ``(k, image)``, an error as ``(-1, error)``."""
    import base64

    from web._browser import Browser
    from web.replay import ReplayViewer
    from web.server import start_server, stop_server, url

    server = start_server(0)
    browser = None
    try:
        viewer = ReplayViewer(server, recording)  # no draw thread: frames are drawn here
        marker = server.gui.add_html(_marker(-1))
        browser = Browser(*size, preserve_drawing=True)
        page = browser.open(url(server) + cam.query())
        browser.canvas_only()
        traced = -np.inf
        for k in ks:
            if stop.is_set():
                return
            viewer.seek(float(times[k]))
            frame = viewer.current_frame()
            with server.atomic():
                viewer.scene.update(frame)
                # the travelled paths (200 points over the run) grow by less than a point
                # a frame: redrawn every TRACE_EVERY s of the run, and at its last frame
                if times[k] - traced >= TRACE_EVERY or k == len(times) - 1:
                    viewer._draw_traces(frame)
                    traced = float(times[k])
                marker.content = _marker(k)
            data = page.evaluate(_CAPTURE, [k, *encoding, 60_000])
            done.put((k, base64.b64decode(data.split(",", 1)[1])))
    except BaseException as e:  # the caller raises it
        done.put((-1, e))
    finally:
        try:
            if browser is not None:
                browser.close()
        finally:
            stop_server(server)


class _Sink:
    """The frames into ``out``: an mp4 written as they come (imageio's ffmpeg), a gif or a png
    (Pillow) at the end."""

    def __init__(self, out: Path, fps: float) -> None:
        self.out, self.fps = out, fps
        self.images: list[Any] = []
        self.writer: Any = None
        self.size: tuple[int, int] | None = None

    def __enter__(self) -> _Sink:
        self.out.parent.mkdir(parents=True, exist_ok=True)
        return self

    def add(self, im: Any) -> None:
        if self.out.suffix.lower() != ".mp4":
            self.images.append(im)
            return
        if self.writer is None:
            import imageio.v2 as iio

            # H.264 wants even sizes: crop a pixel rather than scale
            self.size = (im.width // 2 * 2, im.height // 2 * 2)
            self.writer = iio.get_writer(self.out, fps=self.fps, codec="libx264", quality=8,
                                         pixelformat="yuv420p", macro_block_size=1)
        w, h = self.size or (im.width, im.height)
        self.writer.append_data(np.asarray(im)[:h, :w])

    def __exit__(self, exc_type: Any, *exc: Any) -> None:
        if self.writer is not None:
            self.writer.close()
            if exc_type is not None:
                self.out.unlink(missing_ok=True)  # no half-written video
            return
        if exc_type is not None or not self.images:
            return
        if self.out.suffix.lower() == ".png":
            self.images[0].save(self.out)
        else:
            self.images[0].save(self.out, save_all=True, append_images=self.images[1:],
                                duration=int(round(1000 / self.fps)), loop=0)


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
