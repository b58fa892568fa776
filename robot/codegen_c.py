"""Generates ``robot/csrc/fk_terms.h``, the C twin of :mod:`robot._terms`.

The C is translated from the generated Python itself (its syntax tree), not printed a second time
from sympy: every assignment becomes one C assignment with the same operands in the same order
and every operation parenthesised as Python groups it, so the two evaluate the same IEEE double
operations one by one. With contraction off (``-ffp-contract=off``, no fused multiply-add) and
the same libm ``sin``, ``cos``, ``pow`` (``sqrt`` is exact everywhere), the compiled kernel then
gives the Python results bit for bit. Python's integer literals become doubles: the generated
code has no integer-only arithmetic whose exact result a double could not hold (checked here).

``python -m robot.codegen`` writes this file with ``robot/_terms.py``; the translation needs no
sympy, so the test that the committed header is current runs without it.
"""

from __future__ import annotations

import ast
from pathlib import Path

TARGET = Path(__file__).with_name("csrc") / "fk_terms.h"

_OPS = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/"}
_FUNCS = {"sin", "cos", "sqrt"}
_ARRAYS = {"q", "z"}  # the RK4 steps' coordinate and velocity arguments
_ENV = "force"  # the environment-force callback of rk4_step_env


class _Expr:
    """Python expression -> C expression, with the names of one scope."""

    def __init__(self, local: set[str], consts: set[str]) -> None:
        self.local, self.consts = local, consts

    def __call__(self, node: ast.expr) -> str:
        if isinstance(node, ast.BinOp):
            a, b = self(node.left), self(node.right)
            if isinstance(node.op, ast.Pow):
                return f"fk_pow({a}, {b})"
            return f"({a} {_OPS[type(node.op)]} {b})"
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub):
            return f"(-{self(node.operand)})"
        if isinstance(node, ast.Constant):
            v = node.value
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise ValueError(f"unexpected constant {v!r}")
            if isinstance(v, int):
                if abs(v) > 2**53:
                    raise ValueError(f"integer {v} has no exact double")
                return f"{v}.0"
            return repr(v) if ("." in repr(v) or "e" in repr(v)) else f"{v!r}.0"
        if isinstance(node, ast.Name):
            if node.id in self.local:
                return node.id
            if node.id in self.consts:
                return f"K->{node.id}"
            raise ValueError(f"unknown name {node.id}")
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) \
                and node.func.id in _FUNCS and len(node.args) == 1:
            return f"{node.func.id}({self(node.args[0])})"
        raise ValueError(f"cannot translate {ast.dump(node)}")


def _names(target: ast.expr) -> list[str]:
    if isinstance(target, ast.Name):
        return [target.id]
    assert isinstance(target, ast.Tuple), ast.dump(target)
    return [n for e in target.elts for n in _names(e)]


def _flat(node: ast.expr) -> list[ast.expr]:
    """The leaves of a returned tuple of tuples (or lists)."""
    if isinstance(node, (ast.Tuple, ast.List)):
        return [x for e in node.elts for x in _flat(e)]
    return [node]


def _function(fn: ast.FunctionDef, consts: set[str]) -> tuple[list[str], int]:
    """C source lines of one generated closure, and the number of doubles it writes to
    ``out``."""
    args = [a.arg for a in fn.args.args]
    body = [s for s in fn.body if not (isinstance(s, ast.Expr)
                                       and isinstance(s.value, ast.Constant))]
    ret = body.pop()
    assert isinstance(ret, ast.Return) and ret.value is not None
    local: list[str] = []
    for s in body:
        assert isinstance(s, ast.Assign) and len(s.targets) == 1, ast.dump(s)
        for n in _names(s.targets[0]):
            if n not in local and n not in args:
                local.append(n)
    expr = _Expr(set(local) | set(args), consts)
    params = ["const fk_consts *K"]
    for a in args:
        if a in _ARRAYS:
            params.append(f"const double *{a}")
        elif a == _ENV:
            params.append(f"const fk_env *{a}")
        else:
            params.append(f"double {a}")
    params.append("double *out")
    lines = ["", f"static inline void fk_{fn.name}({', '.join(params)})", "{"]
    for i in range(0, len(local), 8):
        lines.append("    double " + ", ".join(local[i:i + 8]) + ";")
    for s in body:
        assert isinstance(s, ast.Assign), ast.dump(s)
        target, value = s.targets[0], s.value
        if isinstance(target, ast.Tuple) and isinstance(value, ast.Name):
            assert value.id in _ARRAYS and value.id in args
            lines += [f"    {n} = {value.id}[{i}];" for i, n in enumerate(_names(target))]
        elif isinstance(target, ast.Tuple):
            assert isinstance(value, ast.Call) and isinstance(value.func, ast.Name) \
                and value.func.id == _ENV, ast.dump(value)
            t, pos, vel = value.args
            env_args = [expr(t), *(expr(e) for e in _flat(pos)),
                        *(expr(e) for e in _flat(vel))]
            outs = ", ".join(f"&{n}" for n in _names(target))
            lines.append(f"    fk_env_force({_ENV}, {', '.join(env_args)}, {outs});")
        else:
            assert isinstance(target, ast.Name), ast.dump(target)
            lines.append(f"    {target.id} = {expr(value)};")
    leaves = _flat(ret.value)
    lines += [f"    out[{i}] = {expr(e)};" for i, e in enumerate(leaves)]
    lines.append("}")
    return lines, len(leaves)


def generate_c(py_source: str) -> str:
    """The source text of ``robot/csrc/fk_terms.h`` from that of ``robot/_terms.py``."""
    mod = ast.parse(py_source)
    bind = next(s for s in mod.body if isinstance(s, ast.FunctionDef) and s.name == "bind")
    stmts = [s for s in bind.body if not (isinstance(s, ast.Expr)
                                          and isinstance(s.value, ast.Constant))]
    unpack = stmts[0]
    assert isinstance(unpack, ast.Assign) and isinstance(unpack.value, ast.Name)
    params = _names(unpack.targets[0])
    consts = list(params)
    assigns = [s for s in stmts[1:] if isinstance(s, ast.Assign)]
    for s in assigns:
        consts += _names(s.targets[0])
    const_set = set(consts)
    lines = [
        "/* Generated by python -m robot.codegen from robot/_terms.py; do not edit by hand.",
        " *",
        " * The reduced-dynamics functions of robot._terms.bind, operation for operation: each",
        " * closure is a static inline function over the bound constants K. Compile with",
        " * -ffp-contract=off so that no multiply-add is fused. */",
        "",
        "#ifndef FK_TERMS_H",
        "#define FK_TERMS_H",
        "",
        "#include <math.h>",
        "",
        f"#define FK_NPARAMS {len(params)}",
        "",
        "/* Python's float ** (float_pow): a negative base with an integer exponent is raised",
        " * by its magnitude and the sign restored. */",
        "static inline double fk_pow(double x, double y)",
        "{",
        "    if (x < 0.0 && y == floor(y)) {",
        "        double r = pow(-x, y);",
        "        return fmod(y, 2.0) != 0.0 ? -r : r;",
        "    }",
        "    return pow(x, y);",
        "}",
        "",
        "/* One robot's parameters (in the order of robot.codegen.PARAMS) and the",
        " * parameter-only subexpressions computed from them once. */",
        "typedef struct {",
    ]
    for i in range(0, len(consts), 10):
        lines.append("    double " + ", ".join(consts[i:i + 10]) + ";")
    lines += [
        "} fk_consts;",
        "",
        "typedef struct fk_env fk_env;",
        "static void fk_env_force(const fk_env *env, double t, double x, double y, double vx,",
        "                         double vy, double *fx, double *fy);",
        "",
        "/* robot._terms.bind: P holds FK_NPARAMS parameters. */",
        "static void fk_bind(fk_consts *K, const double *P)",
        "{",
    ]
    lines += [f"    K->{n} = P[{i}];" for i, n in enumerate(params)]
    expr = _Expr(set(), const_set)
    for s in assigns:
        (n,) = _names(s.targets[0])
        lines.append(f"    K->{n} = {expr(s.value)};")
    lines.append("}")
    sizes = {}
    for fn in (s for s in bind.body if isinstance(s, ast.FunctionDef)):
        fl, n_out = _function(fn, const_set)
        lines += fl
        sizes[fn.name] = n_out
    lines += [""]
    lines += [f"#define FK_{name.upper()}_N {n}" for name, n in sizes.items()]
    lines += ["", "#endif", ""]
    return "\n".join(lines)


def main() -> int:
    """Rewrite the header from the committed ``robot/_terms.py`` (``python -m robot.codegen``
    regenerates both)."""
    TARGET.write_text(generate_c(Path(__file__).with_name("_terms.py").read_text()))
    print(f"wrote {TARGET}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
