"""Run several scenarios and tabulate how they shared the load: ``fleet compare``.

Each scenario runs in process (the numbers are the same in every time mode) into its own run
folder; the table reads the runs' ``summary.json``, by the names it gives them. Metrics over
``t >= metrics.settle_time`` where marked (``_settled``), so start-up transients do not hide
the steady state.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

from fleet.recording.summary import SUMMARY_FILE
from fleet.scenario import load
from fleet.sim.runner import run
from robot.files import read_regular

__all__ = ["compare", "flat_rows", "format_csv", "format_json", "format_table"]

COLUMNS = (
    ("faults", "faults"),
    ("internal_force_rms_settled", "internal force rms (N, settled)"),
    ("load_share_mean_settled", "load share mean per robot (settled)"),
    ("force_error_rms_settled", "force error rms per robot (N, settled)"),
    ("position_error_max", "payload position error max (m)"),
    ("heading_error_max", "payload heading error max (rad)"),
)
"""The table's columns: keys of the runs' ``summary.json`` (top level, per robot, or of its
``payload`` block), named there the same way (``_settled``: over ``t >= settle_time``)."""
PASSIVE_COLUMNS = (
    ("stop_time_translation", "stopped sliding (s)"),
    ("stop_time_rotation", "stopped turning (s)"),
    ("distance", "distance (m)"),
    ("turn", "turn (rad)"),
    ("energy_dissipated", "energy dissipated (J)"),
)
"""With a payload no robot holds (``summary.json``'s ``payload`` block): how it moved."""


def _row(name: str, out: Path) -> dict:
    """A table row from the run's ``summary.json``."""
    summary = json.loads(read_regular(out / SUMMARY_FILE, what="summary"))
    robots = summary["robots"]
    names = list(robots)
    row: dict = {"scenario": name, "robots": names, "run": str(out)}
    for key, _ in PASSIVE_COLUMNS:
        if key in summary.get("payload", {}):
            row[key] = summary["payload"][key]
    for key, _ in COLUMNS:
        if key == "faults":  # how many, injected or detected (summary.json says which)
            row[key] = len(summary.get("faults") or [])
        elif key in summary:
            row[key] = summary[key]
        elif key in summary.get("payload", {}):
            row[key] = summary["payload"][key]
        elif names:
            row[key] = [robots[n].get(key) for n in names]
        else:
            row[key] = None
    return row


def compare(files: Sequence[str | Path], out_dir: str | Path,
            overrides: Sequence[str] = ()) -> list[dict]:
    """Run every scenario (with the same ``overrides``) and return one row of metrics each."""
    scenarios = [load(f, overrides) for f in files]  # all validated before any runs
    rows = []
    for f, sc in zip(files, scenarios):
        if sc.payload is None:
            raise ValueError(f"{f}: fleet compare needs transport scenarios (with a payload)")
        out = Path(out_dir) / sc.name
        run(sc, out, progress=False)
        rows.append(_row(sc.name, out))
    return rows


def format_table(rows: Sequence[dict]) -> str:
    """A Markdown table of :func:`compare` rows."""
    def fmt(v):
        if isinstance(v, list):
            return " / ".join(fmt(x) for x in v)
        if isinstance(v, int):
            return str(v)
        return "-" if v is None else f"{v:.3g}"

    cols = list(COLUMNS) + [c for c in PASSIVE_COLUMNS if any(c[0] in r for r in rows)]
    head = "| scenario | " + " | ".join(label for _, label in cols) + " |"
    sep = "|---" * (len(cols) + 1) + "|"
    lines = [head, sep]
    for r in rows:
        who = f" ({' / '.join(r['robots'])})" if r["robots"] else " (no robot)"
        lines.append(f"| {r['scenario']}{who} | "
                     + " | ".join(fmt(r.get(k)) for k, _ in cols) + " |")
    return "\n".join(lines)


def flat_rows(rows: Sequence[dict]) -> list[dict]:
    """:func:`compare` rows with one column per robot for the per-robot metrics (the lists:
    ``load_share_mean_settled.<robot>``, ...) instead of lists."""
    out = []
    for r in rows:
        per_robot = [k for k, v in r.items() if isinstance(v, list) and k != "robots"]
        flat = {k: v for k, v in r.items() if k not in per_robot and k != "robots"}
        flat["robots"] = " ".join(r["robots"])
        for key in per_robot:
            for name, v in zip(r["robots"], r[key]):
                flat[f"{key}.{name}"] = v
        out.append(flat)
    return out


def format_json(rows: Sequence[dict]) -> str:
    """:func:`compare` rows as JSON (a list of objects, per-robot metrics as lists in robot
    order, NaN as null)."""
    import json
    import math

    def clean(v):
        if isinstance(v, float) and not math.isfinite(v):
            return None
        if isinstance(v, list):
            return [clean(x) for x in v]
        return v

    return json.dumps([{k: clean(v) for k, v in r.items()} for r in rows], indent=2)


def format_csv(rows: Sequence[dict]) -> str:
    """:func:`compare` rows as CSV (:func:`flat_rows`: one column per robot metric)."""
    import csv
    import io

    flat = flat_rows(rows)
    cols = list(dict.fromkeys(k for r in flat for k in r))
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols, lineterminator="\n")
    w.writeheader()
    w.writerows(flat)
    return buf.getvalue().rstrip("\n")
