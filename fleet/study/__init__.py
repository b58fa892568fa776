"""Studies: sweeps of scenarios over parameters and seeds, run by long-lived local workers or
on a Ray cluster, with their results table and figures (``fleet sweep``).

- :mod:`fleet.study.spec`: the sweep file, resolved into validated runs;
- :mod:`fleet.study.metrics`: the metrics collected from each run's summary;
- :mod:`fleet.study.worker`, :mod:`fleet.study.executors`: where and how a run executes;
- :mod:`fleet.study.sweep`: running a sweep, resumably, rows written as runs finish;
- :mod:`fleet.study.report`: figures of a metric against a parameter and a summary table.

Above :mod:`fleet.sim` and :mod:`fleet.scenario` (and :mod:`fleet.runtime` for a sweep in
lockstep mode); nothing here imports the browser view.
"""

from fleet.study.spec import Run, Sweep, SweepError, load_sweep
from fleet.study.sweep import read_rows, run_sweep

__all__ = ["Run", "Sweep", "SweepError", "load_sweep", "read_rows", "run_sweep"]
