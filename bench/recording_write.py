"""Micro-benchmark: microseconds per robot tick written by fleet.recording.Recorder.

Not a test. Writes a 10 s run at 1 kHz with 6 robots and one wall (60k robot ticks) of smooth
data with full-precision noise (so it compresses about as badly as real simulation output) into
a temporary folder, through the runtime's own path: ``fleet.sim.record.RecordLayout.write``
(what ``World.record`` calls) with the state as the world holds it (Python floats in lists and
tuples, which the recorder packs with its precompiled per-field structs). For comparison, the
same ticks as float64 arrays straight into ``Recorder.robot_tick`` (the recorder's other
path). Both in each of the recorder's layouts (``--layouts``: ``columns``, the default, a
block per channel and chunk; ``rows``, a message per tick). Each round writes once with each
kind and layout, in an order that rotates; medians over the rounds. Prints the write cost per
robot tick (the time inside the writes and ``close``: chunk indexing, compression and I/O
included), the file size and the time ``load`` takes to read it back.

    python bench/recording_write.py [--robots 6] [--seconds 10] [--dt 0.001] [--rounds 5] \
        [--layouts columns rows]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

# Run as a script, bench/ comes first on sys.path, and bench/payload.py would shadow the
# payload package: the project root instead.
ROOT = Path(__file__).resolve().parents[1]
sys.path[:] = [str(ROOT)] + [p for p in sys.path if Path(p or ".").resolve() != ROOT / "bench"]

import numpy as np  # noqa: E402 - after the sys.path fix above

from fleet.recording import Recorder, load  # noqa: E402
from fleet.sim.record import RecordLayout  # noqa: E402
from fleet.sim.sensors import TrueState  # noqa: E402
from robot.plant import EEForces  # noqa: E402


def make_states(n_ticks: int, dt: float, seed: int) -> list[tuple[Any, ...]]:
    """Per tick of one robot, precomputed so that the timing is the recording's alone: ``q``,
    ``zd`` (lists of floats, as the robot bank keeps them), end-effector position and velocity,
    axle midpoint, torques (tuples), the forces on the end-effector (one wall), and the
    references the controller reported (tuples)."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n_ticks):
        s = k * dt
        noise = rng.normal(scale=1e-4, size=8).tolist()
        tau = tuple(rng.normal(size=4).tolist())
        f = tuple(rng.normal(size=2).tolist())
        n0 = noise[0]
        q = [s + n0, 0.01 * np.sin(s) + n0, 0.1 * s + n0, 20 * s + n0, 20 * s + n0, 0.5 + n0,
             1.0 + n0]
        zd = [20.0 + noise[0], 20.0 + noise[1], noise[2], noise[3]]
        ee = (s + 0.5 + noise[4], 0.25 * float(np.sin(s)) + noise[5])
        ee_vel = (1.0 + noise[6], 0.25 * float(np.cos(s)) + noise[7])
        axle = (s - 0.116 + noise[0], noise[1])
        forces = EEForces(f, (0.0, 0.0), ((0.0, 0.0),), (0.0,))
        refs = {"ee_des": (s + 0.5, 0.25 * float(np.sin(s))),
                "ee_vel_des": (1.0, 0.25 * float(np.cos(s))),
                "axle_des": (s - 0.116, 0.0), "F_des": (0.0, 0.0)}
        out.append((q, zd, ee, ee_vel, axle, tau, forces, refs))
    return out


def as_arrays(state: tuple[Any, ...]) -> dict[str, np.ndarray]:
    """The same tick as the float64 arrays of the recorder's buffer path."""
    q, zd, ee, ee_vel, axle, tau, f, refs = state
    a = np.array
    return {"q": a(q), "zd": a(zd), "ee": a(ee), "ee_vel": a(ee_vel), "ee_des": a(refs["ee_des"]),
            "ee_vel_des": a(refs["ee_vel_des"]), "axle": a(axle), "axle_des": a(refs["axle_des"]),
            "tau": a(tau), "F_meas": a(f.measured), "F_dist": a(f.unmeasured),
            "F_des": a(refs["F_des"]), "wall_force": a([c for w in f.walls for c in w], float),
            "wall_pen": a(f.penetration, float)}


def write_runtime(rec: Recorder, names: list[str], states: dict[str, list], n_ticks: int,
                  dt: float) -> None:
    layout = RecordLayout(names)
    for k in range(n_ticks):
        per = [states[name][k] for name in names]
        truth = TrueState(k, k * dt, [s[0] for s in per], [s[1] for s in per],
                          [s[6] for s in per])
        layout.write(rec, truth, ([s[2] for s in per], [s[3] for s in per]),
                     [s[4] for s in per], {name: s[5] for name, s in zip(names, per)},
                     [{}] * len(names), {}, {name: s[7] for name, s in zip(names, per)})


def write_arrays(rec: Recorder, names: list[str], arrays: dict[str, list], n_ticks: int,
                 dt: float) -> None:
    for k in range(n_ticks):
        t = k * dt
        for name in names:
            rec.robot_tick(name, t, arrays[name][k])


def one_round(kind: str, layout: str, names: list[str], data: dict[str, list], n_ticks: int,
              dt: float, options: dict[str, Any]) -> tuple[float, float, float]:
    """us per robot tick written, file size (MB), load time (ms), the recorder writing
    ``layout`` (``columns``: a block per channel and chunk; ``rows``: a message per tick)."""
    total = n_ticks * len(names)
    with tempfile.TemporaryDirectory() as out:
        rec = Recorder(out, {"name": "bench"}, robots=names, walls=["wall"], layout=layout,
                       **options)
        rec.event(0.0, "started")
        # the runtime kind builds its per-tick truth object inside the timed part, as the
        # world does every tick
        start = time.perf_counter()
        (write_runtime if kind == "runtime" else write_arrays)(rec, names, data, n_ticks, dt)
        rec.event(n_ticks * dt, "finished")
        rec.close()
        cost = (time.perf_counter() - start) / total * 1e6
        size = (rec.out_dir / "recording.mcap").stat().st_size / 1e6
        start = time.perf_counter()
        loaded = load(out)
        load_ms = (time.perf_counter() - start) * 1e3
    assert sum(len(tr) for tr in loaded.robots.values()) == total and loaded.complete
    return cost, size, load_ms


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", type=int, default=6)
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--dt", type=float, default=1e-3)
    parser.add_argument("--compression", default="zstd", choices=["zstd", "lz4", ""])
    parser.add_argument("--level", type=int, default=None, help="zstd level")
    parser.add_argument("--rounds", type=int, default=5, help="interleaved rounds")
    parser.add_argument("--layouts", nargs="+", default=["columns", "rows"],
                        choices=["columns", "rows"], help="the recorder's layouts to time")
    args = parser.parse_args()

    n_ticks = round(args.seconds / args.dt)
    names = [f"r{i + 1}" for i in range(args.robots)]
    states = {name: make_states(n_ticks, args.dt, seed=i) for i, name in enumerate(names)}
    data: dict[str, dict[str, list[Any]]] = {
        "runtime": states,
        "arrays": {name: [as_arrays(s) for s in states[name]] for name in names}}
    options: dict[str, Any] = {"compression": args.compression}
    if args.level is not None:
        options["compression_level"] = args.level
    kinds = [(kind, layout) for layout in args.layouts for kind in data]
    results: dict[tuple[str, str], list[tuple[float, float, float]]] = {k: [] for k in kinds}
    for r in range(args.rounds):
        order = kinds[r % len(kinds):] + kinds[: r % len(kinds)]  # rotates round by round
        for kind, layout in order:
            results[kind, layout].append(one_round(kind, layout, names, data[kind], n_ticks,
                                                   args.dt, options))
    total = n_ticks * len(names)
    print(f"{total} robot ticks ({len(names)} robots x {n_ticks}), compression "
          f"{args.compression or 'none'!r}, {args.rounds} interleaved rounds, medians:")
    for key in kinds:
        costs = [c for c, _, _ in results[key]]
        kind = f"{key[0]}, {key[1]}"
        print(f"  {kind:17s} {statistics.median(costs):6.2f} us per robot tick written "
              f"(rounds {min(costs):.2f}..{max(costs):.2f}), file "
              f"{statistics.median(s for _, s, _ in results[key]):.1f} MB, load "
              f"{statistics.median(m for _, _, m in results[key]):.0f} ms")


if __name__ == "__main__":
    main()
