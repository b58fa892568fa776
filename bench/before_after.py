"""Before/after comparisons: one benchmark script run against an older commit and against the
current code, in interleaved rounds, medians of every number it prints.

Not a test. The old code is checked out into a temporary folder with ``git worktree add``
(removed again at the end, whatever happens); ``--only PATH ...`` takes just those paths from
the old commit and everything else from the new side (to time one module's change). The new
side is the working tree, or ``--new REV`` checked out the same way. The same script (the new
side's copy, put into each tree's ``bench/``) runs in each tree with ``PYTHONPATH`` set to it,
so each side imports its own code. A checked-out tree gets its compiled robot kernel built
first where it has one (``robot/_kernel_build.py``, and the column codec,
``fleet/recording/_columns_build.py``; ``--no-build``: the Python path there).

Each round runs both sides once, the order alternating. Every output line's numbers are
matched by the line's text around them, round by round, and printed as their medians, the
old side's line above the new side's. The load average is printed before and after.

    python bench/before_after.py OLD [--new REV] [--only PATH ...] [--rounds 3] \\
        -- bench/SCRIPT.py [ARGS ...]
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
NUMBER = re.compile(r"-?\d[\d,]*(?:\.\d+)?(?:e[-+]?\d+)?")


def git(*args: str, cwd: Path = ROOT) -> str:
    return subprocess.run(["git", *args], cwd=cwd, check=True, capture_output=True,
                          text=True).stdout


def checkout(rev: str, where: Path) -> Path:
    git("worktree", "add", "--detach", str(where), rev)
    return where


BUILDS = ("robot/_kernel_build.py", "fleet/recording/_columns_build.py")  # compiled parts


def build_kernel(tree: Path) -> None:
    """Build the compiled parts a checked-out tree has (the robot kernel; the column codec
    since it exists), so that each side runs as its own checkout would once installed."""
    for build in BUILDS:
        if (tree / build).exists():
            subprocess.run([sys.executable, build], cwd=tree, check=True,
                           capture_output=True, start_new_session=True)


def run_side(tree: Path, script: Path, args: list[str], timeout: float) -> str:
    env = dict(os.environ, PYTHONPATH=str(tree))
    r = subprocess.run([sys.executable, str(tree / "bench" / script.name), *args], cwd=tree,
                       env=env, capture_output=True, text=True, timeout=timeout,
                       start_new_session=True)
    if r.returncode != 0:
        raise RuntimeError(f"{script.name} failed in {tree} ({r.returncode}):\n{r.stderr[-3000:]}")
    return r.stdout


def split(out: str) -> list[tuple[str, list[float]]]:
    """Each line as its text with the numbers taken out, and the numbers."""
    lines = []
    for line in out.splitlines():
        nums = [float(m.replace(",", "")) for m in NUMBER.findall(line)]
        lines.append((NUMBER.sub("\0", line), nums))
    return lines


def medians(outputs: list[str]) -> list[str]:
    """The lines of the first output with each number the median over the outputs of the
    number at its place (lines matched by their text and order)."""
    runs = [split(o) for o in outputs]
    out = []
    for i, (text, _) in enumerate(runs[0]):
        same = [r[i][1] for r in runs if i < len(r) and r[i][0] == text]
        cols = [f"{statistics.median(col):.4g}" for col in zip(*same)]
        pieces = text.split("\0")
        out.append(pieces[0] + "".join(c + rest for c, rest in zip(cols, pieces[1:])))
    return out


def main() -> int:
    argv = sys.argv[1:]
    if "--" not in argv:
        print(__doc__, file=sys.stderr)
        return 2
    cut = argv.index("--")
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("old", help="the commit before")
    p.add_argument("--new", help="the commit after (default: the working tree)")
    p.add_argument("--only", nargs="+", default=[], help="paths taken from the old commit")
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--timeout", type=float, default=1800.0, help="s per run")
    p.add_argument("--no-build", action="store_true", help="no compiled kernel in checkouts")
    args = p.parse_args(argv[:cut])
    script, script_args = Path(argv[cut + 1]), argv[cut + 2:]
    print(f"load average before: {' '.join(f'{x:.1f}' for x in os.getloadavg())}")
    tmp = Path(tempfile.mkdtemp(prefix="fleet-before-after-"))
    trees: list[Path] = []
    try:
        if args.new:
            new = checkout(args.new, tmp / "new")
            trees.append(new)
        else:
            new = ROOT
        if args.only:
            old = checkout(args.new or "HEAD", tmp / "old")
            trees.append(old)
            git("checkout", args.old, "--", *args.only, cwd=old)
        else:
            old = checkout(args.old, tmp / "old")
            trees.append(old)
        source = (new / script).resolve() if not script.is_absolute() else script
        for tree in trees:
            (tree / "bench").mkdir(exist_ok=True)
            if (tree / "bench" / source.name).resolve() != source:  # --new: its own copy
                shutil.copy2(source, tree / "bench" / source.name)
            if not args.no_build:
                build_kernel(tree)
        sides = {"old": old, "new": new}
        outputs: dict[str, list[str]] = {"old": [], "new": []}
        for r in range(args.rounds):
            for side in (("old", "new") if r % 2 == 0 else ("new", "old")):
                outputs[side].append(run_side(sides[side], source, script_args, args.timeout))
        print(f"{source.name} {' '.join(script_args)}: {args.old}"
              f"{' (' + ' '.join(args.only) + ')' if args.only else ''} against "
              f"{args.new or 'the working tree'}, {args.rounds} interleaved rounds, medians")
        old_lines, new_lines = medians(outputs["old"]), medians(outputs["new"])
        for a, b in zip(old_lines, new_lines):
            if a == b:
                print(f"       {a}")
            else:
                print(f"  old: {a}\n  new: {b}")
    finally:
        for tree in trees:
            subprocess.run(["git", "worktree", "remove", "--force", str(tree)], cwd=ROOT,
                           capture_output=True)
        subprocess.run(["git", "worktree", "prune"], cwd=ROOT, capture_output=True)
        shutil.rmtree(tmp, ignore_errors=True)
        print(f"load average after: {' '.join(f'{x:.1f}' for x in os.getloadavg())}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
