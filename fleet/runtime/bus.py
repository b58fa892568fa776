"""The bus between the world and the robots' controllers: Zenoh, or an in-memory double.

Key expressions of one run (``<run>`` is the run id, so two runs never hear each other)::

    fleet/<run>/robot/<name>/sensors    world -> robot   messages.Sensors, messages.Shutdown
    fleet/<run>/robot/<name>/command    robot -> world   messages.Command
    fleet/<run>/robot/<name>/ready      queryable of the robot: messages.Join in, messages.Ready out
    fleet/<run>/alive/<name>            liveliness token of robot <name>'s controller
    fleet/<run>/world/alive             liveliness token of the world
    fleet/<run>/telemetry               world -> anyone  messages.Telemetry (<= 60 Hz wall time)
    fleet/<run>/events                  world -> anyone  messages.Event
    fleet/<run>/control                 anyone -> world  messages.Control

:class:`ZenohBus` opens one Zenoh session: peer mode by default, multicast and gossip scouting
off, the low-latency transport on (see :class:`Endpoints`).

A closed bus: a run's own processes only. By default the world listens on a Unix socket in a
private directory (mode 0700: :func:`private_socket`), which no other user's process can open,
and every session authenticates with Zenoh's user-password scheme as its own user, with a
password derived from the run's secret (:func:`run_secret`: ``FLEET_SECRET``, never on a
command line; :mod:`fleet.runtime.access`); the accepting side reads the expected users from a
dictionary file of mode 0600 that is deleted once the session is open, and lets each only put
and declare on its own keys (Zenoh's access control). A process without a credential of the
run, of this user or another, over the socket or over TCP, is refused by the handshake: it
reads nothing and delivers nothing. See
``docs/distributed.md`` (Security) for what this protects and what not. :class:`MemoryBus`
implements the same interface in one process (sessions on a shared :class:`MemoryNetwork`), so
the world loop and the controllers are tested without a network; closing a memory session drops
its liveliness tokens, as a dead process's session does.

Payloads are bytes (the codecs are in :mod:`fleet.runtime.messages`); the bus does not look inside.
"""

from __future__ import annotations

import json
import queue
import re
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any, Protocol

from fleet.runtime.access import (
    CONTROL,
    CREDENTIAL_ENV,
    SECRET_ENV,
    Credential,
    Roster,
    acl_config,
    credential,
    private_socket,
    run_secret,
    users_file,
)
from fleet.scenario.tls import TlsFiles

__all__ = [
    "Bus",
    "Endpoints",
    "Inbox",
    "JsonConfig",
    "Keys",
    "MemoryBus",
    "MemoryNetwork",
    "Publisher",
    "ZenohBus",
    "free_tcp_port",
    "key_matches",
    "loopback_endpoints",
    "private_socket",
    "robot_digest",
    "robot_digests",
    "run_secret",
]

_RUN_ID = re.compile(r"^[A-Za-z0-9_-]{1,64}$")


class Keys:
    """The key expressions of run ``run_id`` ([A-Za-z0-9_-], at most 64 characters)."""

    def __init__(self, run_id: str) -> None:
        if not _RUN_ID.match(run_id):
            raise ValueError(f"run id {run_id!r} must match {_RUN_ID.pattern}")
        self.run_id = run_id
        self.root = f"fleet/{run_id}"
        self.commands = f"{self.root}/robot/*/command"
        self.alive_all = f"{self.root}/alive/*"
        self.world_alive = f"{self.root}/world/alive"
        self.telemetry = f"{self.root}/telemetry"
        self.events = f"{self.root}/events"
        self.control = f"{self.root}/control"

    def sensors(self, name: str) -> str:
        return f"{self.root}/robot/{name}/sensors"

    def command(self, name: str) -> str:
        return f"{self.root}/robot/{name}/command"

    def ready(self, name: str) -> str:
        return f"{self.root}/robot/{name}/ready"

    def alive(self, name: str) -> str:
        return f"{self.root}/alive/{name}"

    # a controller host's (``time.controllers: grouped``): one batch each way per tick
    def host_sensors(self, host: str) -> str:
        return f"{self.root}/host/{host}/sensors"

    def host_command(self, host: str) -> str:
        return f"{self.root}/host/{host}/command"

    @property
    def host_commands(self) -> str:
        return f"{self.root}/host/*/command"

    def robot_of(self, key: str) -> str:
        """The robot name in a ``.../robot/<name>/...`` or ``.../alive/<name>`` key."""
        parts = key.split("/")
        return parts[3]


def robot_digest(scenario: Any, name: str) -> str:
    """What a controller's commands depend on, hashed: its robot's scenario entry, the time
    settings and, in a transport, what it knows of the others (the payload, the plan, every
    robot's believed anchor). The world refuses a controller whose digest differs (another
    scenario file)."""
    return robot_digests(scenario, [name])[name]


def robot_digests(scenario: Any, names: Sequence[str]) -> dict[str, str]:
    """:func:`robot_digest` of each robot of ``names``, the scenario's shared part made once
    (a transport's resolved scenario, not once per robot)."""
    import hashlib  # here: not in a controller process (see fleet.runtime.access.password)

    t = scenario.time
    shared: dict[str, Any] = {"physics_dt": t.physics_dt, "control_period": t.control_period,
                              "duration": scenario.duration}
    # the resolved entries (what the scenario reloads as), not the models' own dumps: a loaded
    # scenario's robot of a transport has its slot unset (None) where the same scenario
    # reloaded from its resolved form has it written, so the world (given the resolved form)
    # and a controller compiled from the loaded scenario would differ
    d = scenario.to_dict()
    entries = {r["name"]: r for r in d["robots"]}
    if scenario.payload is not None:
        shared["payload"], shared["plan"] = d["payload"], d["plan"]
        shared["anchors"] = [r["anchor_belief"] if r.get("anchor_belief") is not None
                             else r["anchor"] for r in d["robots"]]
    out = {}
    for name in names:
        entry = entries.get(name)
        if entry is None:
            scenario.robot(name)  # KeyError with the known names
        data = {"robot": entry, **shared}
        text = json.dumps(data, sort_keys=True, separators=(",", ":"))
        out[name] = hashlib.sha256(text.encode()).hexdigest()[:16]
    return out


def key_matches(expr: str, key: str) -> bool:
    """Whether the key expression ``expr`` (chunks ``*``: one chunk, ``**``: any number)
    matches the concrete key ``key``."""
    return _match(expr.split("/"), key.split("/"))


def _match(e: list[str], k: list[str]) -> bool:
    if not e:
        return not k
    if e[0] == "**":
        return any(_match(e[1:], k[i:]) for i in range(len(k) + 1))
    if not k:
        return False
    if e[0] == "*" or e[0] == k[0]:
        return _match(e[1:], k[1:])
    return False


# ------------------------------------------------------------------------------- interface
class Handle(Protocol):
    def undeclare(self) -> None: ...


class Inbox(Protocol):
    """A subscription's queue of ``(key, payload)``."""

    def recv(self) -> tuple[str, bytes]:
        """The next sample, waiting for it (signals are still handled while waiting)."""
        ...

    def try_recv(self) -> tuple[str, bytes] | None:
        """The next sample if one is there."""
        ...


class Publisher(Protocol):
    def put(self, data: bytes) -> None: ...

    def wait_matching(self, timeout: float) -> bool:
        """Wait until a subscriber for this key is known (True) or ``timeout`` s pass."""
        ...


class Bus(Protocol):
    """A session on the bus; see the module docstring for the keys of a run."""

    def publisher(self, key: str, *, drop: bool = False) -> Publisher:
        """A publisher on ``key``: express (no batching); reliable and blocking unless
        ``drop`` (then samples may be dropped under congestion: telemetry)."""
        ...

    def put(self, key: str, data: bytes, *, local: bool = False) -> None:
        """One sample on ``key``; ``local``: only to this session's own subscribers."""
        ...

    def subscribe(self, key_expr: str) -> Inbox: ...

    def subscribe_callback(self, key_expr: str, fn: Callable[[str, bytes], None]) -> Handle:
        """``fn(key, payload)`` for every sample, on a bus thread."""
        ...

    def declare_token(self, key: str) -> Handle: ...

    def watch_tokens(self, key_expr: str, fn: Callable[[str, bool], None]) -> Handle:
        """``fn(key, alive)`` when a matching liveliness token appears (also for those already
        there) or goes away (undeclared, or its session closed or died)."""
        ...

    def queryable(self, key: str, fn: Callable[[bytes], bytes]) -> Handle:
        """Answer queries on ``key`` with ``fn(payload)``."""
        ...

    def query(self, key: str, payload: bytes = b"", timeout: float = 1.0) -> list[bytes]:
        """The replies of every queryable on ``key`` within ``timeout`` s."""
        ...

    def close(self) -> None: ...


# ----------------------------------------------------------------------------------- Zenoh
@dataclass(frozen=True)
class Endpoints:
    """Where a Zenoh session listens and connects (Zenoh locators such as
    ``tcp/127.0.0.1:7447``), in ``mode`` ``peer`` or ``client``; ``lowlatency`` selects
    Zenoh's low-latency transport (no QoS priorities; both ends negotiate it, a peer without
    it still connects); ``tls`` the certificates of ``tls/`` endpoints."""

    mode: str = "peer"
    listen: tuple[str, ...] = ()
    connect: tuple[str, ...] = ()
    lowlatency: bool = True
    tls: TlsFiles | None = None

    @classmethod
    def of(cls, zenoh: Any, *, listen: Sequence[str] = (), connect: Sequence[str] = (),
           mode: str | None = None) -> Endpoints:
        """These endpoints with the rest of a scenario's ``zenoh`` block (its mode unless
        ``mode`` is given, low latency, TLS): what every process of a run shares."""
        return cls(mode=mode or zenoh.mode, listen=tuple(listen), connect=tuple(connect),
                   lowlatency=zenoh.lowlatency, tls=zenoh.tls_files)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Endpoints:
        """The inverse of ``dataclasses.asdict`` (JSON lists back to tuples)."""
        tls = d.get("tls")
        return cls(mode=d["mode"], listen=tuple(d["listen"]), connect=tuple(d["connect"]),
                   lowlatency=d["lowlatency"], tls=None if tls is None else TlsFiles(**tls))

    def to_config(self, cred: Credential | None = None, users_file: str = "",
                  acl: dict[str, Any] | None = None) -> Any:
        """The Zenoh configuration; with ``cred``, user-password authentication as that user
        (the accepting side checks against ``users_file``, ``user:password`` lines); ``acl``
        its ``access_control`` (:func:`fleet.runtime.access.acl_config`)."""
        import zenoh

        c = zenoh.Config()
        c.insert_json5("mode", json.dumps(self.mode))
        if self.mode != "client":
            c.insert_json5("listen/endpoints", json.dumps(list(self.listen)))
        c.insert_json5("connect/endpoints", json.dumps(list(self.connect)))
        # Retry a connection that fails (the other end not up yet) soon, not after seconds.
        c.insert_json5("connect/retry", json.dumps(
            {"period_init_ms": 50, "period_max_ms": 1000, "period_increase_factor": 2}))
        c.insert_json5("scouting/multicast/enabled", "false")
        c.insert_json5("scouting/gossip/enabled", "false")
        if self.lowlatency:
            c.insert_json5("transport/unicast/lowlatency", "true")
            c.insert_json5("transport/unicast/qos/enabled", "false")
        if self.tls is not None:
            c.insert_json5("transport/link/tls", json.dumps(self.tls.zenoh_config()))
        if cred is not None:
            auth: dict[str, str] = {"user": cred.user, "password": cred.password}
            if users_file:
                auth["dictionary_file"] = users_file
            c.insert_json5("transport/auth/usrpwd", json.dumps(auth))
        if acl is not None:
            c.insert_json5("access_control", json.dumps(acl))
        return c


class JsonConfig:
    """How a process's configuration dataclass (with an ``endpoints`` field) travels to the
    process: JSON on its standard input, :class:`Endpoints` rebuilt on the way back."""

    def to_json(self) -> str:
        return json.dumps(asdict(self))  # type: ignore[call-overload]  # a dataclass

    @classmethod
    def from_json(cls, text: str) -> Any:
        d = json.loads(text)
        make: Any = cls  # a dataclass with these fields
        return make(endpoints=Endpoints.from_dict(d.pop("endpoints")), **d)


class _ZInbox:
    __slots__ = ("_sub", "_recv", "_try")

    def __init__(self, sub: Any) -> None:
        self._sub = sub
        self._recv = sub.recv
        self._try = sub.try_recv

    def recv(self) -> tuple[str, bytes]:
        s = self._recv()
        return str(s.key_expr), s.payload.to_bytes()

    def try_recv(self) -> tuple[str, bytes] | None:
        s = self._try()
        if s is None:
            return None
        return str(s.key_expr), s.payload.to_bytes()

    def undeclare(self) -> None:
        self._sub.undeclare()


class _ZPublisher:
    __slots__ = ("_pub", "put", "_listener", "_matched")

    def __init__(self, pub: Any) -> None:
        self._pub = pub
        self.put = pub.put
        self._matched = threading.Event()
        self._listener: Any = None

    def wait_matching(self, timeout: float) -> bool:
        if self._pub.matching_status.matching:
            return True
        if self._listener is None:
            self._listener = self._pub.declare_matching_listener(
                lambda st: self._matched.set() if st.matching else None)
        # the listener reports changes only: check again after declaring it
        if self._pub.matching_status.matching:
            return True
        return self._matched.wait(timeout)

    def undeclare(self) -> None:
        self._pub.undeclare()


class ZenohBus:
    """A Zenoh session configured by ``endpoints``, authenticated as Zenoh user ``user``
    (:mod:`fleet.runtime.access`) with the password derived from ``secret`` (None: the
    environment's ``FLEET_CREDENTIAL`` or ``FLEET_SECRET``; ``""``: no authentication).

    A session that listens (peer mode) checks who connects: with the run's secret it accepts
    the users of ``roster`` (the processes of its run) under their access control, or, without
    a roster, only ``control`` without access control (a session that is not a run's)."""

    def __init__(self, endpoints: Endpoints, secret: str | None = None, *,
                 user: str = CONTROL, roster: Roster | None = None) -> None:
        import os

        import zenoh

        self._z = zenoh
        self.endpoints = endpoints
        listening = bool(endpoints.listen) and endpoints.mode != "client"
        if listening and secret is None:
            secret = run_secret()
            if not secret and os.environ.get(CREDENTIAL_ENV):
                raise ValueError(f"a session that listens checks every user of the run: it "
                                 f"needs {SECRET_ENV}, not one user's {CREDENTIAL_ENV}")
        cred = credential(user, secret)
        if listening and secret:
            self.session = _open_accepting(zenoh, endpoints, secret, cred, roster)
        else:
            self.session = zenoh.open(endpoints.to_config(cred))
        self._keep: list[Any] = []

    def publisher(self, key: str, *, drop: bool = False) -> _ZPublisher:
        z = self._z
        cc = z.CongestionControl.DROP if drop else z.CongestionControl.BLOCK
        return _ZPublisher(self.session.declare_publisher(
            key, express=True, congestion_control=cc))

    def put(self, key: str, data: bytes, *, local: bool = False) -> None:
        if local:
            self.session.put(key, data, allowed_destination=self._z.Locality.SESSION_LOCAL)
        else:
            self.session.put(key, data, express=True,
                             congestion_control=self._z.CongestionControl.BLOCK)

    def subscribe(self, key_expr: str) -> _ZInbox:
        return _ZInbox(self.session.declare_subscriber(key_expr))

    def subscribe_callback(self, key_expr: str, fn: Callable[[str, bytes], None]) -> Any:
        return self.session.declare_subscriber(
            key_expr, lambda s: fn(str(s.key_expr), s.payload.to_bytes()))

    def declare_token(self, key: str) -> Any:
        return self.session.liveliness().declare_token(key)

    def watch_tokens(self, key_expr: str, fn: Callable[[str, bool], None]) -> Any:
        put = self._z.SampleKind.PUT
        return self.session.liveliness().declare_subscriber(
            key_expr, lambda s: fn(str(s.key_expr), s.kind == put), history=True)

    def queryable(self, key: str, fn: Callable[[bytes], bytes]) -> Any:
        def answer(query: Any) -> None:
            payload = query.payload.to_bytes() if query.payload is not None else b""
            query.reply(query.key_expr, fn(payload))

        return self.session.declare_queryable(key, answer)

    def query(self, key: str, payload: bytes = b"", timeout: float = 1.0) -> list[bytes]:
        replies = self.session.get(key, payload=payload or None, timeout=timeout)
        out = []
        for reply in replies:
            if reply.ok is not None:
                out.append(reply.ok.payload.to_bytes())
        return out

    def close(self) -> None:
        if not self.session.is_closed():
            self.session.close()


def _open_accepting(zenoh: Any, endpoints: Endpoints, secret: str, cred: Credential | None,
                    roster: Roster | None) -> Any:
    """A session that accepts connections: the users it expects and their access control."""
    with users_file(secret, roster) as users:
        acl = acl_config(roster, Keys(roster.run_id)) if roster is not None else None
        return zenoh.open(endpoints.to_config(cred, users, acl))


# ----------------------------------------------------------------------- in-memory double
class MemoryNetwork:
    """What several :class:`MemoryBus` sessions share: subscriptions, tokens, queryables."""

    def __init__(self) -> None:
        self.lock = threading.RLock()
        self.changed = threading.Condition(self.lock)
        self.subs: list[_MemSub] = []
        self.tokens: dict[int, tuple[str, MemoryBus]] = {}
        self.watchers: list[_MemWatch] = []
        self.queryables: list[_MemQueryable] = []
        self._ids = iter(range(1, 1 << 62))

    def next_id(self) -> int:
        return next(self._ids)


@dataclass(eq=False)
class _MemSub:
    bus: MemoryBus
    expr: str
    inbox: queue.SimpleQueue | None = None
    fn: Callable[[str, bytes], None] | None = None

    def deliver(self, key: str, data: bytes) -> None:
        if self.inbox is not None:
            self.inbox.put((key, data))
        elif self.fn is not None:
            self.fn(key, data)

    def undeclare(self) -> None:
        net = self.bus.net
        with net.lock:
            if self in net.subs:
                net.subs.remove(self)
            net.changed.notify_all()

    # Inbox
    def recv(self) -> tuple[str, bytes]:
        assert self.inbox is not None
        return self.inbox.get()

    def try_recv(self) -> tuple[str, bytes] | None:
        assert self.inbox is not None
        try:
            return self.inbox.get_nowait()
        except queue.Empty:
            return None


@dataclass(eq=False)
class _MemWatch:
    bus: MemoryBus
    expr: str
    fn: Callable[[str, bool], None]

    def undeclare(self) -> None:
        net = self.bus.net
        with net.lock:
            if self in net.watchers:
                net.watchers.remove(self)


@dataclass(eq=False)
class _MemToken:
    bus: MemoryBus
    id: int

    def undeclare(self) -> None:
        self.bus._drop_token(self.id)


@dataclass(eq=False)
class _MemQueryable:
    bus: MemoryBus
    key: str
    fn: Callable[[bytes], bytes]

    def undeclare(self) -> None:
        net = self.bus.net
        with net.lock:
            if self in net.queryables:
                net.queryables.remove(self)


@dataclass(eq=False)
class _MemPublisher:
    bus: MemoryBus
    key: str
    _subs: list = field(default_factory=list)

    def put(self, data: bytes) -> None:
        self.bus.put(self.key, data)

    def wait_matching(self, timeout: float) -> bool:
        net = self.bus.net
        end = time.monotonic() + timeout
        with net.changed:
            while not any(key_matches(s.expr, self.key) for s in net.subs if s.bus.open):
                left = end - time.monotonic()
                if left <= 0:
                    return False
                net.changed.wait(left)
        return True

    def undeclare(self) -> None:
        pass


class MemoryBus:
    """One session on a :class:`MemoryNetwork`; delivery is synchronous, in the publisher's
    thread, to queues (``subscribe``) or callbacks (``subscribe_callback``)."""

    def __init__(self, net: MemoryNetwork) -> None:
        self.net = net
        self.open = True
        self._tokens: set[int] = set()

    def publisher(self, key: str, *, drop: bool = False) -> _MemPublisher:
        return _MemPublisher(self, key)

    def put(self, key: str, data: bytes, *, local: bool = False) -> None:
        if not self.open:
            raise RuntimeError("the session is closed")
        with self.net.lock:
            targets = [s for s in self.net.subs if s.bus.open and key_matches(s.expr, key)
                       and (not local or s.bus is self)]
        for s in targets:
            s.deliver(key, bytes(data))

    def subscribe(self, key_expr: str) -> _MemSub:
        return self._add_sub(_MemSub(self, key_expr, inbox=queue.SimpleQueue()))

    def subscribe_callback(self, key_expr: str, fn: Callable[[str, bytes], None]) -> _MemSub:
        return self._add_sub(_MemSub(self, key_expr, fn=fn))

    def _add_sub(self, sub: _MemSub) -> _MemSub:
        with self.net.lock:
            self.net.subs.append(sub)
            self.net.changed.notify_all()
        return sub

    def declare_token(self, key: str) -> _MemToken:
        net = self.net
        with net.lock:
            tid = net.next_id()
            net.tokens[tid] = (key, self)
            self._tokens.add(tid)
            watchers = [w for w in net.watchers if key_matches(w.expr, key)]
        for w in watchers:
            w.fn(key, True)
        return _MemToken(self, tid)

    def _drop_token(self, tid: int) -> None:
        net = self.net
        with net.lock:
            entry = net.tokens.pop(tid, None)
            self._tokens.discard(tid)
            watchers = [w for w in net.watchers if entry and key_matches(w.expr, entry[0])
                        and w.bus.open]
        for w in watchers:
            w.fn(entry[0], False)  # type: ignore[index]

    def watch_tokens(self, key_expr: str, fn: Callable[[str, bool], None]) -> _MemWatch:
        w = _MemWatch(self, key_expr, fn)
        with self.net.lock:
            self.net.watchers.append(w)
            present = [k for k, _ in self.net.tokens.values() if key_matches(key_expr, k)]
        for k in present:
            fn(k, True)
        return w

    def queryable(self, key: str, fn: Callable[[bytes], bytes]) -> _MemQueryable:
        q = _MemQueryable(self, key, fn)
        with self.net.lock:
            self.net.queryables.append(q)
        return q

    def query(self, key: str, payload: bytes = b"", timeout: float = 1.0) -> list[bytes]:
        with self.net.lock:
            targets = [q for q in self.net.queryables if q.bus.open and key_matches(key, q.key)]
        return [q.fn(payload) for q in targets]

    def close(self) -> None:
        """Close the session: its subscriptions stop and its tokens go away (as when the
        process dies)."""
        if not self.open:
            return
        for tid in list(self._tokens):
            self._drop_token(tid)
        with self.net.lock:
            self.open = False
            self.net.subs = [s for s in self.net.subs if s.bus is not self]
            self.net.watchers = [w for w in self.net.watchers if w.bus is not self]
            self.net.queryables = [q for q in self.net.queryables if q.bus is not self]
            self.net.changed.notify_all()


def free_tcp_port(host: str = "127.0.0.1") -> int:
    """A TCP port that is free on ``host`` now (another process may still take it first)."""
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


def loopback_endpoints(listen: Sequence[str]) -> tuple[str, ...]:
    """Endpoints to connect to for ``listen`` endpoints (``0.0.0.0`` / ``[::]`` -> loopback)."""
    out = []
    for ep in listen:
        ep = ep.replace("/0.0.0.0:", "/127.0.0.1:").replace("/[::]:", "/[::1]:")
        out.append(ep)
    return tuple(out)

