"""Shell completion for the ``fleet`` command (``fleet completion bash|zsh``): a script made
from the argument parser itself, so it offers exactly the commands, options and choices that
:func:`fleet.cli.build_parser` accepts, with no package of its own to install.

The script completes the command after ``fleet``, each command's options (and the values of an
option or argument with choices), and file names everywhere else. zsh runs the same function
through its ``bashcompinit``."""

from __future__ import annotations

import argparse
import shlex

__all__ = ["SHELLS", "script"]

SHELLS = ("bash", "zsh")


def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return dict(action.choices)
    return {}


def _options(parser: argparse.ArgumentParser) -> list[str]:
    return [s for a in parser._actions for s in a.option_strings]


def _case(parser: argparse.ArgumentParser) -> list[str]:
    """The bash ``case`` arms of one command: its options, then the choices of each option
    and positional argument that has them."""
    lines = [f"            opts={shlex.quote(' '.join(_options(parser)))}"]
    values = []
    words: list[str] = []
    for a in parser._actions:
        if isinstance(a, argparse._SubParsersAction):
            words += list(a.choices)
        elif not a.choices:
            continue
        elif a.option_strings:
            names = "|".join(a.option_strings)
            values.append(f"                {names}) COMPREPLY=($(compgen -W "
                          f"{shlex.quote(' '.join(map(str, a.choices)))} -- \"$cur\")); "
                          "return;;")
        else:
            words += [str(c) for c in a.choices]
    if words:
        lines.append(f"            words={shlex.quote(' '.join(words))}")
    if values:
        lines += ['            case "$prev" in', *values, "            esac"]
    return lines


def script(parser: argparse.ArgumentParser, shell: str) -> str:
    """The completion script of ``parser`` (the ``fleet`` command) for ``shell``."""
    if shell not in SHELLS:
        raise ValueError(f"no completion for {shell!r}; known: {', '.join(SHELLS)}")
    prog = parser.prog
    commands = _subparsers(parser)
    arms = []
    for name, sub in commands.items():
        arms += [f"        {name})", *_case(sub), "            ;;"]
    body = "\n".join(arms)
    top = " ".join(_options(parser))
    func = f"_{prog.replace('-', '_')}_complete"
    text = f"""# {shell} completion for {prog}: eval "$({prog} completion {shell})"
{func}() {{
    local cur prev cmd opts words i
    cur="${{COMP_WORDS[COMP_CWORD]}}"
    prev="${{COMP_WORDS[COMP_CWORD-1]}}"
    cmd=""
    for ((i = 1; i < COMP_CWORD; i++)); do
        case "${{COMP_WORDS[i]}}" in
            -*) ;;
            *) cmd="${{COMP_WORDS[i]}}"; break;;
        esac
    done
    if [[ -z "$cmd" ]]; then
        if [[ "$cur" == -* ]]; then
            COMPREPLY=($(compgen -W {shlex.quote(top)} -- "$cur"))
        else
            COMPREPLY=($(compgen -W {shlex.quote(' '.join(commands))} -- "$cur"))
        fi
        return
    fi
    opts=""
    words=""
    case "$cmd" in
{body}
    esac
    if [[ "$cur" == -* ]]; then
        COMPREPLY=($(compgen -W "$opts" -- "$cur"))
    else
        COMPREPLY=($(compgen -W "$words" -- "$cur") $(compgen -f -- "$cur"))
    fi
}}
complete -o filenames -o bashdefault -F {func} {prog}
"""
    if shell == "zsh":
        text = (f"#compdef {prog}\nautoload -U +X bashcompinit && bashcompinit\n" + text)
    return text
