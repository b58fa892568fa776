"""Starting and stopping the viser server: loopback only, a clear word about the port."""

from __future__ import annotations

import contextlib
import io
import sys
from typing import Any, TextIO

__all__ = ["DEFAULT_PORT", "start_server", "stop_server", "url"]

DEFAULT_PORT = 8080


def start_server(port: int | None = None, host: str = "127.0.0.1", label: str = "fleet",
                 out: TextIO | None = None, strict_port: bool = False) -> Any:
    """A viser server on ``host`` (loopback by default) at ``port`` (default 8080).

    When the port is taken, viser serves on the next free one; this says so on ``out``
    (standard error by default), or raises ``OSError`` with ``strict_port``. ``port=0`` asks
    the OS for any free port.
    """
    import viser

    requested = DEFAULT_PORT if port is None else int(port)
    # viser prints a banner with rich on standard output; the callers print their own URL.
    with contextlib.redirect_stdout(io.StringIO()):
        server = viser.ViserServer(host=host, port=requested, label=label, verbose=False)
    got = server.get_port()
    if requested and got != requested:
        if strict_port:
            stop_server(server)
            raise OSError(f"port {requested} on {host} is in use (the next free one is {got})")
        print(f"note: port {requested} on {host} is in use; serving on port {got} instead",
              file=out or sys.stderr)
    return server


def url(server: Any) -> str:
    """The page's address."""
    return f"http://{server.get_host()}:{server.get_port()}/"


def stop_server(server: Any) -> None:
    """Stop ``server`` and its threads (quietly)."""
    with contextlib.redirect_stdout(io.StringIO()):
        server.stop()
