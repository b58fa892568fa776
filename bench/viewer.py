"""Benchmark of the browser view: can it draw 16 robots at 30 frames per second, and what
does it cost the world?

Not a test. Three parts (``--part``; all by default):

``draw``  The per-frame update cost of the scene with 16 robots (one wall, so every arrow kind
          is drawn): a 16-robot run is recorded, replayed at 1x with the draw loop at 30 fps
          and one websocket client draining every message viser sends (what a browser tab
          costs the server, without the rendering), and timed frame by frame; and the same
          for the live view, fed 60 telemetry samples per second on the in-memory bus. The two
          take turns in ``--repeats`` rounds (the order rotating); each figure is the median
          over the rounds of the round's own figure (frames/s, per-frame median, p95, max).
``browser`` The same replay with a real headless chromium connected (software WebGL): the
          frames the page itself renders per second (a browser on a GPU does better), the
          median of ``--repeats`` measurements.
``world`` ``fleet run`` of the 16-robot scenario with its viewer against ``--headless``, in
          the same command line otherwise: the world's real-time factor in each (median of
          ``--repeats`` interleaved pairs, which of the two runs first alternating), and the
          cost of the viewer in per cent.

    python bench/viewer.py [--part draw|browser|world] [--robots 16] [--repeats 3]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# Run as a script, bench/ comes first on sys.path, and bench/payload.py would shadow the
# payload package: the project root instead.
sys.path[:] = [str(ROOT)] + [p for p in sys.path if Path(p or ".").resolve() != ROOT / "bench"]

import numpy as np  # noqa: E402 - after the sys.path fix above


def scenario_yaml(n: int, duration: float, mode: str | None = None) -> str:
    """``n`` robots on a grid, each on a line with its end-effector on a sine, and a wall that
    the first row's end-effectors touch."""
    lines = [f"name: bench-viewer-{n}", f"duration: {duration}",
             f"metrics: {{settle_time: {duration / 2}}}"]
    if mode:
        lines.append(f"time: {{mode: {mode}}}")
    lines.append("robots:")
    cols = int(np.ceil(np.sqrt(n)))
    for i in range(n):
        x0, y0 = 2.5 * (i % cols), 1.6 * (i // cols)
        lines += [
            f"  - name: r{i}",
            "    controller: {gains: {kv: 10, kp: 25, kf: 0, k2: 5, xi: 2, kpv: 4, kpw: 8}}",
            "    task:",
            f"      ee: {{kind: sine, start: [{x0 + 0.4}, {y0 + 0.3}], speed: 0.3,"
            " amplitude: 0.15}",
            f"      base: {{kind: line, start: [{x0}, {y0}], velocity: [0.3, 0.0]}}",
        ]
    lines += ["environment:", "  walls:",
              "    - {name: wall, point: [0.0, 0.42], normal: [0.0, -1.0], stiffness: 1000.0}"]
    return "\n".join(lines) + "\n"


class DrainClient:
    """A websocket client that reads and discards everything the viser server sends, as a
    browser tab would receive it."""

    def __init__(self, port: int) -> None:
        import msgspec
        import viser
        from websockets.sync.client import connect
        from websockets.typing import Subprotocol

        self.ws = connect(f"ws://127.0.0.1:{port}",
                          subprotocols=[Subprotocol(f"viser-v{viser.__version__}")],
                          max_size=None, compression=None)
        # viser counts a client as connected once it reports its camera, as a page does
        self.ws.send(msgspec.msgpack.encode({
            "type": "ViewerCameraMessage", "wxyz": [1.0, 0.0, 0.0, 0.0],
            "position": [0.0, -5.0, 5.0], "fov": 1.0, "near": 0.01, "far": 1000.0,
            "image_height": 800, "image_width": 1280, "look_at": [0.0, 0.0, 0.0],
            "up_direction": [0.0, 0.0, 1.0]}))
        self.bytes = 0
        self.messages = 0
        self._stop = False
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        while not self._stop:
            try:
                data = self.ws.recv(timeout=0.5)
            except TimeoutError:
                continue
            except Exception:
                return
            self.bytes += len(data)
            self.messages += 1

    def close(self) -> None:
        self._stop = True
        self.ws.close()
        self.thread.join(timeout=5)


def _timed_draws(viewer, seconds: float) -> dict:
    """Run the viewer's own draw loop for ``seconds`` and time every frame it draws."""
    times: list[float] = []
    orig = viewer.draw_once

    def timed(force: bool = False) -> bool:
        t0 = time.perf_counter()
        drawn = orig(force)
        if drawn:
            times.append(time.perf_counter() - t0)
        return drawn

    viewer.draw_once = timed
    wall0 = time.perf_counter()
    viewer.start()
    time.sleep(seconds)
    wall = time.perf_counter() - wall0
    viewer._stop.set()
    viewer._thread.join()
    viewer._thread = None
    ms = np.array(times) * 1e3
    return {"frames": len(times), "fps": len(times) / wall,
            "ms_median": float(np.median(ms)), "ms_p95": float(np.percentile(ms, 95)),
            "ms_max": float(ms.max()), "budget_ms": 1000 / viewer.fps}


def record(n: int, duration: float, out: Path) -> Path:
    from fleet.scenario import loads
    from fleet.sim.runner import run

    run(loads(scenario_yaml(n, duration)), out, progress=False)
    return out


def draw_replay(rec, seconds: float) -> dict:
    """One measurement of the replay's draw loop, playing at 1x."""
    from web.replay import ReplayViewer
    from web.server import start_server

    server = start_server(0)
    viewer = ReplayViewer(server, rec)
    client = DrainClient(server.get_port())
    try:
        while not server.get_clients():
            time.sleep(0.01)
        viewer.play()
        res = _timed_draws(viewer, seconds)
        res["MB_per_s"] = client.bytes / seconds / 1e6
        return res
    finally:
        client.close()
        viewer.stop()


def draw_live(rec, n: int, seconds: float) -> dict:
    """One measurement of the live view's draw loop, a fake world publishing 60 telemetry
    samples per second from the recording."""
    from fleet.runtime.bus import Keys, MemoryBus, MemoryNetwork
    from fleet.runtime.messages import RobotTelemetry, Telemetry
    from fleet.scenario import loads
    from web.live import LiveViewer
    from web.server import start_server

    sc = loads(scenario_yaml(n, 2.0))
    net = MemoryNetwork()
    world = MemoryBus(net)
    server = start_server(0)
    viewer = LiveViewer(server, sc, MemoryBus(net), "bench")
    client = DrainClient(server.get_port())
    stop = threading.Event()
    decode_cost: list[float] = []

    def publish() -> None:
        keys = Keys("bench")
        tracks = [rec.robots[nm] for nm in rec.robot_names]
        k = 0
        while not stop.is_set():
            k = (k + 16) % len(tracks[0].t)
            msg = Telemetry(tick=k, t=float(tracks[0].t[k]), rtf=1.0, paused=False, robots=tuple(
                RobotTelemetry(name=nm, q=tuple(tr.q[k]), ee=tuple(tr.ee[k]), faulted=False)
                for nm, tr in zip(rec.robot_names, tracks)), extra={})
            t0 = time.perf_counter()
            world.put(keys.telemetry, msg.encode())  # delivered synchronously: decode included
            decode_cost.append(time.perf_counter() - t0)
            stop.wait(1 / 60)

    pub = threading.Thread(target=publish, daemon=True)
    try:
        while not server.get_clients():
            time.sleep(0.01)
        pub.start()
        res = _timed_draws(viewer, seconds)
        res["MB_per_s"] = client.bytes / seconds / 1e6
        res["telemetry_ms_median"] = float(np.median(decode_cost) * 1e3)
        return res
    finally:
        stop.set()
        pub.join()
        client.close()
        viewer.stop()


def _medians(rounds: list[dict]) -> dict:
    """Each figure's median over the rounds, and the rounds themselves."""
    out: dict = {k: statistics.median(r[k] for r in rounds) for k in rounds[0]}
    out["rounds"] = rounds
    return out


def part_draw(n: int, seconds: float, run_dir: Path, repeats: int) -> dict:
    from fleet.recording import load

    rec = load(run_dir)
    kinds = {"replay": lambda: draw_replay(rec, seconds),
             "live": lambda: draw_live(rec, n, seconds)}
    names = list(kinds)
    rounds: dict[str, list[dict]] = {k: [] for k in names}
    for r in range(repeats):
        for kind in names[r % 2:] + names[: r % 2]:  # interleaved, the order rotating
            rounds[kind].append(kinds[kind]())
    return {k: _medians(v) for k, v in rounds.items()}


def part_browser(seconds: float, run_dir: Path, repeats: int = 1) -> dict:
    """The page's own frame rate, the median of ``repeats`` measurements."""
    rounds = [_browser_once(seconds, run_dir) for _ in range(repeats)]
    if "skipped" in rounds[0]:
        return rounds[0]
    return _medians(rounds)


def _browser_once(seconds: float, run_dir: Path) -> dict:
    from fleet.recording import load
    from web._browser import Browser, chromium_missing
    from web.replay import ReplayViewer
    from web.server import start_server, url

    why = chromium_missing()
    if why:
        return {"skipped": why}
    server = start_server(0)
    viewer = ReplayViewer(server, load(run_dir))
    viewer.start()
    browser = Browser(1280, 800)
    ms = int(seconds * 1000)
    js = ("() => new Promise(r => { let n = 0; const t0 = performance.now(); function f() "
          f"{{ n++; if (performance.now() - t0 < {ms}) requestAnimationFrame(f); else "
          "r(n / ((performance.now() - t0) / 1000)); } requestAnimationFrame(f); })")
    try:
        browser.open(url(server))
        viewer.play()
        n0, t0 = viewer.frames_drawn, time.perf_counter()
        fps = browser.page.evaluate(js)
        server_fps = (viewer.frames_drawn - n0) / (time.perf_counter() - t0)
        return {"page_fps": fps, "server_fps": server_fps}
    finally:
        browser.close()
        viewer.stop()


def _cpu_seconds(tag: str) -> dict[str, float]:
    """CPU time (user + system, s) of the live processes whose command line holds ``tag``,
    by kind: the viewer (``web.live``) and the rest of the run."""
    tick = os.sysconf("SC_CLK_TCK")
    out = {"viewer": 0.0, "run": 0.0}
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            cmd = (d / "cmdline").read_bytes()
            stat = (d / "stat").read_text()
        except OSError:
            continue
        if tag.encode() not in cmd:
            continue
        fields = stat.rsplit(")", 1)[1].split()
        cpu = (int(fields[11]) + int(fields[12])) / tick
        out["viewer" if b"web.live" in cmd else "run"] += cpu
    return out


def _fleet_run(args: list[str], out: Path, tag: str, watch: bool = False
               ) -> tuple[float, dict[str, float]]:
    """The world's real-time factor in one ``fleet run`` (run id ``tag``) and the CPU seconds
    its processes used (the last reading before they ended); with ``watch``, a websocket
    client (a browser tab without the rendering) is connected to the live view as soon as it
    is up, so that the viewer draws every frame."""
    cmd = [sys.executable, "-m", "fleet.cli", "run", *args, "--out", str(out), "-q",
           "--run-id", tag]
    p = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True, start_new_session=True)
    assert p.stdout is not None and p.stderr is not None
    client = None
    cpu = {"viewer": 0.0, "run": 0.0}
    try:
        if watch:
            line = p.stdout.readline()
            if not line.startswith("live view: "):
                raise RuntimeError(f"no live view: {line!r} {p.stderr.read()[-2000:]}")
            port = int(line.split()[2].rstrip("/").rsplit(":", 1)[1])
            client = DrainClient(port)
            base = _cpu_seconds(tag)["viewer"]  # its start-up, before the run: not counted
        else:
            base = 0.0
        while p.poll() is None:
            now = _cpu_seconds(tag)
            cpu = {k: max(cpu[k], now[k]) for k in cpu}
            time.sleep(0.2)
        err = p.stderr.read()
    finally:
        if client is not None:
            client.close()
        if p.poll() is None:
            p.kill()
            p.wait()
    if p.returncode != 0:
        raise RuntimeError(f"fleet run failed ({p.returncode}):\n{err[-2000:]}")
    cpu["viewer"] -= base
    return float(json.loads((out / "summary.json").read_text())["real_time_factor"]), cpu


def part_world(n: int, duration: float, repeats: int, mode: str | None) -> dict:
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        sc = tmp / "scenario.yaml"
        sc.write_text(scenario_yaml(n, duration, mode))
        headless, viewer, ratios, shares = [], [], [], []
        for k in range(repeats):  # interleaved pairs, so that a slow spell hits both alike
            def headless_run(k: int = k) -> tuple[float, dict[str, float]]:
                return _fleet_run([str(sc), "--headless"], tmp / f"h{k}", f"benchh{k}")

            def viewer_run(k: int = k) -> tuple[float, dict[str, float]]:
                return _fleet_run([str(sc), "--port", "0"], tmp / f"v{k}", f"benchv{k}",
                                  watch=True)

            if k % 2 == 0:  # which runs first alternates
                h, _ = headless_run()
                v, cpu = viewer_run()
            else:
                v, cpu = viewer_run()
                h, _ = headless_run()
            headless.append(h)
            viewer.append(v)
            ratios.append(v / h)
            shares.append(100 * cpu["viewer"] / max(cpu["viewer"] + cpu["run"], 1e-9))
    return {"rtf_headless_median": statistics.median(headless),
            "rtf_viewer_median": statistics.median(viewer),
            "cost_percent_median_of_pairs": 100 * (1 - statistics.median(ratios)),
            "viewer_cpu_share_percent_median": statistics.median(shares),
            "runs": {"headless": headless, "viewer": viewer, "viewer_cpu_share": shares}}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--part", choices=["draw", "browser", "world", "all"], default="all")
    p.add_argument("--robots", type=int, default=16)
    p.add_argument("--seconds", type=float, default=10.0, help="of drawing, per measurement")
    p.add_argument("--duration", type=float, default=4.0, help="simulated s of the world runs")
    p.add_argument("--repeats", type=int, default=3, help="rounds of each part")
    p.add_argument("--mode", default="lockstep",
                   help="time mode of the world runs (the live view needs a distributed one)")
    args = p.parse_args()
    results: dict = {"robots": args.robots, "cpus": os.cpu_count()}
    with tempfile.TemporaryDirectory() as tmp:
        run_dir = Path(tmp) / "run"
        if args.part in ("draw", "browser", "all"):
            record(args.robots, 3.0, run_dir)
        if args.part in ("draw", "all"):
            results["draw"] = part_draw(args.robots, args.seconds, run_dir, args.repeats)
        if args.part in ("browser", "all"):
            results["browser"] = part_browser(args.seconds, run_dir, args.repeats)
    if args.part in ("world", "all"):
        results["world"] = part_world(args.robots, args.duration, args.repeats, args.mode)
    print(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
