"""Micro-benchmark: microseconds per robot tick written by fleet.recording.Recorder.

Not a test. Writes a 10 s run at 1 kHz with 6 robots and one wall (60k robot ticks) of smooth
data with full-precision noise (so it compresses about as badly as real simulation output) into
a temporary folder and prints the write cost per robot tick (the time inside ``robot_tick``,
``event`` and ``close``: chunk indexing, compression and I/O included), the file size and the
time ``load`` takes to read it back.

    python bench/recording_write.py [--robots 6] [--seconds 10] [--dt 0.001]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time

import numpy as np

from fleet.recording import Recorder, load


def make_ticks(n_ticks: int, dt: float, seed: int) -> list[dict[str, np.ndarray]]:
    """Precomputed per-tick field dicts (one robot), so the timing is the recorder's alone."""
    rng = np.random.default_rng(seed)
    t = np.arange(n_ticks) * dt
    ticks = []
    for k in range(n_ticks):
        s = t[k]
        noise = rng.normal(scale=1e-4, size=8)
        ticks.append(
            {
                "q": np.array([s, 0.01 * np.sin(s), 0.1 * s, 20 * s, 20 * s, 0.5, 1.0]) + noise[0],
                "zd": np.array([20.0, 20.0, 0.0, 0.0]) + noise[:4],
                "ee": np.array([s + 0.5, 0.25 * np.sin(s)]) + noise[4:6],
                "ee_vel": np.array([1.0, 0.25 * np.cos(s)]) + noise[6:8],
                "ee_des": np.array([s + 0.5, 0.25 * np.sin(s)]),
                "ee_vel_des": np.array([1.0, 0.25 * np.cos(s)]),
                "axle": np.array([s - 0.116, 0.0]) + noise[:2],
                "axle_des": np.array([s - 0.116, 0.0]),
                "tau": rng.normal(size=4),
                "F_meas": rng.normal(size=2),
                "F_dist": np.zeros(2),
                "F_des": np.zeros(2),
                "wall_force": np.zeros(2),
                "wall_pen": np.zeros(1),
            }
        )
    return ticks


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", type=int, default=6)
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--dt", type=float, default=1e-3)
    parser.add_argument("--compression", default="zstd", choices=["zstd", "lz4", ""])
    parser.add_argument("--level", type=int, default=None, help="zstd level")
    parser.add_argument("--repeat", type=int, default=5, help="runs; the machine may be shared")
    args = parser.parse_args()

    n_ticks = round(args.seconds / args.dt)
    names = [f"r{i + 1}" for i in range(args.robots)]
    ticks = {name: make_ticks(n_ticks, args.dt, seed=i) for i, name in enumerate(names)}
    total = n_ticks * len(names)
    options = {"compression": args.compression}
    if args.level is not None:
        options["compression_level"] = args.level
    costs = []
    for _ in range(args.repeat):
        with tempfile.TemporaryDirectory() as out:
            rec = Recorder(out, {"name": "bench"}, robots=names, walls=["wall"], **options)
            rec.event(0.0, "started")
            start = time.perf_counter()
            for k in range(n_ticks):
                t = k * args.dt
                for name in names:
                    rec.robot_tick(name, t, ticks[name][k])
            rec.event(n_ticks * args.dt, "finished")
            rec.close()
            costs.append((time.perf_counter() - start) / total * 1e6)
            size = (rec.out_dir / "recording.mcap").stat().st_size
            start = time.perf_counter()
            loaded = load(out)
            load_s = time.perf_counter() - start
        assert sum(len(tr) for tr in loaded.robots.values()) == total and loaded.complete
    print(
        f"{total} robot ticks ({len(names)} robots x {n_ticks}), compression "
        f"{args.compression or 'none'!r}: {min(costs):.2f} us per robot tick written (best of "
        f"{len(costs)}; median {statistics.median(costs):.2f}), file {size / 1e6:.1f} MB, "
        f"load {load_s * 1e3:.0f} ms"
    )


if __name__ == "__main__":
    main()
