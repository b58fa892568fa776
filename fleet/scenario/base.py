"""The ground every scenario block stands on: the error types that name file, line and key
path, the strict scalar types, and the base models (unknown keys are errors, values are
immutable, a tagged block always names its ``kind``)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Annotated, Any

from annotated_types import Ge, Gt
from pydantic import AllowInfNan, BaseModel, ConfigDict, Strict, StringConstraints

__all__ = ["Issue", "ScenarioError", "Float", "PositiveFloat", "NonNegativeFloat", "Vec2",
           "Name", "PathError", "Spec", "Tagged", "format_path"]


# --------------------------------------------------------------------------------------- errors
@dataclass(frozen=True)
class Issue:
    """One problem in a scenario: the key path (``robots[0].task.ee``, empty for the whole file),
    what is wrong, and the 1-based line in the file when known; ``source`` names the file when
    it is not the scenario's own (a base scenario it extends)."""

    path: str
    message: str
    line: int | None = None
    source: str | None = None


class ScenarioError(ValueError):
    """An invalid scenario. ``source`` is the file (or ``<string>``), ``issues`` every problem
    found; ``str()`` gives one ``file:line: path: message`` line per issue."""

    def __init__(self, source: str, issues: Sequence[Issue]) -> None:
        self.source = source
        self.issues = tuple(issues)
        super().__init__(self._format())

    def __reduce__(self) -> tuple[Any, ...]:  # picklable, e.g. across processes
        return (type(self), (self.source, self.issues))

    def _format(self) -> str:
        lines = [self._format_issue(i) for i in self.issues]
        if len(lines) == 1:
            return lines[0]
        return f"{self.source}: {len(lines)} problems in the scenario:\n" + "\n".join(
            "  " + line for line in lines
        )

    def _format_issue(self, issue: Issue) -> str:
        source = issue.source or self.source
        where = source if issue.line is None else f"{source}:{issue.line}"
        return f"{where}: {issue.path}: {issue.message}" if issue.path else (
            f"{where}: {issue.message}"
        )


class PathError(ValueError):
    """A check inside a validator that belongs to a sub-key of the model being validated
    (``subpath``); the error formatter appends it to pydantic's location."""

    def __init__(self, subpath: tuple[str | int, ...], message: str) -> None:
        self.subpath = subpath
        self.message = message
        super().__init__(f"{format_path(subpath)}: {message}")


# --------------------------------------------------------------------------- scalar field types
# Strict: a YAML string is never turned into a number or a bool; ints are accepted for floats.
Float = Annotated[float, Strict(), AllowInfNan(False)]
PositiveFloat = Annotated[float, Strict(), AllowInfNan(False), Gt(0)]
NonNegativeFloat = Annotated[float, Strict(), AllowInfNan(False), Ge(0)]
Vec2 = tuple[Float, Float]
Name = Annotated[str, Strict(), StringConstraints(pattern=r"^[A-Za-z0-9_-]+$")]


class Spec(BaseModel):
    """Base of every scenario block: unknown keys are errors, values are immutable."""

    model_config = ConfigDict(
        extra="forbid", frozen=True, field_title_generator=lambda name, _info: name
    )


def _require_kind(schema: dict[str, Any]) -> None:
    # ``kind`` has a default so that models can be built in Python without repeating it, but a
    # file must always say which kind it means: mark it required in the published schema.
    required = schema.setdefault("required", [])
    if "kind" not in required:
        required.insert(0, "kind")


class Tagged(Spec):
    """A member of a union discriminated by ``kind`` (which a file must always give)."""

    model_config = ConfigDict(json_schema_extra=_require_kind)

    kind: str  # each member narrows it to its Literal; declared here so that it comes first


def format_path(path: Sequence[str | int]) -> str:
    """``("robots", 0, "task")`` -> ``robots[0].task``."""
    out = ""
    for part in path:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out
