"""``fleet run`` in the distributed modes: start the world and the controllers, watch them,
stop them, and leave no process behind.

The supervisor (the ``fleet run`` process) starts the world process in a new process group and
every controller process in that same group, apart from its own, so that Ctrl-C in the
terminal reaches only the supervisor, which then decides: the first Ctrl-C or SIGTERM asks the
world to stop (it records ``interrupted``, closes the recording, tells the controllers to shut
down and writes the summary); a second one kills the group. Whatever happens, the supervisor
kills the group before it returns (also from ``atexit``), and the children die with it if it
is killed itself (:func:`fleet.runtime.proc.adopt_parent`).

Start-up waits on events only: the world reports ``listening`` on its status pipe once its
session is open, the controllers are started then, and the world starts the run once every
robot has joined (liveliness token, ready reply, subscription seen).

Faults are the world's business (it sees liveliness and deadlines); the supervisor only reaps.
"""

from __future__ import annotations

import atexit
import json
import os
import selectors
import signal
import subprocess
import sys
import time
import uuid
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fleet.runtime import proc, template
from fleet.runtime.access import CREDENTIAL_ENV, SECRET_ENV, Credential, host_user, robot_user
from fleet.runtime.bus import (
    Endpoints,
    loopback_endpoints,
    private_socket,
    robot_digests,
    run_secret,
)
from fleet.runtime.robot_process import ControllerSetup, RobotConfig
from fleet.runtime.template import Child, Request, Template
from fleet.runtime.world_process import EXIT_BUS, WorldConfig, controller_hosts
from fleet.scenario import Scenario
from fleet.sim.outcomes import LaunchError
from fleet.sim.runner import RunResult
from robot.files import read_regular

__all__ = [
    "DistributedRunResult",
    "Supervisor",
    "new_run_id",
    "robot_endpoints",
    "run_distributed",
    "world_endpoints",
]

Process = subprocess.Popen | Child  # a child of the run: started by subprocess or forked

START_TIMEOUT = 60.0  # s for the world process to open its session
GRACE = 5.0  # s the children get to exit on their own at the end


def new_run_id() -> str:
    return uuid.uuid4().hex[:12]


def world_endpoints(scenario: Scenario) -> Endpoints:
    """The world's endpoints: the scenario's, with a Unix socket in a private directory if it
    gives no ``listen`` (peer mode): only this user's processes can open it."""
    z = scenario.zenoh
    listen = tuple(z.listen)
    if z.mode == "peer" and not listen:
        listen = (private_socket(),)
    return Endpoints.of(z, listen=listen, connect=z.connect)


def robot_endpoints(scenario: Scenario, world: Endpoints) -> Endpoints:
    """A controller's endpoints: connect to the scenario's ``connect`` (a router) if any, else
    to where the world listens."""
    z = scenario.zenoh
    connect = tuple(z.connect) or loopback_endpoints(world.listen)
    return Endpoints.of(z, connect=connect)


@dataclass
class _Start:
    """One process to start: its module, configuration (a ``JsonConfig`` with a
    ``parent_pid``), label on its command line, Zenoh user (None: the world, which gets the
    run's secret), name in ``top`` (forked), process group (None: a new one it leads), and
    whether its standard output is a pipe to us."""

    module: str
    config: Any
    label: Sequence[str]
    user: str | None
    title: str
    pgid: int | None
    stdout: bool = False


@dataclass
class DistributedRunResult(RunResult):
    """A :class:`fleet.sim.runner.RunResult` with the exit code for ``fleet run``, the run id and
    the outcome (finished, stopped, interrupted, error)."""

    exit_code: int = 0
    run_id: str = ""
    outcome: str = ""


def _signal_name(n: int) -> str:
    """``SIGKILL`` for 9 (the number itself for a signal without a name here)."""
    try:
        return signal.Signals(n).name
    except ValueError:
        return f"signal {n}"


@dataclass
class RunOutcome:
    """How a distributed run ended: ``outcome`` (finished, stopped, interrupted, error), the
    exit code to give, and the world's status reports."""

    outcome: str
    exit_code: int
    reports: list[dict[str, Any]] = field(default_factory=list)
    world_signal: str | None = None  # the signal that killed the world process (SIGKILL), if one


class Supervisor:
    """Starts and supervises one distributed run (see the module docstring)."""

    def __init__(self, scenario: Scenario, out_dir: str | Path, *, mode: str,
                 run_id: str | None = None, external: Sequence[str] = (),
                 progress: bool = True, join_timeout: float | None = None,
                 source: str | None = None, overrides: Sequence[str] = ()) -> None:
        names = [r.name for r in scenario.robots]
        unknown = [n for n in external if n not in names]
        if unknown:
            raise LaunchError(f"--external: no robot {', '.join(unknown)} in the scenario "
                             f"(robots: {', '.join(names)})")
        if external and scenario.time.controllers == "grouped":
            raise LaunchError("--external needs time.controllers: per_robot (a robot started "
                             "elsewhere has its controller to itself)")
        self.scenario = scenario
        self.out = Path(out_dir)
        self.mode = mode
        self.run_id = run_id or new_run_id()
        self.external = list(external)
        self.progress = progress
        self.join_timeout = join_timeout if join_timeout is not None else (
            600.0 if external else 60.0)
        self.source = source
        self.overrides = list(overrides)
        self.secret = run_secret(create=True)  # inherited by the children, never on argv
        self.world: Process | None = None
        self.robots: dict[str, Process] = {}  # controller processes (robots or hosts)
        self._fork = template.available()
        self._tmpl: Template | None = None
        self.pgid: int | None = None
        self.interrupted = False
        self.failed = False  # a controller failed to start
        self.started = False  # the world reported that the run started
        self.reports: list[dict[str, Any]] = []

    # -- processes --------------------------------------------------------------------
    def _env(self, user: str | None) -> dict[str, str]:
        """The environment of a child: the run's secret for the world (``user`` None, it
        checks everyone), only its own credential for a controller (Zenoh user ``user``)."""
        env = dict(os.environ)
        env.pop(CREDENTIAL_ENV, None)
        if user is not None:
            env.pop(SECRET_ENV, None)
            env[CREDENTIAL_ENV] = Credential.of(self.secret, user).env()
        env[proc.PARENT_ENV] = str(os.getpid())
        env.setdefault("PYTHONUNBUFFERED", "1")
        return env

    def _template(self) -> Template | None:
        """The run's template process (:mod:`fleet.runtime.template`; the one ``fleet run``
        started early, if any), given the scenario on first use; None where processes are
        started with ``subprocess`` (no ``fork`` here, ``FLEET_FORK=0``, or the template
        failed)."""
        if self._tmpl is None and self._fork:
            t = template.take_early()
            if t is None:
                t = Template()
            try:
                if t.proc is None:
                    t.start(template.template_env())
                t.compile(self.scenario.to_dict())
            except OSError:
                t.close()
                self._fork = False
                return None
            self._tmpl = t
        return self._tmpl

    def _spawn(self, starts: Sequence[_Start]) -> list[Process]:
        """Start each process: forked from the run's template where there is one (in one
        round trip), else ``python -m module``."""
        tmpl = self._template()
        if tmpl is not None and tmpl.proc is not None:
            reqs = []
            for st in starts:
                env = self._env(st.user)
                # its parent is the template (or the controller template, the template's
                # child): it dies with it, which dies with us
                parent = tmpl.parent_of(st.module)
                st.config.parent_pid = parent
                env[proc.PARENT_ENV] = str(parent)
                reqs.append(Request(st.module, st.config.to_json(), env, st.title,
                                    st.pgid or 0, st.stdout))
            try:
                return list(tmpl.fork_all(reqs))
            except OSError:  # the template is gone: start them the usual way
                self._fork = False
        out: list[Process] = []
        for st in starts:
            st.config.parent_pid = os.getpid()
            # ``label`` only names the process in ps and top; the configuration comes on stdin
            p = subprocess.Popen(
                [sys.executable, "-m", st.module, *st.label], stdin=subprocess.PIPE,
                env=self._env(st.user), close_fds=True,
                process_group=0 if st.pgid is None else st.pgid,
                stdout=subprocess.PIPE if st.stdout else subprocess.DEVNULL)
            assert p.stdin is not None
            p.stdin.write(st.config.to_json().encode())
            p.stdin.close()
            out.append(p)
        return out

    def _start_world(self, endpoints: Endpoints) -> Process:
        cfg = WorldConfig(self.scenario.to_dict(), str(self.out), self.run_id, self.mode,
                          endpoints, self.join_timeout, self.progress, os.getpid())
        w, = self._spawn([_Start("fleet.runtime.world_process", cfg, ("--run-id", self.run_id),
                                 None, "fleet world", None, stdout=True)])
        self.world = w
        self.pgid = w.pid
        return w

    def _start_controllers(self, endpoints: Endpoints) -> None:
        """Every controller process (robots or hosts) but the external ones, in the world's
        process group."""
        starts: list[tuple[str, _Start]] = []
        hosts = controller_hosts(self.scenario)
        digests = robot_digests(self.scenario, [r.name for r in self.scenario.robots])
        if hosts is not None:
            from fleet.runtime.host_process import HostConfig, HostSetup

            for host, names in hosts.items():
                # compiled here, so that the host needs no scenario schema
                cfg: Any = HostConfig(None, host, names, self.run_id, endpoints,
                                      self.join_timeout, os.getpid(),
                                      setup=HostSetup.of(self.scenario, names,
                                                         digests).to_dict())
                starts.append((host, _Start(
                    "fleet.runtime.host_process", cfg, ("--host", host, "--run-id", self.run_id),
                    host_user(host), f"fleet {host}", self.pgid)))
        else:
            for spec in self.scenario.robots:
                if spec.name in self.external:
                    continue
                name = spec.name
                # compiled here, so that the controller needs no scenario schema
                cfg = RobotConfig(None, name, self.run_id, endpoints, self.join_timeout,
                                  os.getpid(),
                                  setup=ControllerSetup.of(self.scenario, name,
                                                           digests[name]).to_dict())
                starts.append((name, _Start(
                    "fleet.runtime.robot_process", cfg,
                    ("--name", name, "--run-id", self.run_id), robot_user(name),
                    f"robot {name}", self.pgid)))
        for (name, _), p in zip(starts, self._spawn([s for _, s in starts])):
            self.robots[name] = p

    def kill_all(self) -> None:
        """SIGKILL the whole group and reap every child (idempotent)."""
        if self.pgid is not None:
            proc.kill_group(self.pgid, signal.SIGKILL)
        for p in [self.world, *self.robots.values()]:
            if p is not None and p.poll() is None:
                try:
                    p.kill()
                except ProcessLookupError:
                    pass
            if p is not None:
                try:
                    p.wait(timeout=5)
                except subprocess.TimeoutExpired:
                    pass

    # -- the run ----------------------------------------------------------------------
    def _on_signal(self, signum: int, frame: Any) -> None:
        if self.interrupted or not self.started:
            # the second one: no more waiting; before the run started there is nothing to
            # record, and the children may still be importing (an interrupt would only print
            # their tracebacks)
            self.interrupted = True
            self.kill_all()
            return
        self.interrupted = True
        if self.world is not None and self.world.poll() is None:
            try:
                os.kill(self.world.pid, signal.SIGINT)
            except ProcessLookupError:
                pass

    def _reports(self, sel: selectors.BaseSelector, timeout: float | None
                 ) -> list[dict[str, Any]] | None:
        """Status lines of the world that are ready within ``timeout``; None at its EOF."""
        out: list[dict[str, Any]] = []
        assert self.world is not None and self.world.stdout is not None
        for _key, _ in sel.select(timeout):
            line = self.world.stdout.readline()
            if not line:
                return None
            try:
                out.append(json.loads(line))
            except json.JSONDecodeError:
                continue
        self.reports.extend(out)
        return out

    def close(self) -> None:
        """Kill every child (:meth:`kill_all`), then end the template (idempotent)."""
        try:
            self.kill_all()
        finally:
            if self._tmpl is not None:
                self._tmpl.close()

    def run(self) -> RunOutcome:
        old = {s: signal.signal(s, self._on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
        atexit.register(self.close)
        try:
            return self._run()
        finally:
            try:
                self._finish()
            finally:
                self.close()
                atexit.unregister(self.close)
                for s, h in old.items():
                    signal.signal(s, h)

    def _run(self) -> RunOutcome:
        for _attempt in range(3):  # a port of the scenario's can be taken before the world binds
            endpoints = world_endpoints(self.scenario)
            world = self._start_world(endpoints)
            # The controllers start at the same time (their sessions retry connecting until
            # the world listens): the imports (or the forks) of both overlap.
            r_ep = robot_endpoints(self.scenario, endpoints)
            self._start_controllers(r_ep)
            if self.interrupted:  # a Ctrl-C while the template was starting: nothing to stop
                self.kill_all()
                return RunOutcome("interrupted", 130, self.reports)
            sel = selectors.DefaultSelector()
            assert world.stdout is not None
            sel.register(world.stdout, selectors.EVENT_READ)
            listening = self._wait_for(sel, "listening", START_TIMEOUT)
            if listening is not None:
                break
            sel.close()
            rc = world.wait()
            self.kill_all()
            self.robots.clear()
            if self.interrupted:
                return RunOutcome("interrupted", 130, self.reports)
            if rc != EXIT_BUS or self.scenario.zenoh.listen:
                return RunOutcome("error", 1, self.reports)
        else:
            return RunOutcome("error", 1, self.reports)
        if self.external:
            self._print_join_hint(r_ep)
        # until the world exits; a controller that exits before the run started (it failed
        # to start) would keep the world waiting for the join timeout: stop the world then
        started = False
        while True:
            got = self._reports(sel, 0.5)
            if got is None:
                break
            started = started or any(r.get("event") == "started" for r in got)
            self.started = started
            if not started and not self.interrupted:
                dead = [n for n, p in self.robots.items() if p.poll() is not None]
                if dead:
                    print(f"error: the controller of {', '.join(dead)} exited before the run "
                          f"started (exit code {self.robots[dead[0]].returncode})",
                          file=sys.stderr)
                    self.failed = True
                    self.kill_all()  # nothing recorded yet: no clean stop to wait for
        sel.close()
        rc = world.wait()
        done = [r for r in self.reports if r.get("event") == "done"]
        outcome = done[-1]["outcome"] if done else ("interrupted" if self.interrupted
                                                    else "error")
        killed = _signal_name(-rc) if rc < 0 else None
        if killed is not None and not self.interrupted:
            print(f"error: the world process was killed by {killed}", file=sys.stderr)
        if self.failed:
            outcome, rc = "error", 1
        if outcome == "error" and rc == 0:
            rc = 1
        if (self.interrupted and rc in (0, 1)) or rc < 0:  # rc < 0: killed by a signal
            rc = 130 if self.interrupted else 1
        if self.interrupted and not started:
            outcome = "interrupted"
        return RunOutcome(outcome, rc, self.reports, killed)

    def _wait_for(self, sel: selectors.BaseSelector, event: str, timeout: float
                  ) -> dict[str, Any] | None:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            got = self._reports(sel, max(0.0, end - time.monotonic()))
            if got is None:
                return None
            for r in got:
                if r.get("event") == event:
                    return r
                if r.get("event") == "error":
                    return None
        return None

    def _print_join_hint(self, ep: Endpoints) -> None:
        src = self.source or "SCENARIO.yaml"
        sets = "".join(f" --set {o}" for o in self.overrides)
        conn = "".join(f" --connect {c}" for c in ep.connect)
        for name in self.external:  # its own credential, not the run's secret
            cred = Credential.of(self.secret, robot_user(name)).env()
            print(f"waiting for robot {name}: start its controller with\n"
                  f"  {CREDENTIAL_ENV}={cred} fleet robot {src} --name {name} "
                  f"--run-id {self.run_id}{conn}{sets}",
                  file=sys.stderr)

    def _finish(self) -> None:
        """Give the children a grace period to exit by themselves, then the group is killed."""
        end = time.monotonic() + GRACE
        for p in [self.world, *self.robots.values()]:
            if p is None:
                continue
            try:
                p.wait(timeout=max(0.0, end - time.monotonic()))
            except subprocess.TimeoutExpired:
                pass


def run_distributed(scenario: Scenario, out_dir: str | Path, *, mode: str | None = None,
                    run_id: str | None = None, external: Sequence[str] = (),
                    progress: bool = True, join_timeout: float | None = None,
                    source: str | None = None, overrides: Sequence[str] = ()
                    ) -> DistributedRunResult:
    """Run ``scenario`` with one world and one controller process per robot (``external``
    robots are left to ``fleet robot`` commands started elsewhere); ``mode`` defaults to the
    scenario's ``time.mode`` (lockstep or realtime)."""
    from fleet.recording import RECORDING_FILE, RecordingError
    from fleet.recording.summary import SUMMARY_FILE
    from fleet.sim.loop import finish_run

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / SUMMARY_FILE).unlink(missing_ok=True)  # so that a summary there is this run's
    mode = mode or scenario.time.mode
    sup = Supervisor(scenario, out, mode=mode, run_id=run_id, external=external,
                     progress=progress, join_timeout=join_timeout, source=source,
                     overrides=overrides)
    res = sup.run()
    summary: dict[str, Any] = {}
    events: list = []
    if (out / SUMMARY_FILE).exists():
        summary = json.loads(read_regular(out / SUMMARY_FILE, what="summary"))
        # every event in full (the world's summary is computed as it recorded them): the
        # recording is not read back
        events = [dict(e) for e in summary.get("events") or []]
    elif (out / RECORDING_FILE).exists():  # the world died before it wrote the summary
        # the world's own words when it said why (e.g. its recording could not be written)
        said = [r["message"] for r in res.reports
                if r.get("event") == "error" and isinstance(r.get("message"), str)]
        try:
            summary, rec = finish_run(out, scenario, mode, None, False, {
                "run_id": sup.run_id,
                "error": (f"the world process was killed by {res.world_signal}"
                          if res.world_signal else said[-1] if said else
                          f"the world process exited with {res.exit_code}")})
            events = rec.events
        except (RecordingError, OSError) as e:  # nothing readable, or no room for a summary
            print(f"error: no summary of the run: {e}", file=sys.stderr)
    complete = res.outcome == "finished" and res.exit_code == 0
    return DistributedRunResult(out, summary, complete, events, exit_code=res.exit_code,
                                run_id=sup.run_id, outcome=res.outcome)
