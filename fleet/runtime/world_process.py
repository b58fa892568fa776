"""The world process of a distributed run: the physics, sim time and the recording, on the bus.

:func:`main` takes a :class:`WorldConfig` (``python -m fleet.runtime.world_process`` reads it
as JSON from standard input and writes status lines, JSON, to standard output for its
supervisor). It

1. opens its bus session, subscribes to every robot's commands and to liveliness tokens, and
   declares its own token; then reports ``listening``;
2. waits until every robot has joined: its liveliness token is there, it answers the ready
   query (which carries the world's wire protocol version) with the same protocol version and
   the digest of the same scenario, and a subscriber for its sensors is known. So no message
   of tick 0 can be lost, and a controller of another version or scenario is refused;
3. runs the :class:`fleet.sim.loop.WorldLoop` with a :class:`BusLink`:

   - ``lockstep``: each tick, publish every robot's sensors, then gather every command of that
     tick. A robot whose token goes away is faulted at once (the token watcher wakes the
     loop); one that does not answer within ``time.deadline`` s of wall time is faulted then
     (a watchdog thread wakes the loop). Deterministic: the recording equals ``inprocess``'s;
   - ``realtime``: tick ``k`` is published at wall time ``T0 + k * control_period``; just before
     ``T0 + (k + 1) * control_period`` the newest command each robot has sent is applied
     (zero-order hold; ``cmd_age`` records how old it is); a robot silent for longer than
     ``time.deadline`` is faulted;
4. tells every controller to shut down, writes ``summary.json`` and reports ``done``.

Telemetry goes out at ``telemetry.rate`` Hz of wall time, events as they happen, and
``fleet/<run>/control`` is read at that rate (pause, resume, stop).
"""

from __future__ import annotations

import json
import math
import struct
import sys
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from fleet.recording import RECORDING_FILE, write_error
from fleet.runtime.access import WORLD, Roster
from fleet.runtime.bus import Bus, Endpoints, JsonConfig, Keys, ZenohBus, robot_digests
from fleet.runtime.host_wire import HostWire
from fleet.runtime.messages import (
    BATCH_TAG,
    PROTOCOL,
    REFUSED,
    Command,
    Join,
    MessageError,
    Ready,
    Sensors,
    Shutdown,
    Wake,
    codec,
    pack_batch,
    protocol_of,
    split,
    unpack_batch,
)
from fleet.runtime.world_monitor import BusMonitor, RealtimeClock
from fleet.scenario.plugins import fingerprint, fingerprint_difference
from fleet.scenario.tls import join_hint
from fleet.sim.guard import RUNAWAY
from fleet.sim.loop import Answer, WorldLoop, finish_run
from fleet.sim.status import CommandStatus
from robot.kernel import REF_SIZE, REFERENCE

__all__ = ["BusLink", "BusMonitor", "JoinError", "RealtimeClock", "WorldConfig",
           "controller_hosts", "main"]

EXIT_CODES = {"finished": 0, "stopped": 1, "interrupted": 130, "diverged": 4}
EXIT_JOIN = 2  # a robot did not join, or joined with another scenario or protocol version
EXIT_BUS = 3  # the bus session could not be opened (e.g. the port is taken)


class JoinError(RuntimeError):
    """A robot did not join the run in time, or joined with another scenario, other plugins
    or another wire protocol version; ``refused``: the robot whose controller the world turned
    away (it is told why)."""

    def __init__(self, message: str, refused: str | None = None) -> None:
        super().__init__(message)
        self.refused = refused


@dataclass
class WorldConfig(JsonConfig):
    """Everything the world process needs: the resolved scenario (``Scenario.to_dict()``),
    where to write the run, the run id, the time mode (``lockstep`` or ``realtime``), its
    Zenoh endpoints, how long to wait for the robots to join (s), and whether to draw the
    progress bar."""

    scenario: dict[str, Any]
    out_dir: str
    run_id: str
    mode: str = "lockstep"
    endpoints: Endpoints = field(default_factory=Endpoints)
    join_timeout: float = 30.0
    progress: bool = True
    parent_pid: int | None = None


def controller_hosts(scenario: Any) -> dict[str, list[str]] | None:
    """The controller hosts of ``scenario`` and their robots (``time.controllers: grouped``;
    :func:`fleet.runtime.host_process.host_groups`), or None (one process per robot)."""
    from fleet.runtime.host_process import host_groups, host_name

    if scenario.time.controllers != "grouped":
        return None
    names = [r.name for r in scenario.robots]
    return {host_name(i): g for i, g in enumerate(host_groups(names, scenario.time.hosts))}


# ---------------------------------------------------------------------------------- link
_CMD = Command.TAG
_WAKE = Wake.TAG
_OK, _SAT = int(CommandStatus.OK), int(CommandStatus.SATURATED)
_ZERO_FORCES = [(0.0, 0.0)]
# where a command's x_d, xd_d, F_d and axle_d go in a reference row (robot.kernel.pack_reference)
_X_D, _XD_D, _F_D, _BASE_XY = (REFERENCE.offset(k) for k in ("x_d", "xd_d", "F_d", "base_xy"))
_REF_AT = [o + i for o in (_X_D, _XD_D, _F_D, _BASE_XY) for i in (0, 1)]
# the batched tick writes a command's reference row as one literal in this layout (its hot
# loop): the row's slots checked against the reference's layout once, here
if [i for i, x in enumerate(("x", "x", "v", "v", "", "", "f", "f", "p", "p", "", "", ""))
        if x] != _REF_AT or REF_SIZE != 13:  # pragma: no cover - a changed reference layout
    raise ImportError("the batched lockstep tick's reference row is not robot.kernel.REFERENCE")
# controller hosts of this many robots or more (every one of them) exchange their batches with
# the world as arrays (HostWire): grouped 16 robots on 2 hosts gained, 3 robots on 2 hosts (2
# and 1 a host) lost a quarter of their rate to its numpy calls (bench/runtime.py --issue)
WIRE_FROM = 8


class _CommandArrays:
    """The batched tick's commands of ``n`` robots: torques, references, saturation flags,
    and a copy kept of the newest regular tick's (for a later tick that is not)."""

    def __init__(self, n: int) -> None:
        self.tau = np.zeros((n, 4))
        self.ref = np.full((n, REF_SIZE), np.nan)
        self.sat = np.zeros(n)
        self.kept = (np.zeros((n, 4)), np.full((n, REF_SIZE), np.nan), np.zeros(n))
        self.kept_tick = -1

        # the arrays' buffers, written by one struct call each (put)
        self._put = [(struct.Struct(f"<{k * n}d").pack_into, memoryview(a.data).cast("B"))
                     for k, a in ((4, self.tau), (REF_SIZE, self.ref), (1, self.sat))]

    def put(self, taus: list[list[float]], ref: list[float], sats: list[float]) -> None:
        """The commands of a regular tick: ``taus`` (n lists of 4), ``ref`` (n rows of
        ``REF_SIZE``, flat), ``sats`` (n, 1.0 where saturated)."""
        (pt, bt), (pr, br), (ps, bs) = self._put
        pt(bt, 0, *[x for t in taus for x in t])
        pr(br, 0, *ref)
        ps(bs, 0, *sats)

    def keep(self, tick: int) -> None:
        tau, ref, sat = self.kept
        tau[:] = self.tau
        ref[:] = self.ref
        sat[:] = self.sat
        self.kept_tick = tick


class BusLink:
    """The world's side of the bus protocol (see the module docstring)."""

    def __init__(self, bus: Bus, keys: Keys, names: list[str], *, mode: str, deadline: float,
                 period: float, hosts: Mapping[str, Sequence[str]] | None = None,
                 kinds: Mapping[str, str] | None = None) -> None:
        if mode not in ("lockstep", "realtime"):
            raise ValueError(f"unknown distributed mode {mode!r}; known: lockstep, realtime")
        self.bus, self.keys, self.names = bus, keys, list(names)
        # every robot's kind, whose codec its messages use (fleet.runtime.messages.codec);
        # ``_codecs`` only when some robot is not a WMM (the WMM's are the module's own)
        self.kinds = {n: (kinds or {}).get(n, "wmm") for n in self.names}
        self._codecs = ({n: codec(k) for n, k in self.kinds.items()}
                        if any(k != "wmm" for k in self.kinds.values()) else None)
        self._batch_size = min([_COMMAND_SIZE] + [c.command_size for c in
                                                  (self._codecs or {}).values()])
        self.mode, self.deadline, self.period = mode, deadline, period
        # ``hosts`` (controller host -> its robots, time.controllers: grouped): one batch each
        # way per host and tick; else one message each way per robot
        self.hosts = {h: list(rs) for h, rs in hosts.items()} if hosts else None
        if self.hosts is None:
            self.inbox = bus.subscribe(keys.commands)
            self.pubs = {n: bus.publisher(keys.sensors(n)) for n in names}
            self.by_key = {keys.command(n): n for n in names}
            self._wake_keys = {n: keys.command(n) for n in names}
        else:
            listed = [n for rs in self.hosts.values() for n in rs]
            if sorted(listed) != sorted(self.names):
                raise ValueError(f"the hosts serve {listed}, the robots are {self.names}")
            self.inbox = bus.subscribe(keys.host_commands)
            host_pubs = {h: bus.publisher(keys.host_sensors(h)) for h in self.hosts}
            # a robot's publisher is its host's (the join waits for the host's subscriber)
            self.pubs = {n: host_pubs[h] for h, rs in self.hosts.items() for n in rs}
            self._host_pubs = host_pubs
            self._host_keys = {keys.host_command(h): h for h in self.hosts}
            self._wake_keys = {n: keys.host_command(h) for h, rs in self.hosts.items()
                               for n in rs}
            self.by_key = {}
        self._cond = threading.Condition()
        self.alive: set[str] = set()
        self.dead: dict[str, str] = {}
        self.joined: dict[str, Ready] = {}
        self.started = False
        self.newest: dict[str, Answer] = {}
        self.bad_messages = 0
        self.bad_by_robot: dict[str, int] = {}  # malformed messages on each robot's keys
        self._waiting: tuple[int, float] | None = None
        self._woken = -1
        self._closed = threading.Event()
        self.clock: RealtimeClock | None = None
        # the batched tick's commands (compute), and what it gathered of a tick that was not
        # regular, for gather
        self._arrays: _CommandArrays | None = None
        self._held: tuple[dict[str, Answer], dict[str, str]] | None = None
        self._index = {n: i for i, n in enumerate(self.names)}
        # grouped, every robot a WMM: each host's batches as arrays (the batched tick)
        self._wires: dict[str, HostWire] | None = None
        if (self.hosts is not None and self._codecs is None
                and min((len(rs) for rs in self.hosts.values() if rs), default=0) >= WIRE_FROM):
            at = self._index
            self._wires = {keys.host_command(h): HostWire([at[n] for n in rs])
                           for h, rs in self.hosts.items() if rs}
            self._wire_pubs = [(self._host_pubs[h], self._wires[keys.host_command(h)])
                               for h, rs in self.hosts.items() if rs]
        self.tau_rows: list[list[float]] = []
        self.tick = -1
        self._watch = bus.watch_tokens(keys.alive_all, self._on_token)
        self._watchdog: threading.Thread | None = None
        if mode == "lockstep":
            self._watchdog = threading.Thread(target=self._watch_deadline, daemon=True,
                                              name="fleet-deadline")
            self._watchdog.start()

    # -- liveliness and deadlines (bus and watchdog threads) ------------------------
    def _on_token(self, key: str, alive: bool) -> None:
        name = key.rsplit("/", 1)[-1]
        if name not in self.pubs:
            return
        with self._cond:
            if alive:
                self.alive.add(name)
            else:
                self.alive.discard(name)
                if self.started:
                    self.dead.setdefault(name, "liveliness")
                else:
                    self.joined.pop(name, None)
            self._cond.notify_all()
        if not alive and self.started:
            self._wake(name, 0)

    def _wake(self, name: str, tick: int) -> None:
        try:
            self.bus.put(self._wake_keys[name], Wake(tick).encode(), local=True)
        except Exception:  # the session is closing
            pass

    def _watch_deadline(self) -> None:
        interval = min(0.1, max(0.001, self.deadline / 10))
        while not self._closed.wait(interval):
            w = self._waiting
            if w is not None and time.monotonic() >= w[1] and self._woken != w[0]:
                self._woken = w[0]
                self._wake(self.names[0], w[0])

    # -- start-up -------------------------------------------------------------------
    def join(self, timeout: float, digests: Mapping[str, str],
             on_join: Callable[[str, Ready], None] | None = None, plugins: str = "") -> None:
        """Wait until every robot has joined (see the module docstring); :class:`JoinError`
        after ``timeout`` s, naming the robots still missing, or for a controller built from
        another scenario (``digests``) or with other plugins (``plugins``, the world's
        :func:`fleet.scenario.plugins.fingerprint`)."""
        end = time.monotonic() + timeout
        while True:
            with self._cond:
                todo = [n for n in self.names if n in self.alive and n not in self.joined]
                missing = [n for n in self.names if n not in self.joined]
                if not missing:
                    break
                left = end - time.monotonic()
                if left <= 0:
                    raise JoinError(
                        f"robot(s) {', '.join(missing)} did not join run {self.keys.run_id} "
                        f"within {timeout:g} s")
                if not todo:
                    self._cond.wait(left)
                    continue
            retry = False
            for name in todo:
                left = max(0.01, end - time.monotonic())
                ready = self._ask_ready(name, min(2.0, left))
                if ready is None:
                    retry = True
                    continue
                if ready.plugins != plugins:
                    raise JoinError(
                        f"robot {name}'s controller (pid {ready.pid} on {ready.host}) was "
                        f"started with other plugins: "
                        f"{fingerprint_difference(plugins, ready.plugins)}; give it the same "
                        "plugin files as the world's", refused=name)
                if ready.kind != self.kinds[name]:
                    raise JoinError(
                        f"robot {name}'s controller (pid {ready.pid} on {ready.host}) runs a "
                        f"robot of kind {ready.kind}, this world's {name} is of kind "
                        f"{self.kinds[name]}; start it from the same file and --set overrides",
                        refused=name)
                if ready.digest != digests[name]:
                    raise JoinError(
                        f"robot {name}'s controller (pid {ready.pid} on {ready.host}) was "
                        "started from a different scenario (its robot entry or time settings "
                        "differ); start it from the same file and --set overrides",
                        refused=name)
                if not self.pubs[name].wait_matching(min(5.0, left)):
                    retry = True
                    continue
                with self._cond:
                    if name in self.alive:
                        self.joined[name] = ready
                if on_join is not None:
                    on_join(name, ready)
            if retry:
                with self._cond:
                    self._cond.wait(0.05)  # a reply or a declaration still on its way
        with self._cond:
            self.started = True

    def _ask_ready(self, name: str, timeout: float) -> Ready | None:
        """Robot ``name``'s reply to the ready query (None if it did not answer);
        :class:`JoinError` if it speaks another protocol version."""
        query = Join(0, PROTOCOL).encode()
        for data in self.bus.query(self.keys.ready(name), query, timeout=timeout):
            theirs = protocol_of(data)
            if theirs is not None and theirs != PROTOCOL:
                raise JoinError(
                    f"robot {name}'s controller speaks wire protocol version {theirs}, this "
                    f"world speaks version {PROTOCOL}; start the world and every controller "
                    "from the same version of fleet")
            try:
                return Ready.decode(data)
            except MessageError:
                self.bad_messages += 1
        return None

    # -- the batched tick (lockstep) -----------------------------------------------------
    @property
    def batched(self) -> bool:
        """Whether the loop's batched tick may call :meth:`compute` (lockstep: every robot is
        asked every tick and waited for; realtime applies the newest command instead), with
        every robot a WMM (the bank's arrays and the commands' layout are the WMM's)."""
        return self.mode == "lockstep" and self._codecs is None

    def compute(self, tick: int, t: float, q: Any, zd: Any, F: Any) -> bool:
        """Every robot's command for the noiseless reading of ``tick`` (time ``t``, s): its
        sensors packed from the true ``q`` (n, 7), ``zd`` (n, 4) and wrist forces ``F`` (n
        pairs, N; None: all zero), published, the commands gathered as lockstep gathers them.
        Returns whether the tick is regular: every robot answered this tick, none with an
        error, nothing besides the command (no estimates, no message), every torque within
        the guard's bound; then :attr:`tau` (n, 4), :attr:`saturated`, :attr:`ref` (n, 13:
        ``x_d``, ``xd_d``, ``F_d`` and the axle at their places in
        :func:`robot.kernel.pack_reference`) and :attr:`tau_rows` hold the commands, for the
        loop's batched record and step. Else :meth:`gather` has the answers and faults, as
        :meth:`send` and :meth:`gather` would have made them (the same messages)."""
        names = self.names
        n = len(names)
        arrays = self._arrays
        if arrays is None:
            arrays = self._arrays = _CommandArrays(n)
        if self._wires is not None:
            return self._compute_grouped(tick, t, q, zd, F, arrays)
        qs = q.tolist() if isinstance(q, np.ndarray) else q
        zs = zd.tolist() if isinstance(zd, np.ndarray) else zd
        Fs = F if F is not None else _ZERO_FORCES * n
        pack = _pack_sensors
        if self.hosts is not None:  # hosts of few robots: each one's message packed alone
            at = self._index
            for host, members in self.hosts.items():
                if members:
                    self._host_pubs[host].put(pack_batch(
                        [(j, pack(tick, t, qs[i], zs[i], Fs[i]))
                         for j, i in enumerate(at[m] for m in members)]))
        else:
            pubs = self.pubs
            for i, name in enumerate(names):
                pubs[name].put(pack(tick, t, qs[i], zs[i], Fs[i]))
        answers, faults = self._gather_lockstep(tick, names)
        self._held = (answers, faults)
        if faults or len(answers) != n:
            return False
        # plain Python, then three struct calls into the arrays' buffers: a numpy call (or
        # numpy's conversion of a list) costs several times its microbenchmark here, where the
        # process wakes from waiting for the commands with cold caches
        taus: list[list[float]] = []
        ref: list[float] = []
        sats: list[float] = []
        bound, nan = RUNAWAY, math.nan
        for name in names:
            a = answers[name]
            status = a.status
            if a.extra or status not in (_OK, _SAT):
                return False
            t0, t1, t2, t3 = a.tau
            # beyond the guard's bound, or not finite (NaN fails every comparison): the
            # general way
            if not (-bound <= t0 <= bound and -bound <= t1 <= bound and -bound <= t2 <= bound
                    and -bound <= t3 <= bound):
                return False
            taus.append([t0, t1, t2, t3])
            (x0, x1), (v0, v1), (f0, f1), (p0, p1) = a.x_d, a.xd_d, a.F_d, a.axle_d
            # a row of pack_reference's layout, NaN where a command carries nothing
            ref += (x0, x1, v0, v1, nan, nan, f0, f1, p0, p1, nan, nan, nan)
            sats.append(1.0 if status == _SAT else 0.0)
        arrays.put(taus, ref, sats)
        self.tau_rows = taus
        self.tick = tick
        self._held = None
        return True

    def _compute_grouped(self, tick: int, t: float, q: Any, zd: Any, F: Any,
                         arrays: _CommandArrays) -> bool:
        """:meth:`compute` with controller hosts: each host's sensors batch filled from the
        arrays, its commands batch read into them (:class:`HostWire`); the first message that
        is not a host's regular answer of this tick (a wake-up, a fault, an error, a late or
        stray message) hands the tick, with every message received so far, to the general
        gather."""
        q = np.asarray(q, dtype=np.float64)
        zd = np.asarray(zd, dtype=np.float64)
        Fa = None if F is None else np.asarray(F, dtype=np.float64)
        for pub, wire in self._wire_pubs:
            pub.put(wire.sensors(tick, t, q, zd, Fa))
        names = self.names
        due = time.monotonic() + self.deadline
        if self.dead:  # a robot is gone: its fault, the general way
            self._held = self._gather_lockstep(tick, names, due=due)
            return False
        wires = self._wires
        assert wires is not None
        pending = set(wires)
        seen: list[tuple[str, bytes]] = []
        tau, ref, sat = arrays.tau, arrays.ref, arrays.sat
        recv = self.inbox.recv
        self._waiting = (tick, due)
        try:
            while pending:
                key, data = recv()
                seen.append((key, data))
                host = wires.get(key)
                if host is None or key not in pending or not host.commands(data, tick, tau,
                                                                           ref, sat):
                    self._held = self._gather_lockstep(tick, names, seen, due)
                    return False
                pending.discard(key)
        finally:
            self._waiting = None
        self.tau_rows = tau.tolist()
        self.tick = tick
        return True

    @property
    def tau(self) -> np.ndarray:
        """The motor torques of the batched tick (n, 4, N m)."""
        assert self._arrays is not None
        return self._arrays.tau

    @property
    def ref(self) -> np.ndarray:
        """The references of the batched tick (n, 13; see :meth:`compute`)."""
        assert self._arrays is not None
        return self._arrays.ref

    @property
    def saturated(self) -> np.ndarray:
        """Whether a torque limit clipped robot ``i``'s command of the batched tick (n,)."""
        assert self._arrays is not None
        return self._arrays.sat != 0.0

    def keep(self) -> None:
        """Keep the batched tick's commands for :meth:`kept_answers`."""
        assert self._arrays is not None
        self._arrays.keep(self.tick)

    def kept_answers(self) -> dict[str, Answer]:
        """The commands :meth:`keep` kept, as the answers they came as (empty if none)."""
        a = self._arrays
        if a is None or a.kept_tick < 0:
            return {}
        tau, ref, sat = a.kept
        x, v, f, p = _X_D, _XD_D, _F_D, _BASE_XY
        return {name: Answer(a.kept_tick, (ta[0], ta[1], ta[2], ta[3]), (r[x], r[x + 1]),
                             (r[v], r[v + 1]), (r[f], r[f + 1]), (r[p], r[p + 1]),
                             _SAT if s else _OK)
                for name, ta, r, s in zip(self.names, tau.tolist(), ref.tolist(),
                                          sat.tolist())}

    # -- the tick protocol ----------------------------------------------------------
    def send(self, tick: int, readings: Mapping[str, Any], active: list[str]) -> None:
        if self.clock is not None:
            self.clock.sleep_until(tick)
        pack = _pack_sensors
        codecs = self._codecs
        if self.hosts is not None:
            on = set(active)
            for host, members in self.hosts.items():
                items = [(i, (pack if codecs is None else codecs[name].sensors.pack)(
                    tick, r.t, r.q, r.zd, r.F) + r.extra)
                         for i, name in enumerate(members) if name in on
                         for r in (readings[name],)]
                if items:
                    self._host_pubs[host].put(pack_batch(items))
            return
        pubs = self.pubs
        for name in active:
            r = readings[name]
            if codecs is not None:
                pack = codecs[name].sensors.pack
            msg = pack(tick, r.t, r.q, r.zd, r.F)
            pubs[name].put(msg + r.extra if r.extra else msg)

    def _commands(self, key: str, data: bytes) -> list[tuple[str | None, bytes]] | None:
        """The commands in one received payload, with their robots' names (None: not a robot
        of this run's, or a host's batch that does not decode); None if it carries none (a
        wake-up, a stray message)."""
        if not data:
            return None
        if self.hosts is None:
            return [(self.by_key.get(key), data)] if data[0] == _CMD else None
        if data[0] != BATCH_TAG:
            return None
        host = self._host_keys.get(key)
        if host is None:
            return []
        members = self.hosts[host]
        try:
            return [(members[i], m)
                    for i, m in unpack_batch(data, self._batch_size, len(members))]
        except MessageError:
            self.bad_messages += 1
            return []

    def gather(self, tick: int, active: list[str]) -> tuple[dict[str, Answer], dict[str, str]]:
        held, self._held = self._held, None
        if held is not None:  # gathered already by compute(): a tick that was not regular
            return held
        if self.mode == "lockstep":
            return self._gather_lockstep(tick, active)
        return self._gather_realtime(tick, active)

    def _gather_lockstep(self, tick: int, active: list[str],
                         seen: Sequence[tuple[str, bytes]] = (), due: float | None = None
                         ) -> tuple[dict[str, Answer], dict[str, str]]:
        """Every active robot's answer to ``tick``, or its fault; ``seen``: messages received
        for the tick already (the batched tick's, taken first), ``due``: the deadline's time
        (``time.monotonic``; default the deadline from now)."""
        answers: dict[str, Answer] = {}
        faults: dict[str, str] = {}
        dead = self.dead
        pending = set(active)
        for name in active:
            if name in dead:
                faults[name] = dead[name]
                pending.discard(name)
        if due is None:
            due = time.monotonic() + self.deadline
        self._waiting = (tick, due)
        by_key, unpack = self.by_key, _unpack_command
        recv = self.inbox.recv
        if seen:
            first = list(seen)
            first.reverse()

            def recv() -> tuple[str, bytes]:
                return first.pop() if first else self.inbox.recv()
        size = _COMMAND_SIZE
        grouped = self.hosts is not None
        codecs = self._codecs
        try:
            while pending:
                key, data = recv()
                tag = data[0] if data else -1
                if not grouped and tag == _CMD:  # the hot path of one process per robot
                    name = by_key.get(key, "")  # "": not a robot of this run
                    if name in pending:
                        try:
                            if codecs is not None:
                                c = codecs[name]
                                v = _answer_fields(data, c.command.unpack_fields,
                                                   c.command_size)
                            else:
                                v = unpack(data) if len(data) == size else _answer_fields(data)
                        except MessageError:
                            self._bad(name, faults, pending)
                            continue
                        if v[0] == tick:
                            answers[name] = Answer(*v)
                            pending.discard(name)
                        elif v[0] > tick:  # no controller answers a reading it has not had
                            self._bad(name, faults, pending)
                    continue
                got = self._commands(key, data) if grouped else None
                if got is not None:
                    for who, msg in got:
                        if who is not None and who in pending:
                            try:
                                v = self._fields(who, msg)
                            except MessageError:
                                self._bad(who, faults, pending)
                                continue
                            if v[0] == tick:
                                answers[who] = Answer(*v)
                                pending.discard(who)
                            elif v[0] > tick:
                                self._bad(who, faults, pending)
                    continue
                if not grouped and tag != _WAKE:  # not a command, not the world's wake-up
                    name = by_key.get(key, "")
                    if name in pending:
                        self._bad(name, faults, pending)
                # a wake-up (or a stray message): look at deaths and the deadline
                for name in list(pending):
                    if name in dead:
                        faults[name] = dead[name]
                        pending.discard(name)
                if pending and time.monotonic() >= due:
                    for name in pending:
                        faults[name] = "deadline"
                    pending.clear()
        finally:
            self._waiting = None
        return answers, faults

    def _fields(self, name: str, data: bytes | memoryview) -> tuple[Any, ...]:
        """Robot ``name``'s Command ``data`` as an Answer's fields, by its kind's codec."""
        if self._codecs is None:
            return _answer_fields(data)
        c = self._codecs[name]
        return _answer_fields(data, c.command.unpack_fields, c.command_size)

    def _bad(self, name: str, faults: dict[str, str], pending: set[str] | None = None) -> None:
        """A malformed message on robot ``name``'s command key: counted, never applied, and a
        fault of that robot (``bad_message``) under the scenario's policy."""
        self.bad_messages += 1
        self.bad_by_robot[name] = self.bad_by_robot.get(name, 0) + 1
        faults[name] = "bad_message"
        if pending is not None:
            pending.discard(name)

    def _gather_realtime(self, tick: int, active: list[str]
                         ) -> tuple[dict[str, Answer], dict[str, str]]:
        assert self.clock is not None
        self.clock.sleep_until_apply(tick)
        newest = self.newest
        try_recv = self.inbox.try_recv
        faults: dict[str, str] = {}
        grouped = self.hosts is not None
        while (item := try_recv()) is not None:
            key, data = item
            tag = data[0] if data else -1
            if tag == _WAKE:
                continue
            if grouped:
                got = self._commands(key, data) or []
            else:
                name = self.by_key.get(key)
                if name is None:
                    continue
                if tag != _CMD:
                    self._bad(name, faults)
                    continue
                got = [(name, data)]
            for who, msg in got:
                if who is None:
                    continue
                try:
                    v = self._fields(who, msg)
                except MessageError:
                    self._bad(who, faults)
                    continue
                if v[0] > tick:
                    self._bad(who, faults)
                    continue
                a = newest.get(who)
                if a is None or v[0] > a.tick:
                    newest[who] = Answer(*v)
        answers: dict[str, Answer] = {}
        limit = self.deadline / self.period  # ticks of wall time at speed 1
        for name in active:
            if name in self.dead:
                faults[name] = self.dead[name]
                continue
            a = newest.get(name)
            if a is not None:
                answers[name] = a
            if tick - (a.tick if a is not None else 0) > limit:
                faults.setdefault(name, "deadline")
        return answers, faults

    # -- the end --------------------------------------------------------------------
    def refuse(self, name: str, why: str) -> None:
        """Tell robot ``name``'s controller that the world refused it, and ``why``."""
        try:
            self.pubs[name].put(Shutdown(0, REFUSED + why).encode())
        except Exception:
            pass

    def shutdown(self, tick: int, reason: str) -> None:
        """Tell every controller the run is over."""
        data = Shutdown(tick, reason).encode()
        for pub in {id(p): p for p in self.pubs.values()}.values():  # a host's once
            try:
                pub.put(data)
            except Exception:
                pass

    def close(self) -> None:
        self._closed.set()
        for h in (self._watch, self.inbox):
            try:
                h.undeclare()  # type: ignore[union-attr]
            except Exception:
                pass


# the codecs of the hot loop (generated from the messages' fields), bound once; a Command's
# fields are an Answer's, in the same order
_pack_sensors = Sensors.pack
_unpack_command = Command.unpack_fields
_COMMAND_SIZE = Command._struct.size


def _answer_fields(data: bytes | memoryview, unpack: Callable[[Any], tuple] = _unpack_command,
                   size: int = _COMMAND_SIZE) -> tuple[Any, ...]:
    """An :class:`fleet.sim.loop.Answer`'s fields from a Command's bytes, what the robot's
    exchange added included (:func:`fleet.runtime.messages.split`); ``unpack`` and ``size``:
    the codec of the robot's kind (default the WMM's)."""
    head, extra = split(data, size)
    return (*unpack(head), extra) if extra else unpack(head)


# ---------------------------------------------------------------------------------- main
def _print_status(obj: dict[str, Any]) -> None:
    try:
        sys.stdout.write(json.dumps(obj) + "\n")
        sys.stdout.flush()
    except (BrokenPipeError, ValueError):  # the supervisor is gone: nobody reads the status
        pass


EXIT_WRITE = 1  # the recording could not be written


def main(cfg: WorldConfig, bus: Bus | None = None,
         status: Callable[[dict[str, Any]], None] = _print_status) -> int:
    """Run the world of a distributed run; returns the process exit code (0 finished, 1
    stopped, 2 a robot did not join, 3 no bus, 130 interrupted)."""
    from fleet.runtime import proc
    from fleet.runtime.template import compiled
    from fleet.sim.progress import RunProgress
    from fleet.sim.world import World

    proc.adopt_parent(cfg.parent_pid)
    scenario = compiled(cfg.scenario)
    world = World(scenario)
    own_bus = bus is None
    if bus is None:
        try:
            hosts = controller_hosts(scenario)
            roster = Roster(cfg.run_id, () if hosts else tuple(world.names), hosts or {})
            bus = ZenohBus(cfg.endpoints, user=WORLD, roster=roster)
        except Exception as e:
            status({"event": "error", "what": "bus", "message": str(e)})
            print(f"error: cannot open the Zenoh session ({cfg.endpoints}): {e}",
                  file=sys.stderr)
            return EXIT_BUS
    keys = Keys(cfg.run_id)
    link: BusLink | None = None
    token = None
    try:
        link = BusLink(bus, keys, world.names, mode=cfg.mode,
                       deadline=scenario.time.deadline, period=world.control_period,
                       hosts=controller_hosts(scenario),
                       kinds={r.name: r.kind for r in scenario.robots})
        token = bus.declare_token(keys.world_alive)
        status({"event": "listening", "endpoints": list(cfg.endpoints.listen),
                "run_id": cfg.run_id})
        digests = robot_digests(scenario, world.names)
        try:
            link.join(cfg.join_timeout, digests, on_join=lambda n, r: status(
                {"event": "joined", "robot": n, "pid": r.pid, "host": r.host}),
                plugins=fingerprint(scenario.plugins))
        except JoinError as e:
            ep = cfg.endpoints
            print(f"error: {e}{join_hint((*ep.listen, *ep.connect))}", file=sys.stderr)
            status({"event": "error", "what": "join", "message": str(e)})
            if e.refused is not None:  # that controller is told why, the others only that
                link.refuse(e.refused, str(e))
            link.shutdown(0, "error")
            return EXIT_JOIN
        clock = None
        if cfg.mode == "realtime":
            clock = link.clock = RealtimeClock(world.control_period)
        monitor = BusMonitor(bus, keys, world, scenario.telemetry.rate, clock)
        bar = RunProgress(scenario.duration, f"{scenario.name} [{cfg.mode}]",
                          enabled=cfg.progress)
        out = Path(cfg.out_dir)
        try:
            with world.open_recorder(out) as rec:
                loop = WorldLoop(world, rec, link, scenario, progress=bar, monitor=monitor)
                if clock is not None:
                    clock.start(0)
                status({"event": "started"})
                outcome = loop.run()
        except OSError as e:  # the recording cannot be written (a full disk, a read-only dir)
            message = write_error(e, out / RECORDING_FILE)
            print(f"error: {message}", file=sys.stderr)
            status({"event": "error", "what": "write", "message": message})
            link.shutdown(world.tick, "error")
            return EXIT_WRITE
        link.shutdown(world.tick, outcome)
        extra: dict[str, Any] = {"run_id": cfg.run_id,
                                 "robots_joined": {n: {"pid": r.pid, "host": r.host}
                                                   for n, r in link.joined.items()}}
        if clock is not None:
            extra["overruns"] = clock.overruns
        extra["bad_messages"] = dict(link.bad_by_robot)
        extra.update(loop.step_times())
        extra.update(loop.outcome_fields(outcome))
        finish_run(out, scenario, cfg.mode, loop.wall_time, outcome == "finished", extra,
                   live=rec.sink)
        status({"event": "done", "outcome": outcome})
        return EXIT_CODES[outcome]
    except KeyboardInterrupt:  # before the loop started (the loop handles its own)
        if link is not None:
            link.shutdown(world.tick, "interrupted")
        status({"event": "done", "outcome": "interrupted"})
        return EXIT_CODES["interrupted"]
    finally:
        if link is not None:
            link.close()
        if token is not None:
            try:
                token.undeclare()
            except Exception:
                pass
        if own_bus:
            bus.close()


def _run(text: str) -> int:
    """The process's work from its configuration's JSON: what ``python -m`` and a child of
    the template (:mod:`fleet.runtime.template`) both run."""
    from fleet.runtime import proc

    proc.stop_on_sigterm()
    return main(WorldConfig.from_json(text))


def _run_from_stdin() -> int:
    return _run(sys.stdin.read())


if __name__ == "__main__":
    from fleet.runtime.proc import exit_now

    exit_now(_run_from_stdin())

