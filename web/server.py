"""Starting and stopping the viser server: loopback only, a clear word about the port, and no
other site's page let in.

Every HTTP request and websocket handshake is checked first by
:func:`fleet.runtime.http_guard.refused` (the live Foxglove bridge's check too): its ``Host``
must be the address the server serves on, an ``Origin``, when there is one, ``http://`` that
same address, and neither header given twice. Anything else gets 403."""

from __future__ import annotations

import contextlib
import io
import sys
import threading
from collections.abc import Iterator
from typing import Any, TextIO

from fleet.runtime.http_guard import refused

__all__ = ["DEFAULT_PORT", "allowed", "start_server", "stop_server", "url"]

DEFAULT_PORT = 8080


def allowed(headers: Any, bound_host: str, port: int) -> str | None:
    """Why a request with ``headers`` (``Host``, ``Origin``) must be refused by a server on
    ``bound_host``:``port``, or None if it may go on."""
    return refused(headers, bound_host, port)


def _guard_websockets() -> None:
    """Wrap viser's ``websockets`` server so that every request passes :func:`allowed`
    before viser sees it (once per process; the wrapper is websockets' own ``serve``, so it
    lets the servers that are not viser's through untouched)."""
    import http

    import viser.infra._infra as infra
    from websockets.datastructures import Headers
    from websockets.http11 import Response

    serve_mod = infra.websockets.asyncio.server
    if getattr(serve_mod.serve, "_fleet_guarded", False):
        return
    inner_serve = serve_mod.serve

    def serve(handler: Any, host: Any = None, port: Any = None, **kw: Any) -> Any:
        if not str(getattr(handler, "__module__", "") or "").startswith("viser"):
            # another server of this process on websockets (the Foxglove bridge's): its own
            # check, not the browser view's
            return inner_serve(handler, host, port, **kw)
        inner = kw.get("process_request")
        bound = str(host or "127.0.0.1")

        def process_request(connection: Any, request: Any) -> Any:
            why = allowed(request.headers, bound, connection.local_address[1])
            if why is not None:
                return Response(http.HTTPStatus.FORBIDDEN, "Forbidden", Headers(),
                                f"refused: {why}\n".encode())
            return inner(connection, request) if inner is not None else None

        kw["process_request"] = process_request
        return inner_serve(handler, host, port, **kw)

    serve._fleet_guarded = True  # type: ignore[attr-defined]
    serve_mod.serve = serve  # type: ignore[misc,assignment]


def start_server(port: int | None = None, host: str = "127.0.0.1", label: str = "fleet",
                 out: TextIO | None = None, strict_port: bool = False) -> Any:
    """A viser server on ``host`` (loopback by default) at ``port`` (default 8080).

    When the port is taken, viser serves on the next free one; this says so on ``out``
    (standard error by default), or raises ``OSError`` with ``strict_port``. ``port=0`` asks
    the OS for any free port.
    """
    import viser

    _guard_websockets()
    requested = DEFAULT_PORT if port is None else int(port)
    # viser prints a banner with rich on standard output; the callers print their own URL.
    with _quiet():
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
    with _quiet():
        server.stop()


# redirect_stdout swaps the process's sys.stdout: two threads starting or stopping servers at
# once (fleet render's pages) would otherwise leave it on one's StringIO for good
_QUIET = threading.Lock()


@contextlib.contextmanager
def _quiet() -> Iterator[None]:
    with _QUIET, contextlib.redirect_stdout(io.StringIO()):
        yield
