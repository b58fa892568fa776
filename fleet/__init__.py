"""fleet: cooperative payload transport by wheeled mobile manipulators.

The Python API for notebooks and scripts (importing ``fleet`` is cheap: the simulator is
imported on the first call)::

    import fleet

    out = fleet.run("scenarios/transport/beam_line.yaml", overrides=["duration=2"])
    out.summary["internal_force_rms"], out.recording.robots["left"].tau

    table = fleet.sweep("study.yaml", out="runs/study", jobs=2)   # a pandas DataFrame
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from fleet.recording import Recording
    from fleet.scenario import Scenario

__all__ = ["RunOutput", "__version__", "run", "sweep"]

__version__ = "0.1.0"  # the distribution's version too (pyproject.toml reads it from here)


@dataclass(frozen=True)
class RunOutput:
    """A finished run: its ``summary`` (``summary.json`` as data), its ``recording``
    (:class:`fleet.recording.Recording`, numpy arrays) and its folder ``out``."""

    summary: dict[str, Any]
    recording: Recording
    out: Path

    @property
    def complete(self) -> bool:
        return bool(self.summary.get("complete"))


def run(scenario: str | Path | Scenario | dict[str, Any], overrides: list[str] | tuple[str, ...]
        = (), mode: str | None = None, out: str | Path | None = None,
        progress: bool = False) -> RunOutput:
    """Run a scenario (a file, a :class:`fleet.scenario.Scenario` or its data) with
    ``overrides`` (``KEY.PATH=VALUE``, as ``fleet run --set``: ``robots.*.strategy.kind=motion``)
    in ``mode`` (``inprocess``, the default here, ``lockstep`` or ``realtime``) into ``out``
    (default: ``runs/<name>-<time>``); returns its summary and recording.
    :class:`fleet.scenario.ScenarioError` before anything runs if the scenario is invalid."""
    from fleet.scenario import Scenario, from_dict, load

    sets = list(overrides) + [f"time.mode={mode or 'inprocess'}"]
    if isinstance(scenario, Scenario):
        sc = from_dict(scenario.to_dict(), source=scenario.name, overrides=sets)
    elif isinstance(scenario, dict):
        sc = from_dict(scenario, overrides=sets)
    else:
        sc = load(scenario, sets)
    folder = Path(out) if out is not None else (
        Path("runs") / f"{sc.name}-{time.strftime('%Y%m%d-%H%M%S')}")
    from fleet.recording import load as load_recording
    from fleet.runtime.launch import run_scenario

    summary = run_scenario(sc, folder, progress=progress).summary
    return RunOutput(summary, load_recording(folder), folder)


def sweep(spec: str | Path, out: str | Path | None = None, *, jobs: int = 1,
          backend: str = "local", address: str | None = None, keep: str = "summary",
          overrides: list[str] | tuple[str, ...] = (), retry_failed: bool = False,
          progress: bool = False) -> Any:
    """Run the sweep file ``spec`` (as ``fleet sweep``) into ``out`` (default:
    ``runs/sweep-<name>``) and return its results table, one row per run: a pandas DataFrame
    (a list of dicts without pandas). Runs already in ``out`` are not run again.
    :class:`fleet.study.SweepError` before anything runs if a scenario is invalid."""
    from fleet.study import load_sweep, run_sweep
    from fleet.study.sweep import table_columns

    sw = load_sweep(spec, overrides)
    folder = Path(out) if out is not None else Path("runs") / f"sweep-{sw.name}"
    rows = run_sweep(sw, folder, jobs=jobs, backend=backend, address=address, keep=keep,
                     retry_failed=retry_failed, progress=progress)
    try:
        import pandas as pd
    except ImportError:
        return rows
    return pd.DataFrame(rows, columns=table_columns(sw))
