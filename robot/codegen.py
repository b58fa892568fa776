"""Generates :mod:`robot._terms`, the scalar closed forms of the reduced dynamics.

The simulation loop evaluates the reduced dynamics four times per RK4 step for every robot; in
numpy the 7x7 products cost far more than the arithmetic. This module builds the same matrices
as :class:`robot.model.WMM` symbolically (sympy), forms ``H = S^T Hu S``, ``h = C zdot + g``,
``J = Jq S`` and ``Jdot zdot``, and writes common-subexpression-eliminated plain Python: one
function, ``bind(P)``, that evaluates the parameter-only subexpressions of one robot once and
returns closures over them for the hot loops (the plant's ``zddot`` with the Cholesky solve
fused in, the controller's terms with ``W = (J H^-1 J^T)^-1``).

Run ``python -m robot.codegen`` after changing the model: it also writes the compiled kernel's
C twin of this file (``robot/csrc/fk_terms.h``, :mod:`robot.codegen_c`; rebuild it with
``pip install -e .``). ``tests/test_dynamics_fast.py`` checks that the committed files are what
this module generates and that they equal the reference.
sympy is needed only here (a test dependency), never at run time.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

from robot._params import PARAMS  # the order the generated code takes them in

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
    # the end-effector relative to C, and its velocity J zdot
    ee = sp.Matrix([La * cphi + L1 * c1_ + L2 * c2_, La * sphi + L1 * s1 + L2 * s2])
    ee_vel = J * z
    outs = [H[i, j] for i in range(4) for j in range(i, 4)]
    outs += list(h) + [J[i, j] for i in range(2) for j in range(4)] + list(Jdz)
    outs += list(ee) + list(ee_vel)
    a1, a2 = sp.symbols("a1 a2", real=True)
    outs = [o.subs({t1: a1, t2: a2}).subs(phi, 0) for o in outs]
    # the base's world-frame velocity (x_c, y_c, phi rates), for the integrator
    base_rates = [qd[i].subs({t1: a1, t2: a2}) for i in range(3)]
    return sp, (a1, a2, *zd), outs, (phi, base_rates)


def _velocity_form(sp, e, vel, basis, monomials):
    """``e``, a polynomial in the velocities ``vel`` whose coefficients are linear in the
    functions ``basis`` of the angles, as ``sum_monomial monomial * sum_basis k * basis``
    with parameter-only ``k``: each coefficient then costs one product per basis function.
    Monomials of degree 2 become symbols (named after their factors), recorded in
    ``monomials``, so each is computed once."""
    e = sp.expand(e)
    if e == 0:
        return e
    out = sp.S.Zero
    for powers, coeff in sp.Poly(e, *vel).terms():
        parts = sp.collect(sp.expand(coeff), basis, evaluate=False)
        lin = sp.S.Zero
        for f, k in parts.items():
            assert f == 1 or f in basis, f"not linear in the basis: {f}"
            assert not (k.free_symbols & set(vel)) and not k.has(*basis), k
            lin += sp.factor(k) * f
        mono = sp.Mul(*[v**n for v, n in zip(vel, powers)])
        if sum(powers) == 2:
            name = "".join(str(v) * n for v, n in zip(vel, powers))
            monomials.setdefault(sp.Symbol(name, real=True), mono)
            mono = sp.Symbol(name, real=True)
        out += lin * mono
    return out


def _program(sp, args, outs):
    """Straight-line code for every generated function, as ``(symbol, expression)`` pairs in
    evaluation order, and the output symbols of each function.

    The common subexpressions of the dynamics come first; then the named terms (``H`` upper
    triangle ``Hij``, ``h``, base-frame ``J`` and ``Jdot zdot``); then the unrolled Cholesky
    factorisation ``H = L L^T`` (with the reciprocals ``ijj = 1 / ljj`` of its diagonal), and
    on it the plant's solve for ``zddot`` and the controller's ``W = (J H^-1 J^T)^-1``,
    through ``Y = L^-1 J^T`` so that ``J H^-1 J^T = Y^T Y`` needs no back substitution.
    Written symbolically, every entry of these that depends on the parameters alone (the wheel
    block of ``H``, the wheel columns of ``L^-1 J^T``...) is hoisted by :func:`_hoist` out of
    the per-call code.

    Before the common-subexpression pass the terms are rewritten in the base's own velocity
    coordinates, the sum ``zp = z0 + z1`` and difference ``zm = z0 - z1`` of the wheel rates
    (forward speed and yaw rate up to constants), in which the velocity products of ``h`` are
    few; and the wheel rows of ``h`` and ``H`` are formed as half-sum and half-difference,
    which share most of their terms.
    """
    S = sp.Symbol
    a1, a2, z0, z1, z2, z3 = args
    idx = [(i, j) for i in range(4) for j in range(i, 4)]
    names = ([f"H{i}{j}" for i, j in idx] + [f"h{k}" for k in range(4)]
             + [f"J{i}{j}" for i in range(2) for j in range(4)]
             + ["Jd0", "Jd1", "ex", "ey", "evx", "evy"])  # the order of _build's outputs
    zp, zm = sp.symbols("zp zm", real=True)
    basis = [sp.sin(a1), sp.cos(a1), sp.sin(a2), sp.cos(a2), sp.sin(a1 - a2), sp.cos(a1 - a2)]
    outs = [o.subs({z0: (zp + zm) / 2, z1: (zp - zm) / 2}, simultaneous=True) for o in outs]
    pairs = [(names.index(a), names.index(b)) for a, b in (("H02", "H12"), ("H03", "H13"),
                                                            ("h0", "h1"))]
    for i, j in pairs:
        outs[i], outs[j] = (outs[i] + outs[j]) / 2, (outs[i] - outs[j]) / 2
    monomials: dict[object, object] = {}
    outs = [_velocity_form(sp, o, (zp, zm, z2, z3), basis, monomials) for o in outs]
    repl, red = sp.cse(outs, optimizations="basic")
    prog = [(zp, z0 + z1), (zm, z0 - z1), *monomials.items(), *repl]
    for i, j in pairs:
        hs, hd = S(f"{names[i]}_{names[j]}_s"), S(f"{names[i]}_{names[j]}_d")
        prog += [(hs, red[i]), (hd, red[j])]
        red[i], red[j] = hs + hd, hs - hd
    named = {n: S(n) for n in names}
    prog += [(named[n], e) for n, e in zip(names, red)]
    H = {}
    for i, j in idx:
        H[i, j] = H[j, i] = named[f"H{i}{j}"]
    h = [named[f"h{k}"] for k in range(4)]
    J = [[named[f"J{i}{j}"] for j in range(4)] for i in range(2)]
    Jd = [named["Jd0"], named["Jd1"]]
    ee = [named[n] for n in ("ex", "ey", "evx", "evy")]

    L: dict[tuple[int, int], Any] = {}
    inv = []
    for j in range(4):
        d = H[j, j] - sum((L[j, k] ** 2 for k in range(j)), sp.S.Zero)
        L[j, j] = S(f"l{j}{j}")
        inv.append(S(f"i{j}{j}"))
        prog += [(L[j, j], sp.sqrt(d)), (inv[j], 1 / L[j, j])]
        for i in range(j + 1, 4):
            L[i, j] = S(f"l{i}{j}")
            prog.append((L[i, j], (H[i, j] - sum((L[i, k] * L[j, k] for k in range(j)),
                                                  sp.S.Zero)) * inv[j]))

    def forward(name, b):
        """``y = L^-1 b`` as new symbols ``name0..name3``."""
        y = [S(f"{name}{i}") for i in range(4)]
        for i in range(4):
            prog.append((y[i], (b[i] - sum((L[i, k] * y[k] for k in range(i)), sp.S.Zero))
                         * inv[i]))
        return y

    # plant: H zddot = tau + J^T f - h, with the end-effector force f in the base frame
    tau = sp.symbols("tau0:4", real=True)
    fx, fy = sp.symbols("fx fy", real=True)
    rhs = [S(f"rhs{i}") for i in range(4)]
    prog += [(rhs[i], tau[i] + J[0][i] * fx + J[1][i] * fy - h[i]) for i in range(4)]
    y = forward("y", rhs)
    zdd = [S(f"zdd{i}") for i in range(4)]
    for i in reversed(range(4)):
        prog.append((zdd[i], (y[i] - sum((L[k, i] * zdd[k] for k in range(i + 1, 4)),
                                         sp.S.Zero)) * inv[i]))

    # controller: Lambda = J H^-1 J^T = Y^T Y with Y = L^-1 J^T, and W = Lambda^-1
    ya, yb = forward("ya", J[0]), forward("yb", J[1])
    lam = [S("lam00"), S("lam01"), S("lam11")]
    prog += [
        (lam[0], sum((a * a for a in ya), sp.S.Zero)),
        (lam[1], sum((a * b for a, b in zip(ya, yb)), sp.S.Zero)),
        (lam[2], sum((b * b for b in yb), sp.S.Zero)),
    ]
    idet = S("idet")
    W = [S("W00"), S("W01"), S("W11")]
    prog += [(idet, 1 / (lam[0] * lam[2] - lam[1] ** 2)),
             (W[0], lam[2] * idet), (W[1], -lam[1] * idet), (W[2], lam[0] * idet)]

    H_up = [H[i, j] for i, j in idx]
    J_flat = [s for row in J for s in row]
    terms = [H_up, h, J_flat, Jd, ee]
    return prog, {
        "terms": terms,
        "control_terms": terms + [W],
        "plant_accel": [zdd],
    }, (tau, (fx, fy))


class _Call:
    """``a, b = fn(args)`` in generated code: a call of a function passed in at run time."""

    def __init__(self, fn, args):
        self.fn, self.args = fn, tuple(args)

    @property
    def free_symbols(self):
        flat = [b for a in self.args for b in (a if isinstance(a, tuple) else (a,))]
        return set().union(*(b.free_symbols for b in flat))

    def source(self, pr):
        args = [f"({', '.join(pr(b) for b in a)})" if isinstance(a, tuple) else pr(a)
                for a in self.args]
        return f"{self.fn}({', '.join(args)})"


def _rk4(sp, prog, args, tau, f, phi, base_rates, env):
    """A program of one classical RK4 step of the reduced dynamics, unrolled: four copies of
    the plant's ``zddot`` code (its state-dependent lines in ``prog``) with the stage states
    and the base kinematics ``qdot = S(q) zdot`` between them.

    Inputs: the extended coordinates ``xc, yc, phi, thR, thL, th1, th2`` (absolute link
    angles), the velocities ``u0..u3``, the generalized forces ``tau``, a world-frame
    end-effector force ``(Fx, Fy)`` held over the step and the step ``dt``; with ``env``,
    also the time ``t0`` and ``force(t, (x, y), (vx, vy))``, a further world-frame
    end-effector force of the end-effector's position and velocity, called at every stage.
    Wheel angles (and, without ``env``, ``x_c, y_c``) do not enter the dynamics, so only
    their slopes are summed. Returns the program, the input names and the output symbols
    (the new coordinates, then velocities).

    A stage's own lines reuse the names of ``prog``, so that the previous stage's values are
    freed as they are overwritten: hundreds of live floats would outgrow CPython's float free
    list and cost more than the saved calls. Only what later stages and the final sums read
    is named per stage.
    """
    S = sp.Symbol
    a1, a2, z0, z1, z2, z3 = args
    fx, fy = f
    zdd = [S(f"zdd{i}") for i in range(4)]
    ee_b = [S(n) for n in ("ex", "ey", "evx", "evy")]  # base frame, relative to C
    zp, zm = sp.Symbol("zp", real=True), sp.Symbol("zm", real=True)
    q_in = sp.symbols("xc yc phi thR thL th1 th2", real=True)
    X, Y, P, T1, T2 = q_in[0], q_in[1], q_in[2], q_in[5], q_in[6]
    Z = sp.symbols("u0:4", real=True)
    Fx, Fy, dt, t0 = sp.symbols("Fx Fy dt t0", real=True)
    # the plant's lines that depend on the state (the others are the robot's constants), and
    # of those the ones before the end-effector force
    dep = {a1, a2, z0, z1, z2, z3, *tau, fx, fy}
    forced = {fx, fy}
    for sym, e in prog:
        if e.free_symbols & dep:
            dep.add(sym)
        if e.free_symbols & forced:
            forced.add(sym)
    need = set(zdd) | (set(ee_b) if env else set())
    lines = []
    for sym, e in reversed(prog):
        if sym in need and sym in dep:
            lines.append((sym, e))
            need |= e.free_symbols
    lines.reverse()
    c_phi, s_phi = sp.cos(phi), sp.sin(phi)
    monomials: dict[object, object] = {}
    rates = [_velocity_form(sp, r.subs({z0: (zp + zm) / 2, z1: (zp - zm) / 2},
                                       simultaneous=True), (zp, zm, z2, z3), [s_phi, c_phi],
                            monomials) for r in base_rates]
    assert not monomials  # the kinematics are linear in the velocities

    rk = []
    h2 = S("dt2")
    rk.append((h2, dt / 2))
    if env:
        t_half, t_end = S("t_half"), S("t_end")
        rk += [(t_half, t0 + h2), (t_end, t0 + dt)]
    slopes: list[Any] = []  # per stage: rates of (X, Y, P, WR, WL, T1, T2), and zddot
    for k, (ahead, t) in enumerate(((None, t0), (h2, S("t_half")), (h2, S("t_half")),
                                    (dt, S("t_end"))), start=1):
        if ahead is None:
            x, y, p, t1, t2, u = X, Y, P, T1, T2, list(Z)
        else:
            (xd, yd, w, *uq), dz = slopes[-1]
            x, y = S(f"xc_{k}"), S(f"yc_{k}")
            p, t1, t2 = S(f"phi_{k}"), S(f"th1_{k}"), S(f"th2_{k}")
            u = [S(f"u{j}_{k}") for j in range(4)]
            if env:
                rk += [(x, X + ahead * xd), (y, Y + ahead * yd)]
            rk += [(p, P + ahead * w), (t1, T1 + ahead * uq[2]), (t2, T2 + ahead * uq[3])]
            rk += [(u[j], Z[j] + ahead * dz[j]) for j in range(4)]
        c, s = S("cph"), S("sph")
        ren = {sym: S(f"{sym}_{k}") if sym in zdd else sym for sym, _ in lines}
        ren.update({a1: a1, a2: a2, fx: fx, fy: fy, z0: u[0], z1: u[1], z2: u[2], z3: u[3]})
        rk += [(c, sp.cos(p)), (s, sp.sin(p)), (a1, t1 - p), (a2, t2 - p)]
        rk += [(ren[sym], e.xreplace(ren)) for sym, e in lines if sym not in forced]
        fw: Any = (Fx, Fy)
        if env:
            ex, ey, evx, evy = ee_b
            pos = [S("eex"), S("eey"), S("eevx"), S("eevy")]
            fe, fw = [S("fex"), S("fey")], [S("fwx"), S("fwy")]
            rk += [(pos[0], x + c * ex - s * ey), (pos[1], y + s * ex + c * ey),
                   (pos[2], c * evx - s * evy), (pos[3], s * evx + c * evy),
                   (tuple(fe), _Call("force", (t, tuple(pos[:2]), tuple(pos[2:])))),
                   (fw[0], Fx + fe[0]), (fw[1], Fy + fe[1])]
        rk += [(fx, c * fw[0] + s * fw[1]), (fy, c * fw[1] - s * fw[0])]
        rk += [(ren[sym], e.xreplace(ren)) for sym, e in lines if sym in forced]
        kin = {zp: ren[zp], zm: ren[zm], z2: u[2], z3: u[3], c_phi: c, s_phi: s}
        v = [S(f"{n}_{k}") for n in ("xd", "yd", "phid")]
        rk += [(v[i], rates[i].xreplace(kin)) for i in range(3)]
        slopes.append(((*v, *u), [ren[z] for z in zdd]))

    dt6 = S("dt6")
    rk.append((dt6, dt / 6))
    outs = []
    for i, (y0, name) in enumerate(zip((*q_in, *Z), (*map(str, q_in), *map(str, Z)))):
        ks = [st[0][i] if i < 7 else st[1][i - 7] for st in slopes]
        mid, new = S(f"{name}_23"), S(f"{name}_new")
        rk += [(mid, ks[1] + ks[2]), (new, y0 + dt6 * (ks[0] + 2 * mid + ks[3]))]
        outs.append(new)
    extra = ["t0", "force"] if env else []
    return rk, [*map(str, q_in), *map(str, Z), *map(str, tau), "Fx", "Fy", "dt", *extra], outs


def _hoist(sp, progs, param_syms):
    """Split programs into their shared parameter-only constants and their state-dependent
    assignments, pulling the parameter-only factors and summands out of the state-dependent
    expressions."""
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

    bodies = []
    for prog in progs:
        body = []
        for sym, e in prog:
            if isinstance(e, _Call):
                body.append((sym, e))
            elif e.free_symbols <= const_syms:
                consts.append((sym, e))
                const_syms.add(sym)
            else:
                body.append((sym, hoist(e)))
        bodies.append(body)
    return consts, bodies


def _printer(sp):
    from sympy.printing.precedence import precedence
    from sympy.printing.pycode import PythonCodePrinter

    class Printer(PythonCodePrinter):
        """Plain-float Python: ``x*x`` for a squared symbol (float ``**`` calls ``pow``)."""

        def _print_Pow(self, expr, rational=False):
            if expr.exp == 2 and expr.base.is_Symbol:
                b = self._print(expr.base)
                return f"{b}*{b}"
            return super()._print_Pow(expr, rational=rational)

        def _print_Add(self, expr, order=None):
            # a positive term first: ``c - a*b`` rather than ``-a*b + c`` (saves a negation)
            terms = list(self._as_ordered_terms(expr, order=order))
            first = next((t for t in terms if not t.could_extract_minus_sign()), None)
            if first is not None:
                terms.remove(first)
                terms.insert(0, first)
            prec = precedence(expr)
            out = []
            for term in terms:
                t = self._print(term)
                sign = "+"
                if t.startswith("-"):
                    sign, t = "-", t[1:]
                if precedence(term) < prec:
                    t = f"({t})"
                out += [sign, t]
            sign = out.pop(0)
            return ("-" if sign == "-" else "") + " ".join(out)

    return Printer({"fully_qualified_modules": False}).doprint


def _function(pr, name, args, doc, body, groups, prologue=(), as_lists=False):
    """Source lines of one closure returning the tuples (or lists) of symbols ``groups``."""
    lines = ["", f"    def {name}({', '.join(args)}):", *doc, *(f"        {p}" for p in prologue)]
    # keep only the body lines this function's outputs need (transitively)
    need = {str(s) for g in groups for s in g}
    keep = []
    for sym, expr in reversed(body):
        targets = sym if isinstance(sym, tuple) else (sym,)
        if any(str(s) in need for s in targets):
            keep.append((sym, expr))
            need |= {str(s) for s in expr.free_symbols}
    for sym, expr in reversed(keep):
        if isinstance(expr, _Call):
            lines.append(f"        {', '.join(map(str, sym))} = {expr.source(pr)}")
        else:
            lines.append(f"        {sym} = {pr(expr)}")
    if as_lists:
        lines.append("        return (")
        for g in groups:
            lines.append("            [" + ", ".join(str(s) for s in g) + "],")
        lines.append("        )")
        return lines
    if len(groups) == 1:
        lines.append("        return (" + ", ".join(str(s) for s in groups[0]) + ")")
        return lines
    lines.append("        return (")
    for g in groups:
        lines.append("            (" + ", ".join(str(s) for s in g) + ",),")
    lines.append("        )")
    return lines


def generate() -> str:
    """The source text of ``robot/_terms.py``."""
    sp, args, outs, (phi, base_rates) = _build()
    param_syms = [sp.Symbol(n, real=True) for n in PARAMS]
    prog, groups, (tau, f) = _program(sp, args, outs)
    rk4 = [_rk4(sp, prog, args, tau, f, phi, base_rates, env) for env in (False, True)]
    consts, (body, *rk4_bodies) = _hoist(sp, [prog, *(r[0] for r in rk4)], param_syms)
    pr = _printer(sp)
    state = [str(a) for a in args]
    lines = [
        '"""Generated by ``python -m robot.codegen``; do not edit by hand."""',
        "",
        "from math import cos, sin, sqrt",
        "from types import SimpleNamespace",
        "",
        "",
        "def bind(P):",
        '    """The reduced-dynamics functions of one parameter set, as closures over its',
        "    parameter-only subexpressions (computed here, once).",
        "",
        "    ``P`` is the parameter tuple in the order of ``robot.codegen.PARAMS``. Every",
        "    function takes ``a1, a2``, the link angles relative to the heading",
        "    (``theta_i - phi``), and ``z0..z3``, the independent velocities, and works in the",
        "    base frame: ``H`` and ``h`` do not depend on the heading; ``J``, ``Jdot zdot`` and",
        "    ``W`` are to be rotated by ``phi`` into the world frame.",
        '    """',
        "    " + ", ".join(PARAMS) + " = P",
    ]
    for sym, expr in consts:
        lines.append(f"    {sym} = {pr(expr)}")
    lines += _function(pr, "terms", state, [
        '        """``(H (10: upper triangle, row-major), h = C zdot + g (4), J (8, row-major),',
        '        Jdot zdot (2), (ee - C (2), ee velocity J zdot (2)))``."""',
    ], body, groups["terms"])
    lines += _function(pr, "control_terms", state, [
        '        """``terms`` and ``(W00, W01, W11)``, the upper triangle of',
        '        ``W = (J H^-1 J^T)^-1``."""',
    ], body, groups["control_terms"])
    lines += _function(pr, "plant_accel", state + [str(t) for t in tau] + [str(s) for s in f], [
        '        """``zddot`` (4) solving ``H zddot = tau + J^T f - h``; ``tau`` (4) are the',
        '        generalized forces, ``f = (fx, fy)`` the end-effector force in the base frame."""',
    ], body, groups["plant_accel"])
    for (_, rk_args, rk_out), rk_body, env in zip(rk4, rk4_bodies, (False, True)):
        q_names, rest = rk_args[:7], rk_args[7:]
        doc = [
            '        """One classical Runge-Kutta step of ``dt`` (s) from the extended',
            '        coordinates ``q`` (7) and velocities ``z`` (4) under the generalized forces',
            '        ``tau`` and the world-frame end-effector force ``(Fx, Fy)``, both held;',
            '        returns the new ``q`` and ``z`` as lists. The four stages are',
            '        ``plant_accel`` inlined.',
        ]
        if env:
            doc += [
                "",
                "        ``force(t, (x, y), (vx, vy)) -> (fx, fy)`` adds a world-frame",
                "        end-effector force of the time and the end-effector position and",
                "        velocity, evaluated at every stage (``t0``: the time at the start of the",
                "        step).",
            ]
        doc[-1] += '"""'
        lines += _function(pr, "rk4_step_env" if env else "rk4_step", ["q", "z", *rest[4:]],
                           doc, rk_body, [rk_out[:7], rk_out[7:]],
                           prologue=[", ".join(q_names) + " = q", ", ".join(rest[:4]) + " = z"],
                           as_lists=True)
    lines += [
        "",
        "    return SimpleNamespace(terms=terms, control_terms=control_terms, "
        "plant_accel=plant_accel,",
        "                           rk4_step=rk4_step, rk4_step_env=rk4_step_env)",
    ]
    return "\n".join(lines) + "\n"


def main() -> int:
    from robot import codegen_c

    source = generate()
    TARGET.write_text(source)
    print(f"wrote {TARGET}")
    codegen_c.TARGET.write_text(codegen_c.generate_c(source))
    print(f"wrote {codegen_c.TARGET}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
