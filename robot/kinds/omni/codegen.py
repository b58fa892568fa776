"""Generates :mod:`robot.kinds.omni._terms` and its C twin ``csrc/omni_terms.h``.

The dynamics are DERIVED here, not copied from :mod:`robot.kinds.omni.model`: sympy builds the
positions of the bodies' centres of mass, their velocities, the kinetic energy (the bodies' and
the wheels' spin), and from it the inertia matrix (its Hessian in the rates), the Coriolis and
centrifugal forces (Christoffel symbols), the viscous friction (a Rayleigh function of the wheel
and joint rates), the input map (the virtual power of the motors) and the end-effector Jacobian
and its derivative. So the tests that the generated terms equal the hand-written model check two
derivations against each other.

The generated code has the shape of :mod:`robot._terms` (one ``bind(P)`` whose parameter-only
subexpressions are computed once, closures over them for the hot paths, the Cholesky
factorisation of ``M`` unrolled), and it is printed and hoisted by the WMM's machinery
(:mod:`robot.codegen`); the C header is translated from the generated Python's syntax tree by
:func:`robot.codegen_c.generate_c`, operation for operation, so that the two give the same bits
when compiled with ``-ffp-contract=off`` (``tests/test_omni_model.py`` builds it with cffi and
compares).

Run ``python -m robot.kinds.omni.codegen`` after changing the model. sympy is needed only here
(a test dependency), never at run time.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path
from typing import Any

from robot.kinds.omni.model import PARAMS

HERE = Path(__file__).resolve().parent
TARGET = HERE / "_terms.py"
C_TARGET = HERE / "csrc" / "omni_terms.h"
N = 5  # coordinates and rates


def _build():  # pragma: no cover - exercised through generate()
    """The symbolic model: ``(sp, state symbols, named expressions)``."""
    import sympy as sp

    P = {n: sp.Symbol(n, real=True) for n in PARAMS}
    q = sp.symbols("phi t1 t2", real=True)
    phi, t1, t2 = q
    xc, yc = sp.symbols("xc yc", real=True)
    Q = [xc, yc, phi, t1, t2]
    z = sp.symbols("z0:5", real=True)  # the rates of Q
    a, b, r, La, L1, L2 = (P[n] for n in ("a", "b", "r", "L_a", "L1", "L2"))

    def e(angle):
        return sp.Matrix([sp.cos(angle), sp.sin(angle)])

    C = sp.Matrix([xc, yc])
    Pa = C + La * e(phi)
    P1 = Pa + L1 * e(t1)
    com = {"base": C, "link1": Pa + P["Lcm1"] * e(t1), "link2": P1 + P["Lcm2"] * e(t2)}
    ee = P1 + L2 * e(t2)
    mass = {"base": P["m_c"], "link1": P["m1"], "link2": P["m2"]}
    inertia = {"base": P["I_c"], "link1": P["I1"], "link2": P["I2"]}
    rate = {"base": z[2], "link1": z[3], "link2": z[4]}
    zv = sp.Matrix(z)

    def velocity(point):
        return point.jacobian(Q) * zv

    # the wheels: base-frame twist nu, wheel rates Jw nu; the wheel angles are extended
    # coordinates whose rates do not integrate (they depend on phi), so, as for the WMM, the
    # dynamics are S^T (M_e S zdd + M_e Sdot z + c_e) in the extended coordinates Q_e = (Q,
    # wheel angles) with rates S z, M_e the Hessian of their kinetic energy, c_e its
    # Christoffel forces
    R = sp.Matrix([[sp.cos(phi), -sp.sin(phi)], [sp.sin(phi), sp.cos(phi)]])
    vb = R.T * sp.Matrix([z[0], z[1]])
    nu = sp.Matrix([vb[0], vb[1], z[2]])
    k = a + b
    Jw = sp.Matrix([[1, -1, -k], [1, 1, k], [1, 1, -k], [1, -1, k]]) / r
    wheel = Jw * nu
    wd = sp.symbols("wd0:4", real=True)  # the wheel angles' rates, as extended rates
    wa = sp.symbols("wa0:4", real=True)  # the wheel angles (nothing depends on them)
    Qe, ze = [*Q, *wa], sp.Matrix([*z, *wd])
    Te = sp.S.Zero
    for body, p in com.items():
        v = velocity(p)
        Te += mass[body] * (v.T * v)[0] / 2 + inertia[body] * rate[body] ** 2 / 2
    Te += P["I_w"] * sum((x**2 for x in wd), sp.S.Zero) / 2
    ne = N + 4
    # (simplified once per entry of the upper triangle: sympy's simplify is most of the cost)
    Me = sp.zeros(ne, ne)
    for i in range(ne):
        for j in range(i, ne):
            Me[i, j] = Me[j, i] = sp.simplify(sp.diff(Te, ze[i], ze[j]))
    Sm = sp.Matrix.vstack(sp.eye(N), wheel.jacobian(z))  # extended rates = Sm z
    qde = Sm * zv
    dMe = [Me.diff(Qk) for Qk in Qe]
    ce = sp.Matrix([sum((sp.Rational(1, 2) * (dMe[kk][i, j] + dMe[j][i, kk] - dMe[i][j, kk])
                         * qde[j] * qde[kk] for j in range(ne) for kk in range(ne)), sp.S.Zero)
                    for i in range(ne)])
    Sdot = Sm.diff(phi) * z[2]
    # M = S^T M_e S: the bodies' block of M_e, and the wheels' spin through S's wheel rows
    Sw = Sm[N:, :]
    M = Me[:N, :N] + (Sw.T * Me[N:, N:] * Sw).applyfunc(sp.simplify)
    assert all(Me[i, j] == 0 for i in range(N) for j in range(N, ne))
    cor = list(Sm.T * (Me * Sdot * zv + ce))
    # viscous friction: the gradient of the Rayleigh function in the rates
    Ray = (P["c_w"] * (wheel.T * wheel)[0] + P["c1"] * (z[3] - z[2]) ** 2
           + P["c2"] * (z[4] - z[3]) ** 2) / 2
    damp = [sp.simplify(sp.diff(Ray, zi)) for zi in z]
    h = [sp.simplify(cor[i] + damp[i]) for i in range(N)]
    # input map: the motors' virtual power tau_w . (Jw nu) + tau_1 (t1d - phid)
    # + tau_2 (t2d - t1d) = tau_m . (B^T z)
    tm = sp.symbols("tm0:6", real=True)
    power = sum((tm[i] * wheel[i] for i in range(4)), sp.S.Zero) \
        + tm[4] * (z[3] - z[2]) + tm[5] * (z[4] - z[3])
    # evaluated as the base-frame wrench Jw^T tau_w rotated into the world frame (the same
    # forces, checked here, with the rotation done once)
    fw = Jw.T * sp.Matrix(tm[:4])
    gen = [sp.cos(phi) * fw[0] - sp.sin(phi) * fw[1], sp.sin(phi) * fw[0] + sp.cos(phi) * fw[1],
           fw[2] - tm[4], tm[4] - tm[5], tm[5]]
    assert all(sp.simplify(g - sp.diff(power, zi)) == 0 for g, zi in zip(gen, z))
    # the end-effector relative to C, its Jacobian and the velocity product Jdot zdot
    ee_rel = ee - C
    J = ee.jacobian(Q)
    Jdz = (J * zv).jacobian(Q) * zv
    ee_vel = J * zv
    return sp, P, (phi, t1, t2, *z), tm, {
        "M": [M[i, j] for i in range(N) for j in range(i, N)],
        "h": h,
        "J": [J[i, j] for i in range(2) for j in range(N)],
        "Jdz": [sp.simplify(x) for x in Jdz],
        "ee": list(ee_rel) + list(ee_vel),
        "gen": gen,
        "Jw": Jw,
    }


def _program(sp, args, tm, named):
    """Straight-line code, as ``(symbol, expression)`` pairs in evaluation order, and the
    output symbols of each generated function."""
    S = sp.Symbol
    idx = [(i, j) for i in range(N) for j in range(i, N)]
    names = ([f"M{i}{j}" for i, j in idx] + [f"h{i}" for i in range(N)]
             + [f"J{i}{j}" for i in range(2) for j in range(N)]
             + ["Jd0", "Jd1", "ex", "ey", "evx", "evy"])
    outs = named["M"] + named["h"] + named["J"] + named["Jdz"] + named["ee"]
    repl, red = sp.cse(outs, optimizations="basic")
    prog: list[tuple[Any, Any]] = list(repl)
    sym = {n: S(n) for n in names}
    prog += [(sym[n], ex) for n, ex in zip(names, red)]
    M = {}
    for i, j in idx:
        M[i, j] = M[j, i] = sym[f"M{i}{j}"]
    h = [sym[f"h{i}"] for i in range(N)]
    J = [[sym[f"J{i}{j}"] for j in range(N)] for i in range(2)]

    L: dict[tuple[int, int], Any] = {}
    inv = []
    for j in range(N):
        d = M[j, j] - sum((L[j, k] ** 2 for k in range(j)), sp.S.Zero)
        L[j, j] = S(f"l{j}{j}")
        inv.append(S(f"i{j}{j}"))
        prog += [(L[j, j], sp.sqrt(d)), (inv[j], 1 / L[j, j])]
        for i in range(j + 1, N):
            L[i, j] = S(f"l{i}{j}")
            prog.append((L[i, j], (M[i, j] - sum((L[i, k] * L[j, k] for k in range(j)),
                                                  sp.S.Zero)) * inv[j]))

    def forward(name, rhs):
        y = [S(f"{name}{i}") for i in range(N)]
        for i in range(N):
            prog.append((y[i], (rhs[i] - sum((L[i, k] * y[k] for k in range(i)), sp.S.Zero))
                         * inv[i]))
        return y

    # plant: M zdd = B tau_m + J^T f - h, f = (fx, fy) in the world frame
    fx, fy = sp.symbols("fx fy", real=True)
    gen = [S(f"g{i}") for i in range(N)]
    fw = [S(f"fw{i}") for i in range(3)]
    Jw = named["Jw"]
    prog += [(fw[i], sum((Jw[j, i] * tm[j] for j in range(4)), sp.S.Zero)) for i in range(3)]
    cp, sn = S("cphi"), S("sphi")
    prog += [(cp, sp.cos(args[0])), (sn, sp.sin(args[0]))]
    prog += [(gen[0], cp * fw[0] - sn * fw[1]), (gen[1], sn * fw[0] + cp * fw[1]),
             (gen[2], fw[2] - tm[4]), (gen[3], tm[4] - tm[5]), (gen[4], tm[5])]
    rhs = [S(f"rhs{i}") for i in range(N)]
    prog += [(rhs[i], gen[i] + J[0][i] * fx + J[1][i] * fy - h[i]) for i in range(N)]
    y = forward("y", rhs)
    zdd = [S(f"zdd{i}") for i in range(N)]
    for i in reversed(range(N)):
        prog.append((zdd[i], (y[i] - sum((L[k, i] * zdd[k] for k in range(i + 1, N)),
                                         sp.S.Zero)) * inv[i]))
    # controller: Lambda = J M^-1 J^T = Y^T Y with Y = L^-1 J^T, W = Lambda^-1
    ya, yb = forward("ya", J[0]), forward("yb", J[1])
    lam = [S("lam00"), S("lam01"), S("lam11")]
    prog += [(lam[0], sum((x * x for x in ya), sp.S.Zero)),
             (lam[1], sum((x * w for x, w in zip(ya, yb)), sp.S.Zero)),
             (lam[2], sum((w * w for w in yb), sp.S.Zero))]
    idet = S("idet")
    W = [S("W00"), S("W01"), S("W11")]
    prog += [(idet, 1 / (lam[0] * lam[2] - lam[1] ** 2)),
             (W[0], lam[2] * idet), (W[1], -lam[1] * idet), (W[2], lam[0] * idet)]
    # motors: the least-norm tau_m with B tau_m = tau (the arm's two are determined; the
    # wheels' w = Jw (Jw^T Jw)^-1 [R^T tau_xy, tau_phi + tau_1])
    phi = args[0]
    tau = sp.symbols("tau0:5", real=True)
    mt = [S(f"mt{i}") for i in range(6)]
    fb = [S(f"fb{i}") for i in range(3)]
    prog += [(mt[5], tau[4]), (mt[4], tau[3] + mt[5]),
             (fb[0], sp.cos(phi) * tau[0] + sp.sin(phi) * tau[1]),
             (fb[1], sp.cos(phi) * tau[1] - sp.sin(phi) * tau[0]),
             (fb[2], tau[2] + mt[4])]
    JtJ_inv = (Jw.T * Jw).inv()
    wmap = sp.simplify(Jw * JtJ_inv)
    prog += [(mt[i], sum((sp.factor(wmap[i, j]) * fb[j] for j in range(3)), sp.S.Zero))
             for i in range(4)]
    terms = [[M[i, j] for i, j in idx], h, [s for row in J for s in row],
             [sym["Jd0"], sym["Jd1"]], [sym[n] for n in ("ex", "ey", "evx", "evy")]]
    return prog, {"terms": terms, "control_terms": terms + [W], "plant_accel": [zdd],
                  "motors": [mt]}, (tm, (fx, fy), tau)


def generate() -> str:
    """The source text of ``robot/kinds/omni/_terms.py``."""
    from robot.codegen import _function, _hoist, _printer

    sp, P, args, tm, named = _build()
    prog, groups, (tm, f, tau) = _program(sp, args, tm, named)
    consts, (body,) = _hoist(sp, [prog], [P[n] for n in PARAMS])
    pr = _printer(sp)
    state = [str(x) for x in args]
    lines = [
        '"""Generated by ``python -m robot.kinds.omni.codegen``; do not edit by hand."""',
        "",
        "from math import cos, sin, sqrt",
        "from types import SimpleNamespace",
        "",
        "",
        "def bind(P):",
        '    """The dynamics functions of one parameter set of the omnidirectional mobile',
        "    manipulator, as closures over its parameter-only subexpressions (computed here,",
        "    once).",
        "",
        "    ``P`` is the parameter tuple in the order of ``robot.kinds.omni.codegen.PARAMS``.",
        "    The state arguments are ``phi, t1, t2`` (the heading and the absolute link angles)",
        "    and ``z0..z4``, the rates of ``q = [x_c, y_c, phi, theta_1, theta_2]``; every",
        "    vector is in the world frame.",
        '    """',
        "    " + ", ".join(PARAMS) + " = P",
    ]
    for s, ex in consts:
        lines.append(f"    {s} = {pr(ex)}")
    lines += _function(pr, "terms", state, [
        '        """``(M (15: upper triangle, row-major), h = c + D zdot (5), J (10,',
        '        row-major), Jdot zdot (2), (ee - C (2), ee velocity J zdot (2)))``."""',
    ], body, groups["terms"])
    lines += _function(pr, "control_terms", state, [
        '        """``terms`` and ``(W00, W01, W11)``, the upper triangle of',
        '        ``W = (J M^-1 J^T)^-1``."""',
    ], body, groups["control_terms"])
    lines += _function(pr, "plant_accel", state + [str(x) for x in tm] + [str(x) for x in f], [
        '        """``zddot`` (5) solving ``M zddot = B tau_m + J^T f - h`` for the motor',
        '        torques ``tm0..tm5`` and the world-frame end-effector force ``f = (fx, fy)``."""',
    ], body, groups["plant_accel"])
    lines += _function(pr, "motors", [state[0]] + [str(x) for x in tau], [
        '        """The least-norm motor torques (6) giving the generalized forces',
        '        ``tau0..tau4``: ``B(phi) tau_m = tau``."""',
    ], body, groups["motors"])
    lines += [
        "",
        "    return SimpleNamespace(terms=terms, control_terms=control_terms, "
        "plant_accel=plant_accel,",
        "                           motors=motors)",
    ]
    return "\n".join(lines) + "\n"


def generate_c(py_source: str) -> str:
    """The source text of ``csrc/omni_terms.h`` from that of ``_terms.py``: the WMM's
    translation (:func:`robot.codegen_c.generate_c`) with this kind's prefix, so that both
    headers may sit in one extension."""
    from robot.codegen_c import generate_c as wmm_generate_c

    text = wmm_generate_c(py_source)
    text = text.replace("fk_", "omni_").replace("FK_", "OMNI_")
    # no function here calls the environment force back: its declarations go
    env = re.compile(r"typedef struct omni_env omni_env;\n.*?double \*fy\);\n\n", re.S)
    text, n = env.subn("", text)
    assert n == 1 and "omni_env" not in text
    return text.replace("python -m robot.codegen from robot/_terms.py",
                        "python -m robot.kinds.omni.codegen from\n * robot/kinds/omni/_terms.py"
                        ).replace("robot._terms.bind", "robot.kinds.omni._terms.bind").replace(
        "robot.codegen.PARAMS", "robot.kinds.omni.codegen.PARAMS")


def main() -> int:
    source = generate()
    TARGET.write_text(source)
    print(f"wrote {TARGET.name}")
    C_TARGET.write_text(generate_c(source))
    print(f"wrote {C_TARGET.name}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
