"""One run of a sweep, as a worker process (local or Ray) does it: the resolved scenario in,
one result row out. A run that fails or diverges is a row with its status and error, never an
exception: the sweep goes on.

Workers are long-lived: :func:`warm` imports the simulator once when a worker starts, so a run
costs only its own loop, its recording and its summary.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import sys
import tempfile
import time
import traceback
from pathlib import Path
from typing import Any

from robot.files import read_regular

__all__ = ["RUN_FILES_KEPT", "WARM_MODULES", "local_plugins", "run_task",
           "run_task_returning_files", "warm", "write_run_files"]

RUN_FILES_KEPT = ("summary.json", "scenario.yaml")  # what --keep summary leaves of a run


# what every run needs: imported once per worker (or once by the fork server the workers are
# forked from); scipy.spatial is the floor friction's static-limit hull (Qhull), imported at a
# payload's first world otherwise, inside the first run
WARM_MODULES = ("fleet.recording.summary", "fleet.runtime.launch", "payload.metrics",
                "fleet.sim.runner", "scipy.spatial")


def warm() -> None:
    """Import what every run needs (called once per worker process)."""
    import importlib

    for m in WARM_MODULES:
        importlib.import_module(m)


def _status(summary: dict[str, Any]) -> tuple[str, str]:
    """``ok``, ``diverged`` or ``stopped`` and why, from a run's summary."""
    if summary.get("outcome") == "diverged":  # the world's divergence guard stopped it
        return "diverged", str(summary.get("reason") or "diverged")
    if not summary.get("complete", False):
        faults = summary.get("faults") or []
        why = "; ".join(f"fault: robot {f.get('robot')} ({f.get('reason')}) at t = "
                        f"{f.get('t')}" for f in faults)
        return "stopped", why or "the run ended before its duration"
    return "ok", ""


def local_plugins(task: dict[str, Any]) -> dict[str, Any]:
    """The task's scenario with each plugin file (``task["plugins"]``: path -> sha256) where
    this machine has it: at its path if that file has that content, else as shipped into the
    working directory (``<sha256[:16]>/<name>``, Ray's runtime environment). A file found
    nowhere stays as it is, and the scenario's validation names it."""
    wanted: dict[str, str] = task.get("plugins") or {}
    if not wanted:
        return task["scenario"]

    def have(path: Path, sha: str) -> bool:
        try:
            return path.is_file() and hashlib.sha256(read_regular(path)).hexdigest() == sha
        except OSError:
            return False

    out = dict(task["scenario"])
    entries = []
    for entry in out.get("plugins", []):
        sha = wanted.get(entry)
        if sha is not None and not have(Path(entry), sha):
            shipped = Path.cwd() / sha[:16] / Path(entry).name
            if have(shipped, sha):
                entry = str(shipped)
        entries.append(entry)
    out["plugins"] = entries
    return out


def run_task(task: dict[str, Any]) -> dict[str, Any]:
    """Run ``task`` (``scenario``: resolved data, run in its ``time.mode``, the sweep's
    ``mode``; ``out``: its folder, ``keep``: ``all`` or ``summary``, ``columns``: the metric
    columns, ``index``) and return its row: ``index``, ``status`` (ok, diverged, stopped,
    error), ``error``, ``wall_time_s`` (the whole run in the worker), ``run_wall_s`` (its world
    loop), ``worker`` (pid) and the metric columns."""
    from fleet.runtime.launch import run_scenario
    from fleet.scenario import from_dict
    from fleet.study.metrics import extract

    start = time.perf_counter()
    out = Path(task["out"])
    row: dict[str, Any] = {"index": task["index"], "status": "error", "faults": None,
                           "error": "", "run_wall_s": None, "worker": os.getpid()}
    summary: dict[str, Any] = {}
    try:
        if out.exists():
            shutil.rmtree(out)  # a run cut short before: start it anew
        scenario = from_dict(local_plugins(task), source=f"run {out.name}")
        summary = run_scenario(scenario, out, progress=False).summary
        row["status"], row["error"] = _status(summary)
        row["faults"] = len(summary.get("faults") or [])  # injected or detected
        row["run_wall_s"] = summary.get("wall_time_s")
    except Exception as e:  # a run that raises is a row that says why
        where = traceback.extract_tb(e.__traceback__)[-1]
        row["error"] = f"{type(e).__name__}: {e} ({Path(where.filename).name}:{where.lineno})"
        print(f"run {out.name} failed:\n{traceback.format_exc()}", file=sys.stderr)
    for col in task["columns"]:
        row[col] = extract(summary, col) if summary else None
    if task.get("keep", "summary") == "summary" and out.exists():
        for f in out.iterdir():
            if f.name not in RUN_FILES_KEPT:
                shutil.rmtree(f) if f.is_dir() else f.unlink()
    row["wall_time_s"] = time.perf_counter() - start
    return row


def run_task_returning_files(task: dict[str, Any]) -> dict[str, Any]:
    """:func:`run_task` on a worker that may be another machine (a Ray task): the run goes
    into a temporary folder of that machine (named as its own), and its row comes back with
    ``files``, every file it kept (path relative to the run folder -> bytes), for the driver
    to write where the sweep's folder is (:func:`write_run_files`). Imports the simulator
    first (:func:`warm`), outside the run's time."""
    warm()
    with tempfile.TemporaryDirectory(prefix="fleet-run-") as tmp:
        out = Path(tmp) / Path(task["out"]).name
        row = run_task({**task, "out": str(out)})
        files = {}
        if out.is_dir():
            for f in sorted(out.rglob("*")):
                if f.is_file():
                    files[f.relative_to(out).as_posix()] = f.read_bytes()
    row["files"] = files
    return row


def write_run_files(out: str | Path, files: dict[str, bytes]) -> None:
    """Write a run's ``files`` (from :func:`run_task_returning_files`) as the run folder
    ``out``, replacing what a run cut short left there."""
    out = Path(out)
    if out.exists():
        shutil.rmtree(out)
    out.mkdir(parents=True)
    for rel, data in files.items():
        path = out / rel
        if Path(rel).is_absolute() or not path.resolve().is_relative_to(out.resolve()):
            raise ValueError(f"a run's file {rel!r} is outside its folder")
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(data)
