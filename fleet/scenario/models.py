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
    GetCoreSchemaHandler,
    GetJsonSchemaHandler,
    PrivateAttr,
    SerializationInfo,
    Strict,
    StringConstraints,
    ValidationError,
    create_model,
    model_validator,
)
from pydantic_core import PydanticCustomError, core_schema

from fleet.scenario.base import PathError, Spec, Tagged
from robot.registry import Registry
from robot.spec import SpecError

__all__ = ["KindUnion", "Runtime", "kind_unions", "spec_model", "tagged_union", "schema_type"]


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


class _DefaultTaggedRuntime(Runtime):
    """A member of a union whose ``kind`` may be left out (it has a default kind)."""

    kind: str


def _runtime_value(value: Any) -> Any:
    if isinstance(value, Runtime):
        return value.build()
    if isinstance(value, tuple):
        return tuple(_runtime_value(v) for v in value)
    return value


_MODELS: dict[tuple[type, str | None], type[Runtime]] = {}
_UNIONS: dict[type, type[KindUnion]] = {}  # a registry's base class -> its union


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
               extra: Mapping[str, Any] | None = None, kind_required: bool = True
               ) -> type[Runtime]:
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
        __base__=(Runtime if kind is None else _TaggedRuntime if kind_required
                  else _DefaultTaggedRuntime),
        __doc__=cls.__doc__,
        __module__=__name__,
        **fields,
    )
    model.runtime = cls
    model.runtime_args = args
    _MODELS[cache] = model
    return model


def _prefixed(e: ValidationError, kind: str) -> ValidationError:
    """``e`` with ``kind`` in front of every location, as pydantic's own tagged unions put the
    tag of the member that failed."""
    details: list[Any] = []
    for err in e.errors():
        d: dict[str, Any] = {"type": err["type"], "loc": (kind, *err["loc"]),
                             "input": err["input"]}
        if "ctx" in err:
            d["ctx"] = err["ctx"]
        try:
            ValidationError.from_exception_data(e.title, [cast(Any, d)])
        except (KeyError, TypeError, ValueError):  # an error type of its own: keep its text
            d["type"] = PydanticCustomError(err["type"], err["msg"].replace("{", "{{")
                                            .replace("}", "}}"), err.get("ctx"))
            d.pop("ctx", None)
        details.append(d)
    return ValidationError.from_exception_data(e.title, details)


class KindUnion:
    """A tagged union of every kind of a registry, discriminated by ``kind``, read from the
    registry each time a block is validated (and each time a JSON Schema is made), so kinds
    registered after import (plugins) are members like the built-in ones. Subclasses (one per
    registry, :func:`tagged_union`) are field types; :meth:`members` are the current member
    models."""

    registry: ClassVar[Registry[Any]]
    base: ClassVar[type]
    family: ClassVar[str]
    suffix: ClassVar[str]
    extra: ClassVar[Mapping[str, Any]] = {}
    default: ClassVar[str | None] = None  # the kind of a block that names none

    @classmethod
    def kinds(cls) -> tuple[str, ...]:
        """The current kinds, in registration order."""
        return tuple(k for k, _ in cls.registry.items())

    @classmethod
    def member(cls, kind: str) -> type[Runtime]:
        """The model of ``kind`` (KeyError if it is no kind of the registry)."""
        return spec_model(cls.registry[kind], kind,
                          "".join(w.title() for w in kind.split("_")) + cls.suffix,
                          extra=cls.extra or None, kind_required=cls.default is None)

    @classmethod
    def members(cls) -> tuple[type[Runtime], ...]:
        return tuple(cls.member(k) for k in cls.kinds())

    @classmethod
    def plugin_kinds(cls) -> dict[str, str]:
        """The kinds that plugins registered, with the plugin that did (its file's name, or its
        module)."""
        reg = cls.registry
        return {k: label for k in cls.kinds() if (label := reg.plugin(k)) is not None}

    @classmethod
    def _known(cls) -> dict[str, Any]:
        """The context of an unknown or missing kind's error: the family, the kinds known now
        and the plugins that registered some of them."""
        kinds = cls.kinds()
        return {"discriminator": "'kind'", "family": cls.family, "known": list(kinds),
                "expected_tags": ", ".join(f"'{k}'" for k in kinds),
                "plugins": cls.plugin_kinds()}

    @classmethod
    def _validate(cls, value: Any) -> Any:
        if isinstance(value, Tagged) and value.kind in cls.registry and (
                type(value) is cls.member(value.kind)):
            return value  # a block validated already (a default)
        if not isinstance(value, Mapping):
            raise PydanticCustomError("model_type", "Input should be a mapping of keys")
        if "kind" not in value:
            if cls.default is None:
                raise PydanticCustomError("union_tag_not_found", "'kind' missing",
                                          cls._known())
            value = {"kind": cls.default, **value}
        kind = value["kind"]
        if not isinstance(kind, str) or kind not in cls.registry:
            raise PydanticCustomError("union_tag_invalid", "unknown {family} kind {tag}",
                                      {**cls._known(), "tag": str(kind)})
        try:
            return cls.member(kind).model_validate(value)
        except ValidationError as e:
            raise _prefixed(e, kind) from None

    @classmethod
    def __get_pydantic_core_schema__(cls, source: Any, handler: GetCoreSchemaHandler
                                     ) -> core_schema.CoreSchema:
        return core_schema.no_info_plain_validator_function(
            cls._validate, serialization=core_schema.plain_serializer_function_ser_schema(
                _dump, info_arg=True))

    @classmethod
    def __get_pydantic_json_schema__(cls, schema: core_schema.CoreSchema,
                                     handler: GetJsonSchemaHandler) -> Any:
        members = cls.members()
        union = core_schema.tagged_union_schema(
            {m.model_fields["kind"].default: m.__pydantic_core_schema__ for m in members},
            discriminator="kind")
        return handler(union)


def _dump(value: Any, info: SerializationInfo) -> Any:
    return value.model_dump(mode=info.mode, by_alias=bool(info.by_alias),
                            exclude_none=info.exclude_none, round_trip=info.round_trip)


def kind_unions() -> list[type[KindUnion]]:
    """Every tagged union made so far (one per registry whose kinds a scenario names)."""
    return list(_UNIONS.values())


def tagged_union(registry: Registry[Any], base: type, family: str, suffix: str,
                 extra: Mapping[str, Any] | None = None, default: str | None = None
                 ) -> type[KindUnion]:
    """The tagged union of every kind registered in ``registry``, now and later (kinds in
    registration order; :class:`KindUnion`), also the field type of any runtime field
    annotated with ``base``. Models are named ``<Kind><suffix>`` (``CirclePath``,
    ``BoxShape``); ``extra`` are keys every member has besides its class's fields;
    ``default`` the kind of a block without ``kind`` (None: a block must name its kind)."""
    union = type(f"{suffix}Kinds", (KindUnion,), {
        "registry": registry, "base": base, "family": family, "suffix": suffix,
        "extra": dict(extra or {}), "default": default,
        "__doc__": f"A {family}, tagged by ``kind``: one of the kinds registered in its "
                   "registry when it is read."})
    _UNIONS[base] = union
    return union
