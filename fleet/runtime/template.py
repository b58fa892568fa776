"""The run's processes forked from a preloaded template: start-up without an import per process.

A process of a distributed run started as ``python -m fleet.runtime.robot_process`` imports
fleet, numpy, pydantic and the scenario schema (about half a second of CPU on the development
machine) and validates the scenario again; 16 controllers do that 16 times, on the same two
cores as the world. The template is one process that does it once: the supervisor starts it
(``python -m fleet.runtime.template``, a socket pair to talk over), it imports the modules
of the run's processes, validates the scenario the supervisor sends it once (plugins loaded,
setup compiled), and forks the world and every controller process from that state on request.

The controllers are forked from a **controller template**: after importing the controllers'
modules (:data:`LEAN_MODULES`) and before the rest (pydantic, the scenario schema, the world),
the template forks a child (``fleet ctl tmpl``) that serves their fork requests, passed on to
it over a socket pair of its own, and reports their exits, passed back. A forked process
carries every page of its parent, so a controller forked from the template itself would carry
pydantic and the schema's models (about 19 MB of its VmRSS) without ever using them: it builds
its node from the setup the supervisor compiled for it
(:class:`fleet.runtime.robot_process.ControllerSetup`; a controller host its robots' nodes from
:class:`fleet.runtime.host_process.HostSetup`). ``FLEET_LEAN_TEMPLATE=0`` has the
template fork the controllers itself.

Fork safety: the template never opens a Zenoh session and starts no thread of its own (numpy's
BLAS pool is limited to one thread before numpy is imported), so a child forks from a process
whose only thread is the one that forks; each child opens its own session. Where ``os.fork``
is missing (or ``FLEET_FORK=0``) the supervisor starts every process with ``subprocess`` as
before (:func:`available`).

Process hygiene is the same as with ``subprocess``: the supervisor gets every child's pid at
once, each child puts itself into the process group it is given (the world's, which the
supervisor kills at the end) and dies with the template that forked it (``PR_SET_PDEATHSIG``;
:meth:`Template.parent_of` names it), the controller template dies with the template, the
template dies with the supervisor, and each template reaps its children and reports their exit
status (the controller template's through the template),
which :class:`Child` turns into a ``subprocess.Popen``-like handle (``poll``, ``wait``,
``kill``, ``returncode``, ``stdout``). A child's ``comm`` (``top``, ``ps -o comm``) names it
(``fleet world``, ``robot r1``, ``fleet host1``: at most 15 bytes, so a robot's name of up
to 9 characters shows whole), since its command line is the template's.

Wire: each request and report is one JSON line on the socket pair, a request's file
descriptors (the world's status pipe) sent beside it (``SCM_RIGHTS``).
"""

from __future__ import annotations

import gc
import importlib
import json
import os
import selectors
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import IO, Any

__all__ = ["Child", "Request", "Template", "available", "compiled", "discard_early", "main",
           "start_early", "take_early", "template_env"]

FORK_ENV = "FLEET_FORK"  # "0": start every process with subprocess, as before the template
_FD_ENV = "FLEET_TEMPLATE_FD"
_MAX_MSG = 1 << 26  # one request's JSON (the scenario of a large fleet) fits
_PR_SET_NAME = 15
_CLOSE_WAIT = 2.0  # s a closed template is given to reap the controller template and exit

# the modules whose ``_run(text)`` a child runs, imported by the template before any fork
MODULES = ("fleet.runtime.world_process", "fleet.runtime.robot_process",
           "fleet.runtime.host_process")
# those of them that the controller template forks (imported before the fork: no pydantic,
# no scenario schema, no world)
LEAN_MODULES = ("fleet.runtime.robot_process", "fleet.runtime.host_process")
LEAN_ENV = "FLEET_LEAN_TEMPLATE"  # "0": the template forks the controllers itself
LEAN_TITLE = "fleet ctl tmpl"

# the scenario the template validated, as (the data it came from, the Scenario): a child's
# ``compiled(data)`` with equal data returns it without validating again
_COMPILED: list[tuple[dict[str, Any], Any]] = []


def available() -> bool:
    """Whether runs start their processes from a template here: a platform with ``os.fork``
    (not macOS, where forking a process that imported system frameworks is unsafe, nor
    Windows) and ``FLEET_FORK`` not ``0``."""
    if os.environ.get(FORK_ENV, "1") == "0":
        return False
    return hasattr(os, "fork") and sys.platform.startswith("linux")


def template_env() -> dict[str, str]:
    """The template's environment: this process's, without the run's secret or a credential
    (each child is given its own environment), with this process as the parent it dies
    with."""
    from fleet.runtime.access import CREDENTIAL_ENV, SECRET_ENV
    from fleet.runtime.proc import PARENT_ENV

    env = dict(os.environ)
    env.pop(CREDENTIAL_ENV, None)
    env.pop(SECRET_ENV, None)
    env[PARENT_ENV] = str(os.getpid())
    env.setdefault("PYTHONUNBUFFERED", "1")
    return env


_early: Template | None = None  # started ahead of the run that will take it


def start_early() -> None:
    """Start the template of a run this process is about to supervise now, before the
    scenario is loaded (``fleet run`` in a distributed mode): its imports overlap ours. The
    supervisor takes it (:func:`take_early`); :func:`discard_early` ends one left unused."""
    global _early
    if _early is None and available():
        t = Template()
        try:
            t.start(template_env())
        except OSError:
            return
        _early = t


def take_early() -> Template | None:
    """The template :func:`start_early` started, if it is still running (then it is the
    caller's); None otherwise."""
    global _early
    t, _early = _early, None
    if t is not None and (t.proc is None or t.proc.poll() is not None):
        t.close()
        return None
    return t


def discard_early() -> None:
    """End a template started early that no run took (idempotent)."""
    t = take_early()
    if t is not None:
        t.close()


def compiled(data: Mapping[str, Any]) -> Any:
    """The :class:`fleet.scenario.Scenario` of ``data`` (``Scenario.to_dict()`` output): the one
    the template validated before this process was forked from it, when ``data`` is the same,
    else validated here (:func:`fleet.scenario.from_dict`)."""
    for d, scenario in _COMPILED:
        if d == data:
            return scenario
    from fleet.scenario import from_dict

    return from_dict(data)


def _set_comm(title: str) -> None:
    """Name this process in ``top`` and ``ps -o comm`` (Linux, 15 bytes)."""
    from fleet.runtime.proc import prctl

    prctl(_PR_SET_NAME, title.encode()[:15])


def _send(sock: socket.socket, obj: dict[str, Any], fds: list[int] | None = None) -> None:
    data = (json.dumps(obj) + "\n").encode()
    if fds:
        n = socket.send_fds(sock, [data[:1]], fds)
        data = data[n:]
    sock.sendall(data)


# ------------------------------------------------------------------------ the supervisor's side
@dataclass(frozen=True)
class Request:
    """What to fork (see :meth:`Template.fork`)."""

    module: str
    config: str
    env: Mapping[str, str]
    title: str
    pgid: int
    stdout: bool = False


class Child:
    """A process forked by the template, handled like a ``subprocess.Popen``: ``pid``,
    ``returncode`` (negative: killed by that signal), ``poll``, ``wait``, ``kill``,
    ``send_signal``, and ``stdout`` (a binary file) when one was asked for."""

    def __init__(self, template: Template, pid: int, stdout: IO[bytes] | None) -> None:
        self.template = template
        self.pid = pid
        self.stdout = stdout
        self.returncode: int | None = None

    def poll(self) -> int | None:
        if self.returncode is None:
            self.template.collect(0.0)
        return self.returncode

    def wait(self, timeout: float | None = None) -> int:
        end = None if timeout is None else time.monotonic() + timeout
        while self.returncode is None:
            left = None if end is None else end - time.monotonic()
            if left is not None and left <= 0:
                raise subprocess.TimeoutExpired(f"pid {self.pid}", timeout or 0.0)
            self.template.collect(0.5 if left is None else min(left, 0.5))
        return self.returncode

    def send_signal(self, sig: int) -> None:
        if self.returncode is None:
            try:
                os.kill(self.pid, sig)
            except ProcessLookupError:
                pass

    def kill(self) -> None:
        self.send_signal(signal.SIGKILL)


class Template:
    """The template process of one run (see the module docstring): :meth:`start` it with the
    environment its children get, :meth:`compile` the scenario once, then :meth:`fork` the
    processes; :meth:`close` ends it (its children die with it)."""

    def __init__(self) -> None:
        self.proc: subprocess.Popen | None = None
        self.sock: socket.socket | None = None
        self.children: dict[int, Child] = {}
        self._buf = b""
        self._replies: list[dict[str, Any]] = []
        self._busy = False  # reading the socket (a signal handler must not read it then)
        self.lean_pid: int | None = None  # the controller template's (known once compiled)
        self.lean_modules: tuple[str, ...] = ()

    def start(self, env: Mapping[str, str], **popen: Any) -> None:
        """Start the template process (``popen``: more ``subprocess.Popen`` keywords); it
        imports while the caller goes on."""
        mine, theirs = socket.socketpair()
        env = {**env, _FD_ENV: str(theirs.fileno()), "OPENBLAS_NUM_THREADS":
               env.get("OPENBLAS_NUM_THREADS", "1")}
        try:
            # a process group of its own: a Ctrl-C in the terminal is the supervisor's to
            # handle, also while the template is still importing
            self.proc = subprocess.Popen(
                [sys.executable, "-m", "fleet.runtime.template"], stdin=subprocess.DEVNULL,
                env=env, close_fds=True, pass_fds=(theirs.fileno(),), process_group=0,
                **popen)
        finally:
            theirs.close()
        self.sock = mine

    # the socket's reports: replies to requests, and exits
    def _read(self, timeout: float | None) -> bool:
        """Read what the template sent within ``timeout``; False at its end."""
        assert self.sock is not None
        sel = selectors.DefaultSelector()
        try:
            sel.register(self.sock, selectors.EVENT_READ)
            if not sel.select(timeout):
                return True
        finally:
            sel.close()
        try:
            data = self.sock.recv(1 << 16)
        except OSError:
            data = b""
        if not data:
            self.sock.close()
            self.sock = None
            self._gone()
            return False
        self._buf += data
        *lines, self._buf = self._buf.split(b"\n")
        for line in lines:
            msg = json.loads(line)
            if "exit" in msg:
                child = self.children.get(msg["exit"])
                if child is not None:
                    child.returncode = msg["code"]
            else:
                self._replies.append(msg)
        return True

    def _gone(self) -> None:
        """The template ended (or is being read already, below us on the stack: a signal
        handler's call): each child not reported yet that no longer exists is given
        -SIGKILL (the template ended: its children died with it, by their parent-death
        signal)."""
        for child in self.children.values():
            if child.returncode is None:
                try:
                    os.kill(child.pid, 0)
                except ProcessLookupError:
                    child.returncode = -signal.SIGKILL

    def collect(self, timeout: float) -> None:
        """Take in the exits reported within ``timeout`` (s)."""
        if self.sock is None or self._busy:
            if self._busy:  # a signal handler's kill_all while we read: do not interleave
                time.sleep(min(timeout, 0.05))
            self._gone()
            return
        self._busy = True
        try:
            self._read(timeout)
        finally:
            self._busy = False

    def _requests(self, reqs: list[tuple[dict[str, Any], list[int]]],
                  timeout: float = 120.0) -> list[dict[str, Any]]:
        """Send every request (with its descriptors), then take their replies in order: one
        round trip for all of them."""
        if self.sock is None:
            raise OSError("the template process is not running")
        for obj, fds in reqs:
            _send(self.sock, obj, fds)
        end = time.monotonic() + timeout
        while len(self._replies) < len(reqs):
            self._busy = True
            try:
                ok = self._read(min(0.5, end - time.monotonic()))
            finally:
                self._busy = False
            if time.monotonic() > end or not ok:
                raise OSError("the template process did not answer"
                              + (f" (exit code {self.proc.poll()})" if self.proc else ""))
        replies, self._replies = self._replies[:len(reqs)], self._replies[len(reqs):]
        for reply in replies:
            if "error" in reply:
                raise OSError(f"the template process: {reply['error']}")
        return replies

    def compile(self, scenario: Mapping[str, Any]) -> None:
        """Validate ``scenario`` (``Scenario.to_dict()``) in the template once, so the forked
        processes find it compiled (:func:`compiled`); the reply names the controller
        template (:meth:`parent_of`)."""
        reply, = self._requests([({"compile": scenario}, [])])
        lean = reply.get("lean")
        self.lean_pid = None if lean is None else int(lean)
        self.lean_modules = tuple(reply.get("lean_modules", ())) if lean is not None else ()

    def parent_of(self, module: str) -> int:
        """The pid of the process that forks (and so is the parent of) a child running
        ``module``: the controller template for its modules, else the template."""
        if module in self.lean_modules and self.lean_pid is not None:
            return self.lean_pid
        assert self.proc is not None, "not started"
        return self.proc.pid

    def fork(self, module: str, config: str, env: Mapping[str, str], *, title: str,
             pgid: int, stdout: bool = False) -> Child:
        """A child running ``module``'s ``_run(config)`` with environment ``env`` in process
        group ``pgid`` (0: a new one it leads), named ``title``; ``stdout``: a pipe from its
        standard output (``Child.stdout``), else /dev/null."""
        return self.fork_all([Request(module, config, env, title, pgid, stdout)])[0]

    def fork_all(self, requests: Sequence[Request]) -> list[Child]:
        """:meth:`fork` for each request, in one round trip."""
        reqs: list[tuple[dict[str, Any], list[int]]] = []
        ends: list[tuple[int | None, int | None]] = []
        try:
            for q in requests:
                r = w = None
                if q.stdout:
                    r, w = os.pipe()
                ends.append((r, w))
                reqs.append(({"module": q.module, "config": q.config, "env": dict(q.env),
                              "title": q.title, "pgid": q.pgid, "stdout": q.stdout},
                             [] if w is None else [w]))
            replies = self._requests(reqs)
        except BaseException:
            for r, _ in ends:
                if r is not None:
                    os.close(r)
            raise
        finally:
            for _, w in ends:
                if w is not None:
                    os.close(w)
        out = []
        for reply, (r, _) in zip(replies, ends):
            child = Child(self, int(reply["pid"]), os.fdopen(r, "rb") if r is not None else None)
            self.children[child.pid] = child
            out.append(child)
        return out

    def close(self) -> None:
        """End the template (idempotent); its children die with it. Its socket closed, it
        exits by itself once it has reaped the controller template (so that their CPU time is
        counted in this process's children's, ``getrusage``); killed if it has not within
        :data:`_CLOSE_WAIT` s."""
        if self.sock is not None:
            try:
                self.sock.close()
            except OSError:
                pass
            self.sock = None
        if self.proc is not None:
            try:
                self.proc.wait(timeout=_CLOSE_WAIT)
            except subprocess.TimeoutExpired:
                pass
            if self.proc.poll() is None:
                try:
                    self.proc.kill()
                except ProcessLookupError:
                    pass
            try:
                self.proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                pass


# --------------------------------------------------------------------------- the template's side
def _child(req: dict[str, Any], fds: list[int], own: list[Any]) -> None:
    """In the forked child: its group, descriptors, environment and name, then its module's
    main; never returns. ``own``: the template's socket, selector and wake-up pipe, closed."""
    code = 1
    try:
        signal.set_wakeup_fd(-1)
        for o in own:
            if isinstance(o, int):
                os.close(o)
            else:
                o.close()
        for s in (signal.SIGCHLD, signal.SIGTERM):
            signal.signal(s, signal.SIG_DFL)
        signal.signal(signal.SIGINT, signal.default_int_handler)
        os.setpgid(0, int(req["pgid"]))
        null = os.open(os.devnull, os.O_RDWR)
        os.dup2(null, 0)
        os.dup2(fds[0] if req.get("stdout") and fds else null, 1)
        for fd in (null, *fds):
            if fd > 2:
                os.close(fd)
        sys.stdin = open(0, closefd=False)  # noqa: SIM115 - the process's own descriptors
        sys.stdout = open(1, "w", buffering=1, closefd=False)  # noqa: SIM115
        os.environ.clear()
        os.environ.update(req["env"])
        _set_comm(str(req["title"]))
        code = importlib.import_module(req["module"])._run(req["config"])
    except KeyboardInterrupt:
        code = 130
    except BaseException as e:  # noqa: BLE001 - a child must end here, never return to the loop
        print(f"error: {req.get('title')}: {type(e).__name__}: {e}", file=sys.stderr)
    finally:
        from fleet.runtime.proc import exit_now

        exit_now(code)


def _warm(scenario: Any) -> None:
    """Compile ``scenario``'s setup once for every child. (The world and the nodes are built
    in each child, never here: a plugin's constructor may draw from a global generator, and a
    child must start from the state a process of its own would have.)"""
    scenario.setup  # noqa: B018 - a cached property: compiled here once, not in every child


def _reap(sock: socket.socket) -> None:
    while True:
        try:
            pid, status = os.waitpid(-1, os.WNOHANG)
        except ChildProcessError:
            return
        if pid == 0:
            return
        _send(sock, {"exit": pid, "code": os.waitstatus_to_exitcode(status)})


class _Lean:
    """The template's end of the controller template (see the module docstring): the child it
    forked after importing :data:`LEAN_MODULES` and before the rest, which forks the
    controller processes. Its replies are read here in order; the exits of its children it
    reports are passed on to the supervisor as they come."""

    def __init__(self, pid: int, sock: socket.socket, up: socket.socket) -> None:
        self.pid, self.sock, self.up = pid, sock, up
        self.gone = False  # it ended: its modules' requests are refused (the supervisor then
        # starts those processes with subprocess: their parent would not be the one it named)
        self._buf = b""
        self._replies: list[dict[str, Any]] = []

    def read(self, timeout: float | None = 0.0) -> bool:
        """Take in what it sent within ``timeout``; False once it is gone."""
        sel = selectors.DefaultSelector()
        try:
            sel.register(self.sock, selectors.EVENT_READ)
            if not sel.select(timeout):
                return True
        finally:
            sel.close()
        try:
            data = self.sock.recv(1 << 16)
        except OSError:
            data = b""
        if not data:
            return False
        self._buf += data
        *lines, self._buf = self._buf.split(b"\n")
        for line in lines:
            msg = json.loads(line)
            if "exit" in msg:
                _send(self.up, msg)
            else:
                self._replies.append(msg)
        return True

    def fork(self, req: dict[str, Any], fds: list[int], timeout: float = 60.0
             ) -> dict[str, Any]:
        """Have it fork ``req`` (with ``fds``); its reply (OSError: it is gone or silent)."""
        try:
            if self.gone:
                raise OSError
            _send(self.sock, req, fds)
        except OSError:
            self.gone = True
            raise OSError("the controller template ended") from None
        end = time.monotonic() + timeout
        while not self._replies:
            left = end - time.monotonic()
            if left <= 0 or not self.read(min(left, 0.5)):
                self.gone = True
                raise OSError("the controller template did not answer")
        return self._replies.pop(0)


def _warm_lean() -> None:
    """What every controller process does first, done once in the controller template: the
    compiled kernel's check against its sources (a working tree's) and the installed packages'
    plugins (their entry points), as the template does them before it forks the world. A
    failure is left for each child to report."""
    from fleet.scenario.plugins import PluginError, entry_point_plugins
    from robot import kernel

    kernel.available()
    try:
        entry_point_plugins()
    except PluginError:
        pass


def _start_lean(sock: socket.socket) -> _Lean | None:
    """Fork the controller template (:data:`LEAN_MODULES` imported, nothing else of the run):
    it serves fork requests on a socket pair of its own and dies with this process (its
    children with it). None if the fork fails: then this process forks the controllers."""
    mine, theirs = socket.socketpair()
    try:
        pid = os.fork()
    except OSError:
        mine.close()
        theirs.close()
        return None
    if pid == 0:
        code = 1
        try:
            from fleet.runtime import proc

            sock.close()
            mine.close()
            parent = os.getppid()
            proc.adopt_parent(parent)  # SIGTERM when the template goes
            _set_comm(LEAN_TITLE)
            _warm_lean()
            # the imported modules are its children's to share (copy on write): the garbage of
            # the imports collected and the heap's free pages given back first, so that no
            # child inherits them
            gc.collect()
            gc.freeze()
            proc.trim_heap()
            code = _serve(theirs, None)
        except BaseException:  # noqa: BLE001 - never back into the template's code
            code = 1
        finally:
            from fleet.runtime.proc import exit_now

            exit_now(code)
    theirs.close()
    return _Lean(pid, mine, sock)


def main() -> int:
    """The template: import (forking the controller template between the controllers'
    modules and the rest), then serve compile and fork requests until the socket closes."""
    from fleet.runtime import proc

    sock = socket.socket(fileno=int(os.environ.pop(_FD_ENV)))
    os.set_inheritable(sock.fileno(), False)
    proc.adopt_parent()
    # Ctrl-C in the terminal is the supervisor's to handle; SIGTERM (the supervisor died) ends
    # the template and, through their parent-death signal, its children
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    lean = None
    if os.environ.get(LEAN_ENV, "1") != "0":
        for m in LEAN_MODULES:
            importlib.import_module(m)
        lean = _start_lean(sock)
    for m in MODULES:
        importlib.import_module(m)
    try:
        return _serve(sock, lean)
    finally:
        if lean is not None:
            lean.sock.close()  # it ends (its socket closed): reaped here, its CPU time ours
            _wait_for(lean.pid)


def _wait_for(pid: int) -> None:
    """Reap child ``pid``, killed if it has not ended within :data:`_CLOSE_WAIT` s."""
    end = time.monotonic() + _CLOSE_WAIT
    try:
        while os.waitpid(pid, os.WNOHANG)[0] == 0:
            if time.monotonic() > end:
                os.kill(pid, signal.SIGKILL)
                os.waitpid(pid, 0)
                return
            time.sleep(0.005)
    except (ChildProcessError, ProcessLookupError):  # reaped already
        pass


def _serve(sock: socket.socket, lean: _Lean | None) -> int:
    """Serve the requests on ``sock`` until it closes: compile (the template), fork (the
    controllers' through ``lean``, if there is one), and report the exits of the children."""
    wake_r, wake_w = os.pipe()
    os.set_blocking(wake_w, False)
    os.set_blocking(wake_r, False)
    signal.set_wakeup_fd(wake_w)
    signal.signal(signal.SIGCHLD, lambda *_: None)
    sel = selectors.DefaultSelector()
    sel.register(sock, selectors.EVENT_READ)
    sel.register(wake_r, selectors.EVENT_READ)
    if lean is not None:
        sel.register(lean.sock, selectors.EVENT_READ)
    own: list[Any] = [sock, sel, wake_r, wake_w, *([lean.sock] if lean is not None else [])]
    buf = b""
    fds: list[int] = []
    while True:
        for key, _ in sel.select():
            if key.fileobj == wake_r:
                try:
                    os.read(wake_r, 512)
                except BlockingIOError:
                    pass
                _reap(sock)
                continue
            if lean is not None and key.fileobj == lean.sock:
                if not lean.read():  # it ended
                    lean.gone = True
                if lean.gone:
                    sel.unregister(lean.sock)
                continue
            data, got, _flags, _addr = socket.recv_fds(sock, 1 << 16, 4)
            if not data and not got:
                return 0  # the supervisor closed its end
            fds.extend(got)
            buf += data
            if len(buf) > _MAX_MSG:
                return 1
            *lines, buf = buf.split(b"\n")
            for line in lines:
                req = json.loads(line)
                try:
                    if "compile" in req:
                        from fleet.scenario import from_dict

                        sc = from_dict(req["compile"])
                        _warm(sc)
                        _COMPILED[:] = [(req["compile"], sc)]
                        # what is there now is the children's to share: the collector never
                        # writes to it in them (copy-on-write pages stay shared)
                        gc.freeze()
                        _send(sock, {"ok": True, "lean": None if lean is None else lean.pid,
                                     "lean_modules": list(LEAN_MODULES)})
                        continue
                    if lean is not None and req.get("module") in LEAN_MODULES:
                        _send(sock, lean.fork(req, fds))
                        continue
                    pid = os.fork()
                    if pid == 0:
                        _child(req, fds, own)
                    try:  # also in the child: the group exists before the next fork joins it
                        os.setpgid(pid, int(req["pgid"]))
                    except OSError:
                        pass
                    _send(sock, {"pid": pid})
                except Exception as e:  # noqa: BLE001 - the supervisor reports it
                    _send(sock, {"error": f"{type(e).__name__}: {e}"})
                finally:
                    for fd in fds:
                        os.close(fd)
                    fds = []
        _reap(sock)


if __name__ == "__main__":
    # the imported module's main, not this __main__ copy's: the children look up what it
    # compiled in fleet.runtime.template
    from fleet.runtime import template
    from fleet.runtime.proc import exit_now

    exit_now(template.main())
