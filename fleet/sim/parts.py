"""The parts of a world, built from a scenario's setup in one place.

:func:`build_parts` turns the compiled setup (:attr:`fleet.scenario.Scenario.setup`) into the
world's parts (robot bank, coupling, sensor model, record layout, collisions, divergence
guard). Each part takes
plain runtime objects (plants, initial states, a payload world, obstacles, footprints).
"""

from __future__ import annotations

from dataclasses import dataclass

from fleet.scenario import Scenario
from fleet.sim.bank import RobotBank
from fleet.sim.collisions import Collisions, NoCollisions
from fleet.sim.coupling import NoCoupling, PinCoupling
from fleet.sim.guard import Guard
from fleet.sim.record import RecordLayout
from fleet.sim.sensors import SensorModel
from robot import kernel
from robot.plant import Wall

__all__ = ["COLLISION_EVERY", "WorldParts", "build_parts"]

COLLISION_EVERY = 10  # control ticks between footprint collision checks


@dataclass
class WorldParts:
    """What a :class:`fleet.sim.world.World` is made of: the robots' ``names`` (robot order),
    the ``walls`` (compliant walls the end-effectors touch), and its parts."""

    names: list[str]
    walls: tuple[Wall, ...]
    bank: RobotBank
    coupling: NoCoupling | PinCoupling
    sensors: SensorModel
    layout: RecordLayout
    collisions: NoCollisions | Collisions
    guard: Guard | None = None  # None: the default checks for ``names``

    def __post_init__(self) -> None:
        if self.guard is None:
            self.guard = Guard(self.names)


def build_parts(scenario: Scenario, *, batch: bool | None = None) -> WorldParts:
    """The world's parts for ``scenario``: with a payload, the pin coupling and footprint
    collisions among its obstacles; without, the robots alone on their task plans. ``batch``:
    whether the robot bank steps all robots in one kernel call (else robot by robot; same
    bits; None: batched, except a payload's bank without the compiled kernel, which takes
    :class:`fleet.sim.bank.RobotBank`'s default)."""
    setup = scenario.setup
    walls = setup.walls
    names = setup.names
    if batch is None and (not setup.transport or kernel.mode() == "c"):
        # nothing coupled: a batch pays from one robot on (steps in one call); a payload: the
        # coupling's fused steps (fleet.sim.coupling) work on the batch's arrays
        batch = True
    # a fleet with a robot of another kind than the WMM runs robot by robot (RobotBank)
    bank = RobotBank([r.plant(walls) for r in setup.robots], [r.q0 for r in setup.robots],
                     batch=batch, kinds=[r.robot_kind for r in setup.robots])
    coupling: NoCoupling | PinCoupling
    collisions: NoCollisions | Collisions
    if setup.transport:
        assert setup.plan is not None
        coupling = PinCoupling(bank, setup.payload_world(), setup.plan)
        collisions = Collisions(names, [r.footprint.vertices for r in setup.robots],
                                list(setup.obstacles), COLLISION_EVERY)
    else:
        coupling = NoCoupling(bank)
        collisions = NoCollisions()
    sensors = SensorModel(names, scenario.seed, [r.sensors for r in setup.robots])
    return WorldParts(names, walls, bank, coupling, sensors, RecordLayout(names), collisions)
