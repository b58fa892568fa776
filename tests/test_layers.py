"""The package layers and import rules of docs/architecture.md, read from the source: which
package may import which, and no import cycle between files.

Imports under ``if TYPE_CHECKING:`` are only for the type checker and are not counted; imports
inside functions are (they run, later)."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("robot", "payload", "fleet", "web")

# Each layer and the project layers it may import (besides itself and third-party packages).
ALLOWED = {
    "robot": set(),
    "payload": {"robot"},
    "fleet.scenario": {"robot", "payload"},
    "fleet.recording": {"robot", "payload"},
    "fleet.sim": {"robot", "payload", "fleet.scenario", "fleet.recording"},
    "fleet.runtime": {"robot", "payload", "fleet.scenario", "fleet.recording", "fleet.sim"},
    "fleet.output": {"robot", "payload", "fleet.scenario", "fleet.recording", "fleet.sim"},
    # studies: sweeps run scenarios (in process, or distributed through the runtime); no view
    "fleet.study": {"robot", "payload", "fleet.scenario", "fleet.recording", "fleet.sim",
                    "fleet.runtime", "fleet.output"},
    "web": {"robot", "payload", "fleet.scenario", "fleet.recording", "fleet.sim",
            "fleet.runtime"},
    "fleet.cli_output": {"robot", "payload", "fleet.scenario", "fleet.recording", "fleet.sim",
                         "fleet.runtime", "fleet.output", "fleet.study", "web", "fleet"},
    "fleet.cli": {"robot", "payload", "fleet.scenario", "fleet.recording", "fleet.sim",
                  "fleet.runtime", "fleet.output", "fleet.study", "web", "fleet",
                  "fleet.cli_output", "fleet.cli_completion"},
    # the completion script: made from the parser it is given
    "fleet.cli_completion": set(),
    "fleet": {"robot", "payload", "fleet.scenario", "fleet.recording", "fleet.sim",
              "fleet.runtime", "fleet.output", "fleet.study"},
    # the command's entry point: above the command itself
    "fleet._entry": {"fleet.cli"},
    # robot kinds beside the WMM (robot/kinds/<kind>/): they use the robot core; the core never
    # imports a kind
    "robot.kinds": {"robot"},
    "fleet.__main__": {"fleet._entry"},  # python -m fleet
}
# whatever may import the robot core may import its kinds
for _deps in ALLOWED.values():
    if "robot" in _deps:
        _deps.add("robot.kinds")


def modules() -> dict[str, Path]:
    out = {}
    for pkg in PACKAGES:
        for path in (ROOT / pkg).rglob("*.py"):
            rel = path.relative_to(ROOT).with_suffix("")
            parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
            out[".".join(parts)] = path
    return out


def _type_checking(node: ast.If) -> bool:
    t = node.test
    return (isinstance(t, ast.Name) and t.id == "TYPE_CHECKING") or (
        isinstance(t, ast.Attribute) and t.attr == "TYPE_CHECKING")


def imports(path: Path, name: str, known: set[str]) -> set[str]:
    """The project modules that module ``name`` (at ``path``) imports at run time."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    found: set[str] = set()
    is_pkg = path.name == "__init__.py"

    def visit(node: ast.AST) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and _type_checking(child):
                for sub in child.orelse:
                    visit(sub)
                continue
            if isinstance(child, ast.Import):
                found.update(a.name for a in child.names)
            elif isinstance(child, ast.ImportFrom):
                if child.level:
                    base = name.split(".")
                    base = base if is_pkg else base[:-1]
                    base = base[: len(base) - child.level + 1]
                    mod = ".".join(base + ([child.module] if child.module else []))
                else:
                    mod = child.module or ""
                found.add(mod)
                found.update(f"{mod}.{a.name}" for a in child.names)
            visit(child)

    visit(tree)
    return {m for m in found if m in known and m != name}


def layer(name: str) -> str:
    for key in sorted(ALLOWED, key=len, reverse=True):
        if name == key or name.startswith(key + "."):
            return key
    raise AssertionError(f"module {name} is in no layer of ALLOWED")


def graph() -> dict[str, set[str]]:
    mods = modules()
    known = set(mods)
    return {name: imports(path, name, known) for name, path in mods.items()}


def test_every_module_imports_only_the_layers_below_it():
    bad = []
    for name, deps in sorted(graph().items()):
        here = layer(name)
        for dep in sorted(deps):
            there = layer(dep)
            if there != here and there not in ALLOWED[here]:
                bad.append(f"{name} imports {dep} ({here} may not import {there})")
    assert not bad, "\n".join(bad)


def test_the_robot_core_imports_no_kind():
    """A kind's folder is its own: the WMM's modules do not reach into it (and the kinds'
    modules are in a layer)."""
    g = graph()
    kinds = [n for n in g if n.startswith("robot.kinds")]
    assert "robot.kinds.omni.model" in kinds
    assert all(layer(n) == "robot.kinds" for n in kinds)
    bad = [f"{n} imports {d}" for n, deps in g.items() if layer(n) == "robot"
           for d in deps if d.startswith("robot.kinds")]
    assert not bad, "\n".join(bad)


def test_no_import_cycle_between_files():
    g = graph()
    # a package's __init__ re-exporting its modules is not a cycle with them
    edges = {a: {b for b in deps if not a.startswith(b + ".")} for a, deps in g.items()}
    state: dict[str, int] = {}
    stack: list[str] = []
    cycles: list[list[str]] = []

    def dfs(n: str) -> None:
        state[n] = 1
        stack.append(n)
        for m in sorted(edges.get(n, ())):
            if state.get(m) == 1:
                cycles.append(stack[stack.index(m):] + [m])
            elif m not in state:
                dfs(m)
        stack.pop()
        state[n] = 2

    for n in sorted(edges):
        if n not in state:
            dfs(n)
    assert not cycles, "\n".join(" -> ".join(c) for c in cycles)
