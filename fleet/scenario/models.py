"""Scenario schema made from the runtime dataclasses: one definition per concept.

A trajectory kind, a disturbance, a strategy, a payload shape, a plan kind, an obstacle, the
pins, the friction and the gains are each one dataclass in ``robot/`` or ``payload/``, whose
fields say their description and bounds (:func:`robot.spec.param`). :func:`spec_model` makes the
strict pydantic model of such a class (unknown keys refused, no numbers from strings, finite
values, the bounds), and :func:`tagged_union` the union of every kind of a registry,
discriminated by ``kind``. A validated block builds its runtime object once, when it is
validated (the dataclass's own ``__post_init__`` checks run then, and their
:class:`robot.spec.SpecError` names the key); :meth:`Runtime.build` returns it.

So a new kind is one class registered in its registry: the scenario schema, the JSON Schema
and the error messages follow.
"""

from __future__ import annotations

import dataclasses
import types
import typing
from collections.abc import Mapping
from typing import Annotated, Any, ClassVar, Literal, Union, cast, get_args, get_origin

from annotated_types import Ge, Gt, Le, Lt
from pydantic import (
    AllowInfNan,
    Field,
    PrivateAttr,
    Strict,
    StringConstraints,
    create_model,
    model_validator,
)

from fleet.scenario.base import PathError, Spec, Tagged
from robot.registry import Registry
from robot.spec import SpecError

__all__ = ["Runtime", "FAMILIES", "spec_model", "tagged_union", "schema_type"]

FAMILIES: dict[frozenset[str], tuple[str, tuple[str, ...]]] = {}
"""The kinds of each tagged union, by the set of its tags: ``(family, kinds in order)``, for the
error messages ("unknown trajectory kind 'sin'; known trajectory kinds: ...")."""


class Runtime(Spec):
    """A scenario block that stands for a runtime dataclass (``runtime``); validating it builds
    that object, which :meth:`build` returns (the same object every time)."""

    runtime: ClassVar[type]
    runtime_args: ClassVar[dict[str, str]]  # scenario key -> the runtime's argument
    _obj: Any = PrivateAttr(default=None)

    @model_validator(mode="after")
    def _build(self) -> Runtime:
        kwargs = {arg: _runtime_value(getattr(self, key))
                  for key, arg in self.runtime_args.items()}
        try:
            obj = self.runtime(**kwargs)
        except SpecError as e:
            raise PathError(e.path, e.message) from None
        self._obj = obj
        return self

    def build(self) -> Any:
        """The runtime object of this block."""
        return self._obj


class _TaggedRuntime(Runtime, Tagged):
    pass


def _runtime_value(value: Any) -> Any:
    if isinstance(value, Runtime):
        return value.build()
    if isinstance(value, tuple):
        return tuple(_runtime_value(v) for v in value)
    return value


_MODELS: dict[tuple[type, str | None], type[Runtime]] = {}
_UNIONS: dict[type, Any] = {}  # a registry's base class -> its tagged union


def _bounds(meta: Mapping[str, Any]) -> list[Any]:
    out: list[Any] = []
    for key, cls in (("ge", Ge), ("gt", Gt), ("le", Le), ("lt", Lt)):
        if key in meta:
            out.append(cls(meta[key]))
    return out


def schema_type(tp: Any, meta: Mapping[str, Any] = {}) -> Any:  # noqa: B006 - never mutated
    """The strict pydantic type of a runtime field of type ``tp`` (bounds from ``meta`` apply
    to its numbers, at any depth)."""
    origin, args = get_origin(tp), get_args(tp)
    if tp is float:
        return Annotated[float, Strict(), AllowInfNan(False), *_bounds(meta)]
    if tp is int:
        return Annotated[int, Strict(), *_bounds(meta)]
    if tp is bool:
        return Annotated[bool, Strict()]
    if tp is str:
        if "pattern" in meta:
            return Annotated[str, Strict(), StringConstraints(pattern=meta["pattern"])]
        return Annotated[str, Strict()]
    if origin is Literal:
        return tp
    if origin is Annotated:
        return schema_type(args[0], meta)
    if origin in (Union, types.UnionType):
        members = [schema_type(a, meta) for a in args if a is not type(None)]
        out = members[0] if len(members) == 1 else Union[tuple(members)]  # noqa: UP007
        return out | None if type(None) in args else out
    if origin is tuple:
        if len(args) == 2 and args[1] is ...:
            return tuple[schema_type(args[0], meta), ...]  # type: ignore[misc]
        return tuple[tuple(schema_type(a, meta) for a in args)]  # type: ignore[misc]
    if isinstance(tp, type) and tp in _UNIONS:
        return _UNIONS[tp]
    if dataclasses.is_dataclass(tp) and isinstance(tp, type):
        return spec_model(tp)
    raise TypeError(f"no scenario schema for a field of type {tp!r}")


def spec_model(cls: type, kind: str | None = None, name: str | None = None,
               extra: Mapping[str, Any] | None = None) -> type[Runtime]:
    """The strict scenario model of the runtime dataclass ``cls`` (with ``kind`` as its tag
    when it is a member of a tagged union). Made once per class and kind. ``extra``: more
    scenario keys of the block, ``{key: (type, Field(...))}``, that are not arguments of the
    runtime class (the block's other parts, read by whoever builds from it)."""
    cache = (cls, kind)
    if cache in _MODELS:
        return _MODELS[cache]
    hints = typing.get_type_hints(cls, include_extras=True)
    fields: dict[str, Any] = {}
    args: dict[str, str] = {}
    if kind is not None:
        fields["kind"] = (Literal[kind], kind)  # a default for Python; a file must give it
    for f in dataclasses.fields(cls):
        meta = f.metadata
        if not f.init or f.name.startswith("_") or meta.get("schema") is False:
            continue
        tp = schema_type(hints[f.name], meta)
        key = meta.get("key", f.name)
        args[key] = f.name
        info: dict[str, Any] = {"description": meta.get("doc", "")}
        if "min_length" in meta:
            info["min_length"] = meta["min_length"]
        if meta.get("required") or (f.default is dataclasses.MISSING
                                    and f.default_factory is dataclasses.MISSING):
            fields[key] = (tp, Field(**info))
        elif f.default_factory is not dataclasses.MISSING:
            sub = hints[f.name]
            factory = (spec_model(sub) if isinstance(sub, type) and dataclasses.is_dataclass(sub)
                       else f.default_factory)
            fields[key] = (tp, Field(default_factory=factory, **info))
        else:
            fields[key] = (tp, Field(f.default, **info))
    fields.update(extra or {})
    model: Any = cast(Any, create_model)(
        name or cls.__name__,
        __base__=_TaggedRuntime if kind is not None else Runtime,
        __doc__=cls.__doc__,
        __module__=__name__,
        **fields,
    )
    model.runtime = cls
    model.runtime_args = args
    _MODELS[cache] = model
    return model


def tagged_union(registry: Registry[Any], base: type, family: str, suffix: str) -> Any:
    """The tagged union of every kind registered in ``registry`` (kinds in registration
    order), a field type for any runtime field annotated with ``base``. Models are named
    ``<Kind><suffix>`` (``CirclePath``, ``BoxShape``)."""
    kinds = tuple(registry.items())
    members = tuple(
        spec_model(cls, kind, "".join(w.title() for w in kind.split("_")) + suffix)
        for kind, cls in kinds)
    union = Annotated[Union[members], Field(discriminator="kind")]  # type: ignore[valid-type]  # noqa: UP007
    _UNIONS[base] = union
    FAMILIES[frozenset(k for k, _ in kinds)] = (family, tuple(k for k, _ in kinds))
    return union

