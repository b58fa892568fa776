"""Reading scenario files: YAML with limits and line numbers, ``--set`` overrides, and the
validation errors that name the file, the line, the key path and a fix.

YAML is read with a subclass of ``yaml.SafeLoader`` (so no arbitrary objects) that also rejects
duplicate keys and reads YAML 1.2 floats such as ``1e-3`` and ``1.0e3`` as numbers (plain
PyYAML reads them as strings, which the strict models would then refuse).
"""

from __future__ import annotations

import copy
import difflib
import math
import os
import re
import types
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Annotated, Any, Union, get_args, get_origin

from pydantic import BaseModel, ValidationError

from fleet.scenario import compose, plugins, tls
from fleet.scenario.base import Issue, PathError, ScenarioError, format_path
from fleet.scenario.limits import MAX_MAGNITUDE, find_huge
from fleet.scenario.models import KindUnion
from fleet.scenario.schema import (
    PlantParams,
    RobotSpec,
    Scenario,
    kind_params_model,
    params_models,
    params_tag,
)
from fleet.scenario.yaml_io import MAX_BYTES, MAX_DEPTH, safe_yaml
from fleet.scenario.yaml_io import Lines as _Lines
from fleet.scenario.yaml_io import parse_yaml as _parse_yaml
from robot.files import UnreadableFileError, read_regular

__all__ = ["load", "loads", "from_dict", "json_schema", "load_plugins", "parse_override",
           "apply_override"]


# ---------------------------------------------------------------------------------- public API
def load(path: str | Path, overrides: Sequence[str] = ()) -> Scenario:
    """Read and validate the scenario file at ``path``.

    ``overrides`` are ``KEY.PATH=VALUE`` strings applied to the file's data before validation:
    the value is read as YAML (``20``, ``[1, 2]``, ``{kind: hold, point: [0, 1]}``), list
    indices are numbers (``robots.0.controller.gains.kv=20``; ``robots[0]....`` also works).
    Raises :class:`ScenarioError` for any problem.
    """
    return loads(_read(path), source=str(path), overrides=overrides)


def _read(path: str | Path) -> str:
    source = str(path)
    try:
        return read_regular(path, MAX_BYTES, "scenario file").decode("utf-8")
    except UnreadableFileError as e:
        if e.missing:
            raise ScenarioError(source, [Issue("", "scenario file not found")]) from None
        raise ScenarioError(source, [Issue("", str(e))]) from None
    except UnicodeDecodeError as e:
        raise ScenarioError(source, [Issue("", f"cannot read the scenario file: {e}")]) from None


def loads(text: str, source: str = "<string>", overrides: Sequence[str] = ()) -> Scenario:
    """Validate the scenario in the YAML ``text``; ``source`` names it in error messages (and
    is where ``extends`` looks for base files, when it is a file)."""
    data, lines = _parse_yaml(text, source)
    return _validate(data, source, overrides, lines)


def from_dict(
    data: Mapping[str, Any], source: str = "<dict>", overrides: Sequence[str] = ()
) -> Scenario:
    """Validate a scenario given as plain data (e.g. :meth:`Scenario.to_dict` output)."""
    return _validate(copy.deepcopy(dict(data)), source, overrides, {})


def load_plugins(path: str | Path, overrides: Sequence[str] = ()) -> list[plugins.Plugin]:
    """Load the plugins of the scenario file at ``path`` (its ``plugins``, those of the files
    it extends, and the entry points) without validating the rest of it, e.g. for the JSON
    Schema with its plugin kinds. Raises :class:`ScenarioError`."""
    source = str(path)
    text = _read(path)
    data, lines = _parse_yaml(text, source)
    data, _, _ = _prepare(data, source, overrides, lines)
    return plugins.load(data.get(plugins.KEY, []))


def json_schema() -> dict[str, Any]:
    """JSON Schema (draft 2020-12) of a scenario file, with a description (and unit) on every
    field, for editors to complete and check YAML: the scenario's keys, and what a file may
    add (``extends``, ``set``, formation items of ``robots``). Checks that JSON Schema cannot
    express (reach, finiteness, period multiples, unique names) are only done by
    :func:`load`. The kinds are those registered now: the built-in ones, the installed
    packages' entry points and the plugins loaded so far (:func:`load_plugins`)."""
    from pydantic.json_schema import models_json_schema

    try:
        plugins.entry_point_plugins()
    except plugins.PluginError as e:
        raise ScenarioError("the fleet.plugins entry points", [Issue("", str(e))]) from None

    group, _ = compose.file_schema_models()
    kinds = params_models()
    refs, defs = models_json_schema([(Scenario, "validation"), (group, "validation"),
                                     *((m, "validation") for m in kinds)],
                                    ref_template="#/$defs/{model}")
    schema = dict(defs["$defs"].pop(Scenario.__name__))
    schema["$defs"] = defs["$defs"]
    # a robot's params: those of one of the kinds (which one, its kind says: load checks)
    params = schema["$defs"][RobotSpec.__name__]["properties"]["params"]
    params.pop("$ref", None)
    params.pop("allOf", None)
    params["anyOf"] = [refs[(m, "validation")] for m in kinds]
    robots = schema["properties"]["robots"]
    robots["items"] = {"anyOf": [robots["items"], refs[(group, "validation")]]}
    robots["description"] += " An item with a formation block is a group of robots."
    schema["properties"][compose.EXTENDS] = {
        "description": "Base scenario file(s), relative to this file, that this one changes "
        "(merged in order; robots merge by name).",
        "anyOf": [{"type": "string"}, {"type": "array", "items": {"type": "string"}}]}
    schema["properties"][compose.SET] = {
        "description": "Changes after extends, by the key paths of --set (robots by index or "
        "name, * for every item): {KEY.PATH: value}.", "type": "object"}
    # a file that extends another may leave out what its base gives
    schema["if"] = {"not": {"required": [compose.EXTENDS]}}
    schema["then"] = {"required": schema.pop("required")}
    return {"$schema": "https://json-schema.org/draft/2020-12/schema", **schema}


# -------------------------------------------------------------------------------- overrides
_SEGMENT = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_-]*|\*")

Segment = str | int
"""A key path segment: a key, a list index, ``"*"`` (every item of a list) or, in a list of
named items (robots, walls, obstacles), an item's name."""


def parse_override(text: str) -> tuple[tuple[Segment, ...], Any]:
    """``"robots.0.controller.gains.kv=20"`` -> ``(("robots", 0, ...), 20)``.

    In a list, a number is an index, ``*`` every item (``robots.*.strategy.kind=squeeze``) and
    any other segment the item of that ``name`` (``robots.rear.anchor_belief=[-0.7, 0]``).
    Setting the ``kind`` of a tagged block to another kind replaces the block (its old kind's
    keys go, as ``extends`` replaces a block whose kind changes)."""
    key, eq, raw = text.partition("=")
    if not eq:
        raise ValueError("expected KEY.PATH=VALUE")
    path = _parse_path(key)
    try:
        value = safe_yaml(raw)
    except ValueError as e:
        raise ValueError(f"the value {_short(raw)!r}: {e}") from None
    return path, value


def _parse_path(key: str) -> tuple[Segment, ...]:
    dotted = re.sub(r"\[([0-9]+|\*)\]", r".\1", key.strip())
    segments = dotted.split(".")
    if len(segments) > MAX_DEPTH:  # deeper than any scenario: not a key path of one
        raise ValueError(f"the key path has {len(segments)} parts, more than a scenario's "
                         f"{MAX_DEPTH} levels")
    if not all(_SEGMENT.fullmatch(s) for s in segments):
        raise ValueError(
            f"bad key path {key.strip()!r}: expected keys, list indices, * or item names "
            "separated by dots, e.g. robots.0.controller.gains.kv or robots.*.strategy.kind"
        )
    return tuple(int(s) if s.isdigit() else s for s in segments)


def _short(text: str, n: int = 60) -> str:
    return text if len(text) <= n else text[:n] + "..."


def _set_entry(data: Any, key: str, value: Any) -> list[tuple[Segment, ...]]:
    """One entry ``KEY.PATH: value`` of a file's ``set`` block."""
    return apply_override(data, _parse_path(key), copy.deepcopy(value))


def apply_override(data: Any, path: tuple[Segment, ...], value: Any) -> list[tuple[Segment, ...]]:
    """Set ``value`` at ``path`` in ``data`` (in place); returns the indexed paths it set
    (several with ``*``). ``ValueError`` names what is not there."""
    done: list[tuple[Segment, ...]] = []
    _apply(data, _member_path(data, path), value, (), done)
    return done


def _member_path(data: Any, path: tuple[Segment, ...]) -> tuple[Segment, ...]:
    """``path`` with a robot a formation makes (``robots.NAME...``, no plain robot of that
    name) turned into the path of that member's own keys (``robots.I.members.K...``; the
    formation's ``members`` filled to one mapping per member)."""
    if len(path) < 3 or path[0] != "robots" or not isinstance(path[1], str) or path[1] == "*":
        return path
    robots = data.get("robots") if isinstance(data, dict) else None
    if not isinstance(robots, list) or any(
            isinstance(r, dict) and r.get("name") == path[1] for r in robots):
        return path
    found = compose.formation_member(data, path[1])
    if found is None:
        return path
    i, k, n = found
    members = robots[i].get("members")
    if not isinstance(members, list) or not members:
        members = robots[i]["members"] = [{} for _ in range(n)]
    if k >= len(members):  # the expansion says that the count is wrong
        return path
    if members[k] is None:
        members[k] = {}
    return ("robots", i, "members", k, *path[2:])


def _apply(node: Any, path: tuple[Segment, ...], value: Any, here: tuple[Segment, ...],
           done: list[tuple[Segment, ...]]) -> None:
    part, rest = path[0], path[1:]
    where = format_path(here) or "the top level"
    if isinstance(node, list):
        if part == "*":
            indices: list[int] = list(range(len(node)))
        elif isinstance(part, int):
            if part >= len(node):
                raise ValueError(f"{where} has {len(node)} item(s), so it has no item [{part}]")
            indices = [part]
        else:
            names = [item.get("name") for item in node if isinstance(item, dict)]
            if part not in names:
                known = ", ".join(str(n) for n in names if n is not None)
                raise ValueError(f"{where} has no item named {part!r}"
                                 + (f" (names: {known})" if known else " (its items have no "
                                    "names: use an index)")
                                 + _did_you_mean(str(part), [str(n) for n in names if n]))
            indices = [names.index(part)]
        for i in indices:
            if rest:
                _apply(node[i], rest, copy.deepcopy(value), here + (i,), done)
            else:
                node[i] = copy.deepcopy(value)
                done.append(here + (i,))
        return
    if isinstance(part, int) or part == "*":
        what = f"item [{part}]" if isinstance(part, int) else "items (*)"
        raise ValueError(f"{where} is not a list, so it has no {what}")
    if not isinstance(node, dict):
        raise ValueError(f"{where} is not a mapping, so it has no key {part!r}")
    if not rest:
        # another kind: its block anew, as extends replaces it (not a robot's kind: the robot
        # keeps its name, slot and strategy, as extends merges robots by name)
        if part == "kind" and node.get("kind", value) != value and not (
                len(here) == 2 and here[0] == "robots"):
            node.clear()
        node[part] = value
        done.append(here + (part,))
        return
    if part not in node:
        if isinstance(rest[0], int) or rest[0] == "*":
            raise ValueError(f"{format_path(here + (part,))} is not in the scenario, "
                             f"so it has no item [{rest[0]}]")
        node[part] = {}  # a block left out of the file: validation checks its keys
    _apply(node[part], rest, value, here + (part,), done)


# --------------------------------------------------------------------------------- validation
def _read_base(path: Path, named_in: str) -> tuple[Any, _Lines]:
    try:
        text = read_regular(path, MAX_BYTES, "base scenario").decode("utf-8")
    except UnreadableFileError as e:
        raise ScenarioError(named_in, [Issue("extends", str(e))]) from None
    except UnicodeDecodeError as e:
        raise ScenarioError(named_in, [Issue("extends", f"cannot read {path}: {e}")]) from None
    return _parse_yaml(text, str(path))


def _compose_issues(e: compose.CompositionError, lines: _Lines,
                    applied: list[tuple[tuple[str | int, ...], str]]) -> list[Issue]:
    out = []
    for p in e.problems:
        if p.error is not None:
            out.append(_issue({**p.error, "loc": (*p.path, *p.error["loc"])}, lines, applied,
                              p.model, len(p.path)))
        elif e.source is not None:
            out.append(Issue(format_path(p.path), p.message, e.line, e.source))
        else:
            out.append(Issue(format_path(p.path), p.message, _line(lines, p.path),
                             _file(lines, p.path)))
    return out


def _validate(data: Any, source: str, overrides: Sequence[str], lines: dict[Any, int]
              ) -> Scenario:
    data, lines, applied = _prepare(data, source, overrides, lines)
    try:
        data, lines.expansion = compose.expand(data)
    except compose.CompositionError as e:
        raise ScenarioError(source, _compose_issues(e, lines, applied)) from None
    try:
        return Scenario.model_validate(data)
    except (ArithmeticError, RecursionError) as e:  # a value the checks' arithmetic cannot take
        raise ScenarioError(source, [Issue("", f"a value is out of range for the checks "
                                           f"({type(e).__name__}: {e})")]) from None
    except ValidationError as e:
        errors = e.errors()
        # A list whose items failed also reports "too short" (no valid items); drop that echo.
        nested = {tuple(err["loc"][:n]) for err in errors for n in range(len(err["loc"]))}
        errors = [err for err in errors
                  if not (err["type"] == "too_short" and tuple(err["loc"]) in nested)]
        issues = list(dict.fromkeys(_issue(err, lines, applied) for err in errors))
        issues.sort(key=lambda i: math.inf if i.line is None else i.line)
        raise ScenarioError(source, issues) from None


def _prepare(data: Any, source: str, overrides: Sequence[str], lines: dict[Any, int]
             ) -> tuple[dict[str, Any], _Lines, list[tuple[tuple[str | int, ...], str]]]:
    """``data`` with its extends, set and ``overrides`` applied, its relative file paths made
    absolute and its plugins loaded (before any model reads a registry); its lines and the
    paths the overrides set."""
    lines = lines if isinstance(lines, _Lines) else _Lines(lines)
    if isinstance(overrides, str):
        raise TypeError("overrides must be a sequence of 'KEY.PATH=VALUE' strings, not one string")
    if data is None:
        raise ScenarioError(source, [Issue("", "the scenario is empty")])
    if not isinstance(data, dict):
        raise ScenarioError(source, [Issue(
            "", f"the scenario must be a mapping of keys (name, robots, ...), got "
            f"{_describe(data)}", 1 if lines else None)])
    try:
        data, where = compose.resolve(data, lines, source, _read_base, _set_entry)
    except compose.CompositionError as e:
        raise ScenarioError(source, _compose_issues(e, lines, [])) from None
    lines = _Lines({p: n for p, (_, n) in where.items()})
    lines.files = {p: f for p, (f, _) in where.items() if f != source}
    applied: list[tuple[tuple[str | int, ...], str]] = []
    problems = []
    for text in overrides:
        try:
            path, value = parse_override(text)
            paths = apply_override(data, path, value)
        except ValueError as e:
            problems.append(Issue("", f"override {_short(text, 200)!r}: {e}"))
            continue
        applied += [(p, text) for p in paths]
    if problems:
        raise ScenarioError(source, problems)
    tls.absolute_paths(data, lambda path: _folder_of(path, where, applied))
    _load_plugins(data, source, lines, lambda path: _folder_of(path, where, applied))
    huge = find_huge(data)
    if huge is not None:  # before the models: their own checks compute with the values
        path, value = huge
        what = (f"expected a finite number, got {_describe(value)}" if
                isinstance(value, float) and not math.isfinite(value) else
                f"must be at most {MAX_MAGNITUDE:g} in magnitude, got {_describe(value)}")
        raise ScenarioError(source, [Issue(format_path(path), what, _line(lines, path))])
    return data, lines, applied


def _load_plugins(data: dict[str, Any], source: str, lines: _Lines,
                  folder: Any) -> None:
    """Load the entry-point plugins and those of the scenario's ``plugins`` list (in place:
    relative file paths made absolute, relative to ``folder(key_path)``, duplicates dropped),
    so that the validation sees their kinds. :class:`ScenarioError` naming the entry (and the
    plugin's file and line) for one that cannot be loaded."""
    specs = data.get(plugins.KEY, [])
    if isinstance(specs, str):  # one plugin
        specs = [specs]
    if not isinstance(specs, list) or not all(isinstance(s, str) and s for s in specs):
        raise ScenarioError(source, [Issue(plugins.KEY, "expected a list of Python files "
                                           "(.py, relative to this file) or module names, got "
                                           f"{_describe(specs)}", _line(lines, (plugins.KEY,)),
                                           _file(lines, (plugins.KEY,)))])
    resolved: list[str] = []
    for k, spec in enumerate(specs):
        if plugins.is_file_spec(spec):
            try:
                spec = os.path.abspath(folder((plugins.KEY, k)) / Path(spec).expanduser())
            except (OSError, ValueError) as e:  # a NUL byte, a name too long
                raise ScenarioError(source, [_plugin_issue(lines, k, f"bad file name: {e}")]
                                    ) from None
        if spec not in resolved:
            resolved.append(spec)
        try:
            plugins.load([spec])
        except plugins.PluginError as e:
            if e.spec is None:  # an entry point's: no entry of this file
                raise ScenarioError(source, [Issue("", str(e))]) from None
            raise ScenarioError(source, [_plugin_issue(lines, k, str(e))]) from None
    if plugins.KEY in data:
        data[plugins.KEY] = resolved
    else:
        try:
            plugins.entry_point_plugins()
        except plugins.PluginError as e:
            raise ScenarioError(source, [Issue("", str(e))]) from None


def _plugin_issue(lines: _Lines, k: int, message: str) -> Issue:
    path = (plugins.KEY, k)
    return Issue(format_path(path), message, _line(lines, path), _file(lines, path))


def _folder_of(path: tuple[str | int, ...], where: compose.Where,
               applied: list[tuple[tuple[str | int, ...], str]]) -> Path:
    """The folder a relative file path at key ``path`` is relative to: the scenario file's that
    gives it (a base file's, for a key that comes from there), else (an override, a scenario
    that is no file) the working directory."""
    if not any(path[: len(p)] == p for p, _ in applied):
        for n in range(len(path), 0, -1):
            if path[:n] in where:
                f = Path(where[path[:n]][0])
                if f.is_file():
                    return f.parent
                break
    return Path.cwd()


def _issue(err: Any, lines: _Lines, applied: list[tuple[tuple[str | int, ...], str]],
           root: Any = None, skip: int = 0) -> Issue:
    """The issue of the pydantic error ``err``, whose location is in ``root`` (the Scenario)
    below its first ``skip`` parts."""
    loc = tuple(err["loc"])
    kind = err["type"]
    ctx = err.get("ctx") or {}
    cause = ctx.get("error")
    if isinstance(cause, PathError):
        loc += cause.subpath
    if kind == "missing" and loc and isinstance(loc[-1], int):
        loc, kind = loc[:-1], "too_short"  # a fixed-length vector with items missing
    head, loc = loc[:skip], loc[skip:]
    path, tp = _walk(loc, root)
    message = _message(kind, err, ctx, loc, tp, root)
    path = head + path
    if kind == "union_tag_invalid":
        path = path + ("kind",)
    if lines.expansion is not None:
        path, note = lines.expansion.unexpand(path)
        message += note
    for opath, text in applied:
        # the override set this value or a block holding it, or the value holds the override
        if path[: len(opath)] == opath or (path and opath[: len(path)] == path):
            message += f" (set by override {_short(text, 200)!r})"
            break
    return Issue(format_path(path), message, _line(lines, path), _file(lines, path))


def _message(kind: str, err: Any, ctx: Mapping[str, Any], loc: tuple[str | int, ...],
             tp: Any, root: Any = None) -> str:
    """What is wrong, in the file's terms; ``loc`` is pydantic's location, ``tp`` the type
    there."""
    given = f", got {_describe(err['input'])}"
    if kind == "extra_forbidden":
        parent = _single(_walk(loc[:-1], root)[1])
        return "unknown key" + _key_hint(str(loc[-1]), parent)
    if kind == "missing":
        return "required key missing"
    if kind in ("union_tag_invalid", "union_tag_not_found"):
        family = ctx.get("family", "")
        known = list(ctx.get("known") or re.findall(r"'([^']*)'", ctx.get("expected_tags", "")))
        if not known:
            known = [k for k in map(_kind_of, _union_members(_unwrap(tp))) if k]
        what = f"{family} kind" if family else "kind"
        plugins = ctx.get("plugins") or {}
        listing = f"known {what}s: " + ", ".join(
            f"{k} (plugin {plugins[k]})" if k in plugins else k for k in known)
        if kind == "union_tag_not_found":
            return f"'kind' missing; {listing}"
        tag = str(ctx.get("tag"))
        return f"unknown {what} {tag!r}{_did_you_mean(tag, known)}; {listing}"
    if kind in ("value_error", "assertion_error"):
        cause = ctx.get("error")
        return cause.message if isinstance(cause, PathError) else str(cause)
    if kind == "literal_error":
        options = re.findall(r"'([^']*)'", ctx.get("expected", ""))
        value = err["input"]
        hint = _did_you_mean(value, options) if isinstance(value, str) else ""
        return f"expected one of {', '.join(options)}{given}{hint}"
    if kind in ("too_short", "too_long"):
        args = get_args(_single(tp)) if get_origin(_single(tp)) is tuple else ()
        if args and ... not in args:  # a fixed-length vector
            return f"expected exactly {len(args)} numbers{given}"
        if kind == "too_short":
            return f"expected at least {ctx.get('min_length')} item(s){given}"
        return f"expected at most {ctx.get('max_length')} item(s){given}"
    simple = {
        "float_type": "expected a number",
        "int_type": "expected an integer",
        "string_type": "expected a string",
        "bool_type": "expected true or false",
        "tuple_type": "expected a list",
        "list_type": "expected a list",
        "model_type": "expected a mapping of keys",
        "model_attributes_type": "expected a mapping of keys",
        "dict_type": "expected a mapping of keys",
        "finite_number": "expected a finite number",
        "string_pattern_mismatch": f"must match {ctx.get('pattern')}",
    }
    if kind in simple:
        return simple[kind] + given
    bounds = {"greater_than": ">", "greater_than_equal": ">=", "less_than": "<",
              "less_than_equal": "<="}
    if kind in bounds:
        limit = next(iter(ctx.values()))
        return f"must be {bounds[kind]} {limit}{given}"
    return f"{err['msg']}{given}"


def _key_hint(key: str, parent: Any) -> str:
    if not (isinstance(parent, type) and issubclass(parent, BaseModel)):
        return ""
    allowed = list(parent.model_fields)
    close = _did_you_mean(key, allowed)
    if not close:  # the key may belong one level down (``controller.kv`` for ``gains.kv``)
        deeper = [f"{name}.{key}" for name, f in parent.model_fields.items()
                  if _is_model(_unwrap(f.annotation)) and key in _unwrap(f.annotation).model_fields]
        if deeper:
            close = f" (did you mean {deeper[0]!r}?)"
    return f"{close}; allowed keys: {', '.join(allowed)}" if allowed else close


def _did_you_mean(word: str, options: Sequence[str]) -> str:
    by_lower = {o.lower(): o for o in options}
    close = difflib.get_close_matches(word.lower(), list(by_lower), n=1, cutoff=0.6)
    return f" (did you mean {by_lower[close[0]]!r}?)" if close else ""


def _describe(value: Any) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value)
    if isinstance(value, str):
        return f"the string {value!r}"
    if isinstance(value, Mapping):
        return "a mapping"
    if isinstance(value, (list, tuple)):
        return f"a list of {len(value)} item(s)"
    return type(value).__name__


def _line(lines: _Lines, path: tuple[str | int, ...]) -> int | None:
    for n in range(len(path), -1, -1):
        if path[:n] in lines:
            return lines[path[:n]]
    return None


def _file(lines: _Lines, path: tuple[str | int, ...]) -> str | None:
    """The base file ``path``'s line is in (None: the scenario's own)."""
    for n in range(len(path), -1, -1):
        if path[:n] in lines:
            return lines.files.get(path[:n])
    return None


# ------------------------------------------------------------- walking the models along a path
def _unwrap(tp: Any) -> Any:
    while get_origin(tp) is Annotated:
        tp = get_args(tp)[0]
    return tp


def _is_model(tp: Any) -> bool:
    return isinstance(tp, type) and issubclass(tp, BaseModel)


def _kind_of(tp: Any) -> str | None:
    f = tp.model_fields.get("kind") if _is_model(tp) else None
    args = get_args(f.annotation) if f is not None else ()
    return args[0] if len(args) == 1 and isinstance(args[0], str) else None


def _union_members(tp: Any) -> tuple[Any, ...]:
    if isinstance(tp, type) and issubclass(tp, KindUnion):
        return tp.members()
    if get_origin(tp) in (Union, types.UnionType):
        return tuple(_unwrap(a) for a in get_args(tp) if a is not type(None))
    return ()


def _step(tp: Any, part: str | int) -> tuple[Any, bool]:
    """The type one key below ``tp``, and whether ``part`` was a union tag (pydantic puts the
    ``kind`` of a tagged union member into its error locations)."""
    tp = _unwrap(tp)
    members = _union_members(tp)
    if members:
        for m in members:
            if isinstance(part, str) and _kind_of(m) == part:
                return m, True
        return (_step(members[0], part) if len(members) == 1 else (None, False))
    if _is_model(tp):
        if part in tp.model_fields:
            return tp.model_fields[part].annotation, False
        if part == _kind_of(tp):
            return tp, True
        tag = params_tag("")
        if tp is PlantParams and isinstance(part, str) and part.startswith(tag):
            return kind_params_model(part.removeprefix(tag)), True  # another kind's params
        return None, False
    args = get_args(tp)
    if get_origin(tp) is tuple and isinstance(part, int):
        if len(args) == 2 and args[1] is ...:
            return args[0], False
        return (args[part] if part < len(args) else None), False
    if get_origin(tp) is list and isinstance(part, int):
        return args[0], False
    return None, False


def _walk(loc: tuple[str | int, ...], root: Any = None) -> tuple[tuple[str | int, ...], Any]:
    """The user-facing key path of a pydantic location (tags removed) and the type there, from
    ``root`` (default: the Scenario)."""
    tp: Any = Scenario if root is None else root
    path: list[str | int] = []
    for part in loc:
        if tp is None:
            path.append(part)
            continue
        tp, was_tag = _step(tp, part)
        if not was_tag:
            path.append(part)
    return tuple(path), tp


def _single(tp: Any) -> Any:
    """``tp`` without ``Annotated`` and, for a one-member union, its member."""
    tp = _unwrap(tp)
    members = _union_members(tp)
    return members[0] if len(members) == 1 else tp
