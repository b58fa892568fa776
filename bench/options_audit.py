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


def key_mentioned(dotted: str, text: str, strict: bool = False) -> bool:
    """Whether ``text`` mentions the scenario key ``dotted`` (module docstring)."""
    parts = [p for p in dotted.split(".") if p != "*"]
    tail = ".".join(dotted.split(".")[-2:]) if dotted.count(".") else dotted
    if _dotted_pattern(dotted).search(text) or (
            "." in tail and "*" not in tail and _dotted_pattern(tail).search(text)):
        return True
    if strict and len(parts) > 1:
        return False
    name = re.escape(parts[-1])
    forms = (rf"(?<![A-Za-z0-9_]){name}\s*:", rf"[\"']{name}[\"']",
             rf"(?<![A-Za-z0-9_.\-]){name}=", rf"\.{name}(?![A-Za-z0-9_])")
    return any(re.search(f, text) for f in forms)


def flag_mentioned(command: str, flags: tuple[str, ...], text: str, window: int = 400) -> bool:
    """Whether ``text`` gives one of ``flags`` (``--quiet``, ``-q``) near ``command``'s name
    (within ``window`` characters, as in ``main(["sweep", spec, "--retry-failed"])``): the same
    flag of another command is not a mention of this one's."""
    verb = command.split()[-1] if command else ""
    near = [m.start() for m in re.finditer(
        rf"(?<![A-Za-z0-9_-]){re.escape(verb)}(?![A-Za-z0-9_-])", text)] if verb else []
    for flag in flags:
        for m in re.finditer(rf"(?<![A-Za-z0-9_-]){re.escape(flag)}(?![A-Za-z0-9_-])", text):
            if not verb or any(abs(m.start() - n) <= window for n in near):
                return True
    return False


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--tests", type=Path, default=ROOT / "tests", help="the tests' folder")
    ap.add_argument("--strict", action="store_true",
                    help="a key counts only by its dotted path (or its last two parts)")
    args = ap.parse_args(argv)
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
