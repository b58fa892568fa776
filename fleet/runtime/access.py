"""Who may do what on a run's bus: one Zenoh user per process, and the listener's access control.

Every process of a run authenticates as its own Zenoh user (Zenoh's ``transport/auth/usrpwd``):

    world            the world (it listens: it checks the others)
    robot.<name>     robot <name>'s controller process
    host.<host>      a controller host of ``time.controllers: grouped``
    control          an operator: ``fleet control``, the live view (pause, resume, stop)
    bridge           the Foxglove bridge (reads only)

A user's password is an HMAC-SHA256 of the user name keyed by the run's secret
(``FLEET_SECRET``), so the listening side writes the dictionary of every expected user from the
secret alone, and a process can be given its own credential (``FLEET_CREDENTIAL``,
``user:password``) instead of the secret, as the supervisor does for the controllers: a
controller then cannot compute any other user's password.

:func:`acl_config` is the listener's ``access_control``: default deny, in both flows, for every
message; then, for each user, only what its process does (see :class:`Roster`). Zenoh checks a
message where it enters the listener (ingress), before routing it, so a put on a key its sender
may not use reaches no subscriber of the listener nor any other session through it; a
subscription that is refused means the listener never forwards that key to its sender. What the
listener sends (egress) is allowed to everyone: who hears what follows from the subscriptions
it accepted.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

__all__ = ["BRIDGE", "CONTROL", "CREDENTIAL_ENV", "SECRET_ENV", "WORLD", "Credential",
           "Roster", "acl_config", "credential", "host_user", "password", "private_dir",
           "private_socket", "robot_user", "run_secret", "users_file"]

SECRET_ENV = "FLEET_SECRET"  # the run's secret, inherited by the processes that may hold it
CREDENTIAL_ENV = "FLEET_CREDENTIAL"  # one process's own ``user:password``
WORLD = "world"
CONTROL = "control"
BRIDGE = "bridge"

# Zenoh's ACL message kinds (zenoh 1.x ``access_control.rules[].messages``)
_ALL_MESSAGES = ("put", "delete", "declare_subscriber", "query", "reply", "declare_queryable",
                 "liveliness_token", "liveliness_query", "declare_liveliness_subscriber")


def run_secret(create: bool = False) -> str:
    """The run's secret (``FLEET_SECRET``); with ``create``, a new random one is put there
    first when there is none (by ``fleet run``, before it starts any process)."""
    import secrets

    value = os.environ.get(SECRET_ENV, "")
    if not value and create:
        value = os.environ[SECRET_ENV] = secrets.token_hex(16)
    return value


def private_dir() -> str:
    """A new directory only this user can enter (0700), removed when this process exits."""
    import atexit
    import shutil
    import tempfile

    base = tempfile.gettempdir()
    if len(base) > 60:  # a Unix socket path is at most 107 bytes
        base = "/tmp"
    d = tempfile.mkdtemp(prefix="fleet-", dir=base)
    os.chmod(d, 0o700)
    atexit.register(shutil.rmtree, d, True)
    return d


def private_socket() -> str:
    """A Zenoh endpoint on a Unix socket in a new private directory (``unixsock-stream/...``)."""
    return f"unixsock-stream/{os.path.join(private_dir(), 'zenoh.sock')}"


def robot_user(name: str) -> str:
    return f"robot.{name}"


def host_user(host: str) -> str:
    return f"host.{host}"


def password(secret: str, user: str) -> str:
    """The password of ``user`` in the run of ``secret`` (64 hex digits)."""
    # imported here: a controller process, given its credential, never hashes (hashlib loads
    # OpenSSL's libcrypto, 2 MB of its memory)
    import hashlib
    import hmac

    return hmac.new(secret.encode(), f"fleet-zenoh-user:{user}".encode(),
                    hashlib.sha256).hexdigest()


@dataclass(frozen=True)
class Credential:
    """A Zenoh user name and its password."""

    user: str
    password: str

    @classmethod
    def of(cls, secret: str, user: str) -> Credential:
        return cls(user, password(secret, user))

    def env(self) -> str:
        """The value of ``FLEET_CREDENTIAL`` that gives a process this credential."""
        return f"{self.user}:{self.password}"


def credential(user: str, secret: str | None = None) -> Credential | None:
    """The credential of this process as ``user``: from ``secret`` if given (``""``: none),
    else from ``FLEET_CREDENTIAL`` (which must be ``user``'s), else from ``FLEET_SECRET``;
    None without any (no authentication)."""
    if secret is not None:
        return Credential.of(secret, user) if secret else None
    given = os.environ.get(CREDENTIAL_ENV, "")
    if given:
        name, sep, pw = given.partition(":")
        if not sep or not pw:
            raise ValueError(f"{CREDENTIAL_ENV} must be USER:PASSWORD (as `fleet run` prints "
                             f"it), not {name!r}...")
        if name != user:
            raise ValueError(f"{CREDENTIAL_ENV} is the credential of Zenoh user {name!r}; "
                             f"this process authenticates as {user!r}")
        return Credential(name, pw)
    secret = os.environ.get(SECRET_ENV, "")
    return Credential.of(secret, user) if secret else None


@dataclass(frozen=True)
class Roster:
    """The processes a listener of run ``run_id`` expects besides itself: a controller per
    robot of ``robots`` (``time.controllers: per_robot``) or the controller hosts ``hosts``
    (host -> its robots), and the operators (``control``, ``bridge``). Empty ``robots`` and
    ``hosts``: a run without remote controllers (an in-process run with a view)."""

    run_id: str
    robots: tuple[str, ...] = ()
    hosts: Mapping[str, Sequence[str]] = field(default_factory=dict)

    def users(self) -> list[str]:
        return [CONTROL, BRIDGE, *map(robot_user, self.robots), *map(host_user, self.hosts)]

    def users_file(self, secret: str) -> str:
        """The ``usrpwd`` dictionary: ``user:password`` lines."""
        return "".join(f"{u}:{password(secret, u)}\n" for u in self.users())

    def grants(self, k: Any) -> dict[str, list[tuple[tuple[str, ...], list[str]]]]:
        """Per user, what it may send into the listener: (message kinds, key expressions);
        ``k`` the run's :class:`fleet.runtime.bus.Keys`."""
        watch_world = (("declare_liveliness_subscriber", "liveliness_query"), [k.world_alive])
        listen = (("declare_subscriber",), [k.telemetry, k.events])
        out: dict[str, list[tuple[tuple[str, ...], list[str]]]] = {
            CONTROL: [(("put",), [k.control]), listen, watch_world],
            BRIDGE: [listen, watch_world],
        }

        def joins(names: Sequence[str]) -> list[tuple[tuple[str, ...], list[str]]]:
            return [(("declare_queryable", "reply"), [k.ready(n) for n in names]),
                    (("liveliness_token",), [k.alive(n) for n in names]), watch_world]

        for n in self.robots:
            out[robot_user(n)] = [(("put",), [k.command(n)]),
                                  (("declare_subscriber",), [k.sensors(n)]), *joins([n])]
        for h, names in self.hosts.items():
            out[host_user(h)] = [(("put",), [k.host_command(h)]),
                                 (("declare_subscriber",), [k.host_sensors(h)]),
                                 *joins(list(names))]
        return out


def acl_config(roster: Roster, keys: Any) -> dict[str, Any]:
    """The listener's ``access_control`` (zenoh 1.x layout: ``rules``, ``subjects``,
    ``policies``; subjects by ``usernames``, which needs ``usrpwd`` authentication); ``keys``
    the run's :class:`fleet.runtime.bus.Keys`."""
    rules: list[dict[str, Any]] = [
        {"id": "egress", "messages": list(_ALL_MESSAGES), "flows": ["egress"],
         "permission": "allow", "key_exprs": ["**"]}]
    subjects: list[dict[str, Any]] = [{"id": "anyone"}]
    policies: list[dict[str, Any]] = [{"id": "egress", "rules": ["egress"],
                                       "subjects": ["anyone"]}]
    for user, grants in roster.grants(keys).items():
        ids = []
        for i, (messages, exprs) in enumerate(grants):
            if not exprs:  # a host without robots (Zenoh refuses an empty list)
                continue
            ids.append(f"{user}/{i}")
            rules.append({"id": ids[-1], "messages": list(messages), "flows": ["ingress"],
                          "permission": "allow", "key_exprs": exprs})
        subjects.append({"id": user, "usernames": [user]})
        policies.append({"id": user, "rules": ids, "subjects": [user]})
    return {"enabled": True, "default_permission": "deny", "rules": rules,
            "subjects": subjects, "policies": policies}


@contextlib.contextmanager
def users_file(secret: str, roster: Roster | None) -> Iterator[str]:
    """The path of the ``usrpwd`` dictionary of ``roster``'s users (without a roster: only
    ``control``), in a private file (mode 0600) that lives only inside the ``with`` (while
    Zenoh reads it, at open)."""
    import shutil

    d = private_dir()
    path = os.path.join(d, "users")
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    try:
        text = (roster.users_file(secret) if roster is not None
                else f"{CONTROL}:{password(secret, CONTROL)}\n")
        os.write(fd, text.encode())
    finally:
        os.close(fd)
    try:
        yield path
    finally:
        shutil.rmtree(d, ignore_errors=True)
