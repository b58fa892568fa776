"""Writing scenarios from parts: ``extends`` (a scenario on top of others) and formations (a
group of robots written once), both turned into a plain scenario before it is validated.

``extends: base.yaml`` (or a list of files, merged in order; paths relative to the file that
names them) starts from the base scenario, itself resolved first, then lays the file's own
keys over it: mappings merge key by key, except a tagged block whose ``kind`` changes, which
is replaced; ``robots`` merge by name (a robot of the same name is merged, a new one is
appended), ``plugins`` lists add up (each entry relative to the file that gives it); any other
value or list replaces the base's. ``set:`` then changes single values
by the paths of ``--set`` (``robots.rear.strategy.kind: motion``; a robot may be named instead
of numbered, ``*`` is every item). A missing base, a base that is not a scenario mapping and a
cycle are errors at the ``extends`` line; a problem inside a base names the base file and its
line.

A formation is an item of ``robots`` with a ``formation`` block (:mod:`fleet.scenario.
formations`): its other keys are robot keys shared by every member, ``members`` gives each
member's own keys (merged over the shared ones), ``names`` or ``prefix`` its names (default
``r0``, ``r1``...). It becomes one plain robot per anchor of the formation, with that anchor
(rounded to the nanometre) and, unless a slot is given, ``slot: auto``. The loader maps an
error in an expanded robot back to the formation's keys in the file. A ``set`` entry or a
``--set`` may name a member (``robots.r2.gains.kv``): it sets that member's own keys
(``members``), as if written there.
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeAlias

from pydantic import Field, TypeAdapter, ValidationError, create_model

from fleet.scenario.base import Name, Spec
from fleet.scenario.formations import FORMATIONS, Formation
from fleet.scenario.models import tagged_union
from payload.shape import Shape

__all__ = ["EXTENDS", "SET", "GROUP_KEYS", "FormationGroup", "Expansion", "Problem",
           "formation_member",
           "CompositionError", "resolve", "merge", "expand", "file_schema_models"]

KeyPath = tuple[str | int, ...]
Where = dict[KeyPath, tuple[str, int]]  # key path -> (file, 1-based line)

EXTENDS, SET = "extends", "set"
GROUP_KEYS = ("formation", "names", "prefix", "members")

if TYPE_CHECKING:
    FormationSpec: TypeAlias = Any
else:
    FormationSpec = tagged_union(FORMATIONS, Formation, "formation", "Formation")


class FormationGroup(Spec):
    """The keys of a formation item of ``robots`` that are not robot keys."""

    formation: FormationSpec = Field(description="Where the members hold the payload.")
    names: tuple[Name, ...] | None = Field(
        None, description="The members' names, one per member (null: prefix and a number).")
    prefix: Name = Field("r", description="Without names: member k is named prefix + k.")
    members: tuple[dict[str, Any], ...] = Field(
        (), description="Each member's own robot keys, one mapping per member ([]: only the "
        "shared keys).")


# ------------------------------------------------------------------------------------ problems
@dataclass(frozen=True)
class Problem:
    """A problem found while composing: at ``path`` (file terms) with ``message``; or, with
    ``error``, a pydantic error of ``model`` validated at ``path``."""

    path: KeyPath
    message: str = ""
    error: dict[str, Any] | None = None
    model: Any = None


class CompositionError(Exception):
    """Problems of composition; ``source``/``line`` set when the problem is the extends
    itself (its file and line)."""

    def __init__(self, problems: Sequence[Problem], source: str | None = None,
                 line: int | None = None) -> None:
        self.problems = tuple(problems)
        self.source = source
        self.line = line
        super().__init__("; ".join(p.message for p in problems))


# ------------------------------------------------------------------------------------- merging
def _same_kind(a: dict[str, Any], b: dict[str, Any]) -> bool:
    return "kind" not in b or "kind" not in a or a["kind"] == b["kind"]


def _drop(where: Where, path: KeyPath) -> None:
    for p in [p for p in where if p[:len(path)] == path]:
        del where[p]


def _copy(where: Where, src: Where, spath: KeyPath, dpath: KeyPath) -> None:
    for p, w in src.items():
        if p[:len(spath)] == spath:
            where[dpath + p[len(spath):]] = w


def _merge_into(dst: dict[str, Any], where: Where, src: dict[str, Any], swhere: Where,
                dpath: KeyPath, spath: KeyPath) -> None:
    for key, value in src.items():
        dp, sp = dpath + (key,), spath + (key,)
        old = dst.get(key)
        if dp == ("plugins",) and isinstance(value, list) and isinstance(old, list):
            # plugin lists add up: a base's kinds stay known to the scenarios built on it
            if sp in swhere:
                where[dp] = swhere[sp]
            for c in range(len(value)):
                _copy(where, swhere, sp + (c,), dp + (len(old),))
                old.append(copy.deepcopy(value[c]))
        elif dp == ("robots",) and isinstance(value, list) and isinstance(old, list):
            if sp in swhere:
                where[dp] = swhere[sp]
            _merge_robots(old, where, value, swhere, dp, sp)
        elif isinstance(value, dict) and isinstance(old, dict) and _same_kind(old, value):
            if sp in swhere:
                where[dp] = swhere[sp]
            _merge_into(old, where, value, swhere, dp, sp)
        else:
            _drop(where, dp)
            dst[key] = copy.deepcopy(value)
            _copy(where, swhere, sp, dp)


def _merge_robots(dst: list[Any], where: Where, src: list[Any], swhere: Where,
                  dpath: KeyPath, spath: KeyPath) -> None:
    by_name = {r["name"]: m for m, r in enumerate(dst)
               if isinstance(r, dict) and isinstance(r.get("name"), str)}
    for c, item in enumerate(src):
        name = item.get("name") if isinstance(item, dict) else None
        if isinstance(name, str) and name in by_name:
            m = by_name[name]
            if spath + (c,) in swhere:
                where[dpath + (m,)] = swhere[spath + (c,)]
            _merge_into(dst[m], where, item, swhere, dpath + (m,), spath + (c,))
        else:
            m = len(dst)
            dst.append(copy.deepcopy(item))
            _copy(where, swhere, spath + (c,), dpath + (m,))


def merge(base: dict[str, Any], bwhere: Where, over: dict[str, Any], owhere: Where
          ) -> tuple[dict[str, Any], Where]:
    """``over`` laid over ``base`` (see the module docstring), and where each key comes from."""
    out, where = copy.deepcopy(base), dict(bwhere)
    _merge_into(out, where, over, owhere, (), ())
    return out, where


# ------------------------------------------------------------------------------------- extends
Reader = Callable[[Path, str], tuple[Any, dict[KeyPath, int]]]
Setter = Callable[[Any, str, Any], list[KeyPath]]


def resolve(data: Any, lines: dict[KeyPath, int], source: str, read: Reader, set_value: Setter,
            chain: tuple[str, ...] = ()) -> tuple[Any, Where]:
    """``data`` (read from ``source``, lines by key path) with its ``extends`` and ``set``
    resolved, and where each key of the result comes from. ``read(path, named_in)`` reads a
    base file (raising the loader's error for a missing or broken one); ``set_value(data,
    key, value)`` applies one ``set`` entry and returns the concrete paths it set."""
    where: Where = {p: (source, n) for p, n in lines.items()}
    if not isinstance(data, dict) or (EXTENDS not in data and SET not in data):
        return data, where
    if not chain and Path(source).is_file():
        chain = (str(Path(source).resolve()),)
    data = dict(data)
    bases, sets = data.pop(EXTENDS, None), data.pop(SET, None)
    merged: dict[str, Any] = {}
    mwhere: Where = {}
    for key, name in _base_names(bases, lines, source):
        line = lines.get(key, lines.get((EXTENDS,)))
        target = (Path(source).parent if Path(source).is_file() else Path()) / name
        try:  # a name no file can have (too long, a NUL byte) is the file's error
            resolved = str(target.resolve())
            found = target.is_file()
        except (OSError, ValueError) as e:
            why = e.strerror if isinstance(e, OSError) and e.strerror else str(e)
            raise CompositionError([Problem(key, f"base scenario {name[:60]!r}"
                                            f"{'...' if len(name) > 60 else ''} is not a file "
                                            f"name this system takes ({why})")],
                                   source, line) from None
        if resolved in chain:
            cycle = " -> ".join([*(Path(c).name for c in chain), Path(resolved).name])
            raise CompositionError([Problem(key, f"extends cycle: {cycle}")], source, line)
        if not found:
            there = target.exists()  # a FIFO, a device, a folder: there, not a scenario file
            raise CompositionError([Problem(key, f"base scenario {name!r} " + (
                f"is not a regular file ({target})" if there else
                f"not found (no file {target})"))], source, line)
        bdata, blines = read(target, source)
        bdata, bwhere = resolve(bdata, blines, str(target), read, set_value,
                                (*chain, resolved))
        if not isinstance(bdata, dict):
            raise CompositionError([Problem(key, f"base scenario {name!r} is not a mapping of "
                                            "scenario keys")], source, line)
        merged, mwhere = merge(merged, mwhere, bdata, bwhere)
    own = {p: w for p, w in where.items() if p[:1] not in ((EXTENDS,), (SET,))}
    merged, mwhere = merge(merged, mwhere, data, own)
    if sets is not None:
        if not isinstance(sets, dict):
            raise CompositionError([Problem((SET,), "expected a mapping of KEY.PATH: value")],
                                   source, lines.get((SET,)))
        for key, value in sets.items():
            try:
                paths = set_value(merged, str(key), value)
            except ValueError as e:
                raise CompositionError([Problem((SET, key), f"set {key!r}: {e}")], source,
                                       lines.get((SET, key))) from None
            for p in paths:
                _drop(mwhere, p)
                mwhere[p] = (source, lines.get((SET, key), 1))
                _copy(mwhere, where, (SET, key), p)
    return merged, mwhere


def _base_names(bases: Any, lines: dict[KeyPath, int], source: str
                ) -> list[tuple[KeyPath, str]]:
    if bases is None:
        return []
    if isinstance(bases, str):
        return [((EXTENDS,), bases)]
    if isinstance(bases, list) and all(isinstance(b, str) for b in bases):
        return [((EXTENDS, k), b) for k, b in enumerate(bases)]
    raise CompositionError([Problem((EXTENDS,), "expected a scenario file name or a list of "
                                    "them")], source, lines.get((EXTENDS,)))


# ---------------------------------------------------------------------------------- formations
@dataclass(frozen=True)
class _Origin:
    item: int  # index in the file's robots list
    member: int | None = None  # None: a plain robot
    name: str = ""
    own: frozenset[str] = frozenset()  # keys the member gives itself
    named: bool = False  # named by the group's names list


@dataclass
class Expansion:
    """How the expanded ``robots`` map back to the file's: :meth:`unexpand` a key path."""

    origins: list[_Origin] = field(default_factory=list)

    def unexpand(self, path: KeyPath) -> tuple[KeyPath, str]:
        """The file's key path of the expanded ``path``, and a note naming the member."""
        if len(path) < 2 or path[0] != "robots" or not isinstance(path[1], int) or (
                path[1] >= len(self.origins)):
            return path, ""
        o, rest = self.origins[path[1]], path[2:]
        if o.member is None:
            return ("robots", o.item, *rest), ""
        note = f" (robot {o.name!r}, member {o.member} of the formation)"
        if rest and rest[0] in o.own:
            return ("robots", o.item, "members", o.member, *rest), note
        if rest[:1] == ("name",) and o.named:
            return ("robots", o.item, "names", o.member), note
        if rest[:1] == ("anchor",):
            return ("robots", o.item, "formation"), note
        return ("robots", o.item, *rest), note


def _shape(data: dict[str, Any], i: int) -> Shape:
    payload = data.get("payload")
    if not isinstance(payload, dict) or "shape" not in payload:
        raise CompositionError([Problem(("robots", i, "formation"), "a formation places robots "
                                        "on the payload: give payload.shape")])
    from fleet.scenario.schema import ShapeSpec

    try:
        return TypeAdapter(ShapeSpec).validate_python(payload["shape"]).build()
    except ValidationError as e:
        from fleet.scenario.schema import Scenario

        raise CompositionError([Problem(("payload", "shape"), error=dict(err), model=Scenario)
                                for err in e.errors()]) from None


def formation_member(data: Any, name: str) -> tuple[int, int, int] | None:
    """Where a formation of ``data``'s ``robots`` makes the robot ``name``: (the formation's
    item, the member's index, the formation's number of members), or None if none does (or
    the formation is not well formed: its expansion says why)."""
    robots = data.get("robots") if isinstance(data, dict) else None
    if not isinstance(robots, list):
        return None
    for i, item in enumerate(robots):
        if not (isinstance(item, dict) and "formation" in item):
            continue
        try:
            group = FormationGroup.model_validate({k: item[k] for k in GROUP_KEYS if k in item})
            n = len(group.formation.build().anchors(_shape(data, i)))
        except (ValidationError, ValueError, CompositionError):
            continue
        for k in range(n):
            own = group.members[k] if k < len(group.members) else {}
            member = own.get("name") or (group.names[k] if group.names and k < len(group.names)
                                         else f"{group.prefix}{k}")
            if member == name:
                return i, k, n
    return None


def _nm(x: float) -> float:
    # to the nanometre: the resolved scenario reads 0.7, not 0.7000000000000002
    return round(float(x), 9) + 0.0


def expand(data: Any) -> tuple[Any, Expansion | None]:
    """``data`` with every formation of its ``robots`` expanded into plain robots (None: it has
    none). Raises :class:`CompositionError`."""
    robots = data.get("robots") if isinstance(data, dict) else None
    if not isinstance(robots, list) or not any(
            isinstance(r, dict) and "formation" in r for r in robots):
        return data, None
    out: list[Any] = []
    exp = Expansion()
    problems: list[Problem] = []
    shape: Shape | None = None
    for i, item in enumerate(robots):
        if not (isinstance(item, dict) and "formation" in item):
            out.append(item)
            exp.origins.append(_Origin(i))
            continue
        try:
            group = FormationGroup.model_validate({k: item[k] for k in GROUP_KEYS if k in item})
        except ValidationError as e:
            problems += [Problem(("robots", i), error=dict(err), model=FormationGroup)
                         for err in e.errors()]
            continue
        shape = shape if shape is not None else _shape(data, i)
        try:
            anchors = group.formation.build().anchors(shape)
        except ValueError as e:
            sub = tuple(getattr(e, "path", ()))
            problems.append(Problem(("robots", i, "formation", *sub),
                                    getattr(e, "message", str(e))))
            continue
        n = len(anchors)
        shared = {k: v for k, v in item.items() if k not in GROUP_KEYS}
        for key, why in (("name", "a formation names its robots by names or prefix"),
                         ("anchor", "a formation sets its robots' anchors")):
            if key in shared:
                problems.append(Problem(("robots", i, key), why))
        for key, size in (("names", len(group.names or ())), ("members", len(group.members))):
            if size and size != n:
                problems.append(Problem(("robots", i, key), f"the {group.formation.kind} "
                                        f"formation has {n} members, got {size}"))
        if problems:
            continue
        for k in range(n):
            own = group.members[k] if group.members else {}
            if "anchor" in own:
                problems.append(Problem(("robots", i, "members", k, "anchor"),
                                        "a formation sets its robots' anchors"))
                continue
            robot, _ = merge(shared, {}, own, {})
            name = own.get("name") or (group.names[k] if group.names else f"{group.prefix}{k}")
            robot = {"name": name, **{k2: v for k2, v in robot.items() if k2 != "name"},
                     "anchor": [_nm(anchors[k][0]), _nm(anchors[k][1])]}
            out.append(robot)
            exp.origins.append(_Origin(i, k, str(name), frozenset(own),
                                       group.names is not None and "name" not in own))
    if problems:
        raise CompositionError(problems)
    return {**data, "robots": out}, exp


# ---------------------------------------------------------------------------------- JSON Schema
def file_schema_models() -> tuple[type[Spec], type[Spec]]:
    """Models of a file's formation item of ``robots`` (the shared robot keys and the group's)
    and of one of its ``members``, for the JSON Schema only (they are validated as robots
    after expansion)."""
    from fleet.scenario.schema import RobotSpec

    def optional(exclude: tuple[str, ...]) -> dict[str, Any]:
        out = {}
        for k, f in RobotSpec.model_fields.items():
            if k in exclude:
                continue
            tp: Any = f.annotation
            if f.is_required():  # a member's name: given, or from names or prefix
                f = copy.copy(f)
                f.default = None
                tp = tp | None
            out[k] = (tp, f)
        return out

    member: Any = create_model("FormationMember", __base__=Spec,
                               __doc__="One member's own robot keys (any robot key but its "
                               "anchor).", **optional(("anchor",)))
    group_fields: dict[str, Any] = {k: (f.annotation, f)
                                    for k, f in FormationGroup.model_fields.items()}
    group_fields["members"] = (tuple[member, ...], FormationGroup.model_fields["members"])
    group: Any = create_model("FormationItem", __base__=Spec,
                              __doc__="A group of robots written once: a formation and the "
                              "robot keys its members share.",
                              **optional(("anchor", "name")), **group_fields)
    return group, member
