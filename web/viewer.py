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

from web import framing
from web.frame import SERIES, Frame
from web.plots import Line, Plot
from web.scene import FleetScene
from web.server import stop_server

__all__ = ["Viewer"]

_STATUS_MARK = {"ok": "●", "fault": "✖", "stale": "◌", "ended": "■"}


def _hex(c: Sequence[int]) -> str:
    return "#{:02x}{:02x}{:02x}".format(*(int(v) for v in c))


class Viewer:
    """Base of the live and replay views on ``server``.

    Subclasses build their own panel part in :meth:`_build_controls` and provide
    :meth:`current_frame`, :meth:`plot_window` and :meth:`trace_paths`. ``first`` is the
    frame the start camera frames; ``force_scale`` (m/N) the arrows' start scale (None: 20
    mm/N); ``settle_time`` (s) starts the settled window shaded in the plots; ``scene`` a
    scene built by the subclass (several runs), else one :class:`~web.scene.FleetScene`;
    ``lines`` the plots' lines per series key (default: one per robot, in its colour).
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
                 obstacles: Sequence[tuple[str, np.ndarray]] = (), first: Frame | None = None,
                 force_scale: float | None = None, settle_time: float | None = None,
                 scene: Any = None, lines: Mapping[str, Sequence[Line]] | None = None
                 ) -> None:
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
        self.scene = scene if scene is not None else FleetScene(
            server, self.names, params, walls, plans, payload=payload,
            payload_plan=payload_plan, obstacles=obstacles)
        if force_scale is not None:
            self.scene.force_scale = float(force_scale)
        self._first = first
        self._last_frame: Frame | None = None
        self.home = self.camera_preset(framing.PRESETS[0])
        self._set_initial_camera(self.home)
        self._follow = "none"
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._slow_next = 0
        self._force_redraw = True
        self.frames_drawn = 0
        self.draw_seconds = 0.0  # time spent drawing, for the benchmark

        self._header = gui.add_html(f"<b>{title}</b>")
        self._build_controls()
        with gui.add_folder("View"):
            scale_mm = self.scene.force_scale * 1000
            self._scale = gui.add_slider("force scale (mm/N)", min=0.0,
                                         max=float(_round_up(4 * scale_mm)),
                                         step=float(_round_up(scale_mm) / 50),
                                         initial_value=round(scale_mm, 3))
            self._camera_dd = gui.add_dropdown("camera", self._camera_options(),
                                               initial_value=framing.PRESETS[0])
            self._show_plan = gui.add_checkbox("plan", True)
            self._show_traces = gui.add_checkbox("traces", True)
        self._scale.on_update(lambda _: self._redraw())
        self._camera_dd.on_update(lambda e: self.set_camera(e.target.value))
        self._show_plan.on_update(lambda e: self.scene.set_plan_visible(e.target.value))
        self._show_traces.on_update(lambda e: self.scene.set_traces_visible(e.target.value))
        self._status = gui.add_html("")
        self._status_text = ""
        self._plots: dict[str, Plot] = {}
        series = dict(series if series is not None else SERIES)
        labels = dict(series_labels or {})
        colors = {nm: (int(c[0]), int(c[1]), int(c[2]))
                  for nm, c in zip(self.names, self.scene.colors)}
        with gui.add_folder("Plots"):
            self._no_data = gui.add_html('<span style="font-size:0.85em;color:#888">'
                                         "the plots start with the run's first data</span>")
            for key, (label, unit) in series.items():
                title_ = f"{label} ({unit})" if unit != "-" else label
                plot_lines = (list(lines[key]) if lines is not None and key in lines else [
                    Line(nm, colors.get(nm, (60, 60, 60))) for nm in labels.get(key, self.names)])
                self._plots[key] = Plot(gui, title_, unit, plot_lines, settle_time=settle_time)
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

    def _camera_options(self) -> list[str]:
        follow = (["payload"] if self.has_payload else []) + self.names
        return [*framing.PRESETS, *(f"follow {n}" for n in follow)]

    def floor_points(self, frame: Frame) -> np.ndarray:
        """Floor points (M, 2) (m) that the start camera must show: every robot and the
        payload of ``frame``."""
        return self.scene.floor_points(frame)

    # -- the camera --------------------------------------------------------------------------

    def camera_preset(self, name: str, aspect: float = framing.ASPECT,
                      keep_out: tuple[float, float] | None = None) -> framing.Camera:
        """The camera of preset ``name`` (:data:`web.framing.PRESETS`; a ``follow ...``
        option starts from the robots' framing) for an image of ``aspect``; the oblique
        ones keep what they frame clear of the bottom-right corner ``keep_out`` (fractions
        of the width and height; :func:`web.framing.fit`)."""
        if name == "whole plan":
            return framing.fit(self.scene.plan_points(), aspect, keep_out=keep_out)
        frame = self._last_frame or self._first
        pts = (self.floor_points(frame) if frame is not None else self.scene.plan_points())
        if name == "top":
            return framing.top(pts, aspect)
        return framing.fit(pts, aspect, keep_out=keep_out)

    def set_camera(self, option: str) -> None:
        """Move every page's camera to ``option`` (a preset, or ``follow <name>``, which
        then keeps the payload or that robot in the middle)."""
        self._follow = option[len("follow "):] if option.startswith("follow ") else "none"
        server = self.server
        if server is None:
            return
        for client in server.get_clients().values():
            aspect = float(getattr(client.camera, "aspect", framing.ASPECT) or framing.ASPECT)
            preset = option if option in framing.PRESETS else framing.PRESETS[0]
            cam = self.camera_preset(preset, aspect)
            with client.atomic():
                client.camera.fov = cam.fov
                client.camera.look_at = cam.look_at
                client.camera.position = cam.position
                client.camera.up = cam.up
        self._redraw()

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
        plot = self._plots[key]
        if win is None:
            plot.set(np.empty(0), [])
        else:
            plot.set(*win)
        waiting = not any(p.visible for p in self._plots.values())
        if self._no_data.visible != waiting:
            self._no_data.visible = waiting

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

    def _set_initial_camera(self, camera: framing.Camera) -> None:
        cam = self.server.initial_camera
        cam.fov = camera.fov
        cam.look_at = camera.look_at
        cam.position = camera.position
        cam.up = camera.up


def _round_up(x: float) -> float:
    """``x`` rounded up to 1, 2 or 5 x 10^k."""
    if not x > 0:
        return 1.0
    mag = 10.0 ** np.floor(np.log10(x))
    for m in (1.0, 2.0, 5.0, 10.0):
        if m * mag >= x * (1 - 1e-9):
            return float(m * mag)
    return float(10 * mag)
