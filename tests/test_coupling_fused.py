"""The coupling's fused steps (fleet.sim.coupling._FusedSteps: the pins' and the payload's parts
of a physics step in two C calls, chipmunk's step among them) against the step-by-step path
(PinCoupling.advance's own calls), bit for bit: every robot's state, the pin forces, the
payload's pose and twist, the wrenches recorded and the payload world's own bookkeeping, on
every tick, for a rough and a viscous floor, a payload that stops, one that hits a wall, one
whose centre of mass is off its frame's origin, several physics steps per control tick, and
the parts the C hands back to Python."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fleet.scenario import from_dict, load
from fleet.sim.coupling import PinCoupling
from fleet.sim.runner import build_nodes
from fleet.sim.world import World
from robot import kernel

pytestmark = pytest.mark.skipif(not kernel.available(), reason="compiled kernel not built")

GAINS = {"kv": 20, "kp": 100, "kf": 0.2}


def triangle(duration: float, **payload) -> dict:
    """Three robots around a triangle carried along +x at 0.3 m/s into a crate (its right
    upper edge reaches the crate after about 0.7 s) on a rough floor."""
    robots = []
    for k in range(3):
        a = math.pi / 2 + 2 * math.pi * k / 3
        ax, ay = 0.62 * math.cos(a), 0.62 * math.sin(a)
        robots.append({"name": f"r{k}", "anchor": [ax, ay],
                       "slot": [ax + 0.55 * math.cos(a) - 0.216, ay + 0.55 * math.sin(a), 0.0],
                       "strategy": {"kind": "equal_share"}, "controller": {"gains": GAINS}})
    verts = [[round(0.8 * math.cos(math.pi / 2 + 2 * math.pi * k / 3), 9),
              round(0.8 * math.sin(math.pi / 2 + 2 * math.pi * k / 3), 9)] for k in range(3)]
    spec = {"shape": {"kind": "polygon", "vertices": verts}, "mass": 12.0,
            "friction": {"mu": 0.2}}
    spec.update(payload)
    return {"name": "fused-triangle", "duration": duration,
            "metrics": {"settle_time": 0.5 * duration}, "payload": spec,
            "plan": {"kind": "line", "start": [0.0, 0.0, 0.0], "velocity": [0.3, 0.0],
                     "ramp": 0.2},
            "environment": {"obstacles": [
                {"kind": "box", "name": "crate", "center": [0.6, 0.25], "size": [0.2, 0.2]}]},
            "robots": robots}


def world_state(world: World) -> tuple:
    """Everything of a world's state the next tick depends on or the recording shows."""
    c = world.coupling
    assert isinstance(c, PinCoupling)
    c._kept()
    pw = world.payload
    track = c.track_fields(world.t)["payload"]
    return (tuple(map(tuple, world.bank.q)), tuple(map(tuple, world.bank.zd)), tuple(c.pins),
            tuple(c._wrench), tuple(map(tuple, c._rates)), tuple(c._average),
            pw.pose(), pw._velocity(), pw._told, pw._cs, pw._g, pw._com, tuple(pw._fric),
            tuple(pw._contact), pw._apart, tuple(pw._kernel.positions()),
            tuple(np.concatenate([v.reshape(-1) for v in track.values()]).tolist()))


def run(scenario, fused: bool, decline: int = 0, ticks: int | None = None,
        switch: int | None = None) -> list[tuple]:
    """Every tick's :func:`world_state` of a closed-loop run (the controllers of
    :func:`build_nodes`), the coupling fused or step by step (``switch``: fused from that tick
    on, step by step before), the C declining its Python parts as ``decline`` says."""
    world = World(scenario)
    nodes = build_nodes(scenario)
    c = world.coupling
    c.fused = fused if switch is None else False
    out = []
    for tick in range(ticks or world.n_ticks):
        if switch is not None:
            c.fused = tick >= switch
        commands = {name: nodes[name].command(r.t, r.q, r.zd, r.F).tau_m
                    for name, r in world.readings().items()}
        world.advance(commands)
        if c.fused and decline:
            f = c._fused
            assert f is not None, "the fused steps run"
            f.ptr.decline = decline
        out.append(world_state(world))
    if fused or switch is not None:
        assert c._fused is not None, "the fused steps ran"
    return out


def first_difference(a: list[tuple], b: list[tuple]) -> int | None:
    assert len(a) == len(b)
    for i, (x, y) in enumerate(zip(a, b)):
        if x != y:
            return i
    return None


CASES = {
    # pushed into the crate, the contacts summed from chipmunk's arbiters
    "wall": triangle(1.2),
    # a viscous part on top (its first step is the Python's), the centre of mass off the
    # frame's origin (chipmunk's local_to_world places it)
    "viscous-offset": triangle(0.8, com=[0.07, -0.04], friction={"mu": 0.15, "viscous": 0.8}),
    # no floor friction at all, the robots pushing from rest
    "frictionless": triangle(0.6, friction={"mu": 0.0}),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_fused_steps_are_the_step_by_step_path_bit_for_bit(name):
    scenario = from_dict(CASES[name])
    fused, stepwise = run(scenario, True), run(scenario, False)
    assert first_difference(fused, stepwise) is None
    if name == "wall":  # the case does what it is there for
        contact = [s[13] for s in fused]
        assert max(abs(c[0]) for c in contact) > 1.0, "the payload hits the crate"


def test_fused_steps_with_several_physics_steps_per_tick_and_a_stop():
    """``beam_tow`` at a physics step of 0.25 ms (four per control tick), first at rest on the
    floor (the stop check: the static limit is built in Python at the first stop)."""
    scenario = load("scenarios/transport/beam_tow.yaml",
                    ["duration=1.5", "metrics.settle_time=0.5", "time.physics_dt=0.00025"])
    assert scenario.control_every == 4
    fused, stepwise = run(scenario, True), run(scenario, False)
    assert first_difference(fused, stepwise) is None


@pytest.mark.parametrize("decline", [1, 2, 3])
@pytest.mark.parametrize("name", ["wall", "viscous-offset"])
def test_the_parts_the_c_declines_run_in_python_with_the_same_bits(name, decline):
    """The friction (bit 0) and the pins after the drift (bit 1) handed back to the
    step-by-step path's calls mid-step, from the second tick on."""
    scenario = from_dict(CASES[name])
    assert first_difference(run(scenario, True, decline=decline),
                            run(scenario, False)) is None


def test_switching_paths_mid_run_keeps_the_bits():
    scenario = from_dict(CASES["wall"])
    assert first_difference(run(scenario, False, switch=400), run(scenario, False)) is None


def test_a_checkpoint_restored_under_the_fused_steps_goes_on_as_before():
    """Restored, the world given the same torques reaches the same states (the controllers,
    which a checkpoint of the world does not hold, replaced by the torques they gave)."""
    scenario = from_dict(triangle(0.5))
    world = World(scenario)
    nodes = build_nodes(scenario)
    given: list[dict] = []

    def tick(commands: dict | None = None) -> tuple:
        if commands is None:
            commands = {name: nodes[name].command(r.t, r.q, r.zd, r.F).tau_m
                        for name, r in world.readings().items()}
            given.append(commands)
        world.advance(commands)
        return world_state(world)

    for _ in range(100):
        tick()
    saved = world.checkpoint()
    assert saved.exact
    given.clear()
    ahead = [tick() for _ in range(100)]
    world.restore(saved)
    again = [tick(commands) for commands in given]

    def physics(states: list[tuple]) -> list[tuple]:  # the drifts since a contact restart
        return [s[:14] + s[15:] for s in states]

    assert physics(again) == physics(ahead)


def test_the_fused_steps_run_only_where_everything_is_compiled():
    scenario = from_dict(triangle(0.1))
    world = World(scenario)
    c = world.coupling
    assert c._fused_steps() is not None
    world.payload.use_compiled(False)  # the pins in Python: the struct would point at nothing
    assert c._fused_steps() is None
    world.payload.use_compiled(True)
    assert c._fused_steps() is not None
