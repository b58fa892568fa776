"""Replay of a recorded run in the browser: ``fleet view DIR``.

The timeline (play, pause, speed, a time slider) drives the same scene and plots as the live
view; the plots show the window that ends at the cursor. A run cut short replays up to the
end of its recording.
"""

from __future__ import annotations

import os
import sys
import threading
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from web.frame import Frame, RecordingFrames, fault_lines, obstacle_outlines, payload_outlines
from web.framing import arrow_scale
from web.server import start_server, url
from web.viewer import Viewer

__all__ = ["ReplayViewer", "open_replay", "main"]

SPEEDS = ("0.1", "0.25", "0.5", "1", "2", "5", "10")


def _robot_params(scenario: Mapping[str, Any], names: list[str]) -> list[dict[str, Any]]:
    """Each robot's ``params`` of a resolved scenario, with its ``kind`` where it is not the
    WMM (what :meth:`robot.body.BodyParams.from_params` draws it by)."""
    by_name = {r.get("name"): r for r in scenario.get("robots", []) or []}
    out = []
    for n in names:
        r = by_name.get(n, {})
        p = dict(r.get("params", {}) or {})
        if r.get("kind", "wmm") != "wmm":
            p["kind"] = r["kind"]
        out.append(p)
    return out


class ReplayViewer(Viewer):
    """A recorded run (:func:`fleet.recording.load` output) on ``server``."""

    def __init__(self, server: Any, recording: Any, title: str | None = None) -> None:
        self.frames = RecordingFrames(recording)
        self.recording = recording
        scenario = recording.scenario or {}
        names = self.frames.names
        f = self.frames
        plans = dict(zip(names, zip(f.path("ee_des", f.t_start, f.t_end, 200),
                                    f.path("axle_des", f.t_start, f.t_end, 200))))
        env = scenario.get("environment") or {}
        walls = env.get("walls") or []
        outline = payload_outlines(f.view) if f.payload is not None else None
        self._init_timeline(f, recording.complete)
        super().__init__(server, names, _robot_params(scenario, names), walls, plans,
                         title=title or f"replay: {scenario.get('name', 'run')}",
                         series=f.series, series_labels=f.series_labels, payload=outline,
                         payload_plan=f.payload_path("pose_des", f.t_start, f.t_end, 200),
                         obstacles=obstacle_outlines(f.view), first=f.frame(f.t_start),
                         force_scale=arrow_scale(f.force_magnitudes()),
                         settle_time=f.settle_time)

    def _init_timeline(self, frames: Any, complete: bool) -> None:
        """The cursor's state over ``frames`` (anything with ``t_start``, ``t_end``,
        ``duration`` and ``frame(t)``), before the panel is built."""
        self.frames = frames
        self._complete = complete
        self._t = frames.t_start
        self._playing = False
        self._speed = 1.0
        self._seek: float | None = None
        self._wall_prev = time.perf_counter()
        self._frame_lock = threading.Lock()
        self._frame_cache: tuple[float, Frame] | None = None
        self._ui_t: float | None = None
        self._ui_wall = 0.0

    # -- panel -------------------------------------------------------------------------------

    def _build_controls(self) -> None:
        gui = self.server.gui
        f = self.frames
        with gui.add_folder("Timeline"):
            self._play = gui.add_button("Play", icon=None)
            self._pause = gui.add_button("Pause")
            self._speed_dd = gui.add_dropdown("speed (x)", SPEEDS, initial_value="1")
            step = 0.001 if f.duration <= 2 else 0.01
            self._slider = gui.add_slider("time (s)", min=round(f.t_start, 3),
                                          max=round(f.t_end, 3), step=step,
                                          initial_value=round(f.t_start, 3))
        ended = "" if self._complete else " (cut short: replay ends where it does)"
        self._time_text = gui.add_html("")
        self._ended = ended
        self._play.on_click(lambda _: self.play())
        self._pause.on_click(lambda _: self.pause())
        self._speed_dd.on_update(lambda e: setattr(self, "_speed", float(e.target.value)))

        def on_slider(event: Any) -> None:
            if event.client is not None:  # moved in a browser, not by the draw loop
                self.seek(float(event.target.value))

        self._slider.on_update(on_slider)

    # -- control, from Python or the panel ---------------------------------------------------

    @property
    def t(self) -> float:
        """The cursor (s of simulation time)."""
        return self._t

    @property
    def playing(self) -> bool:
        return self._playing

    def play(self) -> None:
        if self._t >= self.frames.t_end:
            self._seek = self.frames.t_start
        self._wall_prev = time.perf_counter()
        self._playing = True

    def pause(self) -> None:
        self._playing = False

    def seek(self, t: float) -> None:
        """Move the cursor to ``t`` (s), clamped to the recording."""
        self._seek = float(np.clip(t, self.frames.t_start, self.frames.t_end))
        self._redraw()

    # -- what the draw loop asks -------------------------------------------------------------

    def current_frame(self) -> Frame:
        now = time.perf_counter()
        dt_wall, self._wall_prev = now - self._wall_prev, now
        seeked = self._seek is not None
        if seeked:
            self._t, self._seek = self._seek, None
        elif self._playing:
            self._t = min(self._t + dt_wall * self._speed, self.frames.t_end)
            if self._t >= self.frames.t_end:
                self._playing = False
        t = self._t
        if self._frame_cache is None or self._frame_cache[0] != t:
            self._frame_cache = (t, self.frames.frame(t))
        # The slider and the time text follow at 10 Hz while playing, at once otherwise.
        if self.server is not None and t != self._ui_t and (
                seeked or not self._playing or now - self._ui_wall >= 0.1):
            self._ui_t, self._ui_wall = t, now
            self._slider.value = round(t, 3)
            self._time_text.content = f"t = {t:.3f} s of {self.frames.t_end:.3f} s{self._ended}"
        return self._frame_cache[1]

    def plot_window(self, key: str, span: float) -> tuple[np.ndarray, list[np.ndarray]]:
        return self.frames.window(key, self._t, span)

    def trace_paths(self) -> tuple[list[np.ndarray], list[np.ndarray], np.ndarray]:
        f = self.frames
        return (f.path("ee", f.t_start, self._t, 200), f.path("axle", f.t_start, self._t, 200),
                f.payload_path("pose", f.t_start, self._t, 200))

    def status_html(self, frame: Frame) -> str:
        lines = fault_lines(self.recording.events, frame.t)
        return "".join(f"<b>{line}</b><br>" for line in lines)


def open_replay(run_dir: str | os.PathLike[str], port: int | None = None,
                host: str = "127.0.0.1") -> ReplayViewer:
    """Load the run in ``run_dir``, serve it and start drawing; the caller stops it."""
    from fleet.recording import load

    recording = load(run_dir)
    server = start_server(port, host=host)
    try:
        viewer = ReplayViewer(server, recording, title=f"replay: {Path(run_dir).name}")
    except BaseException:
        server.stop()
        raise
    viewer.start()
    return viewer


def main(run_dir: str | os.PathLike[str], port: int | None = None) -> int:
    """``fleet view DIR``: serve the replay until Ctrl-C."""
    try:
        viewer = open_replay(run_dir, port)
    except ValueError as e:  # e.g. a recording without a single tick
        print(f"error: {run_dir}: {e}", file=sys.stderr)
        return 2
    return serve(viewer, f"replay of {run_dir}")


def serve(viewer: Viewer, what: str) -> int:
    """Say where ``viewer`` is served, then serve until Ctrl-C (a Ctrl-C from the moment the
    address is said is a clean stop: a client that reads it, opens the page and stops the
    viewer can do all that before this thread gets the interpreter back from the server's)."""
    try:
        print(f"{what} at {url(viewer.server)} (Ctrl-C to stop)", flush=True)
        while True:
            time.sleep(3600)
    except KeyboardInterrupt:
        pass
    finally:
        viewer.stop()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
