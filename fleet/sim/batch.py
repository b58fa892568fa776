"""The in-process controllers as one batch: every robot's reference, then one kernel call for
all robots' laws, the commands left in arrays.

:class:`BatchLink` is the :class:`fleet.sim.loop.InProcessLink` of a run whose controllers all
live in this process. Per tick it computes every robot's reference into one array: the
built-in plans and strategies together in array form (:class:`robot.ref_batch.ReferenceBatch`),
the others (a plugin's, a stateful one, which steps on as in
:meth:`~fleet.sim.node.TransportNode.command`) from each robot's node; then it computes every
robot's law in one :class:`robot.kernel.ControllerArrays` call; the motor torques, the
saturation flags and the references stay in arrays (:attr:`BatchLink.tau`,
:attr:`BatchLink.saturated`, :attr:`BatchLink.ref`), which the loop's batched tick records and
applies directly (:meth:`fleet.sim.world.World.record_batch`,
:meth:`~fleet.sim.world.World.advance_array`).
Robot for robot the commands are those of :meth:`node.command
<fleet.sim.node.RobotNode.command>`, bit for bit: the same reference numbers into the same law
(the kernel's batch equals its single calls).

What is not regular goes the general way, with the same bits: a tick whose readings do not
reach every robot (a fault, an injection, the channel) or are not all of one time (the
channel's delays) calls the nodes one by one
(:meth:`InProcessLink.send`); a reference or a law that raises, or a torque that is not finite,
leaves the tick's answers as :class:`~fleet.sim.loop.Answer` objects and faults for
:meth:`gather`, computed robot by robot from the references already made (a stateful strategy
is not stepped twice).
"""

from __future__ import annotations

import struct
import sys
from collections.abc import Mapping, Sequence
from itertools import chain
from typing import Any, ClassVar

import numpy as np

from fleet.sim.bank import BATCH_FROM
from fleet.sim.guard import RUNAWAY
from fleet.sim.loop import Answer, InProcessLink
from fleet.sim.node import RobotNode, TransportNode, failure_message
from fleet.sim.status import CommandStatus
from robot.controller import RedundancyController, unpack_reference
from robot.kernel import REF_SIZE, REFERENCE, ControllerArrays
from robot.kinds.wmm import WMMKind
from robot.ref_batch import ReferenceBatch

__all__ = ["BatchLink", "KindsLink"]

_OK, _SAT = int(CommandStatus.OK), int(CommandStatus.SATURATED)
# where the 2-vectors a command reports start in the packed reference (the axle's: the base's)
_X_D, _XD_D, _F_D, _BASE_XY = (REFERENCE.offset(k) for k in ("x_d", "xd_d", "F_d", "base_xy"))


def _source(node: Any) -> Any:
    """What computes a node's reference, for :class:`robot.ref_batch.ReferenceBatch`: a
    :class:`RobotNode`'s plan, a :class:`TransportNode`'s strategy (not a plugin's, whose
    references the node checks), None otherwise (the node's own
    :meth:`~TransportNode.packed_reference`)."""
    if type(node) is RobotNode:
        return node.plan
    if type(node) is TransportNode and not node.checked:
        return node.strategy
    return None


class BatchLink(InProcessLink):
    """The nodes of robots ``names`` (robot order; every node has a ``controller`` and a
    ``packed_reference``) computed as one batch; see the module docstring."""

    batched = True  # the loop's batched tick may call compute() instead of send()

    @staticmethod
    def takes(nodes: Mapping[str, Any]) -> bool:
        """Whether every node is one the batch computes as its :meth:`command` would: a
        :class:`~fleet.sim.node.RobotNode` or :class:`~fleet.sim.node.TransportNode` whose
        ``command`` and ``packed_reference`` are its class's own (a node wrapped or patched,
        as a test does, is called as it is, one by one) and whose controller is the paper's
        (a plugin's controller kind computes its own law), and which neither hears nor says
        anything besides its sensors and command (:attr:`TransportNode.talks`)."""
        return bool(nodes) and all(
            type(node) in (RobotNode, TransportNode) and "command" not in vars(node)
            and "packed_reference" not in vars(node)
            and type(node.controller) is RedundancyController
            and not getattr(node, "talks", False) for node in nodes.values())

    def __init__(self, nodes: Mapping[str, Any], names: Sequence[str]) -> None:
        super().__init__(nodes)
        self.names = list(names)
        order = [nodes[n] for n in self.names]
        self.arrays = ControllerArrays([node.controller for node in order])
        self._packers = [node.packed_reference for node in order]
        # the built-in plans and strategies in array form, all robots at once; the others
        # (a plugin's, a stateful one's) robot by robot
        self._refs: ReferenceBatch | None = ReferenceBatch(
            [_source(node) for node in order]) if order else None
        if self._refs is not None and not self._refs.batched:
            self._refs = None
        generic = range(len(order)) if self._refs is None else self._refs.generic
        # a node whose reference reads the state (a strategy) gets it as lists
        self._needs_state = any(not hasattr(order[i], "plan") for i in generic)
        n = len(self.names)
        # the references written into their array by one struct call (numpy's conversion of
        # a list costs several times more); the buffer is the array's own
        self._pack_refs = struct.Struct(f"<{n * REF_SIZE}d").pack_into
        self._ref_bytes = memoryview(self.arrays.ref.data).cast("B") if n else None
        self.tau = self.arrays.out[:, :4]  # views of the law's output, rows in robot order
        self._sat = self.arrays.out[:, 8]
        self.ref = self.arrays.ref
        self.tau_rows: list[list[float]] = []  # tau as lists, once the law has run
        self.tick = -1  # the tick of the arrays' commands
        self.complete = False  # every robot's command of :attr:`tick` is in the arrays, usable
        self._kept = (np.zeros((n, WMMKind.n_u)), np.zeros(n), np.zeros((n, REF_SIZE)))
        self._kept_tick = -1
        self._dicts = True  # whether the answers of the tick are in InProcessLink's dicts

    @property
    def saturated(self) -> np.ndarray:
        """Whether a torque limit clipped robot ``i``'s command (n,) booleans."""
        return self._sat != 0.0

    # ------------------------------------------------------------------ general
    def send(self, tick: int, readings: Mapping[str, Any], active: list[str]) -> None:
        if not active or len(active) != len(self.names):  # not every robot asked: one by one
            self.complete, self._dicts = False, True
            super().send(tick, readings, active)
            return
        rs = [readings[n] for n in self.names]
        t = rs[0].t
        if any(r.t != t for r in rs):  # readings of different times (a channel's delays)
            self.complete, self._dicts = False, True
            super().send(tick, readings, active)
            return
        a = self.arrays
        a.q[:] = [r.q for r in rs]
        a.z[:] = [r.zd for r in rs]
        a.F[:] = [r.F for r in rs]
        self._compute(tick, t, [r.q for r in rs], [r.zd for r in rs],
                      [r.F for r in rs])
        if self.complete:
            self._answers, self._faults = self._answer_dicts(), {}
        self._dicts = True

    def gather(self, tick: int, active: list[str]) -> tuple[dict[str, Answer], dict[str, str]]:
        if not self._dicts:
            self._answers, self._faults = self._answer_dicts(), {}
            self._dicts = True
        return self._answers, self._faults

    # ------------------------------------------------------------------ batched
    def compute(self, tick: int, t: float, q: np.ndarray | Sequence[Sequence[float]],
                zd: np.ndarray | Sequence[Sequence[float]],
                F: np.ndarray | Sequence[Sequence[float]] | None) -> bool:
        """Every robot's command for the noiseless reading of ``tick`` (time ``t``, s): the
        true ``q`` (n, 7), ``zd`` (n, 4) and wrist forces ``F`` (n, 2, N; None: all zero).
        Returns :attr:`complete`; if False, :meth:`gather` has the answers and faults."""
        a = self.arrays
        a.q[:] = q
        a.z[:] = zd
        if F is None:
            a.F.fill(0.0)
        else:
            a.F[:] = F
        if self._needs_state:
            qs, zs = a.q.tolist(), a.z.tolist()
            Fs = [(f[0], f[1]) for f in a.F.tolist()]
        else:
            qs = zs = Fs = None  # type: ignore[assignment]
        self._compute(tick, t, qs, zs, Fs)
        self._dicts = not self.complete
        return self.complete

    def keep(self) -> None:
        """Keep the arrays' commands (of a complete tick) for :meth:`kept_answers`: the
        newest good command of every robot, should a later tick need them as answers."""
        tau, sat, ref = self._kept
        tau[:] = self.tau
        sat[:] = self._sat
        ref[:] = self.ref
        self._kept_tick = self.tick

    def kept_answers(self) -> dict[str, Answer]:
        """The commands :meth:`keep` kept, as answers (empty if none was kept)."""
        if self._kept_tick < 0:
            return {}
        tau, sat, ref = self._kept
        return self._answers_of(self._kept_tick, tau, sat, ref)

    # ------------------------------------------------------------------ inside
    def _compute(self, tick: int, t: float, qs: Sequence[Any] | None,
                 zs: Sequence[Any] | None, Fs: Sequence[Any] | None) -> None:
        self.tick = tick
        refs = self._refs
        if refs is not None:
            try:
                refs.fill(t, self.ref)
            except Exception:  # robot by robot below, each failure its robot's
                if qs is None:  # a strategy reads the state: as lists, as the general path has
                    a = self.arrays
                    qs, zs = a.q.tolist(), a.z.tolist()
                    Fs = [(f[0], f[1]) for f in a.F.tolist()]
            else:
                return self._generic(tick, t, qs, zs, Fs, refs.generic)
        flat: list[float] = []
        failed: dict[str, str] = {}
        if qs is None:  # plans only (no state): all at once, robot by robot if one raises
            try:
                flat = list(chain.from_iterable([p(t, None, None, None) for p in self._packers]))
            except Exception:
                flat = []
            else:
                return self._laws(tick, t, flat, failed)
        for i, pack in enumerate(self._packers):
            try:
                row = pack(t, qs[i], zs[i], Fs[i]) if qs is not None and zs is not None \
                    and Fs is not None else pack(t, None, None, None)
            except Exception as e:  # a failing controller is a fault of its robot, not the run's
                name = self.names[i]
                print(failure_message(name, tick, t, e), file=sys.stderr)
                failed[name] = "error"
                row = (np.nan,) * REF_SIZE
            flat.extend(row)
        self._laws(tick, t, flat, failed)

    def _generic(self, tick: int, t: float, qs: Sequence[Any] | None,
                 zs: Sequence[Any] | None, Fs: Sequence[Any] | None, rows: Sequence[int]
                 ) -> None:
        """The references of robots ``rows`` (those without an array form) one by one into
        the reference array, which holds the others' already; then the laws."""
        failed: dict[str, str] = {}
        ref = self.ref
        for i in rows:
            try:
                row = self._packers[i](t, qs[i], zs[i], Fs[i]) if qs is not None \
                    and zs is not None and Fs is not None else \
                    self._packers[i](t, None, None, None)
                ref[i] = row
            except Exception as e:  # a failing controller is a fault of its robot
                name = self.names[i]
                print(failure_message(name, tick, t, e), file=sys.stderr)
                failed[name] = "error"
                ref[i] = np.nan
        self._laws(tick, t, None, failed)

    def _laws(self, tick: int, t: float, flat: list[float] | None,
              failed: dict[str, str]) -> None:
        """The laws of every robot for the references ``flat`` (robot after robot, ``REF_SIZE``
        each; None: in the reference array already), the robots in ``failed`` faulted
        already."""
        if flat is not None:
            self._pack_refs(self._ref_bytes, 0, *flat)  # type: ignore[arg-type]  # n > 0 here
        a = self.arrays
        if not failed:
            try:
                a.compute(t)
            except Exception:
                failed = {}
            else:
                # torques as lists once (the record takes them so); regular if every one is
                # within the guard's bound (beyond it, or not finite: the general path, which
                # faults a bad command or stops a diverged run, as it would have)
                self.tau_rows = rows = self.tau.tolist()
                if len(rows) < 16:
                    ok = all(-RUNAWAY <= x <= RUNAWAY for r in rows for x in r)
                else:
                    ok = bool(np.abs(self.tau).max() <= RUNAWAY)
                if ok:
                    self.complete = True
                    return
                self.complete = False
                self._answers, self._faults = self._answer_dicts(), {}
                return
        # robot by robot from the references made: the same law, each failure its robot's
        self.complete = False
        answers: dict[str, Answer] = {}
        q, z, F, ref = a.q.tolist(), a.z.tolist(), a.F.tolist(), a.ref.tolist()
        for i, name in enumerate(self.names):
            if name in failed:
                continue
            r = ref[i]
            reference = unpack_reference(r)
            try:
                out = self.nodes[name].controller.compute(t, q[i], z[i], reference,
                                                          (F[i][0], F[i][1]))
            except Exception as e:
                print(failure_message(name, tick, t, e), file=sys.stderr)
                failed[name] = "error"
                continue
            status = _SAT if out.saturated else _OK
            x, v, f, p = _X_D, _XD_D, _F_D, _BASE_XY
            answers[name] = Answer(tick, tuple(out.tau_m), (r[x], r[x + 1]), (r[v], r[v + 1]),
                                   (r[f], r[f + 1]), (r[p], r[p + 1]), status)
        self._answers, self._faults = answers, failed

    def _answer_dicts(self) -> dict[str, Answer]:
        return self._answers_of(self.tick, self.tau, self._sat, self.ref)

    def _answers_of(self, tick: int, tau: np.ndarray, sat: np.ndarray, ref: np.ndarray
                    ) -> dict[str, Answer]:
        a, b, c, d = _X_D, _XD_D, _F_D, _BASE_XY
        return {name: Answer(tick, tuple(ta), (r[a], r[a + 1]), (r[b], r[b + 1]),
                             (r[c], r[c + 1]), (r[d], r[d + 1]), _SAT if s else _OK)
                for name, ta, s, r in zip(self.names, tau.tolist(), sat.tolist(),
                                          ref.tolist())}


class KindsLink(InProcessLink):
    """The nodes of a fleet of several kinds: those a :class:`BatchLink` takes (the WMMs with
    the paper's controller) as one batch, the others one by one, as
    :class:`~fleet.sim.loop.InProcessLink` calls them; the answers and faults in the order of
    the robots asked (the general path's), so robot for robot and tick for tick the same bits
    as the general path. The loop runs its general tick (no :attr:`batched`): the batch's
    ``send`` and ``gather``, which fall back to one by one where :class:`BatchLink`'s do."""

    # nodes a batch takes from which they are one (the general tick's batch costs more than
    # it saves for the mixed team's two WMMs; with 16 beside an omni robot it saves)
    FROM: ClassVar[int] = BATCH_FROM

    @classmethod
    def takes(cls, nodes: Mapping[str, Any]) -> bool:
        """Whether :attr:`FROM` nodes or more are ones a batch takes and some are not (else a
        :class:`BatchLink` or an :class:`~fleet.sim.loop.InProcessLink` for all)."""
        some = [BatchLink.takes({n: node}) for n, node in nodes.items()]
        return sum(some) >= cls.FROM and not all(some)

    def __init__(self, nodes: Mapping[str, Any], names: Sequence[str]) -> None:
        super().__init__(nodes)
        batched = [n for n in names if BatchLink.takes({n: nodes[n]})]
        self._in_batch = set(batched)
        self.batch = BatchLink({n: nodes[n] for n in batched}, batched)
        self.rest = InProcessLink({n: node for n, node in nodes.items()
                                   if n not in self._in_batch})

    def send(self, tick: int, readings: Mapping[str, Any], active: list[str]) -> None:
        mine = self._in_batch
        self.batch.send(tick, readings, [n for n in active if n in mine])
        self.rest.send(tick, readings, [n for n in active if n not in mine])

    def gather(self, tick: int, active: list[str]) -> tuple[dict[str, Answer], dict[str, str]]:
        a, fa = self.batch.gather(tick, [n for n in active if n in self._in_batch])
        b, fb = self.rest.gather(tick, [n for n in active if n not in self._in_batch])
        answers = {n: x for n in active if (x := a.get(n) or b.get(n)) is not None}
        faults = {n: f for n in active if (f := fa.get(n) or fb.get(n)) is not None}
        return answers, faults
