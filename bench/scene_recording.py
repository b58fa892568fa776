"""Benchmark: the recording's cost per robot tick with the Foxglove scene channels and the
column blocks, against the recording before them (the compact channels only, a ROS 1 row per
tick), and the file sizes with and without compression.

Not a test. Runs the demo (``scenarios/transport/box_corridor.yaml``, four robots and a
payload) in process for ``--ticks`` control ticks per round and, at every tick, records the
same world state into one recorder of each kind, in an order that rotates from tick to tick,
timing each ``World.record`` call (the fields, the recorder's packing, its chunks, compression
and writes; the scene's sampling and encoding for the scene kind) and the closing ``close``.
Then, apart from the world (whose reference computations dominate ``World.record`` in a
transport), it replays the fields the world handed over into fresh recorders of each kind,
interleaved likewise: the recorder's own cost per robot tick. Prints the median over
``--rounds`` rounds of the cost per robot tick of each kind, both ways, their ratios to the
rows-only path, and each file's size per 30 simulated seconds.

    python bench/scene_recording.py [--rounds 5] [--ticks 3000] [--scenario FILE]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

# This folder has a payload.py of its own, which would hide the project's payload package.
ROOT = Path(__file__).resolve().parents[1]
sys.path[:] = [str(ROOT)] + [p for p in sys.path if Path(p or ".").resolve() != ROOT / "bench"]

from fleet.recording import Recorder  # noqa: E402 - after the sys.path fix above
from fleet.scenario import load  # noqa: E402 - after the sys.path fix above
from fleet.sim.loop import InProcessLink, WorldLoop  # noqa: E402 - after the sys.path fix above
from fleet.sim.runner import build_nodes  # noqa: E402 - after the sys.path fix above
from fleet.sim.scene_setup import recorder_options  # noqa: E402 - after the sys.path fix above
from fleet.sim.world import World  # noqa: E402 - after the sys.path fix above

BASE = "rows, compact only (zstd)"  # the recording before the scene and the column blocks
KINDS = {
    BASE: {"compression": "zstd", "scene": False, "layout": "rows"},
    "rows, with scene (zstd)": {"compression": "zstd", "scene": True, "layout": "rows"},
    "columns, compact only (zstd)": {"compression": "zstd", "scene": False, "layout": "columns"},
    "columns, with scene (zstd)": {"compression": "zstd", "scene": True, "layout": "columns"},
    "columns, with scene (lz4)": {"compression": "lz4", "scene": True, "layout": "columns"},
    "columns, with scene (none)": {"compression": "", "scene": True, "layout": "columns"},
}


class _Capture:
    """Stands in for a recorder: keeps what the world hands over, for the replay."""

    def __init__(self) -> None:
        self.calls: list[tuple[bool, str, float, dict]] = []

    def robot_tick(self, name, t, fields) -> None:
        self.calls.append((False, name, t, dict(fields)))

    def track_tick(self, name, t, fields) -> None:
        self.calls.append((True, name, t, dict(fields)))


def _recorders(scenario, world, out: Path) -> dict[str, Recorder]:
    recs = {}
    for i, (kind, opt) in enumerate(KINDS.items()):
        extra = recorder_options(scenario) if opt["scene"] else {}
        extra["compression"] = opt["compression"]
        extra["layout"] = opt["layout"]
        recs[kind] = Recorder(out / str(i), scenario.to_dict(), robots=world.names,
                              walls=[w.name for w in world.walls], tracks=world.tracks, **extra)
    return recs


def replay(scenario, world, capture: _Capture, shift: int, out: Path) -> dict[str, float]:
    """Seconds the recorders alone spend on the captured ticks, per kind (interleaved per
    tick: all streams of one tick into one recorder, then the next recorder)."""
    recs = _recorders(scenario, world, out)
    spent = dict.fromkeys(KINDS, 0.0)
    order = list(KINDS)
    per_tick = len(world.names) + len(world.tracks)
    calls = capture.calls
    perf = time.perf_counter
    for k in range(0, len(calls), per_tick):
        tick = calls[k:k + per_tick]
        j = (k // per_tick + shift) % len(order)
        for kind in order[j:] + order[:j]:
            rec = recs[kind]
            t0 = perf()
            for track, name, t, fields in tick:
                (rec.track_tick if track else rec.robot_tick)(name, t, fields)
            spent[kind] += perf() - t0
    for kind in KINDS:
        t0 = perf()
        recs[kind].close()
        spent[kind] += perf() - t0
    return spent


def one_round(scenario, ticks: int, shift: int, out: Path
              ) -> tuple[dict[str, tuple[float, int]], dict[str, float]]:
    """Seconds spent recording per kind over ``ticks`` ticks with each file's size, and the
    recorders' own seconds in the replay."""
    world = World(scenario)
    link = InProcessLink(build_nodes(scenario))
    loop = WorldLoop(world, None, link, scenario)
    recs = _recorders(scenario, world, out / "situ")
    capture = _Capture()
    spent = dict.fromkeys(KINDS, 0.0)
    order = list(KINDS)
    perf = time.perf_counter
    for k in range(ticks):
        readings = world.readings()
        link.send(k, readings, loop.active)
        answers, faults = link.gather(k, loop.active)
        taus, extra = loop.applied(k, answers, readings)
        j = (k + shift) % len(order)
        for kind in order[j:] + order[:j]:
            t0 = perf()
            world.record(recs[kind], taus, extra)
            spent[kind] += perf() - t0
        world.record(capture, taus, extra)
        world.advance(taus)
    out_sizes = {}
    for i, kind in enumerate(KINDS):
        t0 = perf()
        recs[kind].close()
        spent[kind] += perf() - t0
        out_sizes[kind] = (spent[kind],
                           (out / "situ" / str(i) / "recording.mcap").stat().st_size)
    return out_sizes, replay(scenario, world, capture, shift, out / "replay")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--ticks", type=int, default=3000)
    parser.add_argument("--scenario", default=str(ROOT / "scenarios/transport/box_corridor.yaml"))
    args = parser.parse_args()
    scenario = load(args.scenario)
    n = len(scenario.robots)
    costs: dict[str, list[float]] = {k: [] for k in KINDS}
    alone: dict[str, list[float]] = {k: [] for k in KINDS}
    sizes: dict[str, int] = {}
    for r in range(args.rounds):
        with tempfile.TemporaryDirectory() as d:
            situ, rep = one_round(scenario, args.ticks, r, Path(d))
            for kind, (s, size) in situ.items():
                costs[kind].append(s / (args.ticks * n) * 1e6)
                alone[kind].append(rep[kind] / (args.ticks * n) * 1e6)
                sizes[kind] = size
    sim_s = args.ticks * scenario.time.physics_dt * scenario.control_every
    base = statistics.median(costs[BASE])
    base_alone = statistics.median(alone[BASE])
    print(f"{scenario.name}: {n} robots, {args.ticks} ticks ({sim_s:g} s) x {args.rounds} rounds,"
          f" scene at {scenario.recording.scene_rate:g} Hz")
    print(f"{'us per robot tick':<30} {'World.record':>13} {'vs rows':>9} {'recorder':>9} "
          f"{'vs rows':>9} {'MB per 30 s':>12}")
    for kind in KINDS:
        med, med_a = statistics.median(costs[kind]), statistics.median(alone[kind])
        print(f"{kind:<30} {med:>13.2f} {med / base:>9.3f} {med_a:>9.2f} "
              f"{med_a / base_alone:>9.3f} {sizes[kind] / sim_s * 30 / 1e6:>12.2f}")


if __name__ == "__main__":
    main()
