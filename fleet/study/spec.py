"""Sweep files: what a study runs, resolved into one validated scenario per run.

A sweep file (YAML) names one or more base scenarios and the values to vary::

    name: grasp-study
    scenarios: [../scenarios/transport/strategies/equal_share.yaml]   # relative to this file
    set: [duration=6, metrics.settle_time=3]        # for every run
    grid:                                            # every combination
      robots.*.strategy.kind: [equal_share, motion]
      grasp_error: {path: robots.rear.anchor_belief.0, relative: true, values: [0, 0.01, 0.02]}
    zip: {}                                          # lists of one length, varied together
    random:                                          # drawn anew for every seed
      payload.mass: {normal: {mean: 8.0, std: 0.4}}
    seeds: 2                                         # or a list: [0, 4, 7]
    metrics: [internal_force_rms, max(robots.*.force_error_rms)]

A parameter is a key path of the scenario (``*`` and robot names as in ``fleet run --set``,
:func:`fleet.scenario.loader.parse_override`), or a name with ``path`` (one path or a list,
all set to the same value) and ``values``; ``relative: true`` adds each value to the
scenario's own value there (numbers, or vectors item by item). A point is one item of the
zipped lists with one combination of the grid (the last grid parameter varying fastest), for
each base scenario in turn; each point runs once per seed, the seed set as the
scenario's ``seed`` (which drives its sensor noise and channel) and drawing the ``random``
parameters from a generator of ``(sweep seed, seed)``: every point sees the same draws for a
seed (common random numbers, so points differ only by what the grid varies).

Distributions: ``normal: {mean, std}``, ``uniform: {low, high}``, ``lognormal: {mean, sigma}``
(of the logarithm), ``choice: [a, b, ...]``; ``mean``/``low``/``high`` may be vectors.

:func:`load_sweep` validates the sweep file and every resolved scenario before anything runs;
an error names the sweep file, the point (its parameters) and the key.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
import yaml
from annotated_types import Ge
from pydantic import BaseModel, ConfigDict, Field, Strict, ValidationError, field_validator

from fleet.scenario import ScenarioError, plugins
from fleet.scenario.loader import apply_override, from_dict, parse_override
from fleet.scenario.loader import load as load_scenario
from fleet.scenario.plugins import MAX_SOURCE_BYTES, fingerprint
from fleet.scenario.yaml_io import MAX_BYTES
from robot.files import UnreadableFileError, read_regular

__all__ = ["Param", "Run", "Sweep", "SweepError", "SweepSpec", "load_sweep", "resolve",
           "scenario_digest", "sweep_json_schema"]


class SweepError(ValueError):
    """An invalid sweep file or a resolved scenario that does not validate; the message names
    the sweep file, the point and the key."""


def sweep_json_schema() -> dict[str, Any]:
    """JSON Schema (draft 2020-12) of a sweep file (``fleet schema --sweep``), for editors to
    complete and check it: its keys and their types. The scenarios' own keys (what ``set``,
    ``grid`` and ``zip`` name) are checked only by :func:`load_sweep`, against each scenario."""
    schema = SweepSpec.model_json_schema(ref_template="#/$defs/{model}")
    schema["title"] = "fleet sweep file"
    return {"$schema": "https://json-schema.org/draft/2020-12/schema", **schema}


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Normal(_Strict):
    mean: float | list[float]
    std: float | list[float]


class Uniform(_Strict):
    low: float | list[float]
    high: float | list[float]


class LogNormal(_Strict):
    mean: float
    sigma: float


class RandomSpec(_Strict):
    """One random parameter: exactly one distribution, and where it goes."""

    path: str | list[str] | None = None
    relative: bool = False
    normal: Normal | None = None
    uniform: Uniform | None = None
    lognormal: LogNormal | None = None
    choice: list[Any] | None = None


class ParamSpec(_Strict):
    path: str | list[str] | None = None
    relative: bool = False
    values: list[Any] = Field(min_length=1)


class SweepSpec(_Strict):
    """The sweep file's keys (see the module docstring)."""

    name: Annotated[str, Strict()] = Field(
        pattern=r"^[A-Za-z0-9_.-]+$",
        description="The sweep's name (its default folder: runs/sweep-<name>).")
    description: str = Field("", description="What the study asks, in words.")
    scenarios: list[str] = Field(
        min_length=1, description="Base scenario files, relative to this file.")
    set: list[str] = Field(default_factory=list,
                           description="KEY.PATH=VALUE overrides applied to every run.")
    grid: dict[str, list[Any] | ParamSpec] = Field(
        default_factory=dict, description="Parameters varied in every combination: a key "
        "path and its values, or a name with path and values.")
    zip: dict[str, list[Any] | ParamSpec] = Field(
        default_factory=dict, description="Parameters varied together (lists of one length).")
    random: dict[str, RandomSpec] = Field(
        default_factory=dict, description="Parameters drawn anew for every seed.")
    seeds: Annotated[int, Strict(), Ge(1)] | list[Annotated[int, Ge(0)]] = Field(
        1, description="How many seeds (0, 1, ...), or the list of seeds.")
    seed: Annotated[int, Strict(), Ge(0)] = Field(0, description="Seed of the random draws.")
    metrics: list[str] | None = Field(
        None, description="The metric columns (summary.json key paths, max(...), min(...), "
        "mean(...), sum(...) over robots.*); default: the standard ones.")
    mode: Literal["inprocess", "lockstep"] = Field(
        "inprocess", description="The time mode of every run.")

    @field_validator("random")
    @classmethod
    def _one_distribution(cls, v: dict[str, RandomSpec]) -> dict[str, RandomSpec]:
        for name, r in v.items():
            given = [d for d in ("normal", "uniform", "lognormal", "choice")
                     if getattr(r, d) is not None]
            if len(given) != 1:
                raise ValueError(f"random.{name}: give exactly one of normal, uniform, "
                                 f"lognormal, choice (got {', '.join(given) or 'none'})")
        return v


@dataclass(frozen=True)
class Param:
    """A varied value: its column ``name``, the key paths it sets, ``relative`` to their value
    in the scenario."""

    name: str
    paths: tuple[str, ...]
    relative: bool = False


@dataclass(frozen=True)
class Run:
    """One run of a sweep: ``point`` (index), ``seed``, the base ``file`` and the parameters'
    values ``params`` (by column name), the resolved ``scenario`` as data and its ``digest``."""

    point: int
    seed: int
    file: str
    params: dict[str, Any]
    scenario: dict[str, Any] = field(repr=False)
    digest: str

    @property
    def key(self) -> str:
        """The run's folder name under the sweep's ``runs/``."""
        return f"p{self.point:04d}-s{self.seed}-{self.digest[:10]}"


@dataclass(frozen=True)
class Sweep:
    """A validated sweep: its file, spec, parameters (in column order) and runs;
    ``plugin_sources``: the source of every plugin file its runs load, by absolute path, as
    read when the sweep was resolved (what is shipped to workers on other machines)."""

    path: Path
    spec: SweepSpec
    params: tuple[Param, ...]
    runs: tuple[Run, ...]
    robots: tuple[str, ...]  # every robot name of the resolved scenarios, first seen first
    transport: bool
    plugin_sources: dict[str, bytes] = field(default_factory=dict, repr=False)

    @property
    def name(self) -> str:
        return self.spec.name


def scenario_digest(data: Mapping[str, Any], plugins: str = "") -> str:
    """The digest (hex sha256) of a resolved scenario's data and, if any, of the plugins it
    loads (their :func:`fleet.scenario.plugins.fingerprint`: a run with another version of a
    plugin is another run): the key a run is stored by."""
    if plugins:
        data = {**data, "plugins loaded": plugins}
    text = json.dumps(data, sort_keys=True, separators=(",", ":"), allow_nan=True)
    return hashlib.sha256(text.encode()).hexdigest()


def _param(name: str, p: list[Any] | ParamSpec | RandomSpec) -> Param:
    if isinstance(p, list):
        return Param(name, (name,))
    paths = p.path if p.path is not None else name
    return Param(name, tuple([paths] if isinstance(paths, str) else paths), p.relative)


def _values(p: list[Any] | ParamSpec) -> list[Any]:
    return p if isinstance(p, list) else p.values


def draw(r: RandomSpec, rng: np.random.Generator) -> Any:
    """One draw of random parameter ``r`` (numbers as Python floats, vectors as lists)."""
    def out(x: Any) -> Any:
        a = np.asarray(x, dtype=float)
        return float(a) if a.ndim == 0 else [float(v) for v in a]

    if r.normal is not None:
        return out(rng.normal(r.normal.mean, r.normal.std))
    if r.uniform is not None:
        return out(rng.uniform(r.uniform.low, r.uniform.high))
    if r.lognormal is not None:
        return out(rng.lognormal(r.lognormal.mean, r.lognormal.sigma))
    assert r.choice is not None
    return copy.deepcopy(r.choice[int(rng.integers(len(r.choice)))])


def _points(spec: SweepSpec) -> list[dict[str, Any]]:
    """Every point's values by parameter name: the zipped lists (outer) by the grid (inner)."""
    zipped = [{}]  # type: list[dict[str, Any]]
    if spec.zip:
        lengths = {name: len(_values(p)) for name, p in spec.zip.items()}
        if len(set(lengths.values())) != 1:
            raise SweepError("zip: the lists must have one length, got "
                             + ", ".join(f"{k}: {n}" for k, n in lengths.items()))
        zipped = [dict(zip(spec.zip, vals))
                  for vals in zip(*(_values(p) for p in spec.zip.values()))]
    grid = [dict(zip(spec.grid, vals))
            for vals in itertools.product(*(_values(p) for p in spec.grid.values()))]
    return [{**z, **g} for z in zipped for g in grid]


def _get(data: Any, path: tuple[str | int, ...]) -> Any:
    for part in path:
        data = data[part]
    return data


def _add(base: Any, value: Any, where: str) -> Any:
    if isinstance(base, (int, float)) and isinstance(value, (int, float)):
        return base + value
    if isinstance(base, list) and isinstance(value, list) and len(base) == len(value):
        return [_add(b, v, where) for b, v in zip(base, value)]
    raise SweepError(f"{where}: relative needs numbers or vectors of one length, the scenario "
                     f"has {base!r} and the value is {value!r}")


def _overrides(data: dict[str, Any], param: Param, value: Any) -> list[str]:
    """``KEY.PATH=VALUE`` strings, one per indexed path, that set ``param`` to ``value`` in
    ``data`` (applied there too, so that a later relative parameter sees it)."""
    out = []
    for text in param.paths:
        path, _ = parse_override(f"{text}=null")
        concrete = apply_override(copy.deepcopy(data), path, None)
        for p in concrete:
            v = _add(_get(data, p), value, f"{param.name} ({text})") if param.relative \
                else value
            apply_override(data, p, copy.deepcopy(v))
            out.append(f"{'.'.join(map(str, p))}={json.dumps(v)}")
    return out


def resolve(spec: SweepSpec, path: Path) -> Sweep:
    """Every run of ``spec`` (read from ``path``), each scenario validated; SweepError else."""
    where = str(path)
    params = tuple([_param(n, p) for n, p in spec.zip.items()]
                   + [_param(n, p) for n, p in spec.grid.items()]
                   + [_param(n, r) for n, r in spec.random.items()])
    names = [p.name for p in params]
    if len(set(names)) != len(names):
        raise SweepError(f"{where}: a parameter is given twice: {names}")
    seeds = list(range(spec.seeds)) if isinstance(spec.seeds, int) else list(spec.seeds)
    runs: list[Run] = []
    sources: dict[str, bytes] = {}
    robots: dict[str, None] = {}
    transport = False
    points = _points(spec)
    by_name = {p.name: p for p in params}
    for file in spec.scenarios:
        file_path = (path.parent / file).resolve() if not Path(file).is_absolute() else Path(file)
        try:
            base = load_scenario(file_path, spec.set)
        except ScenarioError as e:
            raise SweepError(f"{where}: scenario {file} (with set): {e}") from None
        base_data = base.to_dict()
        for seed in seeds:
            rng = np.random.default_rng([spec.seed, seed])
            drawn = {name: draw(r, rng) for name, r in spec.random.items()}
            for i, values in enumerate(points):
                point = {**values, **drawn}
                data = copy.deepcopy(base_data)
                overrides = [f"seed={seed}", f"time.mode={spec.mode}"]
                label = ", ".join(f"{k}={json.dumps(v)}" for k, v in point.items())
                source = f"{where}: point {i} ({label}; seed {seed}) of {file}"
                try:
                    for name, value in point.items():
                        overrides += _overrides(data, by_name[name], value)
                    sc = from_dict(base_data, source=source, overrides=overrides)
                except ScenarioError as e:  # a ValueError too: first
                    raise SweepError(str(e)) from None
                except ValueError as e:  # an override path that is not in the scenario
                    raise SweepError(f"{source}: {e}") from None
                resolved = sc.to_dict()
                robots.update(dict.fromkeys(r.name for r in sc.robots))
                transport = transport or sc.payload is not None
                runs.append(Run(i, seed, file, dict(point), resolved,
                                scenario_digest(resolved, fingerprint(sc.plugins))))
                for entry in sc.plugins:
                    if plugins.is_file_spec(entry) and entry not in sources:
                        sources[entry] = read_regular(entry, MAX_SOURCE_BYTES, what="plugin")
    # point numbers across files: file by file, the points of one file together
    n = len(points)
    runs = [Run(spec.scenarios.index(r.file) * n + r.point, r.seed, r.file, r.params,
                r.scenario, r.digest) for r in runs]
    runs.sort(key=lambda r: (r.point, seeds.index(r.seed)))
    seen: dict[str, Run] = {}
    for r in runs:
        if r.digest in seen:
            other = seen[r.digest]
            raise SweepError(f"{where}: points {other.point} (seed {other.seed}) and {r.point} "
                             f"(seed {r.seed}) resolve to the same scenario")
        seen[r.digest] = r
    return Sweep(path, spec, params, tuple(runs), tuple(robots), transport, sources)


def load_sweep(path: str | Path, overrides: Sequence[str] = ()) -> Sweep:
    """Read, validate and resolve the sweep file at ``path``; ``overrides`` are more ``set``
    entries for every run. SweepError (naming the file, point and key) for any problem."""
    path = Path(path)
    try:
        data = yaml.safe_load(read_regular(path, MAX_BYTES, "sweep file").decode("utf-8"))
    except UnreadableFileError as e:
        raise SweepError(f"{path}: sweep file not found" if e.missing else str(e)) from None
    except UnicodeDecodeError as e:
        raise SweepError(f"{path}: not UTF-8 text ({e})") from None
    except yaml.YAMLError as e:
        raise SweepError(f"{path}: YAML error: {e}") from None
    if not isinstance(data, dict):
        raise SweepError(f"{path}: a sweep file is a mapping of keys (name, scenarios, grid, "
                         "...)")
    if overrides:
        data["set"] = list(data.get("set") or []) + list(overrides)
    try:
        spec = SweepSpec.model_validate(data)
    except ValidationError as e:
        lines = [f"{path}: {'.'.join(map(str, err['loc'])) or 'the top level'}: {err['msg']}"
                 for err in e.errors()]
        raise SweepError("\n".join(lines)) from None
    return resolve(spec, path)
