"""Which options no test mentions: every flag of the ``fleet`` command (walking the subcommands of
``fleet.cli.build_parser()``) and every key of a scenario file (walking ``fleet.scenario.
json_schema()``, through ``$ref``, ``anyOf``/``oneOf`` and array items), each looked for in the
sources of ``tests/``.

A flag counts as mentioned where its string (``--retry-failed``) appears in a test. A scenario
key counts as mentioned where its dotted path appears (``payload.belief.mass``, with list
indices written ``robots.0``, ``robots.*`` or ``robots.NAME``), or where its own name appears in
the form a scenario gives it in a test: ``name:`` (YAML), ``"name"`` / ``'name'`` (a dict),
``name=`` (``--set`` or a keyword argument) or ``.name`` (an attribute of the loaded model).
That is a lead, not proof: a mention says where to look, and only reading the test says whether
it fails when the option is ignored. ``--strict`` counts a key as mentioned only by its whole
dotted path (or its last two parts, ``belief.mass``), which lists far more.

Run: ``python bench/options_audit.py [--strict] [--tests DIR]``; it prints the flags and keys no
test mentions and a count of all of them, and exits 0."""

from __future__ import annotations

import argparse
import bisect
import re
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
# Run as a script, this folder comes first on sys.path, where bench/payload.py would shadow the
# package payload: the repository root instead.
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != ROOT / "bench"]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


def cli_flags() -> list[tuple[str, tuple[str, ...]]]:
    """Every ``(command, option strings)`` of the ``fleet`` command: ``("sweep", ("--quiet",
    "-q"))``, the long one first;
    the top level's own flags under command ``""``. Positional arguments and ``--help`` are
    left out."""
    from fleet.cli import build_parser

    out: list[tuple[str, tuple[str, ...]]] = []

    def walk(parser: argparse.ArgumentParser, command: str) -> None:
        for action in parser._actions:  # argparse keeps no public list of them
            if isinstance(action, argparse._SubParsersAction):
                for name, sub in action.choices.items():
                    walk(sub, f"{command} {name}".strip())
            elif isinstance(action, argparse._HelpAction):
                continue
            elif action.option_strings:
                out.append((command, tuple(sorted(action.option_strings, key=len,
                                                  reverse=True))))

    walk(build_parser(), "")
    return out


def scenario_keys(schema: dict[str, Any] | None = None) -> list[str]:
    """Every dotted key of a scenario file, list items as ``*``: ``robots.*.belief.mass``.
    A definition reached again below itself (a compound shape's pieces) is not walked twice."""
    if schema is None:
        from fleet.scenario import json_schema

        schema = json_schema()
    defs = schema.get("$defs", {})
    found: set[str] = set()

    def walk(node: Any, path: str, seen: frozenset[str]) -> None:
        if not isinstance(node, dict):
            return
        ref = node.get("$ref")
        if isinstance(ref, str) and ref.startswith("#/$defs/"):
            name = ref.rsplit("/", 1)[1]
            if name not in seen:
                walk(defs.get(name, {}), path, seen | {name})
        for alt in ("anyOf", "oneOf", "allOf"):
            for sub in node.get(alt, ()):
                walk(sub, path, seen)
        for sub in node.get("prefixItems", ()):
            walk(sub, path, seen)
        if isinstance(node.get("items"), dict):
            walk(node["items"], f"{path}.*" if path else "*", seen)
        if isinstance(node.get("additionalProperties"), dict):
            walk(node["additionalProperties"], f"{path}.*" if path else "*", seen)
        for key, sub in (node.get("properties") or {}).items():
            dotted = f"{path}.{key}" if path else key
            found.add(dotted)
            walk(sub, dotted, seen)

    walk(schema, "", frozenset())
    return sorted(found)


def test_sources(folder: Path) -> str:
    """All test sources and YAML fixtures below ``folder``, as one text."""
    parts = []
    for path in sorted(folder.rglob("*")):
        if path.suffix in (".py", ".yaml", ".yml", ".json") and path.is_file():
            parts.append(path.read_text(encoding="utf-8", errors="replace"))
    return "\n".join(parts)


def _dotted_pattern(dotted: str) -> re.Pattern[str]:
    """A dotted key as a test writes it: ``*`` as an index, ``*`` or a robot's name."""
    parts = [r"(?:\*|\d+|[A-Za-z_][A-Za-z0-9_-]*)" if p == "*" else re.escape(p)
             for p in dotted.split(".")]
    return re.compile(r"(?<![A-Za-z0-9_])" + r"\.".join(parts) + r"(?![A-Za-z0-9_])")


_NAMES: dict[int, set[str]] = {}


def _name_forms(text: str) -> set[str]:
    """Every name of ``text`` in a scenario's forms (``name:``, ``"name"``, ``'name'``,
    ``name=``, ``.name``), found once per text."""
    got = _NAMES.get(id(text))
    if got is None:
        got = set(re.findall(r"(?<![A-Za-z0-9_])([A-Za-z_][A-Za-z0-9_]*)\s*:", text))
        got |= set(re.findall(r"[\"']([A-Za-z_][A-Za-z0-9_]*)[\"']", text))
        got |= set(re.findall(r"(?<![A-Za-z0-9_.\-])([A-Za-z_][A-Za-z0-9_]*)=", text))
        got |= set(re.findall(r"\.([A-Za-z_][A-Za-z0-9_]*)(?![A-Za-z0-9_])", text))
        _NAMES.clear()
        _NAMES[id(text)] = got
    return got


def key_mentioned(dotted: str, text: str, strict: bool = False) -> bool:
    """Whether ``text`` mentions the scenario key ``dotted`` (module docstring)."""
    parts = [p for p in dotted.split(".") if p != "*"]
    if not strict and parts[-1] in _name_forms(text):
        return True
    if parts[-1] not in text:
        return False
    tail = ".".join(dotted.split(".")[-2:]) if dotted.count(".") else dotted
    return bool(_dotted_pattern(dotted).search(text) or (
        "." in tail and "*" not in tail and _dotted_pattern(tail).search(text)))


def flag_mentioned(command: str, flags: tuple[str, ...], text: str, window: int = 400) -> bool:
    """Whether ``text`` gives one of ``flags`` (``--quiet``, ``-q``) near ``command``'s name
    (within ``window`` characters, as in ``main(["sweep", spec, "--retry-failed"])``): the same
    flag of another command is not a mention of this one's."""
    verb = command.split()[-1] if command else ""
    near = [m.start() for m in re.finditer(
        rf"(?<![A-Za-z0-9_-]){re.escape(verb)}(?![A-Za-z0-9_-])", text)] if verb else []
    for flag in flags:
        for m in re.finditer(rf"(?<![A-Za-z0-9_-]){re.escape(flag)}(?![A-Za-z0-9_-])", text):
            if not verb:
                return True
            i = bisect.bisect_left(near, m.start() - window)
            if i < len(near) and near[i] <= m.start() + window:
                return True
    return False


# keys whose effect is outside what a short run records, or that only say how it is run
NO_EFFECT_EXPECTED = ("name", "description", "seed", "metrics.", "viewer.", "telemetry.",
                      "zenoh.", "recording.", "time.mode", "time.deadline", "time.controllers",
                      "time.hosts", "duration", "plugins")


def numeric_leaves(data: Any, path: str = "") -> list[tuple[str, Any]]:
    """Every number (and every vector's first number) of plain scenario data, as ``(dotted
    path, value)``; list items by index."""
    out: list[tuple[str, Any]] = []
    if isinstance(data, dict):
        for k, v in data.items():
            out += numeric_leaves(v, f"{path}.{k}" if path else str(k))
    elif isinstance(data, list):
        if data and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in data):
            out.append((f"{path}.0", data[0]))
        else:
            for i, v in enumerate(data):
                out += numeric_leaves(v, f"{path}.{i}")
    elif isinstance(data, (int, float)) and not isinstance(data, bool):
        out.append((path, data))
    return out


def perturbed(value: Any, key: str = "") -> Any:
    if key == "time.physics_dt":  # the control period stays a whole number of steps
        return value / 2
    if key == "time.control_period":
        return value * 2
    if isinstance(value, int):
        return value + 1
    return value * 1.1 if value != 0 else 0.01


def perturb(file: str, duration: float) -> list[tuple[str, str]]:
    """Each number of the scenario ``file`` (and each plant parameter as the controller's
    ``controller.model`` belief) changed by 10 % (an integer by 1, a zero to 0.01), the run
    repeated for ``duration`` s in process: ``(key, what happened)`` for every change that left
    the recording as it was, or was refused. Keys of :data:`NO_EFFECT_EXPECTED` are skipped."""
    import tempfile

    import numpy as np

    from fleet.recording import load as load_recording
    from fleet.scenario import ScenarioError
    from fleet.scenario import load as load_scenario
    from fleet.sim.runner import run

    short = [f"duration={duration}", f"metrics.settle_time={duration / 2}",
             "time.mode=inprocess", "recording.scene_rate=0"]
    base = load_scenario(file, short)
    data = base.to_dict()
    leaves = numeric_leaves(data)
    for i, r in enumerate(data.get("robots", [])):
        leaves += [(f"robots.{i}.controller.model.{k}", v) for k, v in r["params"].items()
                   if isinstance(v, (int, float)) and not isinstance(v, bool)]

    def arrays(sc: Any, out: Path) -> list[np.ndarray]:
        run(sc, out, progress=False)
        rec = load_recording(out)
        got = [rec.robots[n][k] for n in rec.robot_names for k in rec.robots[n].keys()]
        got += [tr[k] for tr in rec.tracks.values() for k in tr.keys()]
        return got

    found = []
    with tempfile.TemporaryDirectory() as tmp:
        ref = arrays(base, Path(tmp) / "ref")
        for key, value in leaves:
            if key.startswith(NO_EFFECT_EXPECTED):
                continue
            try:
                sc = load_scenario(file, [*short, f"{key}={perturbed(value, key)!r}"])
            except ScenarioError as e:
                found.append((key, f"refused: {str(e).splitlines()[-1].strip()}"))
                continue
            got = arrays(sc, Path(tmp) / "run")
            if len(got) == len(ref) and all(
                    a.shape == b.shape and np.array_equal(a, b, equal_nan=True)
                    for a, b in zip(got, ref, strict=True)):
                found.append((key, f"{value!r} -> {perturbed(value, key)!r}: the same recording"))
    return found


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--tests", type=Path, default=ROOT / "tests", help="the tests' folder")
    ap.add_argument("--strict", action="store_true",
                    help="a key counts only by its dotted path (or its last two parts)")
    ap.add_argument("--perturb", metavar="SCENARIO", action="append",
                    help="instead: change each number of this scenario by 10 %% and list those "
                    "whose change leaves a short run's recording as it was (repeatable)")
    ap.add_argument("--duration", type=float, default=0.3,
                    help="with --perturb: the runs' duration (s; default 0.3)")
    args = ap.parse_args(argv)
    if args.perturb:
        for file in args.perturb:
            found = perturb(file, args.duration)
            print(f"{file}: {len(found)} change(s) with no effect on a {args.duration:g} s run "
                  "(or refused):")
            for key, what in found:
                print(f"  {key}: {what}")
        return 0
    text = test_sources(args.tests)
    flags = cli_flags()
    keys = scenario_keys()
    lone_flags = [(c, f) for c, f in flags if not flag_mentioned(c, f, text)]
    lone_keys = [k for k in keys if not key_mentioned(k, text, strict=args.strict)]
    print(f"CLI flags no test mentions ({len(lone_flags)} of {len(flags)}):")
    for command, names in lone_flags:
        print(f"  fleet {command} {names[0]}" if command else f"  fleet {names[0]}")
    print(f"scenario keys no test mentions ({len(lone_keys)} of {len(keys)}"
          f"{', strict' if args.strict else ''}):")
    for k in lone_keys:
        print(f"  {k}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
