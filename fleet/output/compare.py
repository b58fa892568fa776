"""Run several scenarios and tabulate how they shared the load: ``fleet compare``.

Each scenario runs in process (the numbers are the same in every time mode) into its own run
folder; the table reads the runs' summaries. Metrics over ``t >= metrics.settle_time`` where
marked, so start-up transients do not hide the steady state.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from fleet.recording import load as load_recording
from fleet.scenario import load
from fleet.sim.runner import run

__all__ = ["compare", "flat_rows", "format_csv", "format_json", "format_table"]

COLUMNS = (
    ("internal_rms", "internal force rms (N, settled)"),
    ("shares", "load share mean per robot (settled)"),
    ("force_error_rms", "force error rms per robot (N, settled)"),
    ("position_error_max", "payload position error max (m)"),
    ("heading_error_max", "payload heading error max (rad)"),
)


def _row(name: str, out: Path, settle: float) -> dict:
    from payload.metrics import transport_metrics

    rec = load_recording(out)
    tm = transport_metrics(rec)
    late = tm.t >= settle
    return {
        "scenario": name,
        "internal_rms": float(np.sqrt(np.mean(tm.internal_norm[late] ** 2))),
        "shares": [float(np.nanmean(tm.load_share[late, i])) for i in range(len(tm.names))],
        "force_error_rms": [float(np.sqrt(np.mean(tm.force_error[late, i] ** 2)))
                            for i in range(len(tm.names))],
        "position_error_max": float(tm.position_error.max()),
        "heading_error_max": float(tm.heading_error.max()),
        "robots": tm.names,
        "run": str(out),
    }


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
        rows.append(_row(sc.name, out, sc.metrics.settle_time))
    return rows


def format_table(rows: Sequence[dict]) -> str:
    """A Markdown table of :func:`compare` rows."""
    def fmt(v):
        if isinstance(v, list):
            return " / ".join(f"{x:.3g}" for x in v)
        return f"{v:.3g}"

    head = "| scenario | " + " | ".join(label for _, label in COLUMNS) + " |"
    sep = "|---" * (len(COLUMNS) + 1) + "|"
    lines = [head, sep]
    for r in rows:
        lines.append(f"| {r['scenario']} ({' / '.join(r['robots'])}) | "
                     + " | ".join(fmt(r[k]) for k, _ in COLUMNS) + " |")
    return "\n".join(lines)


def flat_rows(rows: Sequence[dict]) -> list[dict]:
    """:func:`compare` rows with one column per robot for the per-robot metrics
    (``shares.<robot>``, ``force_error_rms.<robot>``) instead of lists."""
    out = []
    for r in rows:
        flat = {k: v for k, v in r.items() if k not in ("shares", "force_error_rms", "robots")}
        flat["robots"] = " ".join(r["robots"])
        for key in ("shares", "force_error_rms"):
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
