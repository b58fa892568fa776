"""One robot's decentralized controller node: its plan, its controller, its own sensors only.

The same object serves every time mode: called directly in ``inprocess`` mode, behind the bus
in the distributed modes. Each call returns the motor torques with the reference they track
(:class:`NodeOutput`), which the world records: what the controller itself tracked, from its
own model and state (a stateful strategy's included), not a copy recomputed elsewhere. A
node's :meth:`packed_reference` is the first half of its :meth:`command` (the reference, as
the kernel takes it), for the in-process batch (:mod:`fleet.sim.batch`), which computes every
robot's law in one call.
"""

from __future__ import annotations

import math
import os
import traceback
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path as FilePath
from typing import TYPE_CHECKING, Any

from robot.comms import PayloadReading, decode_down, encode_up
from robot.controller import Controller, ControllerKind, ControlOutput, Gains, Reference
from robot.kernel import REFERENCE, pack_reference
from robot.plan import TaskPlan
from robot.registry import is_builtin, user_frame
from robot.sharing import STRATEGIES, Strategy
from robot.trajectory import Path

if TYPE_CHECKING:
    from fleet.scenario.setup import RobotSetup

__all__ = ["NodeOutput", "NodeSetup", "RobotNode", "StrategyError", "TransportNode",
           "failure_message"]

Vec = tuple[float, float]


class StrategyError(RuntimeError):
    """A plugin strategy's reference that no controller can track (not finite)."""


def failure_message(name: str, tick: int, t: float, exc: BaseException) -> str:
    """One line for robot ``name``'s controller that raised ``exc`` at ``tick`` (its reading's
    time ``t``, s): what and where, the innermost line of the user's own code when the error is
    in a plugin (``FLEET_DEBUG=1`` adds the whole traceback)."""
    # a StrategyError says what and whose already
    where = None if isinstance(exc, StrategyError) else user_frame(exc)
    at = f" ({FilePath(where.filename).name}:{where.lineno}, in {where.name})" if where else ""
    text = (f"controller {name} failed at tick {tick} (t = {t:.3f} s): "
            f"{type(exc).__name__}: {exc}{at}")
    if os.environ.get("FLEET_DEBUG"):
        text += "\n" + "".join(traceback.format_exception(exc))
    return text


@dataclass(slots=True)
class NodeOutput:
    """One command of a node, for the reading at time ``t``: motor torques ``tau_m``
    (``[tau_R, tau_L, tau_1, tau_2]``, N m, after limits), whether a limit clipped them, and
    the reference they track (world frame): end-effector position ``x_d`` (m) and velocity
    ``xd_d`` (m/s), the force ``F_d`` (N) to exert on the environment, and the axle midpoint
    ``axle_d`` (m) of the base reference. Treated as immutable (not frozen: it is made every
    tick, and a frozen dataclass costs several times more to build)."""

    tau_m: tuple[float, float, float, float]
    saturated: bool
    x_d: Vec
    xd_d: Vec
    F_d: Vec
    axle_d: Vec
    extra: bytes = b""  # its estimates and message (robot.comms.encode_up)

    @classmethod
    def of(cls, out: ControlOutput, ref: Reference, extra: bytes = b"") -> NodeOutput:
        """The controller's output ``out`` for the reference ``ref``."""
        base = ref.base
        return cls(tuple(out.tau_m), out.saturated, tuple(ref.x_d), tuple(ref.xd_d),  # type: ignore[arg-type]
                   tuple(ref.F_d), (base.x, base.y), extra)  # type: ignore[arg-type]


@dataclass
class RobotNode:
    """Computes a robot's motor torques from its sensor reading and the shared plan."""

    name: str
    controller: Controller
    plan: TaskPlan

    def command(self, t: float, q: Sequence[float], zd: Sequence[float],
                F: tuple[float, float], extra: bytes = b"") -> NodeOutput:
        """Motor torques and their reference for the reading at time ``t`` (s): joint state
        ``q`` (7), ``zd`` (4) and the wrist force ``F`` (N, acting on the robot); ``extra``
        (what the world adds to a transport robot's reading) is not for it."""
        ref = self.plan.reference(t)
        return NodeOutput.of(self.controller.compute(t, q, zd, ref, F), ref)

    def packed_reference(self, t: float, q: Sequence[float], zd: Sequence[float],
                         F: tuple[float, float]) -> tuple[float, ...]:
        """The reference :meth:`command` tracks for the reading at ``t``, as
        :func:`robot.kernel.pack_reference` packs it (the plan's samples unpacked directly,
        without making the :class:`Reference`)."""
        plan = self.plan
        if type(plan) is not TaskPlan or type(plan.base).unicycle is not Path.unicycle:
            return pack_reference(plan.reference(t))
        (a, b), (c, d), (e, f) = plan.ee.sample(t)
        g, h = plan.force
        return (a, b, c, d, e, f, g, h, *plan.base.unicycle_values(t))


@dataclass
class TransportNode:
    """A robot of a cooperative transport: its force-sharing strategy turns the shared plan and
    its own measurements into its reference."""

    name: str
    controller: Controller
    strategy: Strategy
    relays: bool = False  # it measures the payload for the others (payload.sensors.to)
    # a plugin's strategy: its references are checked (a built-in one's are tested)
    checked: bool = field(init=False, default=False)
    # whether it hears or says anything besides its sensors and command (robot.comms)
    talks: bool = field(init=False, default=False)

    def __post_init__(self) -> None:
        kind = getattr(self.strategy, "kind", None)
        self.checked = not (isinstance(kind, str) and kind in STRATEGIES
                            and is_builtin(STRATEGIES.origin(kind)))
        comms = getattr(self.strategy, "comms", None)
        self.talks = bool(self.relays or self.strategy.estimates
                          or (comms is not None and comms.enabled))

    def command(self, t: float, q: Sequence[float], zd: Sequence[float],
                F: tuple[float, float], extra: bytes = b"") -> NodeOutput:
        """Motor torques and their reference for the reading at time ``t`` (s); ``F`` is the
        wrist (pin) force, ``extra`` what the world adds to the reading (the messages delivered
        to it, the payload measurement). The strategy sees the end-effector as the
        controller's model places it."""
        ee, ee_vel = self.controller.ee_state(q, zd)
        strategy = self.strategy
        if not (self.talks or extra):
            ref = strategy.reference(t, ee, ee_vel, F)
            if self.checked:
                self._check(t, pack_reference(ref))
            return NodeOutput.of(self.controller.compute(t, q, zd, ref, F), ref)
        relay = self._hear(extra)
        ref = strategy.reference(t, ee, ee_vel, F)
        if self.checked:
            self._check(t, pack_reference(ref))
        return NodeOutput.of(self.controller.compute(t, q, zd, ref, F), ref, self._say(relay))

    def _hear(self, extra: bytes) -> PayloadReading | None:
        """Hand the strategy what the world added to its reading; the payload measurement it
        is to relay (None: none)."""
        strategy = self.strategy
        down = decode_down(extra)
        relayed = strategy.comms.deliver(down.delivered)
        own = down.payload
        if own is not None:
            strategy.payload = own
            return own if self.relays else None
        if relayed is not None and (strategy.payload is None or relayed.t > strategy.payload.t):
            strategy.payload = relayed
        return None

    def _say(self, relay: PayloadReading | None) -> bytes:
        """What this robot adds to its command: its estimates and its message."""
        strategy = self.strategy
        names = strategy.estimates
        est: tuple[float, ...] = ()
        if names:
            est = tuple(float(v) for v in strategy.estimate())
            if len(est) != len(names):
                raise StrategyError(f"strategy {strategy.kind!r} estimated {len(est)} values "
                                    f"for its {len(names)} estimates {list(names)}")
        return encode_up(est, strategy.comms.take(relay))

    def packed_reference(self, t: float, q: Sequence[float], zd: Sequence[float],
                         F: tuple[float, float]) -> tuple[float, ...]:
        """(Not for a node that :attr:`talks`: the batch leaves those out.) The reference
        :meth:`command` tracks for this reading, as
        :func:`robot.kernel.pack_reference` packs it (a stateful strategy steps on: call it
        once per reading, in place of :meth:`command`)."""
        ee, ee_vel = self.controller.ee_state(q, zd)
        out = pack_reference(self.strategy.reference(t, ee, ee_vel, F))
        if self.checked:
            self._check(t, out)
        return out

    def _check(self, t: float, packed: tuple[float, ...]) -> None:
        try:
            ok = math.isfinite(math.fsum(packed))
        except (TypeError, OverflowError):
            ok = False
        if not ok:
            names = ("x_d", "xd_d", "xdd_d", "F_d", "base")
            bad = [n for n in names
                   if not all(isinstance(x, float) and math.isfinite(x)
                              for x in packed[REFERENCE.slice(n)])]
            kind = self.strategy.kind
            label = STRATEGIES.plugin(kind) if kind in STRATEGIES else None
            raise StrategyError(f"strategy {kind!r}{f' ({label})' if label else ''} returned a "
                                f"reference that is not finite at t = {t:.6g} s "
                                f"({', '.join(bad)})")


@dataclass(frozen=True)
class NodeSetup:
    """What one robot's controller node is built from, and nothing else of the scenario: its
    robot ``kind``, the controller's ``model`` of it, ``gains``, ``torque_limits`` and
    controller kind ``law``, and its own ``task`` or, in a transport, its ``strategy``
    (unbound) with what it knows (``context``) and whether it ``relays`` the payload
    measurement. Plain objects of ``robot`` (a plugin's strategy included), so it pickles: the
    supervisor compiles it from the validated scenario and a controller process builds its
    node from it without the scenario schema (:mod:`fleet.runtime.robot_process`). The
    in-process runner builds its nodes through it too: one way to build a node."""

    name: str
    kind: str
    model: Any
    gains: Gains
    torque_limits: tuple[float, float, float, float] | None
    law: ControllerKind
    task: TaskPlan | None = None
    strategy: Strategy | None = None
    context: Any = None  # robot.sharing.SharingContext, in a transport
    relays: bool = False

    @classmethod
    def of(cls, r: RobotSetup, relays: bool = False) -> NodeSetup:
        """Robot ``r``'s (of a compiled setup) node setup."""
        return cls(r.name, r.kind, r.model, r.gains, r.torque_limits, r.law, r.task,
                   r.strategy, r.context, relays)

    def controller(self) -> Controller:
        """A fresh controller, as :meth:`fleet.scenario.setup.RobotSetup.controller` makes it:
        its kind's for a robot of another kind than the WMM, else of its controller kind."""
        if self.kind != "wmm":
            from robot.kind import KINDS

            return KINDS[self.kind].controller(self.model, self.gains, self.torque_limits)
        return self.law.make(self.model, self.gains, self.torque_limits)

    def build(self) -> RobotNode | TransportNode:
        """A fresh node: its controller, then (a transport) its strategy bound to what it
        knows (a new one each call: it may keep state)."""
        controller = self.controller()
        if self.strategy is not None:
            assert self.context is not None
            return TransportNode(self.name, controller, self.strategy.bind(self.context),
                                 relays=self.relays)
        assert self.task is not None, "neither a task nor a strategy"
        return RobotNode(self.name, controller, self.task)
