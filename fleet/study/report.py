"""The figures and the summary table of a sweep: ``fleet sweep report DIR``.

A figure shows one metric against one parameter (``x``), one line per value of another
(``by``), each point the mean over the seeds (and over any other parameter that varies) with
a band from the smallest to the largest value and bars of one standard deviation. By default
every metric gets a figure, against the first parameter with several numeric values, one line
per value of the first other parameter that varies (a logarithmic y axis when the values span
more than two decades); a parameter that is not a number (a vector, such as an anchor) has its
values as places on the x axis. The axes carry units: a metric's from its name, a parameter's
from the scenario schema's description of the key it sets. The summary table has one row per
combination of the parameters (seeds pooled): the number of runs, how many were not ``ok``,
and each metric's mean and standard deviation over the seeds.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from fleet.study.sweep import FIXED, TAIL, read_rows
from robot.files import read_regular

__all__ = ["Figure", "make_figures", "metric_unit", "parameter_unit", "parameters_and_metrics",
           "summary_table", "write_report"]

Figure = tuple[str, str, str | None]  # metric, x, by


def _key(v: Any) -> str:
    return v if isinstance(v, str) else json.dumps(v)


def _number(v: Any) -> float | None:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return None
    return float(v) if math.isfinite(v) else None


def parameters_and_metrics(rows: Sequence[dict[str, Any]], sweep: dict[str, Any] | None
                           ) -> tuple[list[str], list[str]]:
    """The parameter columns (the grid's and the zipped lists') and the metric columns of
    ``rows``, from the sweep's file (``sweep``; without it every column is taken for a
    metric). Random parameters are neither: they vary with the seed and are pooled with it."""
    skip = set(FIXED) | set(TAIL) | {"index", "worker"}
    cols = list(dict.fromkeys(c for r in rows for c in r if c not in skip))
    if sweep is not None:
        params = [p for p in [*(sweep.get("zip") or {}), *(sweep.get("grid") or {})]
                  if p in cols]
        if len(_varied(rows, "file")) > 1:  # several scenarios: which one is a parameter
            params.insert(0, "file")
        drawn = set(sweep.get("random") or {})  # drawn per seed: pooled with the seeds
        return params, [c for c in cols if c not in params and c not in drawn]
    return [], cols


def _varied(rows: Sequence[dict[str, Any]], col: str) -> list[Any]:
    return list({_key(r.get(col)): r.get(col) for r in rows}.values())


def default_figures(rows: Sequence[dict[str, Any]], params: Sequence[str],
                    metrics: Sequence[str]) -> list[Figure]:
    """One figure per metric: against the first parameter with several numeric values (else
    the first with several values of any kind, a vector's or a name's, each value a place on
    the x axis), a line per value of the first other parameter that varies."""
    many = [p for p in params if len(_varied(rows, p)) > 1]
    numeric = [p for p in many if all(_number(v) is not None for v in _varied(rows, p))]
    vectors = [p for p in many if all(isinstance(v, list) for v in _varied(rows, p))]
    if not (numeric or vectors):
        return []
    x = (numeric or vectors)[0]
    by = next((p for p in many if p != x), None)
    return [(m, x, by) for m in metrics]


def _places(rows: Sequence[dict[str, Any]], x: str) -> dict[str, float] | None:
    """The x place of each value of a parameter that is not a number (a vector, a name): its
    rank, vectors in order of their components; None for a numeric parameter."""
    values = _varied(rows, x)
    if all(_number(v) is not None for v in values if v is not None):
        return None
    def order(v: Any) -> Any:
        return (0, [float(c) if _number(c) is not None else 0.0 for c in v]) if isinstance(
            v, list) and all(_number(c) is not None for c in v) else (1, _key(v))
    try:
        ranked = sorted(values, key=order)
    except TypeError:  # vectors of different lengths or kinds: as they come
        ranked = values
    return {_key(v): float(i) for i, v in enumerate(ranked)}


def _groups(rows: Sequence[dict[str, Any]], x: str, by: str | None, metric: str
            ) -> dict[str, dict[float, list[float]]]:
    out: dict[str, dict[float, list[float]]] = {}
    places = _places(rows, x)
    for r in rows:
        xv = _number(r.get(x)) if places is None else places.get(_key(r.get(x)))
        y = _number(r.get(metric))
        if xv is None or y is None or r.get("status") != "ok":
            continue
        line = _key(r.get(by)) if by is not None else metric
        if by == "file":  # a scenario by its file's name
            line = Path(line).stem
        out.setdefault(line, {}).setdefault(xv, []).append(y)
    return out


def _where(rows: Sequence[dict[str, Any]], params: Sequence[str], where: Sequence[str],
           out: Path) -> list[dict[str, Any]]:
    """The rows that meet every ``PARAM=VALUE`` of ``where`` (a value as YAML reads it, a
    scenario by its file's name or path)."""
    import yaml

    kept = list(rows)
    for cond in where:
        name, sep, text = cond.partition("=")
        if not sep or name not in params:
            raise ValueError(f"--where {cond!r}: PARAM=VALUE with PARAM one of "
                             f"{', '.join(params)} ({out})")
        want = yaml.safe_load(text)
        kept = [r for r in kept if r.get(name) == want or _key(r.get(name)) == _key(want)
                or (name == "file" and Path(str(r.get(name))).stem == str(want))]
        if not kept:
            values = ", ".join(_key(v) for v in _varied(rows, name))
            raise ValueError(f"--where {cond!r}: no run has it; {name} takes {values}")
    return kept


_METRIC_UNITS = (  # the words of summary.json's metric names, and their SI units
    ("share", "-"), ("agree", "-"), ("tau", "N m"), ("energy", "J"), ("torque", "N m"),
    ("force", "N"), ("heading", "rad"), ("turn", "rad"), ("time", "s"), ("_s", "s"),
    ("error", "m"), ("distance", "m"), ("penetration", "m"), ("delivered", "-"),
    ("lost", "-"), ("sent", "-"), ("ticks", "-"))


def metric_unit(metric: str) -> str | None:
    """The SI unit of a sweep's metric (a path into ``summary.json``, maybe reduced over the
    robots), from its name (``internal_force_rms``: N; ``payload.heading_error_max``: rad;
    ``robots.rear.load_share_mean``: - ); None when the name does not tell."""
    name = metric.lower()
    for word, unit in _METRIC_UNITS:
        if word in name:
            return unit
    return None


# a unit in a description's brackets: (m), (N s/m), (1/s), (kg m^2), (a grasp error; m, ...)
_UNIT = re.compile(r"^(?:kg|rad|Hz|bit|[mNsJW1]|[/^ 0-9])+$")
_BRACKETS = re.compile(r"\(([^()]*)\)")


def parameter_unit(param: str, sweep: dict[str, Any] | None = None) -> str | None:
    """The unit of a sweep parameter: that of the scenario key it sets (its ``path`` in the
    sweep file, or its name), from the scenario schema's description of that key (``Delay of
    every message (s).``: s); None when the schema does not say."""
    from fleet.scenario import json_schema

    entry: Any = None
    for block in ("grid", "zip"):
        entry = ((sweep or {}).get(block) or {}).get(param, entry)
    path = entry.get("path", param) if isinstance(entry, dict) else param
    schema = json_schema()
    defs = schema.get("$defs", {})

    def resolve(node: Any) -> list[Any]:
        if not isinstance(node, dict):
            return []
        if "$ref" in node:
            return resolve(defs.get(node["$ref"].rsplit("/", 1)[-1]))
        alts = [a for k in ("anyOf", "oneOf", "allOf") for a in node.get(k, [])]
        return [n for a in alts for n in resolve(a)] if alts else [node]

    nodes = resolve(schema)
    described: str | None = None
    for part in str(path).split("."):
        nxt: list[Any] = []
        for n in nodes:
            if part in n.get("properties", {}):
                nxt += resolve(n["properties"][part])
                described = n["properties"][part].get("description", described)
            elif "items" in n:
                nxt += resolve(n["items"])
            elif "prefixItems" in n and part.isdigit() and int(part) < len(n["prefixItems"]):
                nxt += resolve(n["prefixItems"][int(part)])
        nodes = nxt
        if not nodes:
            return None
    for n in nodes:
        described = n.get("description", described)
    for group in _BRACKETS.findall(described or ""):
        for piece in re.split(r"[;,]", group):
            piece = piece.strip()
            if piece and _UNIT.match(piece) and not piece.isdigit() or piece == "1":
                return "-" if piece == "1" else piece
    return "-" if "probability" in (described or "").lower() else None


def _label(name: str, unit: str | None) -> str:
    return name if unit is None else f"{name} ({unit})"


def make_figures(rows: Sequence[dict[str, Any]], figures: Sequence[Figure], out: Path,
                 suffix: str = "", sweep: dict[str, Any] | None = None) -> list[Path]:
    """Draw ``figures`` of ``rows`` into ``out`` (PNG, one per figure, its name ending in
    ``suffix``); their paths. The axes carry the units of the metric and of the parameter
    (:func:`metric_unit`, :func:`parameter_unit` with the sweep file ``sweep``); a parameter
    that is not a number (a vector) has its values as the x ticks."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for metric, x, by in figures:
        groups = _groups(rows, x, by, metric)
        if not groups:
            continue
        fig, ax = plt.subplots(figsize=(6.4, 4.2))
        for line, pts in groups.items():
            xs = sorted(pts)
            ys = [np.asarray(pts[v]) for v in xs]
            mean = np.array([y.mean() for y in ys])
            sd = np.array([y.std() for y in ys])
            lo, hi = np.array([y.min() for y in ys]), np.array([y.max() for y in ys])
            n = max(len(y) for y in ys)
            (h,) = ax.plot(xs, mean, marker="o", label=f"{line}" if by else None)
            ax.fill_between(xs, lo, hi, color=h.get_color(), alpha=0.15, linewidth=0)
            ax.errorbar(xs, mean, yerr=sd, fmt="none", ecolor=h.get_color(), capsize=3)
        ys_all = [y for pts in groups.values() for v in pts.values() for y in v]
        if min(ys_all) > 0 and max(ys_all) > 100 * min(ys_all):
            ax.set_yscale("log")  # values over more than two decades
        places = _places(rows, x)
        if places is not None:
            ax.set_xticks(list(places.values()), list(places), fontsize=8)
            ax.set_xlabel(_label(x, parameter_unit(x, sweep)))
        else:
            ax.set_xlabel(_label(x, parameter_unit(x, sweep)))
        ax.set_ylabel(_label(metric, metric_unit(metric)))
        ax.set_title(f"{metric} against {x}" + (f", by {by}" if by else "")
                     + (f" ({suffix[1:].replace('-', ', ')})" if suffix else "")
                     + f"\nmean over {n} seed(s); band: min to max, bars: 1 std", fontsize=9)
        if by:
            ax.legend(title=by, fontsize=8)
        ax.grid(alpha=0.3)
        fig.tight_layout()
        name = "".join(c if c.isalnum() or c in "-_." else "_"
                       for c in f"{metric}-vs-{x}{suffix}")
        path = out / f"{name}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths


def summary_table(rows: Sequence[dict[str, Any]], params: Sequence[str],
                  metrics: Sequence[str]) -> tuple[list[str], list[list[Any]]]:
    """The summary table's header and rows (see the module docstring)."""
    groups: dict[tuple[str, ...], list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault(tuple(_key(r.get(p)) for p in params), []).append(r)
    head = [*params, "runs", "not ok"]
    for m in metrics:
        head += [f"{m} mean", f"{m} std"]
    body = []
    for key, rs in groups.items():
        line: list[Any] = [*key, len(rs), sum(r.get("status") != "ok" for r in rs)]
        for m in metrics:
            vals = [v for r in rs if r.get("status") == "ok"
                    and (v := _number(r.get(m))) is not None]
            line += [float(np.mean(vals)) if vals else None,
                     float(np.std(vals)) if vals else None]
        body.append(line)
    return head, body


def format_markdown(head: Sequence[str], body: Sequence[Sequence[Any]]) -> str:
    def fmt(v: Any) -> str:
        if v is None:
            return ""
        if isinstance(v, float):
            return f"{v:.4g}"
        return str(v)

    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(fmt(v) for v in row) + " |" for row in body]
    return "\n".join(lines)


def write_report(out: str | Path, metric: str | None = None, x: str | None = None,
                 by: str | None = None, where: Sequence[str] = ()
                 ) -> tuple[list[Path], Path, str]:
    """The figures (``DIR/report/*.png``) and the summary table (``DIR/report/summary.md``,
    ``summary.csv``) of the sweep in ``out``; returns the figures, the table's path and its
    Markdown. ``metric``, ``x``, ``by``: one figure of these instead of the defaults (a sweep
    of several scenarios has the parameter ``file``: one line per scenario with ``by file``);
    ``where``: ``PARAM=VALUE`` conditions, only the runs that meet them drawn (the table has
    every run)."""
    import csv

    import yaml

    out = Path(out)
    rows = read_rows(out)
    if not rows:
        raise FileNotFoundError(f"{out}: no results of a sweep here ({out}/results.jsonl)")
    spec_path = out / "sweep.yaml"
    sweep = (yaml.safe_load(read_regular(spec_path, what="sweep file").decode("utf-8"))
             if spec_path.exists() else None)
    params, metrics = parameters_and_metrics(rows, sweep)
    for name, what in ((x, "parameter"), (by, "parameter"), (metric, "metric")):
        known = params if what == "parameter" else metrics
        if name is not None and name not in known:
            raise ValueError(f"no {what} {name!r} in {out}; {what}s: {', '.join(known)}")
    drawn = _where(rows, params, where, out)
    if metric or x:
        default = default_figures(rows, params, metrics)
        x = x or (default[0][1] if default else None)
        if by is None and default and default[0][2] != x:
            by = default[0][2]
        if x is None:
            raise ValueError("no numeric parameter to plot against; give --x")
        figures: list[Figure] = [(m, x, by) for m in ([metric] if metric else metrics)]
    else:
        figures = default_figures(rows, params, metrics)
    report = out / "report"
    # the figures of a part of the runs are named for it
    paths = make_figures(drawn, figures, report, suffix="".join(f"-{w}" for w in where),
                         sweep=sweep)
    head, body = summary_table(rows, params, metrics)
    text = format_markdown(head, body)
    report.mkdir(parents=True, exist_ok=True)
    (report / "summary.md").write_text(text + "\n")
    with (report / "summary.csv").open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(head)
        w.writerows([["" if v is None else v for v in row] for row in body])
    return paths, report / "summary.md", text
