"""Scenario files and ``--set`` values for the fuzzer (tests/test_fuzz.py, bench/fuzz.py).

A case is a scenario text and overrides, made from a seed: structural mutations of a real
scenario (keys dropped, values replaced by other types, extreme numbers, lists grown or
emptied), textual mutations of its YAML (bytes flipped, cut, inserted, NUL and other binary),
YAML bombs (aliases expanded exponentially), deep nesting, and the file system's edges
(``files``: a scenario, a base scenario or a TLS file that is a device, a FIFO or a folder, names
too long or with a NUL byte, keys of thousands of parts, writes to a full disk).
:func:`check_case` runs ``fleet check`` on one in process and says how it ended: ``ok``
(valid), ``error`` (a clean error, exit code 2; exit 1 for a write that failed), or
``traceback`` (anything else: an exception or an unexpected code).

A ``files`` case may carry two pseudo-overrides: ``@case=NAME`` checks the file NAME of the
case's folder instead of the case's text, and ``@cmd=ARGS`` runs the command ARGS instead of
``fleet check``; ``{dir}`` in the text and the overrides is the case's folder, where
:func:`check_case` puts the odd files: ``zero.yaml`` and ``urandom.yaml`` (links to those
devices), ``fifo.yaml`` (a FIFO with no writer), ``dir.yaml`` (a folder) and ``full.out`` (a
link to /dev/full).
"""

from __future__ import annotations

import contextlib
import copy
import io
import os
import random
import shlex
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
                       "binary", "files"])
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
    elif kind == "files":
        text, overrides = _files_case(rng, text)
    else:  # binary
        text = bytes(rng.randrange(256) for _ in range(rng.randint(1, 4000))).decode(
            "latin-1")
    return text, overrides, kind


_ODD = ["zero.yaml", "urandom.yaml", "fifo.yaml", "dir.yaml"]
_NAMES = _ODD + ["x" * 1000 + ".yaml", "a\0b.yaml", "../" * 300 + "x.yaml", "/dev/stdin",
                 "/proc/self/mem", ""]


def _files_case(rng: random.Random, text: str) -> tuple[str, list[str]]:
    """A case at the file system's edges (see the module's docstring)."""
    sub = rng.randrange(6)
    name = rng.choice(_NAMES)
    if sub == 0:  # the scenario itself
        return text, [f"@case={name}"]
    if sub == 1:  # its base
        return f"extends: {yaml.safe_dump(name).splitlines()[0]}\nname: x\n", []
    if sub == 2:  # the TLS files
        files = {k: f"{{dir}}/{rng.choice(_NAMES)}" for k in
                 ("certificate", "private_key", "root_ca_certificate")}
        return text, ["zenoh.tls={" + ", ".join(f"{k}: '{v}'" for k, v in files.items()) + "}"]
    if sub == 3:  # a key of very many parts, or with a NUL byte
        key = rng.choice([".".join(["a"] * rng.choice([65, 1000, 5000])), "robots.0.na\0me",
                          "duration" + "." * 3000])
        return text, [f"{key}=1"]
    if sub == 4:  # writes that fail: a full disk, a folder, a path too long
        out = rng.choice(["{dir}/full.out", "{dir}/dir.yaml", "{dir}/" + "y" * 5000,
                          "{dir}/zero.yaml"])
        return text, [f"@cmd=schema --out {shlex.quote(out)}"]
    # a value where a file is named: a plugin or a base given by --set
    return text, [rng.choice([f"plugins=['{{dir}}/{name}']", f"extends={name}"])]


def _odd_files(folder: Path) -> None:
    for name, target in (("zero.yaml", "/dev/zero"), ("urandom.yaml", "/dev/urandom"),
                         ("full.out", "/dev/full")):
        if not (folder / name).is_symlink():
            (folder / name).symlink_to(target)
    if not (folder / "fifo.yaml").exists():
        os.mkfifo(folder / "fifo.yaml")
    (folder / "dir.yaml").mkdir(exist_ok=True)


def check_case(text: str, overrides: list[str], path: Path) -> tuple[str, str]:
    """Write ``text`` to ``path`` and run ``fleet check`` on it (or what the case's ``@case``
    and ``@cmd`` say); (outcome, standard error)."""
    from fleet.cli import main

    folder = path.parent
    _odd_files(folder)
    text = text.replace("{dir}", str(folder))
    overrides = [o.replace("{dir}", str(folder)) for o in overrides]
    path.write_text(text, encoding="utf-8", errors="surrogateescape")
    target, command = str(path), None
    for o in [o for o in overrides if o.startswith("@")]:
        overrides.remove(o)
        what, _, value = o.partition("=")
        if what == "@case":
            target = str(folder / value) if value else ""
        else:
            command = shlex.split(value)
    args = command or ["check", target] + [a for o in overrides for a in ("--set", o)]
    err = io.StringIO()
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            code = main(args)
    except BaseException as e:  # what a user would see as a traceback
        return "traceback", f"{type(e).__name__}: {e}"
    stderr = err.getvalue()
    if code == 0:
        return "ok", stderr
    clean = "internal error" not in stderr and "Traceback" not in stderr
    if clean and (code == 2 or (command is not None and code == 1 and "error:" in stderr)):
        return "error", stderr
    return "traceback", stderr
