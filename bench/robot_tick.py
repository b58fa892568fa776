"""Benchmark: the cost of one robot tick, against Pinocchio computing the dynamics terms.

Not a test. One robot tick is one ``Plant.step(state, tau_m, dt=1e-3)`` plus one
``RedundancyController.compute(t, q, zd, ref, F)``, timed tick by tick over a real closed-loop
run (the paper's test 1: end-effector on a sine path, base on a line). For scale, Pinocchio
computes the mass matrix (``crba``), the nonlinear effects (``nonLinearEffects``) and the
end-effector Jacobian (``computeFrameJacobian``) of the same robot, built as a holonomic
kinematic tree with the same inertial parameters, at the same states.

Before timing, the script checks that the two models are the same robot: on the constraint
manifold (``qdot = S(q) zdot``) the Pinocchio kinetic energy ``1/2 v^T M v`` equals
``WMM.kinetic_energy``, and likewise the projected terms ``S^T M S = H``,
``S^T (M Sdot zdot + nle + damping) = C zdot + g`` and ``J_pin S = J``.

The measurements are interleaved: every round times each kind once over the same states, in an
order that rotates from round to round, so a burst of load on the machine hits all kinds alike.
Each round gives a median and a 90th percentile per kind; the table shows their medians over the
rounds.

    python bench/robot_tick.py [--rounds 20] [--ticks 2000]
"""

from __future__ import annotations

import argparse
import datetime
import math
import platform
import statistics
import time

import numpy as np
import pinocchio as pin

import robot.controller as rc
import robot.ik
import robot.trajectory as tr
from robot.model import WMM, WMMParams
from robot.plant import Plant, PlantState

DT = 1e-3  # s, the control and plant period
TARGET_US = 50.0  # per robot tick


# ---------------------------------------------------------------- the same robot in Pinocchio
def pinocchio_model(p: WMMParams) -> tuple[pin.Model, int]:
    """The WMM as a holonomic kinematic tree (gravity off: the robot moves in the floor plane).

    Joints, in this order: ``PX, PY, RZ`` carry the base (mass ``m_c``, yaw inertia ``I_c`` at
    C); two ``RY`` wheel joints at ``(-d, -b)`` (right) and ``(-d, +b)`` (left) in the base
    frame, each wheel of mass ``m_w`` with spin inertia ``I_w`` and, as in the project's model,
    no yaw inertia; link 1 on ``RZ`` at the mount ``(L_a, 0)``; link 2 on ``RZ`` at ``(L1, 0)``
    of link 1. The ``ee`` frame sits at ``(L2, 0)`` of link 2. Link inertias are about their
    centres of mass, which lie on the link axes at ``Lcm1`` and ``Lcm2``.

    Returns the model and the id of the ``ee`` frame.
    """
    model = pin.Model()
    model.gravity = pin.Motion.Zero()
    eye, origin = pin.SE3.Identity(), np.zeros(3)

    def at(x: float, y: float = 0.0) -> pin.SE3:
        return pin.SE3(np.eye(3), np.array([x, y, 0.0]))

    def yaw_inertia(m: float, x_cm: float, izz: float) -> pin.Inertia:
        return pin.Inertia(m, np.array([x_cm, 0.0, 0.0]), np.diag([0.0, 0.0, izz]))

    jx = model.addJoint(0, pin.JointModelPX(), eye, "base_x")
    jy = model.addJoint(jx, pin.JointModelPY(), eye, "base_y")
    jb = model.addJoint(jy, pin.JointModelRZ(), eye, "base_yaw")
    model.appendBodyToJoint(jb, yaw_inertia(p.m_c, 0.0, p.I_c), eye)
    for name, side in (("wheel_R", -1.0), ("wheel_L", 1.0)):
        jw = model.addJoint(jb, pin.JointModelRY(), at(-p.d, side * p.b), name)
        wheel = pin.Inertia(p.m_w, origin, np.diag([0.0, p.I_w, 0.0]))
        model.appendBodyToJoint(jw, wheel, eye)
    j1 = model.addJoint(jb, pin.JointModelRZ(), at(p.L_a), "joint_1")
    model.appendBodyToJoint(j1, yaw_inertia(p.m1, p.Lcm1, p.I1), eye)
    j2 = model.addJoint(j1, pin.JointModelRZ(), at(p.L1), "joint_2")
    model.appendBodyToJoint(j2, yaw_inertia(p.m2, p.Lcm2, p.I2), eye)
    ee = model.addFrame(pin.Frame("ee", j2, 0, at(p.L2), pin.FrameType.OP_FRAME))
    return model, ee


# Pinocchio's coordinates are the project's with RELATIVE joint angles:
# [x_c, y_c, phi, theta_R, theta_L, theta_1 - phi, theta_2 - theta_1] = REL @ q.
REL = np.eye(7)
REL[5, 2] = -1.0
REL[6, 5] = -1.0


def to_pinocchio(wmm: WMM, q: np.ndarray, zd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pinocchio ``(q, v)`` of the project's state ``(q, zdot)`` (feasible: ``v = REL S zdot``)."""
    return REL @ q, REL @ (wmm.S(q) @ zd)


def cross_check(p: WMMParams, states: list[tuple[np.ndarray, np.ndarray]]) -> dict[str, float]:
    """Largest relative disagreements between the two models over ``states``; asserts them."""
    wmm = WMM(p)
    model, ee = pinocchio_model(p)
    data = model.createData()
    damping = np.diag([0.0, 0.0, 0.0, p.c_R, p.c_L, p.c1, p.c2])  # on the relative joint rates
    worst = {"kinetic energy": 0.0, "H = S^T M S": 0.0, "h = C zdot + g": 0.0, "J": 0.0}

    def rel(a: np.ndarray | float, b: np.ndarray | float) -> float:
        a, b = np.asarray(a), np.asarray(b)
        return float(np.max(np.abs(a - b)) / max(1.0, float(np.max(np.abs(b)))))

    for q, zd in states:
        qp, vp = to_pinocchio(wmm, q, zd)
        Sp = REL @ wmm.S(q)
        M = pin.crba(model, data, qp)
        M = np.triu(M) + np.triu(M, 1).T  # crba fills the upper triangle only
        nle = pin.nonLinearEffects(model, data, qp, vp)
        Jp = pin.computeFrameJacobian(model, data, qp, ee, pin.LOCAL_WORLD_ALIGNED)[:2]
        H, C, g = wmm.reduced(q, zd)
        h_pin = Sp.T @ (M @ (REL @ wmm.Sdot(q, zd) @ zd) + nle + damping @ vp)
        for key, a, b in (
            ("kinetic energy", 0.5 * vp @ M @ vp, wmm.kinetic_energy(q, zd)),
            ("H = S^T M S", Sp.T @ M @ Sp, H),
            ("h = C zdot + g", h_pin, C @ zd + g),
            ("J", Jp @ Sp, wmm.J(q)),
        ):
            worst[key] = max(worst[key], rel(a, b))
    assert worst["kinetic energy"] <= 1e-12, worst
    assert max(worst.values()) <= 1e-10, worst
    return worst


# ---------------------------------------------------------------- the closed-loop run
class Test1:
    """The paper's test 1 with default parameters and gains, references precomputed."""

    def __init__(self, ticks: int) -> None:
        self.params = WMMParams()
        ee = tr.Sine((0.0, 0.0), 1.0, 0.25, 1.0)
        base = tr.Line((0.0, 0.0), (1.0, 0.0))
        self.q0 = robot.ik.initial_q(self.params, (0.0, 0.0), 0.0, (0.0, 0.0))
        self.refs = []
        for k in range(ticks):
            t = k * DT
            x_d, xd_d, xdd_d = ee.sample(t)
            self.refs.append(rc.Reference(x_d, xd_d, xdd_d, (0.0, 0.0), base.unicycle(t)))

    def run(self) -> tuple[list[int], list[int], list[PlantState]]:
        """One closed-loop run from rest: per-tick ``(compute ns, step ns)`` and the states at
        which the controller ran."""
        plant = Plant(self.params)
        ctrl = rc.RedundancyController(self.params)
        compute, step = ctrl.compute, plant.step
        clock = time.perf_counter_ns
        state = PlantState.at_rest(self.q0)
        t_compute, t_step, states = [], [], []
        zero = (0.0, 0.0)
        for k, ref in enumerate(self.refs):
            states.append(state)
            t0 = clock()
            out = compute(k * DT, state.q, state.zd, ref, zero)
            t1 = clock()
            state = step(state, out.tau_m, DT)
            t2 = clock()
            t_compute.append(t1 - t0)
            t_step.append(t2 - t1)
        return t_compute, t_step, states


def time_pinocchio(model: pin.Model, ee: int, pin_states: list[tuple[np.ndarray, np.ndarray]]
                   ) -> tuple[list[int], list[int]]:
    """Per state: ns for ``crba + nonLinearEffects + computeFrameJacobian``, and for
    ``computeAllTerms`` (which also fills every joint Jacobian, the centroidal terms...)."""
    data = model.createData()
    crba, nle, jac, all_terms = (pin.crba, pin.nonLinearEffects, pin.computeFrameJacobian,
                                 pin.computeAllTerms)
    frame = pin.LOCAL_WORLD_ALIGNED
    clock = time.perf_counter_ns
    three, allt = [], []
    for qp, vp in pin_states:
        t0 = clock()
        crba(model, data, qp)
        nle(model, data, qp, vp)
        jac(model, data, qp, ee, frame)
        t1 = clock()
        all_terms(model, data, qp, vp)
        t2 = clock()
        three.append(t1 - t0)
        allt.append(t2 - t1)
    return three, allt


def time_our_terms(p: WMMParams, states: list[PlantState]) -> list[int]:
    """Per state: ns for ``FastDynamics.terms`` (H, h, J, Jdot zdot, ee, ee velocity), the
    project's counterpart of the Pinocchio calls, on the lists the controller works on."""
    terms = Plant(p).dyn.terms
    lists = [(s.q.tolist(), s.zd.tolist()) for s in states]
    clock = time.perf_counter_ns
    out = []
    for q, zd in lists:
        t0 = clock()
        terms(q, zd)
        out.append(clock() - t0)
    return out


def p90(xs: list[float]) -> float:
    return statistics.quantiles(xs, n=10)[-1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=20, help="interleaved rounds")
    parser.add_argument("--ticks", type=int, default=2000,
                        help="robot ticks per round (2000 = the first 2 s of test 1)")
    args = parser.parse_args()

    test = Test1(args.ticks)
    wmm = WMM(test.params)
    model, ee = pinocchio_model(test.params)
    _, _, states = test.run()  # warm-up, and the states every kind is timed at
    sample = [(s.q, s.zd) for s in states[:: max(1, len(states) // 200)]]
    worst = cross_check(test.params, sample)
    pin_states = [to_pinocchio(wmm, s.q, s.zd) for s in states]

    kinds = ("tick", "step", "compute", "our terms", "pin 3 calls", "pin computeAllTerms")
    per_round: dict[str, list[tuple[float, float]]] = {k: [] for k in kinds}

    def summarize(kind: str, ns: list[int]) -> None:
        us = [x / 1e3 for x in ns]
        per_round[kind].append((statistics.median(us), p90(us)))

    def ours() -> None:
        t_compute, t_step, _ = test.run()
        summarize("tick", [a + b for a, b in zip(t_compute, t_step)])
        summarize("step", t_step)
        summarize("compute", t_compute)

    def pinocchio() -> None:
        three, allt = time_pinocchio(model, ee, pin_states)
        summarize("pin 3 calls", three)
        summarize("pin computeAllTerms", allt)

    def terms() -> None:
        summarize("our terms", time_our_terms(test.params, states))

    jobs = [ours, pinocchio, terms]
    for r in range(args.rounds):
        for job in jobs[r % 3:] + jobs[: r % 3]:
            job()

    def med(kind: str, i: int) -> float:
        return statistics.median(x[i] for x in per_round[kind])

    label = {
        "tick": "robot tick: Plant.step + RedundancyController.compute",
        "step": "  Plant.step (RK4, 4 derivative evaluations)",
        "compute": "  RedundancyController.compute",
        "our terms": "FastDynamics.terms (H, h, J, Jdot zdot, ee, ee vel)",
        "pin 3 calls": "pinocchio crba + nonLinearEffects + computeFrameJacobian",
        "pin computeAllTerms": "pinocchio computeAllTerms (M, nle, all Jacobians, com...)",
    }
    now = datetime.datetime.now().astimezone().strftime("%Y-%m-%d %H:%M %Z")
    print(f"robot_tick benchmark, {now}, Python {platform.python_version()}, "
          f"numpy {np.__version__}, pinocchio {pin.__version__}, {args.rounds} rounds x "
          f"{args.ticks} ticks of test 1, dt = {DT * 1e3:g} ms")
    print()
    print("cross-check on the constraint manifold, pinocchio vs robot.model.WMM "
          f"({len(sample)} states of the run), largest relative difference:")
    for key, val in worst.items():
        print(f"  {key:<16} {val:.1e}")
    print()
    width = max(len(s) for s in label.values())
    print(f"{'':<{width}}  median us   p90 us")
    for kind in kinds:
        print(f"{label[kind]:<{width}}  {med(kind, 0):9.2f} {med(kind, 1):8.2f}")
    print()
    tick, pin3, ours_terms = med("tick", 0), med("pin 3 calls", 0), med("our terms", 0)
    print(f"ratio robot tick / pinocchio terms:        {tick / pin3:6.1f}")
    print(f"ratio FastDynamics.terms / pinocchio terms: {ours_terms / pin3:6.1f}")
    verdict = "meets" if tick <= TARGET_US else "misses"
    print(f"robot tick median {tick:.1f} us {verdict} the {TARGET_US:g} us target "
          f"({tick / TARGET_US * 100:.0f} % of it); "
          f"round medians spread {min(x[0] for x in per_round['tick']):.1f}"
          f"..{max(x[0] for x in per_round['tick']):.1f} us")
    assert math.isfinite(tick)


if __name__ == "__main__":
    main()
