"""Templates of a user's own kinds: ``fleet new strategy NAME`` writes ``NAME.py``, a commented
strategy that works as it is, and ``NAME.yaml``, a scenario that runs it.

The texts are package data (``strategy.py.tmpl``, ``strategy.yaml.tmpl``: ``string.Template``
with ``${name}`` the kind and ``${class_name}`` its class), so that they read as the files they
become. The scenario is self-contained (the task of ``scenarios/transport/beam_tow.yaml``
written out, the plugin named relative to it), so the pair works in any folder;
``tests/test_plugin_template.py`` checks that its task is still ``beam_tow.yaml``'s.
"""

from __future__ import annotations

import keyword
import os
import re
from dataclasses import dataclass
from pathlib import Path

__all__ = ["KINDS", "NAME", "TemplateError", "Written", "class_name", "new_strategy",
           "render_strategy"]

KINDS = ("strategy",)
"""What ``fleet new`` writes a template of."""

NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]{0,63}$")
"""A kind's name: a letter, then letters, digits and underscores (64 at most); it is also the
file's name."""

# names the strategy template uses: a class of one of these names would shadow it
_TAKEN = frozenset({"Gains", "Reference", "Strategy", "dataclass", "math", "param",
                    "register_strategy", "replace"})


class TemplateError(ValueError):
    """A template that cannot be written: a bad name, a file in the way."""


@dataclass(frozen=True)
class Written:
    """What :func:`new_strategy` wrote: the ``plugin`` file and the ``scenario`` that uses it."""

    plugin: Path
    scenario: Path


def class_name(name: str) -> str:
    """The class of kind ``name``: its words capitalised (``my_share`` -> ``MyShare``), with a
    suffix if that would shadow a name the template imports."""
    out = "".join(w[:1].upper() + w[1:] for w in name.split("_"))
    return out + "Strategy" if out in _TAKEN or keyword.iskeyword(out) else out


def _check_name(name: str) -> None:
    if not NAME.match(name):
        raise TemplateError(
            f"{name!r} is not a kind name: use a letter, then letters, digits and "
            "underscores (at most 64), e.g. my_share")
    from fleet.scenario.plugins import PluginError, entry_point_plugins
    from robot.strategies import STRATEGIES  # the built-in kinds

    try:
        entry_point_plugins()  # and the installed packages' (every scenario loads them)
    except PluginError:
        pass  # every command that reads a scenario reports it; the name is what matters here
    if name in STRATEGIES:
        where = STRATEGIES.plugin(name)
        raise TemplateError(f"a strategy named {name!r} exists already ("
                            f"{'plugin ' + where if where else 'built in'}); choose another name")


def _text(template: str, name: str) -> str:
    from importlib import resources  # here: the parser of every command imports KINDS
    from string import Template

    source = resources.files(__name__).joinpath(template).read_text(encoding="utf-8")
    return Template(source).substitute(name=name, class_name=class_name(name))


def render_strategy(name: str) -> tuple[str, str]:
    """The texts of ``NAME.py`` and ``NAME.yaml`` for the strategy ``name``."""
    _check_name(name)
    return _text("strategy.py.tmpl", name), _text("strategy.yaml.tmpl", name)


def new_strategy(name: str, out: str | os.PathLike[str] = ".", force: bool = False) -> Written:
    """Write ``out/NAME.py`` (the strategy ``name``) and ``out/NAME.yaml`` (a scenario that runs
    it), making ``out`` if needed. :class:`TemplateError` for a bad name or, unless ``force``,
    a file that exists (nothing is written then)."""
    plugin_text, scenario_text = render_strategy(name)
    folder = Path(out)
    if folder.exists() and not folder.is_dir():
        raise TemplateError(f"{folder} is not a folder")
    written = Written(folder / f"{name}.py", folder / f"{name}.yaml")
    if not force:
        for path in (written.plugin, written.scenario):
            if path.exists() or path.is_symlink():
                raise TemplateError(f"{path} exists already (--force overwrites it)")
    folder.mkdir(parents=True, exist_ok=True)
    written.plugin.write_text(plugin_text, encoding="utf-8")
    written.scenario.write_text(scenario_text, encoding="utf-8")
    return written
