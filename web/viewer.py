"""What the live and the replay view share: the scene, the panel, the plots and the draw loop.

One thread draws at a fixed rate (30 frames per second by default): it asks the subclass for
the current :class:`~web.frame.Frame`, moves the scene to it, and refreshes the slower parts
(plots, traces, text) at a lower rate. GUI callbacks only set flags that the draw thread reads,
so only that thread changes the scene. While no browser is connected nothing is drawn.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from web.frame import SERIES, Frame
from web.scene import FleetScene
from web.server import stop_server

__all__ = ["Viewer"]

_STATUS_MARK = {"ok": "●", "fault": "✖", "stale": "◌", "ended": "■"}


def _hex(c: Sequence[int]) -> str:
    return "#{:02x}{:02x}{:02x}".format(*(int(v) for v in c))


class Viewer:
    """Base of the live and replay views on ``server``.

    Subclasses build their own panel part in :meth:`_build_controls` and provide
    :meth:`current_frame`, :meth:`plot_window` and :meth:`trace_paths`.
    """

    fps = 30.0
    plot_span = 5.0  # s of simulation time in the plots

    def __init__(self, server: Any, names: Sequence[str], params: Sequence[Mapping[str, Any]],
                 walls: Sequence[Mapping[str, Any]] = (),
                 plans: Mapping[str, tuple[np.ndarray, np.ndarray]] | None = None,
                 title: str = "fleet", series: Mapping[str, tuple[str, str]] | None = None,
                 series_labels: Mapping[str, Sequence[str]] | None = None,
                 payload: np.ndarray | Sequence[np.ndarray] | None = None,
                 payload_plan: np.ndarray | None = None,
                 obstacles: Sequence[tuple[str, np.ndarray]] = ()) -> None:
        self.server = server
        self.names = list(names)
        self.title = title
        gui = server.gui
        gui.configure_theme(show_share_button=False, control_width="medium")
        gui.main_panel.dock_right()
        # Shadows and the environment map cost a software renderer (a VM, a CI browser) about
        # 30x in frame rate; the flat "toon" materials of the scene need neither.
        server.scene.configure_default_lights(True, cast_shadow=False)
        server.scene.configure_environment_map(None)
        self.has_payload = payload is not None
        self.scene = FleetScene(server, self.names, params, walls, plans, payload=payload,
                                payload_plan=payload_plan, obstacles=obstacles)
        self._set_initial_camera()
        self._follow = "none"
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._last_frame: Frame | None = None
        self._slow_next = 0
        self._force_redraw = True
        self.frames_drawn = 0
        self.draw_seconds = 0.0  # time spent drawing, for the benchmark

        self._header = gui.add_html(f"<b>{title}</b>")
        self._build_controls()
        with gui.add_folder("View"):
            self._scale = gui.add_slider("force scale (mm/N)", min=0.0, max=50.0, step=0.5,
                                         initial_value=self.scene.force_scale * 1000)
            self._follow_dd = gui.add_dropdown("follow", self._follow_options(),
                                                initial_value="none")
            self._show_plan = gui.add_checkbox("plan", True)
            self._show_traces = gui.add_checkbox("traces", True)
        self._scale.on_update(lambda _: self._redraw())
        self._follow_dd.on_update(lambda e: setattr(self, "_follow", e.target.value))
        self._show_plan.on_update(lambda e: self.scene.set_plan_visible(e.target.value))
        self._show_traces.on_update(lambda e: self.scene.set_traces_visible(e.target.value))
        self._status = gui.add_html("")
        self._status_text = ""
        self._plots = {}
        self._plot_data: dict[str, tuple[np.ndarray, ...]] = {}
        series = dict(series if series is not None else SERIES)
        labels = dict(series_labels or {})
        with gui.add_folder("Plots"):
            for key, (label, unit) in series.items():
                title_ = f"{label} ({unit})" if unit != "-" else label
                self._plots[key] = self._add_plot(title_, labels.get(key, self.names))
        server.on_client_connect(lambda _client: self._redraw())

    # -- for subclasses ----------------------------------------------------------------------

    def _build_controls(self) -> None:
        """Add the subclass's own panel widgets (called inside ``__init__``)."""

    def current_frame(self) -> Frame | None:
        """The frame to draw now, or None when there is nothing (yet)."""
        raise NotImplementedError

    def plot_window(self, key: str, span: float) -> tuple[np.ndarray, list[np.ndarray]] | None:
        """The plotted series ``key`` over the last ``span`` s: ``(times, per robot)``."""
        return None

    def trace_paths(self) -> tuple[list[np.ndarray], list[np.ndarray], np.ndarray | None] | None:
        """The travelled ``(ee, axle, payload)`` paths, (K, 2) per robot (and one for the
        payload, or None), or None."""
        return None

    def status_html(self, frame: Frame) -> str:
        """Extra lines of the status block."""
        return ""

    def _follow_options(self) -> list[str]:
        return ["none", *(["payload"] if self.has_payload else []), *self.names]

    # -- the draw loop -----------------------------------------------------------------------

    def _redraw(self) -> None:
        self._force_redraw = True

    def start(self) -> Viewer:
        """Start drawing in a background thread."""
        if self._thread is None:
            self._thread = threading.Thread(target=self._run, name="fleet-viewer", daemon=True)
            self._thread.start()
        return self

    def stop_drawing(self) -> None:
        """Stop the draw thread; the server goes on (e.g. for another view on it)."""
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=5)
        self._thread = None

    def stop(self) -> None:
        """Stop drawing and stop the server; safe to call more than once."""
        self.stop_drawing()
        if self.server is not None:
            stop_server(self.server)
            self.server = None

    def __enter__(self) -> Viewer:
        return self.start()

    def __exit__(self, *exc: Any) -> None:
        self.stop()

    def _run(self) -> None:
        period = 1.0 / self.fps
        next_t = time.perf_counter()
        while not self._stop.is_set():
            try:
                self.draw_once()
            except Exception as e:  # a drawing bug must not take the run down with it
                import traceback

                traceback.print_exc()
                print(f"viewer: drawing failed: {e}")
                self._stop.wait(1.0)
            next_t += period
            delay = next_t - time.perf_counter()
            if delay < -period:  # fell behind: skip the missed frames, do not catch up
                next_t = time.perf_counter()
                delay = 0.0
            self._stop.wait(max(delay, 0.0))

    def draw_once(self, force: bool = False) -> bool:
        """Draw the current frame if a browser is connected (or ``force``); True if drawn.

        Each frame moves the scene and does one of the slower refreshes (a plot, the traces,
        the text) in turn, so that no frame does them all: with five plots each is refreshed
        about four times a second at 30 fps. A forced redraw does everything.
        """
        server = self.server
        if server is None:
            return False
        frame = self.current_frame()
        if not force and not server.get_clients():
            return False
        if frame is None:
            return False
        t0 = time.perf_counter()
        redraw = self._force_redraw or force
        self._force_redraw = False
        self.scene.force_scale = float(self._scale.value) / 1000.0
        with server.atomic():
            if redraw or frame is not self._last_frame:
                self.scene.update(frame)
            tasks = self._slow_tasks()
            if redraw:
                for task in tasks:
                    task(frame)
            else:
                self._slow_next = (self._slow_next + 1) % len(tasks)
                tasks[self._slow_next](frame)
        self._follow_camera(frame)
        self._last_frame = frame
        self.frames_drawn += 1
        self.draw_seconds += time.perf_counter() - t0
        return True

    def _slow_tasks(self) -> list:
        tasks = [lambda f, k=key: self._draw_plot(k) for key in self._plots]
        return [*tasks, self._draw_traces, self._draw_text]

    def _draw_plot(self, key: str) -> None:
        win = self.plot_window(key, self.plot_span)
        if win is None:
            return
        x, ys = win
        data = (np.asarray(x, float), *(np.asarray(y, float) for y in ys))
        last = self._plot_data.get(key)
        # viser cannot compare tuples of arrays, so it would send an unchanged plot again
        if last is None or not all(np.array_equal(a, b, equal_nan=True)
                                   for a, b in zip(last, data)):
            self._plots[key].data = data
            self._plot_data[key] = data

    def _draw_traces(self, frame: Frame) -> None:
        if self.scene.traces_visible:
            paths = self.trace_paths()
            if paths is not None:
                self.scene.set_traces(*paths)

    def _draw_text(self, frame: Frame) -> None:
        text = self._status_block(frame)
        if text != self._status_text:
            self._status_text = text
            self._status.content = text

    def _status_block(self, frame: Frame) -> str:
        rows = []
        status = frame.status or ["ok"] * len(self.names)
        for name, color, st in zip(self.names, self.scene.colors, status):
            mark = _STATUS_MARK.get(st, "?")
            rows.append(f'<span style="color:{_hex(color)}">{mark}</span> {name}: {st}')
        cols = "<br>".join(rows)
        return f'<div style="font-size:0.85em">{self.status_html(frame)}{cols}</div>'

    def _follow_camera(self, frame: Frame) -> None:
        target = self.follow_target(frame)
        if target is None:
            return
        goal = np.array([target[0], target[1], 0.0])
        for client in self.server.get_clients().values():
            cam = client.camera
            offset = np.asarray(cam.position) - np.asarray(cam.look_at)
            if np.allclose(np.asarray(cam.look_at), goal, atol=1e-4):
                continue
            with client.atomic():
                cam.look_at = goal
                cam.position = goal + offset

    def follow_target(self, frame: Frame) -> tuple[float, float] | None:
        """The floor point the camera follows, or None."""
        name = self._follow
        if name in self.names:
            i = self.names.index(name)
            return float(frame.q[i, 0]), float(frame.q[i, 1])
        if name == "payload" and frame.payload is not None:
            x, y = np.asarray(frame.payload.pose, float)[:2]
            return float(x), float(y)
        return None

    # -- pieces ------------------------------------------------------------------------------

    def _set_initial_camera(self) -> None:
        x0, x1, y0, y1 = self.scene.extent
        cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
        size = max(x1 - x0, y1 - y0, 2.0)
        cam = self.server.initial_camera
        cam.look_at = (cx, cy, 0.0)
        cam.position = (cx, cy - 0.75 * size, 0.6 * size)
        cam.up = (0.0, 0.0, 1.0)

    def _add_plot(self, title: str, labels: Sequence[str]) -> Any:
        from viser import uplot

        n = len(labels)
        x = np.array([0.0, 1e-3])
        data = (x, *(np.full(2, np.nan) for _ in range(n)))
        series = [uplot.Series(label="t (s)")]
        colors = dict(zip(self.names, self.scene.colors))
        for name in labels:
            c = colors.get(name, (60, 60, 60))
            series.append(uplot.Series(label=name, stroke=_hex(c), width=1.5))
        return self.server.gui.add_uplot(
            data, tuple(series), title=title, height=140,
            scales={"x": uplot.Scale(time=False, auto=True)},
            legend=uplot.Legend(show=n <= 6),
        )
