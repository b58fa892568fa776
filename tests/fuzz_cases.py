"""Scenario files and ``--set`` values for the fuzzer (tests/test_fuzz.py, bench/fuzz.py).

A case is a scenario text and overrides, made from a seed: structural mutations of a real
scenario (keys dropped, values replaced by other types, extreme numbers, lists grown or
emptied), textual mutations of its YAML (bytes flipped, cut, inserted, NUL and other binary),
YAML bombs (aliases expanded exponentially) and deep nesting. :func:`check_case` runs
``fleet check`` on one in process and says how it ended: ``ok`` (valid), ``error`` (a clean
error, exit code 2), or ``traceback`` (anything else: an exception or an unexpected code).
"""

from __future__ import annotations

import contextlib
import copy
import io
import random
from pathlib import Path
from typing import Any

import yaml

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = sorted((ROOT / "scenarios").rglob("*.yaml"))

_EXTREME: list[Any] = [0, -1, 1e-324, 5e-324, 1e-300, 1e300, -1e300, 1e308, float("inf"),
                       float("nan"), 2**63, -(2**63), 10**400, "", "x" * 1000, None, True, [],
                       {}, [1e300, 1e300], [[0, 0]] * 50, "1e3", 0.0, -0.0, 1e15, 1e9]


def _paths(data: Any, prefix: tuple = ()) -> list[tuple]:
    out = [prefix]
    if isinstance(data, dict):
        for k, v in data.items():
            out += _paths(v, prefix + (k,))
    elif isinstance(data, list):
        for i, v in enumerate(data):
            out += _paths(v, prefix + (i,))
    return out


def _set(data: Any, path: tuple, value: Any) -> Any:
    if not path:
        return value
    node = data
    for p in path[:-1]:
        node = node[p]
    node[path[-1]] = value
    return data


def _dotted(path: tuple) -> str:
    return ".".join(str(p) for p in path)


def make_case(seed: int) -> tuple[str, list[str], str]:
    """Case ``seed``: (scenario text, overrides, what kind of mutation)."""
    rng = random.Random(seed)
    base = SCENARIOS[rng.randrange(len(SCENARIOS))]
    text = base.read_text()
    kind = rng.choice(["structural", "structural", "override", "textual", "bomb", "deep",
                       "binary"])
    overrides: list[str] = []
    if kind == "structural":
        data = yaml.safe_load(text)
        for _ in range(rng.randint(1, 3)):
            paths = _paths(data)
            path = paths[rng.randrange(len(paths))]
            if path and rng.random() < 0.3:
                parent = data
                for p in path[:-1]:
                    parent = parent[p]
                try:
                    del parent[path[-1]]
                except (KeyError, IndexError, TypeError):
                    pass
            else:
                data = _set(data, path, copy.deepcopy(rng.choice(_EXTREME)))
        text = yaml.safe_dump(data, sort_keys=False, allow_unicode=True)
    elif kind == "override":
        data = yaml.safe_load(text)
        paths = [p for p in _paths(data) if p]
        for _ in range(rng.randint(1, 3)):
            path = paths[rng.randrange(len(paths))]
            value = rng.choice(["1e300", "-1", "0", "5e-324", "nan", ".inf", "[1, 2", "{a: b}",
                                "[]", "x", "&a [*a]", "[" * 80 + "]" * 80, "1e-9", "1e9",
                                "null", "\x00", "!!python/object:os.system x"])
            key = _dotted(path) if rng.random() < 0.9 else rng.choice(
                ["", "=", "a..b", "robots.99.name", "robots[0]]", "..", "x" * 300])
            overrides.append(f"{key}={value}")
    elif kind == "textual":
        b = bytearray(text.encode())
        for _ in range(rng.randint(1, 8)):
            op = rng.random()
            if not b:
                b = bytearray(b"\n")
            p = rng.randrange(len(b))
            if op < 0.4:
                b[p] = rng.randrange(256)
            elif op < 0.6:
                del b[p:p + rng.randint(1, 40)]
            elif op < 0.8:
                b[p:p] = rng.choice([b":", b"- ", b"  ", b"&a ", b"*a", b"{", b"[", b"\t", b"'",
                                     b'"', b"!!", b"%YAML 1.1\n", b"---\n", b"? "])
            else:
                b = b[: p]
        text = b.decode("utf-8", "replace")
    elif kind == "bomb":
        n = rng.randint(5, 12)
        width = rng.randint(4, 10)
        lines = [f"a0: &a0 [{', '.join(['x'] * width)}]"]
        lines += [f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * width) + "]"
                  for i in range(1, n)]
        text = "\n".join(lines) + "\n" + text if rng.random() < 0.5 else \
            text + "\ndescription: " + "\n".join(lines)
    elif kind == "deep":
        depth = rng.choice([65, 200, 1000, 5000, 50000])
        opener, closer = rng.choice([("[", "]"), ("{a: ", "}")])
        text = text + "\nextra: " + opener * depth + closer * depth + "\n"
    else:  # binary
        text = bytes(rng.randrange(256) for _ in range(rng.randint(1, 4000))).decode(
            "latin-1")
    return text, overrides, kind


def check_case(text: str, overrides: list[str], path: Path) -> tuple[str, str]:
    """Write ``text`` to ``path`` and run ``fleet check`` on it; (outcome, standard error)."""
    from fleet.cli import main

    path.write_text(text, encoding="utf-8", errors="surrogateescape")
    args = ["check", str(path)] + [a for o in overrides for a in ("--set", o)]
    err = io.StringIO()
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            code = main(args)
    except BaseException as e:  # what a user would see as a traceback
        return "traceback", f"{type(e).__name__}: {e}"
    stderr = err.getvalue()
    if code == 0:
        return "ok", stderr
    if code == 2 and "internal error" not in stderr and "Traceback" not in stderr:
        return "error", stderr
    return "traceback", stderr
