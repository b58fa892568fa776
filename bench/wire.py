"""Benchmark: the wire codec's hot paths, per call (ns), against hand-indexed struct code.

Not a test. The world packs a :class:`Sensors` and unpacks a :class:`Command` per robot and
tick, the controller the other way round. Their hot loops call the entry points that
:func:`fleet.runtime.messages.fast_codec` generates from the dataclass layout
(``Sensors.pack``, ``Command.unpack_fields``, ...). The baseline, in the same run, is what the
hot loops did before: the message's ``struct`` called inline with the field slices written out
by hand (``v[3:10]``, ...), for the same layout. The generic codec (``encode`` and ``decode``
through the dataclass) is shown for scale.

Each number is the median over ``--repeat`` rounds of ``--number`` calls, in ns per call; the
three forms of a case take turns in every round, the order rotating from round to round (so a
burst of load on the machine hits them alike), and the ratio is the median of the rounds'
ratios.

    python bench/wire.py [--number 200000] [--repeat 9]
"""

from __future__ import annotations

import argparse
import platform
import statistics
import sys
import timeit
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from fleet.runtime.messages import Command, Sensors, decode  # noqa: E402

Q = tuple(0.1 * i for i in range(7))
ZD = (0.5, -0.5, 0.25, 0.125)
F = (1.5, -2.5)
TAU = (1.0, 2.0, 3.0, 4.0)
REF = ((0.1, 0.2), (0.3, 0.4), (0.5, 0.6), (0.7, 0.8))

ENV = {
    "Sensors": Sensors, "Command": Command, "decode": decode,
    "q": Q, "zd": ZD, "F": F, "tau": TAU, "x": REF[0], "v": REF[1], "f": REF[2], "a": REF[3],
    "sp": Sensors._struct.pack, "su": Sensors._struct.unpack,
    "cp": Command._struct.pack, "cu": Command._struct.unpack,
    "ST": Sensors.TAG, "CT": Command.TAG,
    "s_pack": Sensors.pack, "s_unpack": Sensors.unpack_fields,
    "c_pack": Command.pack, "c_unpack": Command.unpack_fields,
}
ENV["sw"] = Sensors.pack(7, 0.007, Q, ZD, F)
ENV["cw"] = Command.pack(7, TAU, *REF, 0)
ENV["smsg"] = Sensors(7, 0.007, Q, ZD, F)
ENV["cmsg"] = Command(7, TAU, *REF)

# (what, hand-indexed baseline, generated entry point, generic codec)
CASES = [
    ("Sensors pack", "sp(ST, 7, 0.007, *q, *zd, *F)", "s_pack(7, 0.007, q, zd, F)",
     "smsg.encode()"),
    ("Sensors unpack", "w = su(sw); r = w[1], w[2], w[3:10], w[10:14], w[14:16]",
     "r = s_unpack(sw)", "decode(sw)"),
    ("Command pack", "cp(CT, 7, *tau, *x, *v, *f, *a, 0)", "c_pack(7, tau, x, v, f, a, 0)",
     "cmsg.encode()"),
    ("Command unpack",
     "w = cu(cw); r = w[1], w[2:6], w[6:8], w[8:10], w[10:12], w[12:14], w[14]",
     "r = c_unpack(cw)", "decode(cw)"),
]


def ns_per_call(stmts: list[str], number: int, repeat: int) -> list[list[float]]:
    """Time per call (ns) of each statement in each round, the statements timed in turn in
    every round, the order rotating (so a burst of load on the machine hits them alike)."""
    timers = [timeit.Timer(s, globals=ENV) for s in stmts]
    rounds: list[list[float]] = [[] for _ in stmts]
    n = len(stmts)
    for r in range(repeat):
        for i in [(r + j) % n for j in range(n)]:
            rounds[i].append(timers[i].timeit(number) / number * 1e9)
    return rounds


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--number", type=int, default=200_000)
    ap.add_argument("--repeat", type=int, default=9)
    args = ap.parse_args()
    # the generated entry points decode what the baseline decodes
    for _, base, fast, _generic in CASES[1::2]:
        a, b = dict(ENV), dict(ENV)
        exec(base, a)
        exec(fast, b)
        assert a["r"] == b["r"], (a["r"], b["r"])
    print(f"python {platform.python_version()}, {platform.machine()}; ns per call, median of "
          f"{args.repeat} interleaved rounds x {args.number}")
    print(f"{'':16} {'hand-indexed':>13} {'generated':>10} {'ratio':>6} {'generic':>8}")
    for what, base, fast, generic in CASES:
        rb, rf, rg = ns_per_call([base, fast, generic], args.number, args.repeat)
        ratio = statistics.median(f / b for f, b in zip(rf, rb))
        tb, tf, tg = (statistics.median(x) for x in (rb, rf, rg))
        print(f"{what:16} {tb:13.0f} {tf:10.0f} {ratio:6.2f} {tg:8.0f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
