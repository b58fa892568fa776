"""Who may talk to a server of fleet's on this machine: the browser view (``web.server``) and
the live Foxglove bridge (:mod:`fleet.runtime.foxglove_ws`) check every HTTP request and
websocket handshake here before serving it.

A page the user visits elsewhere could otherwise reach such a server: by a websocket to
``ws://127.0.0.1:8080`` (the browser sends that page's ``Origin``), or by DNS rebinding (a name
of the attacker's that resolves to 127.0.0.1: the browser sends that name as ``Host``). So the
``Host`` must be the address the server serves on (its host, ``localhost`` or a loopback
address, with its port), and an ``Origin``, when there is one, must be ``http://`` that same
address or one the server names (the Foxglove app's). A request with two ``Host`` or two
``Origin`` headers is refused too: which one a proxy or a browser meant cannot be known."""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

__all__ = ["LOOPBACK_NAMES", "refused"]

LOOPBACK_NAMES = ("127.0.0.1", "localhost", "[::1]")


def _values(headers: Any, name: str) -> list[str]:
    """Every value of header ``name`` (``websockets``' ``Headers`` keeps each one; a plain
    mapping has at most one)."""
    if hasattr(headers, "get_all"):
        return [str(v) for v in headers.get_all(name)]
    value = headers.get(name)
    return [] if value is None else [str(value)]


def refused(headers: Any, bound_host: str, port: int, origins: Iterable[str] = ()) -> str | None:
    """Why a request with ``headers`` must be refused by a server on ``bound_host``:``port``,
    or None if it may go on. ``origins``: other sites whose pages may connect (exact
    ``scheme://host[:port]``)."""
    names = {*LOOPBACK_NAMES, bound_host if ":" not in bound_host else f"[{bound_host}]"}
    hosts = {f"{n}:{port}" for n in names}
    host = _values(headers, "Host")
    if len(host) > 1:
        return "more than one Host header"
    if not host or host[0] not in hosts:
        return f"Host {host[0] if host else ''!r} is not this server's address"
    origin = _values(headers, "Origin")
    if len(origin) > 1:
        return "more than one Origin header"
    if origin and origin[0] not in {f"http://{h}" for h in hosts} | set(origins):
        return f"Origin {origin[0]!r} is another site"
    return None
