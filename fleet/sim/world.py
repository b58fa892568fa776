"""The world: the physics of every robot and of their payload, simulation time, the sensor
readings and the recording of each tick.

The world never runs a controller. Each control tick it hands every robot its own reading
(:class:`fleet.sim.sensors.Reading`), receives motor torques back, records the tick, and
advances the physics by one control period (``control_every`` physics steps, torques held). It
is the core of the ``world`` process and of the in-process runner alike.

A world is the composition of parts with one job each (built from the scenario by
:func:`fleet.sim.parts.build_parts`):

- the robot bank (:mod:`fleet.sim.bank`): every robot's state and plant, stepped together;
- the coupling (:mod:`fleet.sim.coupling`): the payload's pins around the bank's steps, or
  nothing;
- the sensor model (:mod:`fleet.sim.sensors`): readings from the true state;
- the record layout (:mod:`fleet.sim.record`): the fields of every robot's record;
- the collisions of the robots' footprints (:mod:`fleet.sim.collisions`);
- the divergence guard (:mod:`fleet.sim.guard`): torques, state and forces checked at every
  step boundary.

The true state of a tick (:meth:`World.true_state`: joint states and end-effector forces) is
one value, computed once per tick from the physics whoever asks first; :meth:`World.readings`
and :meth:`World.record` both read it, so neither depends on the other having run.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from fleet.scenario import Scenario
from fleet.sim.bank import BankState
from fleet.sim.guard import DivergenceError, Guard
from fleet.sim.parts import COLLISION_EVERY, WorldParts, build_parts
from fleet.sim.sensors import Reading, TrueState
from robot.plant import Plant

__all__ = ["Reading", "World", "WorldState"]


@dataclass(frozen=True)
class WorldState:
    """A copy of a world's state at control tick ``tick`` (:meth:`World.checkpoint`): the
    bank's, the coupling's, the sensor model's generator, the collisions' and, when the run
    has one, the exchange's (:mod:`fleet.sim.exchange`: the messages in flight, the network's
    and the payload measurement's generators, the newest estimates)."""

    tick: int
    bank: BankState
    coupling: Any
    sensors: Any
    collisions: Any
    exchange: Any = None

    @property
    def exact(self) -> bool:
        """Whether restoring gives the same bits as going on (not when the payload touches
        an obstacle or its centre of mass is off its frame origin: see :mod:`payload.world`)."""
        return getattr(self.coupling, "exact", True)


class World:
    """Physics of all robots of a scenario, and of their payload when there is one.

    ``parts`` (default: :func:`fleet.sim.parts.build_parts` of ``scenario``) are its robot
    bank, coupling, sensor model, record layout and collisions; ``scenario`` gives the time
    settings and is written into the recording.
    """

    COLLISION_EVERY = COLLISION_EVERY  # control ticks between footprint collision checks

    def __init__(self, scenario: Scenario, parts: WorldParts | None = None) -> None:
        if parts is None:
            parts = build_parts(scenario)
        self.scenario = scenario
        self.dt = scenario.time.physics_dt
        self.substeps = scenario.control_every
        self.control_period = self.dt * self.substeps
        self.n_ticks = scenario.n_steps // self.substeps
        self.names = parts.names
        self.walls = parts.walls
        self.bank = parts.bank
        self.coupling = parts.coupling
        self.sensors = parts.sensors
        self.layout = parts.layout
        self.collisions = parts.collisions
        self.guard = parts.guard or Guard(parts.names)
        self.tick = 0
        self._truth: TrueState | None = None  # the current tick's, once computed
        # what the robots say besides their commands (fleet.sim.exchange), set by the loop
        self.exchange: Any = None

    @property
    def t(self) -> float:
        """Simulation time (s) of the current tick, computed from the tick count (no drift)."""
        return self.tick * self.control_period

    @property
    def plants(self) -> dict[str, Plant]:
        """Every robot's plant by name."""
        return dict(zip(self.names, self.bank.plants))

    @property
    def payload(self):
        """The payload world (:class:`payload.world.PayloadWorld`), or None."""
        return self.coupling.payload

    @property
    def tracks(self) -> list[str]:
        """The recording's tracks besides the robots (``payload`` with one)."""
        return list(self.coupling.tracks)

    def open_recorder(self, out_dir):
        """The run's recorder, with this world's robots, walls and tracks, and the run's
        summary computed from what it writes (``rec.sink``, a
        :class:`fleet.recording.live.LiveSummary`: :func:`fleet.sim.loop.finish_run` takes it,
        so that the end of the run reads nothing back)."""
        from fleet.recording import Recorder
        from fleet.recording.live import LiveSummary
        from fleet.sim.scene_setup import recorder_options

        live = LiveSummary(self.scenario.metrics.settle_time)
        rec = Recorder(out_dir, scenario=self.scenario.to_dict(), robots=self.names,
                       walls=[w.name for w in self.walls], tracks=self.tracks,
                       view=self.scenario.setup.view(), sink=live,
                       **recorder_options(self.scenario))
        return rec

    # ---------------------------------------------------------------------- a tick
    def true_state(self) -> TrueState:
        """The true state of the current tick: every robot's joint state and end-effector
        forces (its wrist sensor's share includes its pin). Computed from the physics the first
        time it is asked at a tick (by :meth:`readings` or :meth:`record`, in either order); a
        change made to the physics by hand after that shows from the next tick on."""
        truth = self._truth
        if truth is None:
            bank, t = self.bank, self.t
            forces = self.coupling.wrist_forces(bank.env_forces(t))
            # copies of the outer lists: the bank puts new state lists in them as it steps
            truth = self._truth = TrueState(self.tick, t, list(bank.q), list(bank.zd), forces)
        return truth

    def readings(self) -> dict[str, Reading]:
        """Every robot's reading at the current tick (the sensor model's, of the true state);
        with sensor noise each call draws anew."""
        return self.sensors.measure(self.true_state())

    def true_arrays(self) -> tuple[Any, Any, Any]:
        """The true state of the current tick for all robots at once, what a noiseless
        reading is: ``q`` (n, 7), ``zd`` (n, 4) (the bank's own arrays when it is batched,
        else its lists) and the wrist forces (n, 2, N; None when nothing can act on any
        wrist: no payload, no wall, no disturbance)."""
        truth = self.true_state()
        bank = self.bank
        q: Any
        zd: Any
        if bank.arrays is not None:
            q, zd = bank.arrays.q, bank.arrays.z
        else:
            q, zd = truth.q, truth.zd
        if self.coupling.payload is None and not bank.any_env:
            return q, zd, None
        return q, zd, [f.measured for f in truth.forces]

    def record(self, rec, commands: dict[str, tuple[float, ...]],
               extra: dict[str, dict] | None = None) -> None:
        """Write the current tick of every robot (state, references, command, forces) and of
        the tracks (:mod:`fleet.sim.record`); ``extra`` gives fields per robot (the loop's
        ``cmd_age``, ``cmd_status`` and the references the controller tracked: ``ee_des``,
        ``ee_vel_des``, ``F_des``, ``axle_des``, NaN where ``extra`` has none), taken instead of
        computed ones of the same name."""
        truth = self.true_state()
        c = self.coupling
        self.layout.write(rec, truth, self.bank.ee_states(), self.bank.axle_midpoints(),
                          commands, c.robot_fields(), c.track_fields(truth.t), extra)

    def record_batch(self, rec, taus: list[list[float]], saturated: np.ndarray,
                     refs: np.ndarray, tau_array: np.ndarray | None = None) -> None:
        """:meth:`record` of a tick where every robot applies its controller's command of this
        tick (the loop's batched path): the motor torques ``taus`` (n lists of 4, N m),
        ``saturated``
        (n,) whether a limit clipped them, and the references ``refs`` (n, 13, as
        :func:`robot.kernel.pack_reference`) they track, robot order (``tau_array``: the
        torques as an array too, n x 4). Writes what :meth:`record` writes for the same
        commands (``cmd_age`` 0, ``cmd_status`` OK or saturated, the references recorded), bit
        for bit."""
        truth = self.true_state()
        c = self.coupling
        bank = self.bank
        arrays = bank.arrays
        no_forces = c.payload is None and not bank.any_env
        if arrays is not None:
            self.layout.write_batch(rec, truth, bank.ee_states, bank.axle_midpoints, taus,
                                    saturated, refs, c.robot_fields(), c.track_fields(truth.t),
                                    arrays.q, arrays.z, bank.ee_rows(), tau_array, no_forces)
        else:
            self.layout.write_batch(rec, truth, bank.ee_states, bank.axle_midpoints, taus,
                                    saturated, refs, c.robot_fields(), c.track_fields(truth.t),
                                    None, None, None, tau_array, no_forces)

    def advance(self, commands: dict[str, tuple[float, ...]]) -> None:
        """One control period with each robot's motor torques held (zero-order hold).

        Raises :class:`fleet.sim.guard.DivergenceError` if a torque is not finite (before the step)
        or the state reached is not (after it; the world is then at the next tick with that
        state, which the loop does not record)."""
        taus = [commands[name] for name in self.names]
        self.guard.torques(self.tick, taus)
        self._advance(taus)

    def advance_array(self, taus: np.ndarray, checked: bool = False) -> None:
        """:meth:`advance` with every robot's motor torques as one array (n, 4, N m, robot
        order); the same bits. ``checked``: the caller has found every torque within the
        guard's bound already."""
        if not checked:
            self.guard.torques_array(self.tick, taus)
        self._advance(taus if self.bank.arrays is not None else taus.tolist())

    def _advance(self, taus) -> None:
        guard = self.guard
        try:
            self.coupling.advance(self.t, taus, self.dt, self.substeps)
        except (ArithmeticError, np.linalg.LinAlgError) as e:  # the numbers blew up mid-step
            self.tick += 1
            self._truth = None
            guard.state(self.tick, self.bank, self.coupling)  # names the culprit if it can
            raise DivergenceError("world", f"physics ({type(e).__name__}: {e})", self.tick,
                           float("nan")) from e
        self.tick += 1
        self._truth = None
        guard.state(self.tick, self.bank, self.coupling)
        self.collisions.update(self.tick, self.bank.q)

    def pop_events(self) -> list[tuple[str, dict]]:
        """Events the physics produced since the last call (collisions), for the recording."""
        return self.collisions.pop_events()

    # ---------------------------------------------------------------------- state
    def snapshot(self) -> tuple[dict[str, tuple[list[float], tuple[float, float]]],
                                dict[str, tuple[float, ...]]]:
        """For live telemetry: every robot's ``(q, ee)`` now, and named extras (the payload's
        ``payload.pose`` ``[x, y, theta]`` and each robot's pin force ``pin.<name>``, N; the
        robots' estimates and messages, :meth:`fleet.sim.exchange.Exchange.telemetry`)."""
        ees, _ = self.bank.ee_states()
        robots = {name: (q, ee) for name, q, ee in zip(self.names, self.bank.q, ees)}
        extra = self.coupling.telemetry(self.names)
        if self.exchange is not None:
            extra.update(self.exchange.telemetry())
        return robots, extra

    def checkpoint(self) -> WorldState:
        """A copy of the whole state of the run at this tick, for :meth:`restore` (pause,
        copy, branch)."""
        return WorldState(self.tick, self.bank.snapshot(), self.coupling.snapshot(),
                          self.sensors.snapshot(), self.collisions.snapshot(),
                          self.exchange.snapshot() if self.exchange is not None else None)

    def restore(self, state: WorldState) -> None:
        """Put the run back at ``state`` (of this world, or of one built from the same
        scenario)."""
        self.bank.restore(state.bank)
        self.coupling.restore(state.coupling)
        self.sensors.restore(state.sensors)
        self.collisions.restore(state.collisions)
        if self.exchange is not None:
            if state.exchange is None:
                raise ValueError("the state is of a world without this one's exchange")
            self.exchange.restore(state.exchange)
        self.tick = state.tick
        self._truth = None
