"""A private Ray instance for a test (:func:`private_ray`, a fixture): its own temporary folder
(``RAY_TMPDIR``, short, for Ray's socket paths), no ``RAY_ADDRESS`` from the environment, Ray's
traffic kept on 127.0.0.1, and at the end no process of it left, each ended by its pid (found
by that folder in its command line), never by ``ray stop``, which would stop every Ray instance
on the machine.

Ray replaces a loopback address given to ``ray.init`` by the machine's own address unless
``RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER`` is 0 (its switch for clusters of one machine), which the
test's processes get."""

from __future__ import annotations

import os
import shutil
import signal
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

__all__ = ["end_processes", "private_ray", "ray_processes"]


def ray_processes(folder: str) -> list[int]:
    """The pids of the processes whose command line names ``folder`` (a Ray instance's
    temporary folder: every process of that instance has it among its arguments)."""
    pids = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit() or int(d.name) == os.getpid():
            continue
        try:
            cmd = (d / "cmdline").read_bytes()
        except OSError:
            continue
        if folder.encode() in cmd:
            pids.append(int(d.name))
    return pids


def end_processes(folder: str, timeout: float = 60) -> list[int]:
    """End what is left of the Ray instance in ``folder``, by pid; the pids that were left."""
    left = ray_processes(folder)
    for sig in (signal.SIGTERM, signal.SIGKILL):
        for pid in left:
            try:
                os.kill(pid, sig)
            except ProcessLookupError:
                pass
        deadline = time.monotonic() + timeout
        while ray_processes(folder) and time.monotonic() < deadline:
            time.sleep(0.2)
        if not ray_processes(folder):
            break
    return left


def ray_logs(folder: str, prefix: str, tail: int = 4000) -> str:
    """The last ``tail`` characters of each log file of a Ray instance in ``folder`` whose
    name starts with ``prefix`` (a failing test shows what Ray's own processes said)."""
    said = []
    for path in sorted(Path(folder).glob(f"**/logs/{prefix}*")):
        try:
            text = path.read_text(errors="replace")
        except OSError as e:
            text = f"(unreadable: {e})"
        said.append(f"--- {path.name}\n{text[-tail:]}")
    return "\n".join(said) or f"(no {prefix}* log in {folder})"


def private_ray(monkeypatch: pytest.MonkeyPatch) -> Iterator[str]:
    """A private Ray temporary folder (``RAY_TMPDIR``) and no ``RAY_ADDRESS``; at the end no
    process of it is left. A fixture in a test module: ``ray_tmp = pytest.fixture(private_ray,
    name="ray_tmp")``."""
    ray = pytest.importorskip("ray", reason="needs ray (pip install 'fleet-wmm[ray]')")
    import ray._private.ray_constants as constants

    folder = tempfile.mkdtemp(prefix="fr-")
    monkeypatch.setenv("RAY_TMPDIR", folder)
    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    monkeypatch.setenv(constants.ENABLE_RAY_CLUSTERS_ENV_VAR, "0")  # loopback stays loopback
    monkeypatch.setattr(constants, "ENABLE_RAY_CLUSTER", False)  # read when ray was imported
    yield folder
    if ray.is_initialized():
        ray.shutdown()
    deadline = time.monotonic() + 60  # Ray's own shutdown takes a moment
    while ray_processes(folder) and time.monotonic() < deadline:
        time.sleep(0.2)
    left = end_processes(folder)
    shutil.rmtree(folder, ignore_errors=True)
    assert not left, f"Ray processes left behind: {left}"
