"""Generates :mod:`robot._terms`, the scalar closed forms of the reduced dynamics.

The simulation loop evaluates the reduced dynamics four times per RK4 step for every robot; in
numpy the 7x7 products cost far more than the arithmetic. This module builds the same matrices
as :class:`robot.model.WMM` symbolically (sympy), forms ``H = S^T Hu S``, ``h = C zdot + g``,
``J = Jq S`` and ``Jdot zdot``, and writes common-subexpression-eliminated plain Python.

Run ``python -m robot.codegen`` after changing the model; ``tests/test_dynamics_fast.py``
checks that the committed file is what this module generates and that it equals the reference.
sympy is needed only here (a test dependency), never at run time.
"""

from __future__ import annotations

import sys
from pathlib import Path

PARAMS = ("b", "d", "r", "L_a", "L1", "L2", "Lcm1", "Lcm2", "m_c", "I_c", "m_w", "I_w",
          "m1", "m2", "I1", "I2", "c_R", "c_L", "c1", "c2")

TARGET = Path(__file__).with_name("_terms.py")


def _build():  # pragma: no cover - exercised through generate()
    import sympy as sp

    P = {n: sp.Symbol(n, real=True) for n in PARAMS}
    phi, t1, t2 = sp.symbols("phi t1 t2", real=True)
    zd = sp.symbols("z0 z1 z2 z3", real=True)
    g_ = P
    c = g_["r"] / (2 * g_["b"])
    b, d, La, L1, L2 = g_["b"], g_["d"], g_["L_a"], g_["L1"], g_["L2"]
    m1, m2, Lcm1, Lcm2 = g_["m1"], g_["m2"], g_["Lcm1"], g_["Lcm2"]
    sphi, cphi = sp.sin(phi), sp.cos(phi)
    S = sp.Matrix([
        [c * (b * cphi - d * sphi), c * (b * cphi + d * sphi), 0, 0],
        [c * (b * sphi + d * cphi), c * (b * sphi - d * cphi), 0, 0],
        [c, -c, 0, 0],
        [1, 0, 0, 0],
        [0, 1, 0, 0],
        [0, 0, 1, 0],
        [0, 0, 0, 1],
    ])
    p1 = g_["m_c"] + m1 + m2
    p2 = La * (m1 + m2)
    p3 = m1 * Lcm1 + m2 * L1
    p4 = m2 * Lcm2
    p5 = La**2 * (m1 + m2) + g_["I_c"]
    p6 = m1 * Lcm1**2 + m2 * L1**2 + g_["I1"]
    p7 = g_["m_w"] * g_["r"] ** 2 + g_["I_w"]
    p8 = La * p3 * sp.cos(t1 - phi)
    p9 = m2 * La * Lcm2 * sp.cos(t2 - phi)
    p10 = m2 * Lcm2**2 + g_["I2"]
    p11 = m2 * L1 * Lcm2 * sp.cos(t1 - t2)
    s1, c1_, s2, c2_ = sp.sin(t1), sp.cos(t1), sp.sin(t2), sp.cos(t2)
    Hu = sp.Matrix([
        [p1, 0, -p2 * sphi, 0, 0, -p3 * s1, -p4 * s2],
        [0, p1, p2 * cphi, 0, 0, p3 * c1_, p4 * c2_],
        [-p2 * sphi, p2 * cphi, p5, 0, 0, p8, p9],
        [0, 0, 0, p7, 0, 0, 0],
        [0, 0, 0, 0, p7, 0, 0],
        [-p3 * s1, p3 * c1_, p8, 0, 0, p6, p11],
        [-p4 * s2, p4 * c2_, p9, 0, 0, p11, p10],
    ])
    z = sp.Matrix(zd)
    qd = S * z
    phid, tRd, tLd, t1d, t2d = qd[2], qd[3], qd[4], qd[5], qd[6]
    K1, K2, K3 = La * p3, m2 * La * Lcm2, m2 * L1 * Lcm2
    cR, cL, cc1, cc2 = g_["c_R"], g_["c_L"], g_["c1"], g_["c2"]
    V = sp.Matrix([
        -p2 * cphi * phid**2 - p3 * t1d**2 * c1_ - p4 * c2_ * t2d**2,
        -p2 * sphi * phid**2 - p3 * t1d**2 * s1 - p4 * s2 * t2d**2,
        -K1 * t1d**2 * sp.sin(t1 - phi) - K2 * t2d**2 * sp.sin(t2 - phi) - cc1 * t1d + cc1 * phid,
        cR * tRd,
        cL * tLd,
        K1 * phid**2 * sp.sin(t1 - phi) - cc1 * phid - cc2 * t2d + (cc1 + cc2) * t1d
        + K3 * t2d**2 * sp.sin(t1 - t2),
        K2 * phid**2 * sp.sin(t2 - phi) - K3 * t1d**2 * sp.sin(t1 - t2) + cc2 * t2d - cc2 * t1d,
    ])
    Sdot = S.diff(phi) * phid
    H = S.T * Hu * S
    h = S.T * Hu * Sdot * z + S.T * V
    Jq = sp.Matrix([
        [1, 0, -La * sphi, 0, 0, -L1 * s1, -L2 * s2],
        [0, 1, La * cphi, 0, 0, L1 * c1_, L2 * c2_],
    ])
    J = Jq * S
    Jqdot = Jq.diff(phi) * phid + Jq.diff(t1) * t1d + Jq.diff(t2) * t2d
    Jdz = Jqdot * qd + Jq * Sdot * z
    # The dynamics are invariant under a rotation of the whole robot, so everything is generated
    # in the base frame (phi = 0, link angles relative to the heading); the caller rotates J
    # and Jdot zdot into the world frame. This removes most of the trigonometry.
    outs = [H[i, j] for i in range(4) for j in range(i, 4)]
    outs += list(h) + [J[i, j] for i in range(2) for j in range(4)] + list(Jdz)
    a1, a2 = sp.symbols("a1 a2", real=True)
    outs = [o.subs({t1: a1, t2: a2}).subs(phi, 0) for o in outs]
    return sp, (a1, a2, *zd), outs


def _hoist(sp, exprs, param_syms):
    """Split cse output into parameter-only constants and state-dependent expressions."""
    repl, red = sp.cse(exprs, optimizations="basic")
    const_syms = set(param_syms)
    consts: list[tuple[object, object]] = []
    memo: dict[object, object] = {}

    def new_const(e):
        if e.is_Atom:
            return e
        if e not in memo:
            s = sp.Symbol(f"k{len(consts)}")
            consts.append((s, e))
            memo[e] = s
            const_syms.add(s)
        return memo[e]

    def hoist(e):
        if e.is_Atom:
            return e
        if e.free_symbols <= const_syms:
            return new_const(e)
        if isinstance(e, (sp.Add, sp.Mul)):
            cs = [a for a in e.args if a.free_symbols <= const_syms]
            vs = [hoist(a) for a in e.args if not a.free_symbols <= const_syms]
            if len(cs) > 1 or (cs and not all(a.is_Atom for a in cs)):
                cs = [new_const(e.func(*cs))]
            return e.func(*cs, *vs, evaluate=False)
        return e.func(*[hoist(a) for a in e.args])

    body = []
    for sym, e in repl:
        if e.free_symbols <= const_syms:
            consts.append((sym, e))
            const_syms.add(sym)
        else:
            body.append((sym, hoist(e)))
    return consts, body, [hoist(e) for e in red]


def _function(sp, name, doc, names, body, red, groups):
    """Source lines of one generated function returning ``red`` in tuples of ``groups``."""
    pr = sp.printing.pycode
    lines = ["", "", f"def {name}(K, a1, a2, z0, z1, z2, z3):", *doc,
             "    (" + ", ".join(names) + ",) = K"]
    # keep only the body lines this function's outputs need (transitively)
    need = {str(s) for e in red for s in e.free_symbols}
    keep = []
    for sym, expr in reversed(body):
        if str(sym) in need:
            keep.append((sym, expr))
            need |= {str(s) for s in expr.free_symbols}
    for sym, expr in reversed(keep):
        lines.append(f"    {sym} = {pr(expr, fully_qualified_modules=False)}")
    exprs = [pr(e, fully_qualified_modules=False) for e in red]
    lines.append("    return (")
    i = 0
    for n in groups:
        lines.append("        (" + ", ".join(exprs[i:i + n]) + "),")
        i += n
    lines.append("    )")
    return lines


def generate() -> str:
    """The source text of ``robot/_terms.py``."""
    sp, args, outs = _build()
    param_syms = [sp.Symbol(n, real=True) for n in PARAMS]
    consts, body, red = _hoist(sp, outs, param_syms)
    pr = sp.printing.pycode
    # terms() unpacks the parameters as well as the constants: some appear bare in its body
    names = list(PARAMS) + [str(s) for s, _ in consts]
    lines = [
        '"""Generated by ``python -m robot.codegen``; do not edit by hand."""',
        "",
        "from math import cos, sin",
        "",
        "",
        "def constants(P):",
        '    """Parameter-only subexpressions, computed once per parameter set.',
        "",
        "    ``P`` is the parameter tuple in the order of ``robot.codegen.PARAMS``.",
        '    """',
        "    " + ", ".join(PARAMS) + " = P",
    ]
    for sym, expr in consts:
        lines.append(f"    {sym} = {pr(expr, fully_qualified_modules=False)}")
    lines.append("    return (" + ", ".join(names) + ",)")
    doc = [
        '    """Reduced-dynamics terms of one WMM in its base frame, as flat tuples.',
        "",
        "    ``K`` is ``constants(P)``; ``a1, a2`` are the link angles relative to the heading",
        "    (``theta_i - phi``) and ``z0..z3`` the independent velocities. Returns",
        "    ``(H_upper (10, row-major upper triangle), h = C zdot + g (4), J (8, row-major),",
        "    Jdot zdot (2))``; ``H`` and ``h`` do not depend on the heading, ``J`` and",
        "    ``Jdot zdot`` are in the base frame (rotate them by ``phi``).",
        '    """',
    ]
    lines += _function(sp, "terms", doc, names, body, red, (10, 4, 8, 2))
    doc = [
        '    """``terms`` without ``Jdot zdot``: what the plant needs at every RK4 stage."""',
    ]
    lines += _function(sp, "plant_terms", doc, names, body, red[:22], (10, 4, 8))
    return "\n".join(lines) + "\n"


def main() -> int:
    TARGET.write_text(generate())
    print(f"wrote {TARGET}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
