"""The world's parts on their own: the robot bank steps every robot as its plant alone would,
snapshots restore the same bits, the noiseless sensor model reads the true state, the record
layout takes what the loop gives, and a restored world reads what it read before."""

from __future__ import annotations

import math
from functools import partial
from pathlib import Path

import numpy as np
import pytest
from golden.digests import key as scenario_key
from golden.digests import run_digest, scenario_files
from sampling import random_params

from fleet.scenario import load
from fleet.sim.bank import RobotBank
from fleet.sim.parts import build_parts
from fleet.sim.record import REFERENCE_FIELDS, RecordLayout
from fleet.sim.sensors import Reading, SensorModel, TrueState
from fleet.sim.world import World
from robot.model import WMMParams
from robot.plant import EEForces, Plant, PlantState, Wall, make_disturbance

ROOT = Path(__file__).resolve().parents[1]
H = 1e-3


def three_plants(rng: np.random.Generator) -> tuple[list[Plant], list[list[float]]]:
    """Three different robots: random parameters, one end-effector in a wall, one shaken by a
    disturbance; their starting configurations."""
    q0 = [[float(x) for x in rng.uniform(-1.0, 1.0, 7)] for _ in range(3)]
    free = Plant(random_params(rng))
    walled_params = random_params(rng)
    ee = Plant(walled_params).ee_state(q0[1], [0.0] * 4)[0]
    wall = Wall((ee[0] - 0.01, ee[1]), (-1.0, 0.0), stiffness=2000.0, damping=5.0)  # 1 cm in
    shaken = Plant(WMMParams(), (), [make_disturbance("time_sine", amplitude=(3.0, -2.0),
                                                      frequency=5.0)])
    return [free, Plant(walled_params, [wall]), shaken], q0


def random_taus(rng: np.random.Generator, n: int) -> list[tuple[float, ...]]:
    return [tuple(float(x) for x in rng.uniform(-2.0, 2.0, 4)) for _ in range(n)]


def test_the_bank_steps_every_robot_as_its_plant_alone_bit_for_bit():
    rng = np.random.default_rng(3)
    plants, q0 = three_plants(rng)
    zd0 = [[float(x) for x in rng.uniform(-0.5, 0.5, 4)] for _ in plants]
    bank = RobotBank(plants, q0, zd0, batch=True)
    alone = [(list(q), list(z)) for q, z in zip(q0, zd0)]
    in_wall = PlantState(0.0, np.array(q0[1]), np.array(zd0[1]))
    assert plants[1].ee_forces(in_wall).walls[0] != (0.0, 0.0)
    for k in range(300):
        taus = random_taus(rng, len(plants))
        bank.step(k * H, taus, H)
        alone = [p.step_lists(k * H, q, z, tau, H) for p, (q, z), tau in zip(plants, alone, taus)]
        assert bank.q == [q for q, _ in alone] and bank.zd == [z for _, z in alone]
    ees, vels = bank.ee_states()
    assert (ees, vels) == tuple(map(list, zip(*(p.ee_state(q, z)
                                                  for p, (q, z) in zip(plants, alone)))))
    F = [(1.0, -2.0), (0.5, 0.25), (-3.0, 0.0)]
    rates = bank.kick_rates(F)
    bank.kick(rates, 0.5 * H)
    assert bank.zd == [p.kick(q, z, f, 0.5 * H) for p, (q, z), f in zip(plants, alone, F)]


@pytest.mark.parametrize("mixed", [False, True])
def test_a_batched_bank_reads_every_end_effector_and_axle_as_its_plant_does(mixed):
    """The batched bank's end-effector states and axle midpoints (one kernel call for all,
    kept until the state changes) against each plant's own, bit for bit, at every step and
    kick, and where a state is not finite (the C reports, the plant's Python answers); also in
    a bank whose first robot has no kernel (each plant's own calls then)."""
    rng = np.random.default_rng(8)
    plants, q0 = three_plants(rng)
    if mixed:
        plants[0]._kernel = None  # stepped by its Python path in the batch
    zd0 = [[float(x) for x in rng.uniform(-0.5, 0.5, 4)] for _ in plants]
    bank = RobotBank(plants, q0, zd0, batch=True)

    def alone() -> tuple:
        states = [p.ee_state(q, z) for p, q, z in zip(plants, bank.q, bank.zd)]
        return ([e for e, _ in states], [v for _, v in states],
                [p.axle_midpoint(q) for p, q in zip(plants, bank.q)])

    for k in range(50):
        bank.step(k * H, random_taus(rng, len(plants)), H)
        assert (*bank.ee_states(), bank.axle_midpoints()) == alone()
        bank.kick(bank.kick_rates([(1.0, -2.0)] * len(plants)), 0.5 * H)
        assert (*bank.ee_states(), bank.axle_midpoints()) == alone()
    q = bank.q
    q[1] = q[1][:6] + [math.nan]  # the second arm link's angle
    bank._set(q, None)
    assert repr((*bank.ee_states(), bank.axle_midpoints())) == repr(alone())


def test_a_restored_bank_steps_on_to_the_same_bits_and_a_snapshot_copies_a_bank():
    rng = np.random.default_rng(5)
    plants, q0 = three_plants(rng)
    bank = RobotBank(plants, q0)
    for k in range(50):
        bank.step(k * H, random_taus(rng, 3), H)
    snap = bank.snapshot()
    taus = [random_taus(rng, 3) for _ in range(100)]

    def go(b: RobotBank) -> list:
        out = []
        for k, tau in enumerate(taus):
            b.step((50 + k) * H, tau, H)
            out.append((b.snapshot(), b.ee_states()))
        return out

    first = go(bank)
    assert bank.snapshot() != snap  # it moved on, the snapshot did not
    bank.restore(snap)
    assert go(bank) == first
    other = RobotBank(three_plants(np.random.default_rng(5))[0], [[0.0] * 7] * 3)
    other.restore(snap)
    assert go(other) == first


def test_the_noiseless_sensor_model_reads_the_true_state_and_draws_nothing():
    q = [[0.1 * i + 0.01 * j for j in range(7)] for i in range(2)]
    zd = [[-0.2 * i + 0.03 * j for j in range(4)] for i in range(2)]
    forces = [EEForces((1.5, -2.25), (0.1, 0.2)), EEForces((-0.0, 3.0e-17), (0.0, 0.0))]
    truth = TrueState(7, 7e-3, q, zd, forces)
    model = SensorModel(["a", "b"], seed=11)
    before = model.snapshot()
    got = model.measure(truth)
    assert got == {"a": Reading(7, 7e-3, tuple(q[0]), tuple(zd[0]), (1.5, -2.25)),
                   "b": Reading(7, 7e-3, tuple(q[1]), tuple(zd[1]), (-0.0, 3.0e-17))}
    assert math.copysign(1.0, got["b"].F[0]) == -1.0  # the very floats, signed zero included
    assert model.snapshot() == before


def test_the_sensor_model_owns_a_generator_seeded_by_the_scenario_and_restores_it():
    sc = load(ROOT / "scenarios/multi/three_lines.yaml", ("seed=42",))
    model = World(sc).sensors
    assert model.names == ["r1", "r2", "r3"]
    assert model.snapshot()["rng"] == np.random.default_rng(42).bit_generator.state
    model.rng.normal(size=3)
    snap = model.snapshot()
    drawn = model.rng.normal(size=5)
    model.restore(snap)
    assert np.array_equal(model.rng.normal(size=5), drawn)
    with pytest.raises(ValueError, match="need as many noise lists"):
        SensorModel(["a"], noise=[(), ()])


class Capture:
    """A recorder that keeps every tick's fields."""

    def __init__(self) -> None:
        self.robots: dict[str, list[dict]] = {}
        self.tracks: dict[str, list[dict]] = {}

    def robot_tick(self, name, t, fields) -> None:
        self.robots.setdefault(name, []).append({"t": t, **fields})

    def track_tick(self, name, t, fields) -> None:
        self.tracks.setdefault(name, []).append({"t": t, **{k: v.tolist()
                                                            for k, v in fields.items()}})


def one_tick(layout: RecordLayout, extra) -> dict:
    truth = TrueState(3, 0.003, [[0.0] * 7], [[0.0] * 4], [EEForces((1.0, 2.0), (0.0, 0.0))])
    rec = Capture()
    layout.write(rec, truth, ([(0.4, 0.1)], [(0.0, 0.2)]), [(0.2, 0.1)], {"a": (1.0,) * 4},
                 [{"F_pin": (1.0, 2.0)}], {}, extra)
    return rec.robots["a"][0]


def test_the_record_takes_every_field_the_loop_gives_and_has_no_references_of_its_own():
    layout = RecordLayout(["a"])
    computed = one_tick(layout, {"a": {"cmd_age": 0.0}})
    assert list(computed) == ["t", "q", "zd", "ee", "ee_vel", "ee_des", "ee_vel_des", "axle",
                              "axle_des", "tau", "F_meas", "F_dist", "F_des", "wall_force",
                              "wall_pen", "F_pin", "cmd_age"]
    # no controller reference given: NaN, not a reference of the world's own
    for key in REFERENCE_FIELDS:
        assert all(math.isnan(v) for v in computed[key])
    given = {"ee_des": (9.0, 8.0), "ee_vel_des": (7.0, 6.0), "F_des": (5.0, 4.0),
             "axle_des": (3.0, 2.0), "ee": (1.5, 1.5)}
    got = one_tick(layout, {"a": {**given, "cmd_age": 0.0}})
    assert list(got) == list(computed)  # in their places
    assert {k: got[k] for k in given} == given


def damping(readings: dict[str, Reading]) -> dict[str, tuple[float, ...]]:
    """A controller without state: motor torques against the wheel and joint rates."""
    return {n: tuple(-0.5 * z for z in r.zd) for n, r in readings.items()}


def run_ticks(world: World, n: int) -> tuple[list, Capture]:
    rec = Capture()
    seen = []
    for _ in range(n):
        readings = world.readings()
        taus = damping(readings)
        world.record(rec, taus, {name: {"cmd_age": 0.0} for name in world.names})
        world.advance(taus)
        seen.append((readings, world.pop_events(), world.snapshot()))
    return seen, rec


@pytest.mark.parametrize("path", ["multi/three_lines.yaml", "paper/test4.yaml",
                                  "transport/triangle_arc.yaml",
                                  "transport/box_corridor.yaml"])
def test_a_restored_world_reads_and_records_what_it_did_before(path):
    sc = load(ROOT / "scenarios" / path, ("duration=0.6", "metrics.settle_time=0.3"))
    world = World(sc)
    run_ticks(world, 150)
    state = world.checkpoint()
    assert state.exact and state.tick == 150
    first, rec = run_ticks(world, 200)
    world.restore(state)
    assert world.tick == 150
    again, rec_again = run_ticks(world, 200)
    assert again == first
    assert rec_again.robots == rec.robots and rec_again.tracks == rec.tracks
    copy = World(sc)  # a second world put at the first one's state goes on alike
    copy.restore(state)
    assert run_ticks(copy, 200)[0] == first


def test_the_record_needs_no_readings_first():
    """The tick's forces are one value of the tick, not something readings() leaves behind."""
    from fleet.sim.runner import build_nodes

    # the wall of the paper's test 4: the robot touches it after about 0.56 s
    sc = load(ROOT / "scenarios/paper/test4.yaml", ("duration=0.8", "metrics.settle_time=0.1"))
    a, b = World(sc), World(sc)
    node = build_nodes(sc)["wmm"]
    rec_a, rec_b = Capture(), Capture()
    for _ in range(a.n_ticks):
        r = a.readings()["wmm"]
        taus = {"wmm": tuple(node.command(r.t, r.q, r.zd, r.F).tau_m)}
        b.record(rec_b, taus)  # before its readings
        assert b.readings()["wmm"] == r
        a.record(rec_a, taus)
        a.advance(taus)
        b.advance(taus)
    assert rec_a.robots == rec_b.robots
    assert any(f["F_meas"] != (0.0, 0.0) for f in rec_a.robots["wmm"])


@pytest.mark.parametrize("path", scenario_files(), ids=scenario_key)
def test_the_batched_bank_records_what_the_robot_by_robot_bank_records(path, monkeypatch):
    """Every scenario, in process: the bank stepping all robots in one kernel call gives the
    same recording, field by field and bit for bit, as each plant stepping on its own."""
    import fleet.sim.world as world_module

    monkeypatch.setattr(world_module, "build_parts", partial(build_parts, batch=True))
    got = run_digest(path)
    monkeypatch.setattr(world_module, "build_parts", partial(build_parts, batch=False))
    want = run_digest(path)
    changed = sorted(k for k in set(want) | set(got) if want.get(k) != got.get(k))
    assert not changed, f"{scenario_key(path)}: the batched bank differs in {', '.join(changed)}"


def test_a_restored_world_with_an_exchange_hears_and_records_what_it_did_before():
    """A run with a network (lossy, jittery, bandwidth-bound: its generator and the messages
    in flight) and a noisy common payload measurement (its generator): the checkpoint holds
    the exchange (fleet.sim.exchange), so what the robots hear and what is recorded after a
    restore is what it was, bit for bit; the robots' answers are made up from the tick (their
    estimates and messages), so only the world's side is under test."""
    from fleet.sim.exchange import make_exchange
    from fleet.sim.loop import Answer
    from robot.comms import encode_fields, encode_up

    sc = load(ROOT / "scenarios/transport/decentralized/adaptive_relayed.yaml", (
        "duration=0.6", "metrics.settle_time=0.3", "comms.jitter=0.004",
        "comms.bandwidth=40000", "comms.loss=0.3",
        "payload.sensors={to: all, noise: [{kind: payload_noise, pose_std: [0.002, 0.002, "
        "0.01], twist_std: [0.02, 0.02, 0.05]}]}"))
    world = World(sc)
    world.exchange = ex = make_exchange(sc, world)
    assert ex is not None and ex.network is not None and ex.sensor is not None
    names = list(world.names)
    sizes = dict(ex.estimates)

    def answers(k: int) -> dict[str, Answer]:
        return {n: Answer(k, (0.0,) * 4, (0.0, 0.0), (0.0, 0.0), (0.0, 0.0), (0.0, 0.0), 0,
                          encode_up([k * 1e-3 + i] * sizes.get(n, 0),
                                    encode_fields({"k": float(k), "who": float(i)})))
                for i, n in enumerate(names)}

    def ticks(n: int):
        rec, seen = Capture(), []
        for _ in range(n):
            k = world.tick
            sent = ex.readings(k, world.t, world.readings(), names)
            said = ex.take(k, answers(k))
            taus = {name: (0.0,) * 4 for name in names}
            world.record(rec, taus, said)
            world.advance(taus)
            seen.append(({n: r.extra for n, r in sent.items()}, said, ex.telemetry()))
        return seen, rec

    ticks(150)
    state = world.checkpoint()
    assert state.exchange is not None
    first, rec = ticks(200)
    heard = sum(len(extras[n]) > 0 for extras, _, _ in first for n in names)
    assert heard > 300  # messages and measurements came (and some were lost: loss 0.3)
    assert any(sum(f["msg_lost"]) > 0 for _, said, _ in first for f in said.values())
    world.restore(state)
    again, rec_again = ticks(200)
    assert again == first
    assert rec_again.robots == rec.robots
