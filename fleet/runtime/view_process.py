"""How ``fleet run`` starts its live view: a viewer process beside the run.

The viewer runs in its own process (``python -m web.live``), so drawing never competes with
the world for the Python interpreter, and it only listens: the world publishes telemetry
whether or not anyone watches, and the viewer process dying or lagging changes nothing for the
run. It joins the run's Zenoh network on loopback: where the world listens (a free port fixed
here when the scenario names none) or the router the scenario connects to.

When the run is over, the view turns into the replay of the run's recording on the same page
(:meth:`ViewProcess.replay`); ``fleet run`` keeps it open in an interactive terminal until
Ctrl-C.
"""

from __future__ import annotations

import contextlib
import json
import os
import selectors
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, TypeVar

import yaml

__all__ = ["ViewProcess", "finish", "joinable", "monitor", "start", "start_beside"]


def joinable(scenario: Any) -> tuple[Any, tuple[str, ...]]:
    """``scenario`` made joinable by a viewer, and the Zenoh endpoints a viewer connects to:
    the scenario's router (``zenoh.connect``), or where the world listens, given a Unix socket
    in a private directory when the scenario leaves it to the world."""
    from fleet.runtime.bus import loopback_endpoints, private_socket
    from fleet.scenario import from_dict

    z = scenario.zenoh
    if z.connect:
        return scenario, tuple(z.connect)
    if z.listen:
        return scenario, loopback_endpoints(z.listen)
    ep = private_socket()
    return from_dict(scenario.to_dict(), overrides=[f"zenoh.listen={json.dumps([ep])}"]), (ep,)


class ListenerProcess:
    """A process beside a run that only listens to its telemetry (the live view, the Foxglove
    bridge): ``python -m module -`` with ``args``, the resolved scenario on its standard input,
    dying with this process; it prints ``<banner> at <address>`` once it serves."""

    banner = ""

    def __init__(self, module: str, args: list[str], scenario: Any) -> None:
        from fleet.runtime import proc

        env = dict(os.environ)
        env[proc.PARENT_ENV] = str(os.getpid())  # it dies with us
        env.setdefault("PYTHONUNBUFFERED", "1")
        self.proc = subprocess.Popen([sys.executable, "-m", module, "-", *args],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=None,
                                     text=True, env=env, start_new_session=True)
        assert self.proc.stdin is not None
        self.proc.stdin.write(yaml.safe_dump(scenario.to_dict(), sort_keys=False))
        self.proc.stdin.close()
        self.url: str | None = None

    def wait_url(self, timeout: float = 60.0) -> str | None:
        """The address it serves, once it serves (None if it failed to start)."""
        assert self.proc.stdout is not None
        sel = selectors.DefaultSelector()
        sel.register(self.proc.stdout, selectors.EVENT_READ)
        end = time.monotonic() + timeout
        try:
            while time.monotonic() < end:
                if not sel.select(max(0.0, end - time.monotonic())):
                    break
                line = self.proc.stdout.readline()
                if not line:
                    return None
                if line.startswith(f"{self.banner} at "):
                    self.url = line.split(" at ", 1)[1].strip()
                    return self.url
        finally:
            sel.close()
        return None

    def close(self) -> None:
        """Stop it (SIGTERM, then SIGKILL of its group) and reap it."""
        from fleet.runtime import proc

        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                pass
        proc.kill_group(self.proc.pid)
        if self.proc.poll() is None:
            self.proc.wait(timeout=5)
        if self.proc.stdout is not None:
            self.proc.stdout.close()


class ViewProcess(ListenerProcess):
    """The viewer process of run ``run_id`` of ``scenario`` (a Scenario), serving on 127.0.0.1
    at ``port`` (default 8080, or the next free one), joining ``connect``; ``out_dir`` is the
    run's folder, replayed once the run is over."""

    banner = "live view"

    def __init__(self, scenario: Any, run_id: str, connect: tuple[str, ...],
                 port: int | None, out_dir: str | os.PathLike[str]) -> None:
        args = ["--run-id", run_id, "--replay-dir", str(out_dir), "--mode", scenario.zenoh.mode]
        for ep in connect:
            args += ["--connect", ep]
        if port is not None:
            args += ["--port", str(port)]
        super().__init__("web.live", args, scenario)

    def replay(self) -> None:
        """Turn the view into the replay of the finished run."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGUSR1)


def start(scenario: Any, run_id: str, port: int | None, out_dir: str | os.PathLike[str]
          ) -> tuple[Any, ViewProcess | None]:
    """For ``fleet run``: make the scenario joinable, start its viewer and print the page's
    address; ``(scenario to run, viewer or None if it could not start)``."""
    return start_beside(scenario, lambda sc, connect: ViewProcess(sc, run_id, connect, port,
                                                                  Path(out_dir)),
                        "live view", "live view", "--headless runs without it")


_L = TypeVar("_L", bound=ListenerProcess)


def start_beside(scenario: Any, make: Callable[[Any, tuple[str, ...]], _L], what: str,
                 label: str, note: str) -> tuple[Any, _L | None]:
    """Make ``scenario`` joinable, start the listener ``make(scenario, endpoints)`` and print
    its address (``<label>: <url>  (<note>)``); ``(scenario to run, the listener or None if it
    could not start, said as the ``what`` that did not start)``."""
    scenario, connect = joinable(scenario)
    listener = make(scenario, connect)
    url = listener.wait_url()
    if url is None:
        listener.close()
        print(f"warning: the {what} did not start; running without it", file=sys.stderr)
        return scenario, None
    print(f"{label}: {url}  ({note})", flush=True)
    return scenario, listener


def finish(view: ViewProcess | None, complete: bool) -> None:
    """For ``fleet run`` at the end of the run: in an interactive terminal, the view turns
    into the replay of the run and stays until Ctrl-C; otherwise it closes."""
    if view is None:
        return
    try:
        if sys.stdin.isatty() and sys.stdout.isatty():
            view.replay()
            print(f"the run is over; {view.url} now replays it (Ctrl-C to close)", flush=True)
            try:
                view.proc.wait()
            except KeyboardInterrupt:
                pass
    finally:
        view.close()


@contextlib.contextmanager
def monitor(listened: bool, scenario: Any, run_id: str | None
            ) -> Iterator[Callable[[Any], Any] | None]:
    """For an ``inprocess`` run that is ``listened`` to (by a live view, or a Foxglove bridge,
    :mod:`fleet.runtime.foxglove_bridge`): a Zenoh session of the running process, where the
    scenario says the world listens, and the factory of the world loop's monitor on it
    (telemetry out, events out, control in); None without a listener or a run id."""
    if not listened or run_id is None:
        yield None
        return
    from fleet.runtime.access import WORLD, Roster
    from fleet.runtime.bus import Endpoints, Keys, ZenohBus
    from fleet.runtime.world_process import BusMonitor

    z = scenario.zenoh
    # the world of this run, without remote controllers: the views connect as operators
    bus = ZenohBus(Endpoints.of(z, listen=z.listen, connect=z.connect), user=WORLD,
                   roster=Roster(run_id))
    try:
        yield lambda world: BusMonitor(bus, Keys(run_id), world, scenario.telemetry.rate)
    finally:
        bus.close()
