"""The mutants of one Python module: one-line bugs a reviewer would try, found with ``ast`` and
applied as a text replacement of one node's source span (the rest of the file stays as it is,
so that a mutant's diff is one or two lines).

Operators (``Mutant.op``):

- ``arith``: ``+`` <-> ``-``, ``*`` <-> ``/`` (binary and augmented assignments);
- ``matmul``: ``a @ b`` -> ``b @ a``; ``transpose``: ``x.T`` -> ``x``;
- ``neg``: unary minus removed; ``not``: ``not x`` -> ``x``;
- ``const``: a number ``c`` -> ``2c`` and ``-c``; ``0`` -> ``1``; ``1`` -> ``0``, ``2``, ``-1``;
- ``compare``: ``<`` <-> ``<=``, ``>`` <-> ``>=``, ``==`` <-> ``!=``, ``is`` <-> ``is not``,
  ``in`` <-> ``not in``;
- ``bool``: ``and`` <-> ``or``;
- ``index``: ``a[i]`` -> ``a[i + 1]`` for an index that is a name or an expression (a constant
  index is the ``const`` operator's);
- ``drop``: an augmented assignment or a call statement replaced by ``pass``;
- ``return``: ``return x`` -> ``return -x``.

Not mutated: docstrings, annotations, ``__all__``, decorators, the scenario key declarations
(``param(...)``/``field(...)`` calls: their defaults and bounds are the schema's, checked by the
scenario tests), calls that only print or warn, and lines marked ``# pragma: no mutate``.
"""

from __future__ import annotations

import ast
import hashlib
from dataclasses import dataclass

_ARITH = {ast.Add: (ast.Sub, "+", "-"), ast.Sub: (ast.Add, "-", "+"),
          ast.Mult: (ast.Div, "*", "/"), ast.Div: (ast.Mult, "/", "*")}
_CMP = {ast.Lt: ("<", "<="), ast.LtE: ("<=", "<"), ast.Gt: (">", ">="), ast.GtE: (">=", ">"),
        ast.Eq: ("==", "!="), ast.NotEq: ("!=", "=="), ast.Is: ("is", "is not"),
        ast.IsNot: ("is not", "is"), ast.In: ("in", "not in"), ast.NotIn: ("not in", "in")}
_SKIP_CALLS = {"param", "field", "print", "warn", "debug", "info", "warning", "error"}
_TYPE_NAMES = {"list", "dict", "tuple", "set", "frozenset", "type", "Sequence", "Mapping",
               "Callable", "Iterator", "Iterable", "Optional", "Union", "Literal", "ClassVar"}


@dataclass(frozen=True)
class Mutant:
    """One mutant of ``path``: the text ``start:end`` (character offsets) becomes ``new``."""

    path: str
    line: int
    op: str
    start: int
    end: int
    old: str
    new: str
    mid: str = ""  # stable id: the module, the old and new text, and which occurrence

    def apply(self, source: str) -> str:
        return source[:self.start] + self.new + source[self.end:]

    def diff(self) -> str:
        return f"{self.path}:{self.line}: `{_one_line(self.old)}` -> `{_one_line(self.new)}`"


def _one_line(text: str) -> str:
    text = " ".join(text.split())
    return text if len(text) <= 90 else text[:87] + "..."


class _Offsets:
    """ast's (line, UTF-8 byte column) -> offsets into the ``str`` source."""

    def __init__(self, source: str) -> None:
        self.lines = source.splitlines(keepends=True)
        self.starts = [0]
        for line in self.lines:
            self.starts.append(self.starts[-1] + len(line))

    def at(self, line: int, col: int) -> int:
        text = self.lines[line - 1].encode()[:col].decode()
        return self.starts[line - 1] + len(text)

    def span(self, node: ast.AST) -> tuple[int, int]:
        return (self.at(node.lineno, node.col_offset),  # type: ignore[attr-defined]
                self.at(node.end_lineno, node.end_col_offset))  # type: ignore[attr-defined]


def _skipped_nodes(tree: ast.Module) -> set[int]:
    """ids of the nodes (with everything under them) that are never mutated."""
    skip: list[ast.AST] = []
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            skip.extend(node.decorator_list)
            if node.returns is not None:
                skip.append(node.returns)
            for a in node.args.args + node.args.kwonlyargs + node.args.posonlyargs:
                if a.annotation is not None:
                    skip.append(a.annotation)
        elif isinstance(node, ast.ClassDef):
            skip.extend(node.decorator_list)
        elif isinstance(node, ast.AnnAssign):
            skip.append(node.annotation)
        elif isinstance(node, ast.Assign) and any(
                isinstance(t, ast.Name) and t.id == "__all__" for t in node.targets):
            skip.append(node)
        elif isinstance(node, ast.Call) and _call_name(node) in _SKIP_CALLS:
            skip.append(node)
        elif isinstance(node, ast.Subscript) and isinstance(node.value, ast.Name) \
                and node.value.id in _TYPE_NAMES:
            skip.append(node)
        if isinstance(node, (ast.Module, ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)) \
                and node.body and isinstance(node.body[0], ast.Expr) \
                and isinstance(node.body[0].value, ast.Constant) \
                and isinstance(node.body[0].value.value, str):
            skip.append(node.body[0])
    out: set[int] = set()
    for s in skip:
        out.update(id(n) for n in ast.walk(s))
    return out


def _call_name(call: ast.Call) -> str:
    f = call.func
    if isinstance(f, ast.Name):
        return f.id
    if isinstance(f, ast.Attribute):
        return f.attr
    return ""


def _gap_replace(src: str, a: int, b: int, old: str, new: str) -> str | None:
    """``src[a:b]`` (the text between two operands) with the operator ``old`` -> ``new``, or
    None when that text holds anything but the operator, brackets and blanks."""
    gap = src[a:b]
    body = gap.replace("(", " ").replace(")", " ").replace("\\", " ")
    if body.split() != old.split():
        return None
    i = gap.find(old.split()[0])
    return gap[:i] + new + gap[i + len(old):] if " ".join(gap[i:].split()).startswith(old) \
        else None


def _index_name(name: str) -> bool:
    """A name that reads as an integer index (a dict key shifted by one is no sane mutant)."""
    return len(name) <= 2 or "idx" in name or "index" in name or name.startswith(("i_", "n_"))


def _number(value: float | int) -> list[float | int]:
    if value == 0:
        return [1]
    if value == 1:
        return [0, 2, -1]
    return [2 * value, -value]


def _literal(value: float | int) -> str:
    text = repr(value)
    return f"({text})" if value < 0 else text


def mutants(path: str, source: str) -> list[Mutant]:
    """Every mutant of the module ``path`` (its text ``source``), in source order, each one a
    module that compiles and differs from the original."""
    tree = ast.parse(source)
    off = _Offsets(source)
    skip = _skipped_nodes(tree)
    no_mutate = {i + 1 for i, line in enumerate(off.lines) if "pragma: no mutate" in line}
    found: list[tuple[int, str, int, int, str]] = []

    def add(node: ast.AST, op: str, start: int, end: int, new: str) -> None:
        found.append((node.lineno, op, start, end, new))  # type: ignore[attr-defined]

    for node in ast.walk(tree):
        if id(node) in skip or getattr(node, "lineno", None) in no_mutate:
            continue
        if isinstance(node, ast.BinOp):
            a, b = off.span(node.left)[1], off.span(node.right)[0]
            if type(node.op) in _ARITH:
                _, old, new = _ARITH[type(node.op)]
                gap = _gap_replace(source, a, b, old, new)
                if gap is not None:
                    add(node, "arith", a, b, gap)
            elif isinstance(node.op, ast.MatMult):
                ls, rs = off.span(node.left), off.span(node.right)
                add(node, "matmul", ls[0], rs[1], f"({source[rs[0]:rs[1]]}) @ "
                                                  f"({source[ls[0]:ls[1]]})")
        elif isinstance(node, ast.AugAssign):
            s, e = off.span(node)
            if type(node.op) in _ARITH:
                _, old, new = _ARITH[type(node.op)]
                t_end, v_start = off.span(node.target)[1], off.span(node.value)[0]
                gap = _gap_replace(source, t_end, v_start, old + "=", new + "=")
                if gap is not None:
                    add(node, "arith", t_end, v_start, gap)
            add(node, "drop", s, e, "pass")
        elif isinstance(node, ast.UnaryOp):
            s, e = off.span(node)
            os_, oe = off.span(node.operand)
            if isinstance(node.op, ast.USub):
                add(node, "neg", s, e, f"({source[os_:oe]})")
            elif isinstance(node.op, ast.Not):
                add(node, "not", s, e, f"({source[os_:oe]})")
        elif isinstance(node, ast.Constant) and isinstance(node.value, (int, float)) \
                and not isinstance(node.value, bool):
            s, e = off.span(node)
            for v in _number(node.value):
                add(node, "const", s, e, _literal(v))
        elif isinstance(node, ast.Compare):
            operands = [node.left, *node.comparators]
            for i, cmp_op in enumerate(node.ops):
                old, new = _CMP[type(cmp_op)]
                a, b = off.span(operands[i])[1], off.span(operands[i + 1])[0]
                gap = _gap_replace(source, a, b, old, new)
                if gap is not None:
                    add(node, "compare", a, b, gap)
        elif isinstance(node, ast.BoolOp):
            old, new = ("and", "or") if isinstance(node.op, ast.And) else ("or", "and")
            s, e = off.span(node)
            spans = [off.span(v) for v in node.values]
            text, last, ok = "", s, True
            for (_, ve), (ns, _) in zip(spans, spans[1:]):
                gap = _gap_replace(source, ve, ns, old, new)
                if gap is None:
                    ok = False
                    break
                text += source[last:ve] + gap
                last = ns
            if ok:
                add(node, "bool", s, e, text + source[last:e])
        elif isinstance(node, ast.Subscript) and (
                isinstance(node.slice, ast.BinOp) or isinstance(node.slice, ast.Name)
                and _index_name(node.slice.id)):
            s, e = off.span(node.slice)
            add(node, "index", s, e, f"({source[s:e]}) + 1")
        elif isinstance(node, ast.Attribute) and node.attr == "T":
            s, e = off.span(node)
            vs, ve = off.span(node.value)
            add(node, "transpose", s, e, source[vs:ve])
        elif isinstance(node, ast.Expr) and isinstance(node.value, ast.Call):
            s, e = off.span(node)
            add(node, "drop", s, e, "pass")
        elif isinstance(node, ast.Return) and node.value is not None and not isinstance(
                node.value, (ast.Constant, ast.Tuple, ast.Compare, ast.BoolOp, ast.Dict,
                             ast.List, ast.JoinedStr, ast.ListComp, ast.DictComp)):
            s, e = off.span(node.value)
            add(node, "return", s, e, f"-({source[s:e]})")

    out: list[Mutant] = []
    seen: set[str] = set()
    occurrences: dict[tuple[str, str, str], int] = {}
    for line, op, start, end, new in sorted(found, key=lambda f: (f[2], f[3], f[4])):
        old = source[start:end]
        text = source[:start] + new + source[end:]
        digest = hashlib.sha1(text.encode()).hexdigest()
        if text == source or digest in seen:
            continue
        try:
            compile(text, path, "exec")
        except SyntaxError:
            continue
        seen.add(digest)
        key = (op, old, new)
        n = occurrences[key] = occurrences.get(key, 0) + 1
        mid = hashlib.sha1(f"{path}|{op}|{old}|{new}|{n}".encode()).hexdigest()[:10]
        out.append(Mutant(path, line, op, start, end, old, new, mid))
    return out
