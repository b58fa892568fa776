"""The ROS 2 recording's messages (``fleet export DIR --format ros2``): every topic laid out for
the whole run at once (``fleet.recording.ros2._ticks_fast``, what the export uses) against each
message serialized by rosbags (``_ticks``, the reference), on the same recording in the same
process, interleaved rounds; then the whole export. Checks first that both give the same bytes.

``python bench/ros2_export.py [--duration 10] [--rounds 3]``
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

# Run as a script, bench/ comes first on sys.path, and bench/payload.py would shadow the
# payload package: the project root instead.
ROOT = Path(__file__).resolve().parents[1]
sys.path[:] = [str(ROOT)] + [p for p in sys.path if Path(p or ".").resolve() != ROOT / "bench"]

from fleet.recording import load, ros2  # noqa: E402 - after the sys.path fix above
from fleet.scenario import load as load_scenario  # noqa: E402
from fleet.sim.runner import run  # noqa: E402


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--duration", type=float, default=10.0, help="s of box_corridor")
    p.add_argument("--rounds", type=int, default=3)
    args = p.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp) / "run"
        sc = load_scenario(ROOT / "scenarios/transport/box_corridor.yaml",
                           [f"duration={args.duration}", "metrics.settle_time=1"])
        run(sc, d, progress=False)
        rec = load(d)
        enc = ros2.Encoder(rec.robot_names)
        fast = ros2._ticks_fast(rec, enc)
        assert fast is not None and list(fast) == list(ros2._ticks(rec, enc)), "not the same"
        n = sum(len(m) for _, m in ros2._ticks(rec, enc))
        times: dict[str, list[float]] = {"reference": [], "fast": [], "export": []}
        for r in range(args.rounds):
            kinds = ["reference", "fast", "export"]
            for kind in kinds[r % 3:] + kinds[:r % 3]:
                t0 = time.perf_counter()
                if kind == "reference":
                    for _ in ros2._ticks(rec, enc):
                        pass
                elif kind == "fast":
                    for _ in ros2._ticks_fast(rec, enc) or ():
                        pass
                else:
                    ros2.export(d, Path(tmp) / "out")
                times[kind].append(time.perf_counter() - t0)
        size = (Path(tmp) / "out" / ros2.FILE).stat().st_size
    ref = statistics.median(times["reference"])
    print(f"box_corridor {args.duration:g} s: {n} messages, ros2.mcap {size / 1e6:.1f} MB")
    print("| kind | s (median) | us/message | x reference |")
    print("|---|---:|---:|---:|")
    for kind, ts in times.items():
        med = statistics.median(ts)
        print(f"| {kind} | {med:.3f} | {med / n * 1e6:.2f} | {ref / med:.1f} |")


if __name__ == "__main__":
    main()
