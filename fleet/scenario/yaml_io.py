"""Reading YAML for scenarios: a safe loader that refuses duplicate keys and reads YAML 1.2
floats (``1e-3``), within limits of size, nesting and alias expansion, and the 1-based line of
every key path for the error messages."""

from __future__ import annotations

import re
from typing import Any

import yaml

from fleet.scenario import compose
from fleet.scenario.base import Issue, ScenarioError

__all__ = ["Lines", "MAX_BYTES", "MAX_DEPTH", "MAX_NODES", "parse_yaml", "safe_yaml"]


class _Loader(yaml.SafeLoader):
    """``yaml.SafeLoader`` that rejects duplicate keys and reads YAML 1.2 floats (``1e-3``)."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        seen: dict[Any, int] = {}
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":
                continue
            key = self.construct_object(key_node, deep=True)
            try:
                first = seen.get(key)
            except TypeError:  # unhashable key: the base constructor reports it
                continue
            if first is not None:
                raise yaml.constructor.ConstructorError(
                    "while constructing a mapping", node.start_mark,
                    f"found duplicate key {key!r} (first given on line {first})",
                    key_node.start_mark,
                )
            seen[key] = key_node.start_mark.line + 1
        return super().construct_mapping(node, deep=deep)


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^(?:[-+]?[0-9][0-9_]*(?:\.[0-9_]*)?[eE][-+]?[0-9]+|[-+]?\.[0-9_]+[eE][-+]?[0-9]+)$"),
    list("-+0123456789."),
)

class Lines(dict[tuple[str | int, ...], int]):
    """The 1-based line of every key path; ``files``: the file of the paths that come from a
    base scenario; ``expansion``: how expanded formations map back to the file's robots."""

    def __init__(self, *args: Any) -> None:
        super().__init__(*args)
        self.files: dict[tuple[str | int, ...], str] = {}
        self.expansion: compose.Expansion | None = None


MAX_BYTES = 1 << 20  # a scenario file is a few kB; this bounds the parser's time and memory
MAX_DEPTH = 64  # nesting of mappings and lists
MAX_NODES = 100_000  # values after expanding every alias (an alias bomb expands exponentially)


class _LimitError(ValueError):
    """The YAML text is beyond one of the limits; the message says which."""


def _compose(text: str) -> tuple[_Loader, yaml.Node | None]:
    """Parse ``text`` into its node graph (no Python objects yet), within the limits: at most
    :data:`MAX_BYTES` (UTF-8), :data:`MAX_DEPTH` levels, :data:`MAX_NODES` values with every
    alias expanded. Raises :class:`_LimitError` or ``yaml.YAMLError``."""
    size = len(text.encode("utf-8", "surrogatepass"))
    if size > MAX_BYTES:
        raise _LimitError(f"the YAML text is {size} bytes, more than the limit of {MAX_BYTES}")
    _flow_depth(text)
    loader = _Loader(text)  # its reader refuses NUL and other unprintable characters
    try:
        node = loader.get_single_node()
    except RecursionError:
        loader.dispose()
        raise _LimitError(f"nested too deeply (the limit is {MAX_DEPTH} levels)") from None
    except BaseException:
        loader.dispose()
        raise
    if node is not None:
        try:
            _check_graph(node)
        except BaseException:
            loader.dispose()
            raise
    return loader, node


_BRACKETS = re.compile(r"[\[\]{}]")


def _flow_depth(text: str) -> None:
    """Refuse brackets nested beyond :data:`MAX_DEPTH` before the YAML scanner sees them: it
    looks ahead over every open bracket, at a cost that grows with the square of their number.
    (Brackets inside quoted strings count too; no scenario nests 64 of them.)"""
    depth = 0
    for m in _BRACKETS.finditer(text):
        depth += 1 if m.group() in "[{" else -1
        if depth > MAX_DEPTH:
            raise _LimitError(f"nested too deeply (the limit is {MAX_DEPTH} levels)")
        depth = max(depth, 0)


def _check_graph(root: yaml.Node) -> None:
    """Depth and expanded size of the node graph (aliases are shared nodes: each is measured
    once, its expansion counted every time it is used), without recursion."""
    size: dict[int, int] = {}
    depth: dict[int, int] = {}
    on_path: set[int] = set()
    stack: list[tuple[yaml.Node, bool]] = [(root, False)]
    while stack:
        node, done = stack.pop()
        nid = id(node)
        kids: list[yaml.Node] = []
        if isinstance(node, yaml.MappingNode):
            kids = [n for pair in node.value for n in pair]
        elif isinstance(node, yaml.SequenceNode):
            kids = list(node.value)
        if done:
            on_path.discard(nid)
            size[nid] = 1 + sum(size[id(k)] for k in kids)
            depth[nid] = 1 + max((depth[id(k)] for k in kids), default=0)
            if size[nid] > MAX_NODES:
                raise _LimitError(f"more than {MAX_NODES} values once its aliases are expanded "
                              "(an alias bomb?)")
            if depth[nid] > MAX_DEPTH:
                raise _LimitError(f"nested too deeply (the limit is {MAX_DEPTH} levels)")
            continue
        if nid in size:
            continue
        if nid in on_path:
            raise _LimitError("an alias refers to a value that holds it (a recursive alias)")
        on_path.add(nid)
        stack.append((node, True))
        if len(on_path) > MAX_DEPTH:
            raise _LimitError(f"nested too deeply (the limit is {MAX_DEPTH} levels)")
        stack.extend((k, False) for k in kids if id(k) not in size)


def safe_yaml(text: str) -> Any:
    """The data of the YAML ``text`` (safe loader, duplicate keys refused, within the limits of
    :func:`_compose`); ``ValueError`` with what is wrong."""
    try:
        loader, node = _compose(text)
    except yaml.YAMLError as e:
        raise ValueError(f"not valid YAML: {e}") from None
    try:
        return loader.construct_document(node) if node is not None else None
    except yaml.YAMLError as e:
        raise ValueError(f"not valid YAML: {e}") from None
    finally:
        loader.dispose()


def parse_yaml(text: str, source: str) -> tuple[Any, Lines]:
    loader: _Loader | None = None
    try:
        loader, node = _compose(text)
        data = loader.construct_document(node) if node is not None else None
    except _LimitError as e:
        raise ScenarioError(source, [Issue("", f"YAML error: {e}")]) from None
    except yaml.MarkedYAMLError as e:
        mark = e.problem_mark or e.context_mark
        what = e.problem or e.context or "invalid YAML"
        if e.context and e.problem and e.problem.startswith("but "):
            what = f"{e.context}, {e.problem}"  # "expected a single document, but found ..."
        if mark is not None:
            what += f" (column {mark.column + 1})"
        if e.context and e.context_mark is not None and e.context.startswith("while "):
            what += f", {e.context} that starts on line {e.context_mark.line + 1}"
        line = mark.line + 1 if mark is not None else None
        raise ScenarioError(source, [Issue("", f"YAML error: {what}", line)]) from None
    except yaml.YAMLError as e:
        raise ScenarioError(source, [Issue("", f"YAML error: {e}")]) from None
    finally:
        if loader is not None:
            loader.dispose()
    lines = Lines()
    if node is not None:
        _line_map(node, (), lines, set())
    return data, lines


def _line_map(node: yaml.Node, path: tuple[str | int, ...], out: Lines, seen: set[int]) -> None:
    """Record the 1-based line of every key and list item, by its key path. A node reached
    again through an alias is not walked again (its keys keep the anchor's lines; a path under
    the alias falls back to the alias's line), so the walk is linear in the file."""
    out.setdefault(path, node.start_mark.line + 1)
    if id(node) in seen:
        return
    seen.add(id(node))
    if isinstance(node, yaml.MappingNode):
        for key_node, value_node in node.value:
            if isinstance(key_node, yaml.ScalarNode):
                out[path + (key_node.value,)] = key_node.start_mark.line + 1
                _line_map(value_node, path + (key_node.value,), out, seen)
    elif isinstance(node, yaml.SequenceNode):
        for i, item in enumerate(node.value):
            _line_map(item, path + (i,), out, seen)
