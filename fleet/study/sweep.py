"""Running a sweep: the runs not done yet, on an executor, with their rows written as they
finish.

``DIR/results.jsonl`` gets one line per finished run at once (the sweep's record, typed);
``DIR/results.csv`` too, and ``DIR/results.parquet`` (with pyarrow: ``fleet-wmm[export]``) is
rewritten from all rows every few seconds and at the end. A row has the run's ``point``,
``seed``, ``file`` (its base scenario), every parameter (vectors as JSON text in the tables),
every metric, ``status`` (ok, diverged, stopped, error), ``error``, ``wall_time_s`` (the whole
run in its worker), ``run_wall_s`` (its world loop), ``digest`` (of the resolved scenario)
and ``run`` (its folder under ``DIR/runs/``).

Run again, a sweep skips every run whose digest has a row (``retry_failed``: except the rows
that are not ``ok``): it is resumable after a stop, and adding points or seeds runs only the
new ones.
"""

from __future__ import annotations

import csv
import hashlib
import json
import multiprocessing
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any, TextIO

import yaml

from fleet.sim.progress import Progress
from fleet.study.executors import GUARD, make_executor
from fleet.study.metrics import DEFAULT_METRICS, DEFAULT_TRANSPORT_METRICS, columns
from fleet.study.spec import Sweep
from robot.files import read_regular

__all__ = ["RESULTS", "SweepProgress", "metric_columns", "read_rows", "run_sweep",
           "table_columns"]

RESULTS = "results"  # DIR/results.{jsonl,csv,parquet}
PARQUET_EVERY = 5.0  # s of wall time between rewrites of the parquet file while runs finish
FIXED = ("point", "seed", "file")
TAIL = ("status", "faults", "error", "wall_time_s", "run_wall_s", "digest", "run")


def metric_columns(sweep: Sweep) -> list[str]:
    """The sweep's metric columns (its ``metrics``, or the defaults)."""
    metrics = sweep.spec.metrics
    if metrics is None:
        metrics = list(DEFAULT_METRICS) + (list(DEFAULT_TRANSPORT_METRICS)
                                           if sweep.transport else [])
    return columns(metrics, sweep.robots)


def table_columns(sweep: Sweep) -> list[str]:
    """Every column of the results, in order."""
    return [*FIXED, *(p.name for p in sweep.params), *metric_columns(sweep), *TAIL]


class SweepProgress(Progress):
    """A sweep's runs done of the total (those done before included, not in the rate),
    failures, time elapsed and left (:class:`fleet.sim.progress.Progress`: a bar on a terminal
    or in a notebook, a line per run otherwise)."""

    def __init__(self, name: str, total: int, skipped: int, enabled: bool = True,
                 stream: TextIO | None = None) -> None:
        self.done = 0
        self.failed = 0
        self.skipped = skipped
        super().__init__(total, f"sweep {name}", "runs", enabled=enabled, stream=stream,
                         initial=skipped, every_step=True, postfix=self._said)

    def _said(self, done: float, elapsed: float) -> str:
        before = f"{self.skipped} done before, " if self.skipped else ""
        return f"{before}{self.failed} failed"

    def add(self, row: dict[str, Any]) -> None:
        """One more run finished, with its ``row``."""
        self.done += 1
        self.failed += row.get("status") != "ok"
        self.update(self.skipped + self.done)


def skipped_note(name: str, done: int, total: int, failed: int, out: Path) -> str:
    """What a sweep run again says first: the runs it skips, having their rows already."""
    kept = (f", {failed} of them failed (--retry-failed runs those again)" if failed else "")
    rest = ("nothing left to run" if done == total else f"running the other {total - done}")
    return (f"sweep {name}: skipping {done} of {total} runs done before (their rows are in "
            f"{out / (RESULTS + '.jsonl')}){kept}; {rest}")


def read_rows(out: str | Path) -> list[dict[str, Any]]:
    """The rows recorded in ``DIR/results.jsonl`` (a line cut short by a crash is skipped), one
    per run: a run run again (``retry_failed``) appends its new row, which takes the old one's
    place."""
    path = Path(out) / f"{RESULTS}.jsonl"
    rows: dict[Any, dict[str, Any]] = {}
    if path.exists():
        for i, line in enumerate(read_regular(path, what="results").decode("utf-8")
                                 .splitlines()):
            try:
                row = json.loads(line)
            except json.JSONDecodeError:
                continue
            rows[row.get("digest", i) if isinstance(row, dict) else i] = row
    return list(rows.values())


def _cell(v: Any) -> Any:
    if isinstance(v, (list, dict)):
        return json.dumps(v)
    return "" if v is None else v


def _write_csv(path: Path, cols: Sequence[str], rows: Sequence[dict[str, Any]]) -> None:
    tmp = path.with_suffix(".csv.tmp")
    with tmp.open("w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(cols)
        for r in rows:
            w.writerow([_cell(r.get(c)) for c in cols])
    tmp.replace(path)


def _append_csv(path: Path, cols: Sequence[str], row: dict[str, Any]) -> None:
    with path.open("a", newline="", encoding="utf-8") as f:
        csv.writer(f).writerow([_cell(row.get(c)) for c in cols])


def write_parquet(path: Path, cols: Sequence[str], rows: Sequence[dict[str, Any]]) -> bool:
    """The rows as Parquet (False, writing nothing, without pandas and pyarrow)."""
    try:
        import pandas as pd
        import pyarrow  # noqa: F401
    except ImportError:
        return False
    frame = pd.DataFrame([{c: (json.dumps(r.get(c)) if isinstance(r.get(c), (list, dict))
                               else r.get(c)) for c in cols} for r in rows], columns=list(cols))
    tmp = path.with_suffix(".parquet.tmp")
    frame.to_parquet(tmp, index=False)
    tmp.replace(path)
    return True


def _import_in_background(names: Sequence[str]) -> None:
    """Import modules ``names`` (those installed) in a thread of their own: the results'
    Parquet needs pandas, whose import (about 0.4 s on the development machine, more than
    the rest of a short sweep's own overhead) then happens while the runs go, in a process
    that only waits for them, rather than after the last run."""
    import importlib
    import importlib.util
    import threading

    def load() -> None:
        for name in names:
            try:
                if importlib.util.find_spec(name) is None:
                    return
                importlib.import_module(name)
            except Exception:  # noqa: BLE001 - the writer imports (or misses) it again
                return

    threading.Thread(target=load, name="fleet-sweep-import", daemon=True).start()


def run_sweep(sweep: Sweep, out: str | Path, *, jobs: int = 1, backend: str = "local",
              address: str | None = None, keep: str = "summary", retry_failed: bool = False,
              progress: bool = True) -> list[dict[str, Any]]:
    """Run every run of ``sweep`` not done yet into ``out`` and return all its rows (done
    before and now, in run order). ``jobs``: local worker processes (0: this process);
    ``backend``: ``local`` or ``ray`` (``address``: an existing cluster); ``keep``: ``all``
    (each run's folder) or ``summary`` (its summary and scenario only)."""
    if keep not in ("all", "summary"):
        raise ValueError(f"keep must be all or summary, got {keep!r}")
    if getattr(multiprocessing.current_process(), "_inheriting", False):
        # a worker process importing the script that started the sweep: the script has no
        # main guard, and would start the sweep again in every worker
        raise SystemExit(f"error: {GUARD}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "sweep.yaml").write_text(yaml.safe_dump(sweep.spec.model_dump(mode="json"),
                                                   sort_keys=False))
    cols = table_columns(sweep)
    metrics = metric_columns(sweep)
    by_digest = {r["digest"]: r for r in read_rows(out) if "digest" in r}
    wanted = {r.digest for r in sweep.runs}
    done = {d for d, r in by_digest.items()
            if d in wanted and (r.get("status") == "ok" or not retry_failed)}
    todo = [r for r in sweep.runs if r.digest not in done]
    csv_path, jsonl = out / f"{RESULTS}.csv", out / f"{RESULTS}.jsonl"
    parquet = out / f"{RESULTS}.parquet"
    finished: dict[str, dict[str, Any]] = {d: by_digest[d] for d in done}

    def ordered() -> list[dict[str, Any]]:
        return [finished[r.digest] for r in sweep.runs if r.digest in finished]

    _write_csv(csv_path, cols, ordered())  # the header (and the rows done before)
    if done and progress:
        print(skipped_note(sweep.name, len(done), len(sweep.runs),
                           sum(by_digest[d].get("status") != "ok" for d in done), out),
              file=sys.stderr, flush=True)
    hashes = {path: hashlib.sha256(src).hexdigest() for path, src in
              sweep.plugin_sources.items()}
    tasks = [{"index": i, "scenario": r.scenario, "out": str((out / "runs" / r.key).absolute()),
              "keep": keep, "columns": metrics,
              "plugins": {p: hashes[p] for p in r.scenario.get("plugins", ()) if p in hashes}}
             for i, r in enumerate(todo)]
    last_parquet = time.perf_counter()
    executor = make_executor(backend, jobs, address, sweep.plugin_sources) if tasks else None
    if tasks:
        _import_in_background(("pandas", "pyarrow"))
    # from here: the executor's start-up (a Ray cluster's) is neither a run nor the runs' time
    bar = SweepProgress(sweep.name, len(sweep.runs), len(done), enabled=progress)
    try:
        for result in (executor.run(tasks) if executor is not None else ()):
            r = todo[result.pop("index")]
            result.pop("worker", None)
            row = {"point": r.point, "seed": r.seed, "file": r.file, **r.params, **result,
                   "digest": r.digest, "run": f"runs/{r.key}"}
            finished[r.digest] = row
            with jsonl.open("a", encoding="utf-8") as f:
                f.write(json.dumps(row) + "\n")
            _append_csv(csv_path, cols, row)
            bar.add(row)
            if time.perf_counter() - last_parquet > PARQUET_EVERY:
                write_parquet(parquet, cols, ordered())
                last_parquet = time.perf_counter()
    finally:
        if executor is not None:
            executor.close()
        bar.close()
        rows = ordered()
        _write_csv(csv_path, cols, rows)  # in run order
        if not write_parquet(parquet, cols, rows) and progress:
            print("note: results.parquet needs pandas and pyarrow (pip install "
                  "'fleet-wmm[export]'); wrote results.csv", file=sys.stderr)
    return rows
