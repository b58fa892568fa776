"""One run of a scenario in its time mode: the one place that chooses between the in-process
runner (:func:`fleet.sim.runner.run`, ``time.mode: inprocess``) and the world and controller
processes (:func:`fleet.runtime.supervisor.run_distributed`, ``lockstep`` or ``realtime``).

``fleet run``, :func:`fleet.run` and a sweep's workers all start their runs here, so a scenario
runs the same way from each of them, and they read one result whatever the mode. It lives in
``fleet.runtime`` because that is the lowest layer that may import both (docs/architecture.md).
The supervisor is imported on the call: an in-process run does not import the processes' code.
"""

from __future__ import annotations

import contextlib
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fleet.scenario import Scenario
from fleet.sim.outcomes import LaunchError, exit_code
from fleet.sim.runner import run

__all__ = ["LaunchError", "LaunchResult", "run_scenario"]


@dataclass(frozen=True)
class LaunchResult:
    """A run that is over, in any time mode.

    ``summary`` is ``summary.json`` as data (empty if a distributed run ended before its world
    recorded anything), ``outcome`` how it ended (finished, stopped, interrupted, diverged,
    error), ``exit_code`` what ``fleet run`` exits with (:mod:`fleet.sim.outcomes`),
    ``complete`` whether it ran to its duration, ``events`` the recording's events and
    ``run_id`` the run's id on the bus (empty for an in-process run given none)."""

    out_dir: Path
    summary: dict[str, Any]
    outcome: str
    exit_code: int
    complete: bool
    events: list[Any] = field(default_factory=list)
    run_id: str = ""


def run_scenario(scenario: Scenario, out_dir: str | Path, *, progress: bool = True,
                 telemetry: bool = False, run_id: str | None = None,
                 external: Sequence[str] = (), join_timeout: float | None = None,
                 source: str | None = None, overrides: Sequence[str] = ()) -> LaunchResult:
    """Run ``scenario`` in its ``time.mode`` and write ``out_dir`` (the resolved scenario, the
    recording, the summary); Ctrl-C stops it cleanly in every mode.

    ``progress`` draws the progress bar. ``run_id`` names the run on the bus (default: a new
    one for a distributed run). ``telemetry``: an in-process run publishes its telemetry and
    events on the run's bus and takes control requests from it, for a live view or a Foxglove
    bridge started beside it (it needs ``run_id``; the world process of a distributed run
    always does). For the distributed modes only: ``external`` robots are left to ``fleet
    robot`` commands started elsewhere, ``join_timeout`` (s) is how long the world waits for
    the controllers to join (default 60, 600 with ``external``), and ``source`` (the scenario
    file) and ``overrides`` make the command line printed for an external robot.

    :class:`LaunchError` (a ValueError), before any process starts, if the run cannot start as
    asked: ``external`` in process, naming no robot of the scenario, or with grouped
    controllers."""
    if scenario.time.mode == "inprocess":
        if external:
            raise LaunchError("--external needs a distributed mode (lockstep or realtime)")
        with monitor(telemetry, scenario, run_id) as monitor_for:
            res = run(scenario, out_dir, progress=progress, monitor_for=monitor_for)
        return LaunchResult(res.out_dir, res.summary, res.outcome, exit_code(res.outcome),
                            res.complete, res.events, run_id or "")
    from fleet.runtime.supervisor import run_distributed

    dist = run_distributed(scenario, out_dir, run_id=run_id, external=external,
                           progress=progress, join_timeout=join_timeout, source=source,
                           overrides=overrides)
    return LaunchResult(dist.out_dir, dist.summary, dist.outcome, dist.exit_code,
                        dist.complete, dist.events, dist.run_id)


def monitor(listened: bool, scenario: Scenario, run_id: str | None
            ) -> contextlib.AbstractContextManager[Any]:
    """:func:`fleet.runtime.view_process.monitor` (the in-process run's bus session for its
    listeners), imported only for a run that has a listener: a run without one imports none of
    the viewer's and the bus's code."""
    if not listened:
        return contextlib.nullcontext(None)
    from fleet.runtime.view_process import monitor as bus_monitor

    return bus_monitor(listened, scenario, run_id)
