"""Where a sweep's runs execute: local worker processes that stay alive across runs, a Ray
cluster, or the calling process. Every executor takes the same tasks
(:func:`fleet.study.worker.run_task`) and yields rows as runs finish, in any order; the rows
are the same bits whichever ran them (a run is deterministic).
"""

from __future__ import annotations

import hashlib
import multiprocessing
import os
import sys
import tempfile
from collections.abc import Iterator, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Any, Protocol

from fleet.study.worker import (
    WARM_MODULES,
    run_task,
    run_task_returning_files,
    warm,
    write_run_files,
)

__all__ = ["GUARD", "Executor", "InlineExecutor", "LocalExecutor", "RayExecutor", "make_executor"]


GUARD = ("a script that runs a sweep must call it under 'if __name__ == \"__main__\":' "
         "(each worker process imports the script: see the README), or run it with jobs=0")


class Executor(Protocol):
    def run(self, tasks: Sequence[dict[str, Any]]) -> Iterator[dict[str, Any]]:
        """The row of every task, as each finishes."""
        ...

    def close(self) -> None: ...


class InlineExecutor:
    """Every run in the calling process, one after the other (``--jobs 0``)."""

    def run(self, tasks: Sequence[dict[str, Any]]) -> Iterator[dict[str, Any]]:
        for t in tasks:
            yield run_task(t)

    def close(self) -> None:
        pass


class LocalExecutor:
    """``jobs`` worker processes on this machine, started once (``forkserver``: clean
    processes that import the simulator once, :func:`fleet.study.worker.warm`) and fed one run
    at a time, so a run never waits for an interpreter to start. At most ``jobs`` runs are in
    flight, so a stopped sweep leaves nothing queued."""

    def __init__(self, jobs: int) -> None:
        if jobs < 1:
            raise ValueError(f"--jobs must be >= 1 for worker processes, got {jobs}")
        method = "forkserver" if "forkserver" in multiprocessing.get_all_start_methods() \
            else "spawn"
        ctx = multiprocessing.get_context(method)
        if method == "forkserver":
            # the fork server imports the simulator once and every worker forks from it (the
            # workers' warm() then finds it imported): one import for all workers, not one
            # each on the same cores (takes effect where this process's fork server is not
            # running yet)
            ctx.set_forkserver_preload(["__main__", *WARM_MODULES])
        self.jobs = jobs
        self.pool = ProcessPoolExecutor(jobs, mp_context=ctx, initializer=warm)

    def run(self, tasks: Sequence[dict[str, Any]]) -> Iterator[dict[str, Any]]:
        todo = list(tasks)[::-1]
        running: set[Future[dict[str, Any]]] = set()
        while todo or running:
            while todo and len(running) < self.jobs:
                running.add(self.pool.submit(run_task, todo.pop()))
            done, running = wait(running, return_when=FIRST_COMPLETED)
            for f in done:
                try:
                    yield f.result()
                except BrokenProcessPool:
                    raise RuntimeError(_broken_pool()) from None

    def close(self) -> None:
        self.pool.shutdown(wait=True, cancel_futures=True)


def _broken_pool() -> str:
    """What to say when the worker processes died: a script run without a main guard, most
    likely, if a script is running (each worker imports it)."""
    main = sys.modules.get("__main__")
    if getattr(main, "__file__", None) and getattr(getattr(main, "__spec__", None), "name",
                                                      None) is None:
        return f"the sweep's worker processes stopped as they started: {GUARD}"
    return "the sweep's worker processes stopped as they started (see their errors above)"


class RayExecutor:
    """Runs as Ray tasks: on the cluster at ``address`` (``--address``, else the environment's
    ``RAY_ADDRESS``: ``auto``, ``HOST:PORT`` of a cluster started by ``ray start --head``,
    ``ray://HOST:10001`` through Ray's client), joined with the resources it has; or, with no
    address, on a private local instance started here with this machine's cores (Ray's
    ``address="local"``, so that a ``ray_current_cluster`` file left in Ray's temporary folder
    by a cluster that has gone is not joined), stopped again by :meth:`close`.

    Ray keeps its worker processes across tasks; each imports the simulator before its first
    run (:func:`fleet.study.worker.warm`), so that import is not a run's time. A run executes in
    a temporary folder of the worker's machine and comes back with the files it kept
    (:func:`fleet.study.worker.run_task_returning_files`), which are written into the sweep's
    folder here: on a cluster of several machines the run folders are where the user asked.
    The cluster's workers need fleet installed (the same version); the runs' plugin files
    (``plugin_sources``, by path) go to them through Ray's runtime environment: a working
    directory holding each file as ``<sha256[:16]>/<name>``, where a worker finds the file its
    machine lacks (:func:`fleet.study.worker.local_plugins`). A Ray session started before (by
    the caller) keeps its own runtime environment: its workers read the plugin files at their
    paths."""

    def __init__(self, address: str | None = None, jobs: int | None = None,
                 plugin_sources: Mapping[str, bytes] | None = None) -> None:
        try:
            import ray
        except ImportError:
            raise RuntimeError("the ray backend needs Ray: pip install 'fleet-wmm[ray]'") \
                from None
        self.ray = ray
        self.own = not ray.is_initialized()
        self._shipped: tempfile.TemporaryDirectory[str] | None = None
        env: dict[str, Any] = {}
        if plugin_sources and self.own:  # a runtime environment is the job's: ray.init's
            self._shipped = tempfile.TemporaryDirectory(prefix="fleet-plugins-")
            for path, source in plugin_sources.items():
                folder = Path(self._shipped.name) / hashlib.sha256(source).hexdigest()[:16]
                folder.mkdir(exist_ok=True)
                (folder / Path(path).name).write_bytes(source)
            env["runtime_env"] = {"working_dir": self._shipped.name}
        self.address = address or os.environ.get("RAY_ADDRESS") or None
        if self.own:
            try:
                if self.address:  # a cluster's resources are its own: Ray refuses num_cpus
                    ray.init(address=self.address, log_to_driver=False, **env)
                else:
                    ray.init(address="local", num_cpus=jobs or os.cpu_count() or 1,
                             include_dashboard=False, log_to_driver=False,
                             object_store_memory=80 * 1024 * 1024, **env)
            except (ConnectionError, ValueError, RuntimeError) as e:
                self.close()
                where = (f"the Ray cluster at {self.address}" if self.address
                         else "a local Ray instance")
                raise RuntimeError(f"cannot start the sweep on {where}: {e}") from None
        self.remote = ray.remote(num_cpus=1, max_retries=0)(run_task_returning_files)
        self.jobs = jobs or max(1, int(ray.cluster_resources().get("CPU", 1)))

    def run(self, tasks: Sequence[dict[str, Any]]) -> Iterator[dict[str, Any]]:
        ray = self.ray
        todo = list(tasks)[::-1]
        running: dict[Any, dict[str, Any]] = {}
        while todo or running:
            while todo and len(running) < self.jobs:
                task = todo.pop()
                running[self.remote.remote(task)] = task
            done, _ = ray.wait(list(running), num_returns=1)
            for ref in done:
                task = running.pop(ref)
                row = ray.get(ref)
                write_run_files(task["out"], row.pop("files"))
                yield row

    def close(self) -> None:
        if self.own and self.ray.is_initialized():
            self.ray.shutdown()
        if self._shipped is not None:
            self._shipped.cleanup()
            self._shipped = None


def make_executor(backend: str, jobs: int, address: str | None = None,
                  plugin_sources: Mapping[str, bytes] | None = None) -> Executor:
    """``local`` (``jobs`` worker processes; 0: in this process) or ``ray`` (the plugin
    files, ``plugin_sources``, shipped to its workers)."""
    if backend == "ray":
        return RayExecutor(address, jobs or None, plugin_sources)
    if backend != "local":
        raise ValueError(f"unknown backend {backend!r}; known: local, ray")
    return InlineExecutor() if jobs == 0 else LocalExecutor(jobs)
