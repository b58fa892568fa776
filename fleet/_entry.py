"""The ``fleet`` command's entry point: :func:`fleet.cli.main`, with a Ctrl-C that comes while
the command's own modules are still being imported ending it the same way as one that comes
later (``interrupted``, exit 130, no traceback), and one line instead of an ImportError when
another installed package has taken one of the import names fleet ships beside itself
(``robot``, ``payload``, ``web``: Robot Framework's package is also ``robot``)."""

from __future__ import annotations

import sys
from pathlib import Path

# fleet's own top-level packages, each with a module only fleet's has
OWN_PACKAGES = {"robot": "kernel.py", "payload": "shape.py", "web": "server.py"}


def shadowed() -> str | None:
    """Why fleet cannot import its own ``robot``, ``payload`` or ``web`` (another package of
    that name comes first, or fleet's is missing), or None if they are fleet's."""
    import importlib.util

    home = Path(__file__).resolve().parents[1]
    for name, marker in OWN_PACKAGES.items():
        try:
            spec = importlib.util.find_spec(name)
        except (ImportError, ValueError):
            spec = None
        if spec is None:
            return (f"fleet's package {name!r} is missing (it belongs in {home / name}); "
                    "reinstall fleet (pip install -e . in its source folder)")
        places = [Path(p) for p in (spec.submodule_search_locations or ())]
        if not places and spec.origin:
            places = [Path(spec.origin).parent]
        ours = home / name
        if not any(p.resolve() == ours.resolve() and (p / marker).is_file() for p in places):
            found = ", ".join(str(p) for p in places) or spec.origin or "?"
            return (f"the package {name!r} imported here is not fleet's: it is {found}, "
                    f"another installed package of that name (Robot Framework's is robot); "
                    f"install fleet in a virtual environment of its own, or uninstall that "
                    f"package and then reinstall fleet (pip install -e .)")
    return None


def main() -> int:
    try:
        why = shadowed()
        if why is not None:
            print(f"error: {why}", file=sys.stderr)
            return 1
        from fleet.cli import main as cli

        return cli()
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
