"""Process hygiene for the distributed runtime: no process outlives its supervisor.

A child started by ``fleet run`` calls :func:`adopt_parent` first: on Linux the kernel sends
it SIGTERM when its parent dies (``PR_SET_PDEATHSIG`` through ``prctl``), and elsewhere a
daemon thread polls the parent pid. :func:`stop_on_sigterm` turns SIGTERM into
KeyboardInterrupt, so a child stops the way Ctrl-C stops it: cleanly, recording closed.
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys
import threading
from typing import Any

__all__ = ["adopt_parent", "kill_group", "stop_on_sigterm", "PARENT_ENV"]

PARENT_ENV = "FLEET_PARENT_PID"
_PR_SET_PDEATHSIG = 1


def prctl(option: int, arg: int | bytes) -> bool:
    """Linux's ``prctl(option, arg)``; False elsewhere or if it fails. The C library is the
    one this process already has loaded (``ctypes.util.find_library`` would run ``ldconfig``
    in a subprocess, a tenth of a second at every process start)."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(option, arg, 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def trim_heap() -> bool:
    """Give the C heap's free pages back to the system (glibc's ``malloc_trim(0)``): a
    process about to be forked many times passes on less memory. False where there is no
    such call."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        return bool(ctypes.CDLL(None).malloc_trim(0))
    except (OSError, AttributeError):
        return False


def _prctl_pdeathsig(sig: int) -> bool:
    return prctl(_PR_SET_PDEATHSIG, int(sig))


def adopt_parent(parent_pid: int | None = None, sig: int = signal.SIGTERM) -> None:
    """Die with the parent: ``sig`` when the parent process ``parent_pid`` (default: the
    ``FLEET_PARENT_PID`` environment variable; none: do nothing) goes away."""
    if parent_pid is None:
        env = os.environ.get(PARENT_ENV)
        parent_pid = int(env) if env else None
    if parent_pid is None:
        return
    if not _prctl_pdeathsig(sig):
        threading.Thread(target=_poll_parent, args=(parent_pid, sig), daemon=True,
                         name="fleet-parent-watch").start()
    # the parent may have died before prctl took effect
    if os.getppid() != parent_pid:
        os.kill(os.getpid(), sig)


def _poll_parent(parent_pid: int, sig: int) -> None:
    ev = threading.Event()
    while not ev.wait(0.5):
        if os.getppid() != parent_pid:
            os.kill(os.getpid(), sig)
            return


def _raise_interrupt(signum: int, frame: Any) -> None:
    # One stop is enough: a dying parent can deliver its death signal more than once (once per
    # thread the child is re-parented to as the parent's threads exit), and a second
    # KeyboardInterrupt would abort the clean stop the first one started (the recording's
    # last chunk, the summary). The supervisor escalates with SIGKILL, not a second SIGTERM.
    signal.signal(signum, signal.SIG_IGN)
    raise KeyboardInterrupt(f"signal {signum}")


def stop_on_sigterm() -> None:
    """SIGTERM raises KeyboardInterrupt in the main thread (also while it waits on the bus:
    Zenoh's blocking receive checks for signals)."""
    signal.signal(signal.SIGTERM, _raise_interrupt)


def kill_group(pgid: int, sig: int = signal.SIGKILL) -> bool:
    """Send ``sig`` to process group ``pgid``; False if it has no process left."""
    try:
        os.killpg(pgid, sig)
        return True
    except ProcessLookupError:
        return False
    except PermissionError:  # a recycled group id that is not ours
        return False


def exit_now(code: int) -> None:
    """End this process with ``code`` once its work is done: the output flushed and the exit
    handlers run (a private socket's folder removed), then out without the interpreter's
    teardown, during which a Zenoh thread calling back into Python can abort the process
    ("FATAL: exception not rethrown", SIGABRT) after a run that went well."""
    import atexit

    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    try:
        atexit._run_exitfuncs()
    finally:
        os._exit(code)

