"""Plugins: a user's own kinds (strategies, controllers, sensor noise models, payload shapes,
plans, trajectories, disturbances, obstacles) from files and packages outside fleet.

A plugin is Python code that registers kinds with the same decorators the built-in kinds use
(:mod:`fleet.plugins` names them). It comes from one of three places:

- a scenario's ``plugins:`` list: a Python file (``my_share.py``, relative to the scenario file
  that names it; the resolved scenario gives its absolute path) or an importable module name
  (``mylab.strategies``);
- an installed package's entry point in the group ``fleet.plugins`` (a module, or a
  ``module:function`` called with no arguments), loaded in every process before its first
  scenario is read.

The scenario loader loads a scenario's plugins before it validates the scenario, so every
process that reads one (the CLI, the world, each controller process and host, sweep workers,
the viewer) has the same kinds. A file is executed once per process and content: loading it
again is free, loading it after it changed replaces the kinds of its earlier version, and the
same content at another path is the same plugin. A plugin that fails leaves the registries as
they were before it ran, and its error (:class:`PluginError`) names the file and line.

:func:`fingerprint` is what the join of a distributed run compares: every plugin a scenario
loads, by name and the SHA-256 of its source, so that a controller started on another host
with another version of a plugin file is refused, naming the file.
"""

from __future__ import annotations

import dataclasses
import importlib
import importlib.metadata
import importlib.util
import os
import re
import sys
import traceback
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from robot.registry import DuplicateNameError, Registry, all_registries, is_builtin

__all__ = ["GROUP", "KEY", "Plugin", "PluginError", "entry_point_plugins", "fingerprint",
           "fingerprint_difference", "is_file_spec", "load", "load_file", "load_module"]

GROUP = "fleet.plugins"
KEY = "plugins"  # the scenario's key
MAX_SOURCE_BYTES = 16 << 20  # a plugin file is source code: this bounds what is read

_MODULE_NAME = re.compile(r"^[A-Za-z_]\w*(\.[A-Za-z_]\w*)*$")


@dataclass(frozen=True)
class Plugin:
    """A loaded plugin: ``spec`` as a scenario gives it (an absolute file path or a module
    name; for an entry point, ``name = value``), ``label`` as messages name it (the file's
    name, the module's), its source ``file`` and that file's ``sha256``, the ``module`` it
    runs as, and the kinds it registered (``(registry, name)``)."""

    spec: str
    label: str
    file: str | None
    sha256: str
    module: str
    kinds: tuple[tuple[str, str], ...] = ()


class PluginError(Exception):
    """A plugin that cannot be loaded: ``message`` says why, ``file`` and ``line`` where (the
    plugin's own file and line, when known)."""

    spec: str | None = None  # the scenario's entry of the plugin (None: an entry point's)

    def __init__(self, message: str, file: str | None = None, line: int | None = None) -> None:
        self.message, self.file, self.line = message, file, line
        where = f"{file}:{line}: " if file and line else (f"{file}: " if file else "")
        super().__init__(where + message)


_files: dict[str, Plugin] = {}  # absolute path -> the plugin loaded from it
_by_hash: dict[str, Plugin] = {}  # sha256 -> the file plugin of that content
_modules: dict[str, Plugin] = {}  # module name -> plugin
_entry_points: list[Plugin] | None = None


def is_file_spec(spec: str) -> bool:
    """Whether the ``plugins:`` entry ``spec`` names a file (``.py``, or a path) rather than
    a module."""
    return spec.endswith(".py") or "/" in spec or os.sep in spec


# ------------------------------------------------------------------------------------ loading
def load(specs: Sequence[str]) -> list[Plugin]:
    """The entry-point plugins, then every plugin of ``specs`` (absolute file paths or module
    names), loading what is not loaded yet; :class:`PluginError` for the first that fails
    (its entry in :attr:`PluginError.spec`)."""
    out = list(entry_point_plugins())
    for spec in specs:
        try:
            out.append(load_file(Path(spec)) if is_file_spec(spec) else load_module(spec))
        except PluginError as e:
            e.spec = spec
            raise
    return out


def _read_source(path: Path) -> bytes:
    try:
        if not path.is_file():
            if not path.exists():
                raise PluginError("plugin file not found", str(path))
            raise PluginError("is not a regular file", str(path))
        with path.open("rb") as f:
            data = f.read(MAX_SOURCE_BYTES + 1)
    except OSError as e:
        raise PluginError(f"cannot read the plugin file: {e.strerror or e}", str(path)) from None
    if len(data) > MAX_SOURCE_BYTES:
        raise PluginError(f"larger than {MAX_SOURCE_BYTES >> 20} MB: not a plugin's source",
                          str(path))
    return data


def _sha256(data: bytes) -> str:
    import hashlib  # here: a controller process without plugin files never hashes

    return hashlib.sha256(data).hexdigest()


def load_file(path: Path) -> Plugin:
    """The plugin of the Python file ``path`` (absolute), executed now unless this content was
    loaded before."""
    path = Path(os.path.abspath(path))
    source = _read_source(path)
    sha = _sha256(source)
    key = str(path)
    old = _files.get(key)
    if old is not None and old.sha256 == sha:
        return old
    same = _by_hash.get(sha)
    if same is not None:  # the same content at another path: the same plugin
        _files[key] = same
        return same
    if old is not None:  # a new version of the file: its old kinds go
        _forget(old)
    stem = re.sub(r"\W", "_", path.stem)
    module = f"fleet_plugin_{stem}_{sha[:12]}"
    plugin = _run(key, path.name, str(path), sha, module,
                  lambda: _exec_file(module, path, source))
    _files[key] = _by_hash[sha] = plugin
    return plugin


def _exec_file(module: str, path: Path, source: bytes) -> None:
    try:
        code = compile(source, str(path), "exec", dont_inherit=True)
    except SyntaxError as e:
        raise PluginError(f"SyntaxError: {e.msg}", str(path), e.lineno) from None
    except ValueError as e:  # a NUL byte in the source
        raise PluginError(f"not Python source: {e}", str(path)) from None
    spec = importlib.util.spec_from_file_location(module, path)
    assert spec is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[module] = mod  # dataclasses and the type hints of its classes look it up
    try:
        exec(code, mod.__dict__)
    except BaseException:
        sys.modules.pop(module, None)
        raise


def load_module(name: str) -> Plugin:
    """The plugin of the importable module ``name``, imported now unless it was before."""
    if name in _modules:
        return _modules[name]
    if not _MODULE_NAME.match(name):
        raise PluginError(f"{name!r} is neither a Python file (.py) nor a module name")

    def run() -> None:
        try:
            importlib.import_module(name)
        except ModuleNotFoundError as e:
            if e.name is not None and (name == e.name or name.startswith(e.name + ".")):
                raise PluginError(f"no module named {name!r} (a plugin is a .py file, relative "
                                  "to the scenario file, or an importable module)") from None
            raise

    plugin = _with_source(_run(name, name, None, "", name, run))
    _modules[name] = plugin
    return plugin


def _with_source(plugin: Plugin) -> Plugin:
    """``plugin`` (of a module) with its module's source file and that file's SHA-256."""
    file = _module_file(plugin.module)
    sha = _sha256(_read_source(Path(file))) if file and Path(
        file).is_file() else ""
    return dataclasses.replace(plugin, file=file, sha256=sha)


def entry_point_plugins() -> list[Plugin]:
    """The plugins of the installed packages' ``fleet.plugins`` entry points, loaded once per
    process."""
    global _entry_points
    if _entry_points is not None:
        return _entry_points
    out = []
    for ep in sorted(importlib.metadata.entry_points(group=GROUP), key=lambda e: e.name):
        dist = getattr(ep, "dist", None)
        package = f"{dist.name} {dist.version}" if dist is not None else "an installed package"
        label = f"entry point {ep.name!r} of {package}"

        def run(ep: Any = ep) -> None:
            obj = ep.load()
            if ep.attr and callable(obj):
                obj()

        try:
            plugin = _run(f"{ep.name} = {ep.value}", label, None, "", ep.module, run)
        except PluginError as e:
            raise PluginError(f"the {GROUP} {label} failed: {e}") from None
        out.append(_with_source(plugin))
    _entry_points = out
    return out


def _run(spec: str, label: str, file: str | None, sha: str, module: str, run: Any) -> Plugin:
    """Run a plugin's code (``run()``), with every registry as it was if it fails; the
    kinds it registered are checked (a class of its family, a schema a scenario can give)."""
    registries = all_registries()
    before = [r.snapshot() for r in registries]
    try:
        run()
        kinds = _new_kinds(registries, before)
        for reg, name in kinds:
            reg.set_plugin(name, label)
        for reg, name in kinds:
            _check_kind(reg, name)
    except BaseException as e:
        for r, snap in zip(registries, before):
            r.restore(snap)
        if isinstance(e, PluginError):
            raise
        if isinstance(e, DuplicateNameError):
            raise PluginError(f"{e.what} {e.name!r} is registered twice: by {_name(e.first)} "
                              f"and by {_name(e.second)}; rename one", file,
                              _line_in(e, file)) from None
        if isinstance(e, (KeyboardInterrupt, SystemExit)):
            raise
        where = file or _module_file(module)
        raise PluginError(f"{type(e).__name__}: {e}", where, _line_in(e, where)) from None
    return Plugin(spec, label, file, sha, module,
                  tuple((r.what, n) for r, n in kinds))


def _name(origin: str) -> str:
    """A registration's source file, as a message names it: a plugin file by its path, a
    built-in one as such."""
    return f"fleet's own {Path(origin).name}" if is_builtin(origin) else origin


def _new_kinds(registries: list[Registry[Any]], before: list[Any]
               ) -> list[tuple[Registry[Any], str]]:
    return [(r, name) for r, snap in zip(registries, before)
            for name in r.names() if name not in snap[0]]


def _check_kind(reg: Registry[Any], name: str) -> None:
    """A kind registered into a registry whose kinds a scenario names must be a dataclass
    subclassing the registry's base, with fields a scenario can give."""
    from fleet.scenario.models import KindUnion, kind_unions

    union: type[KindUnion] | None = next((u for u in kind_unions() if u.registry is reg), None)
    if union is None:
        return
    cls = reg[name]
    where = f"{reg.what} {name!r}"
    if not isinstance(cls, type) or not issubclass(cls, union.base):
        raise PluginError(f"{where}: {getattr(cls, '__name__', cls)!r} must be a class "
                          f"subclassing {union.base.__module__}.{union.base.__qualname__}",
                          *_class_line(cls))
    if not dataclasses.is_dataclass(cls):
        raise PluginError(f"{where}: {cls.__name__} must be a dataclass (decorate it with "
                          "@dataclass below the register decorator)", *_class_line(cls))
    try:
        union.member(name)
    except (TypeError, NameError) as e:
        raise PluginError(f"{where}: {cls.__name__}'s fields cannot be scenario keys: {e} "
                          "(use float, int, bool, str, tuple[float, ...] or a dataclass)",
                          *_class_line(cls)) from None


def _class_line(cls: Any) -> tuple[str | None, int | None]:
    import inspect

    try:
        return inspect.getsourcefile(cls), inspect.getsourcelines(cls)[1]
    except (TypeError, OSError):
        return None, None


def _module_file(module: str) -> str | None:
    """The source file of the imported ``module`` (None: it has none, or is not imported)."""
    return getattr(sys.modules.get(module), "__file__", None)


def _line_in(e: BaseException, file: str | None) -> int | None:
    """The line of the innermost frame of ``e``'s traceback in ``file``."""
    if file is None:
        return None
    line = None
    for frame in traceback.extract_tb(e.__traceback__):
        if frame.filename == file:
            line = frame.lineno
    return line


def _forget(plugin: Plugin) -> None:
    """Unregister ``plugin``'s kinds and drop its module (a new version replaces it)."""
    by_what = {r.what: r for r in all_registries()}
    for what, name in plugin.kinds:
        if what in by_what:
            by_what[what].unregister(name)
    sys.modules.pop(plugin.module, None)
    _by_hash.pop(plugin.sha256, None)
    for k in [k for k, p in _files.items() if p is plugin]:
        del _files[k]


# ----------------------------------------------------------------------------------- the join
def fingerprint(specs: Sequence[str]) -> str:
    """The plugins a scenario with ``plugins: specs`` loads (the entry points' too), as one
    line of ``label=sha256`` (12 hex digits) entries: what a controller's join must match."""
    plugins = load(specs)
    return ";".join(sorted({f"{p.label}={p.sha256[:12]}" for p in plugins}))


def fingerprint_difference(world: str, mine: str) -> str:
    """What differs between two :func:`fingerprint` lines, in words (empty: nothing)."""
    a = dict(e.rsplit("=", 1) for e in world.split(";") if e)
    b = dict(e.rsplit("=", 1) for e in mine.split(";") if e)
    out = []
    for label in sorted(set(a) | set(b)):
        if label not in b:
            out.append(f"it did not load plugin {label}, which the world loaded")
        elif label not in a:
            out.append(f"it loaded plugin {label}, which the world did not")
        elif a[label] != b[label]:
            out.append(f"its plugin {label} differs from the world's (sha256 {b[label]}... "
                       f"against {a[label]}...)")
    return "; ".join(out)
