"""The fuzzer's long campaign: ``python bench/fuzz.py [N] [--seed S]``.

Runs ``fleet check`` in process on N fuzzed scenario cases (tests/fuzz_cases.py: structural
and textual mutations of the shipped scenarios, ``--set`` values, YAML bombs, deep nesting,
binary, the file system's edges), each with a time bound, and prints the counts: valid, clean
error, traceback, hang, by kind of mutation, with the slowest case and the peak memory. A
traceback or a hang is a bug; the first few are printed with their seeds (``make_case(seed)``
gives the case back).
"""

from __future__ import annotations

import argparse
import os
import resource
import signal
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

# not bench/ first (its payload.py would shadow the payload package), the tests' cases instead
_ROOT = Path(__file__).resolve().parents[1]
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _ROOT / "bench"]
sys.path.insert(0, str(_ROOT / "tests"))
from fuzz_cases import check_case, make_case  # noqa: E402

TIME_BOUND = 30.0  # s per case


class _HangError(Exception):
    pass


def _alarm(signum, frame):
    raise _HangError()


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("n", type=int, nargs="?", default=1200)
    p.add_argument("--seed", type=int, default=1_000_000, help="first case's seed")
    args = p.parse_args()
    counts: Counter[tuple[str, str]] = Counter()
    bad: list[str] = []
    slowest = (0.0, -1)
    signal.signal(signal.SIGALRM, _alarm)
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "case.yaml"
        for seed in range(args.seed, args.seed + args.n):
            text, overrides, kind = make_case(seed)
            start = time.perf_counter()
            signal.setitimer(signal.ITIMER_REAL, TIME_BOUND)
            try:
                outcome, err = check_case(text, overrides, path)
            except _HangError:
                outcome, err = "hang", f"past {TIME_BOUND} s"
            finally:
                signal.setitimer(signal.ITIMER_REAL, 0)
            took = time.perf_counter() - start
            slowest = max(slowest, (took, seed))
            counts[(kind, outcome)] += 1
            if outcome in ("traceback", "hang") and len(bad) < 10:
                bad.append(f"seed {seed} ({kind}): {outcome}: {err.strip()[-300:]}")
    wall = time.perf_counter() - t0
    kinds = sorted({k for k, _ in counts})
    outcomes = ("ok", "error", "traceback", "hang")
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # kB on Linux
    print(f"{args.n} cases in {wall:.1f} s (load {os.getloadavg()[0]:.1f}); slowest "
          f"{slowest[0]:.2f} s (seed {slowest[1]}); peak memory {peak:.0f} MB")
    print(f"{'kind':<12}" + "".join(f"{o:>11}" for o in outcomes))
    for k in kinds:
        print(f"{k:<12}" + "".join(f"{counts[(k, o)]:>11}" for o in outcomes))
    print(f"{'total':<12}" + "".join(
        f"{sum(counts[(k, o)] for k in kinds):>11}" for o in outcomes))
    for line in bad:
        print(line)
    return 1 if any(counts[(k, o)] for k in kinds for o in ("traceback", "hang")) else 0


if __name__ == "__main__":
    sys.exit(main())
