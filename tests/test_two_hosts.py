"""A run across two hosts for real: two network namespaces of this machine joined by a veth
pair, the world in one and a ``fleet robot`` controller per robot in the other, over mutual
TLS between the namespaces' own addresses (nothing on loopback crosses); lockstep records
what the in-process run records, bit for bit.

The namespaces, the pair and the addresses are made per test run (unique names, a /30 of
10.200.0.0/16) and removed in a finally, whatever happened; without the right to make
namespaces (not root, no ``ip``) the test is skipped and says why."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import uuid
from collections.abc import Iterator
from pathlib import Path

import pytest
from test_distributed import Procs, same_bits, sets, wait_line
from test_tls import make_authority, tls_sets

from fleet.recording import load as load_recording

ROOT = Path(__file__).resolve().parents[1]
THREE = str(ROOT / "scenarios" / "multi" / "three_lines.yaml")
ROBOTS = ("r1", "r2", "r3")
PORT = 7447  # inside the world's namespace: no other process listens there


def _ip(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(["ip", *args], capture_output=True, text=True, timeout=30)


class Hosts:
    """Two namespaces ``world`` and ``robots`` joined by a veth pair, addresses
    ``world_ip`` and ``robots_ip`` (a /30), their loopbacks up."""

    def __init__(self) -> None:
        tag = uuid.uuid4().hex[:8]
        self.world, self.robots = f"fleet-w-{tag}", f"fleet-r-{tag}"
        self._veth = (f"fw{tag}", f"fr{tag}")  # at most 15 characters
        k = int(tag[:4], 16) % 16384  # 10.200.0.0/16 in /30s: 16384 of them
        base = (10 << 24) | (200 << 16) | (k * 4)
        self.world_ip = ".".join(str((base + 1) >> s & 255) for s in (24, 16, 8, 0))
        self.robots_ip = ".".join(str((base + 2) >> s & 255) for s in (24, 16, 8, 0))
        self.made: list[str] = []

    def make(self) -> str | None:
        """Make them; why not, or None when made."""
        for ns in (self.world, self.robots):
            r = _ip("netns", "add", ns)
            if r.returncode != 0:
                return f"ip netns add: {r.stderr.strip()}"
            self.made.append(ns)
        a, b = self._veth
        steps = [
            ("link", "add", a, "netns", self.world, "type", "veth", "peer", "name", b,
             "netns", self.robots),
            ("-n", self.world, "addr", "add", f"{self.world_ip}/30", "dev", a),
            ("-n", self.robots, "addr", "add", f"{self.robots_ip}/30", "dev", b),
            ("-n", self.world, "link", "set", a, "up"),
            ("-n", self.robots, "link", "set", b, "up"),
            ("-n", self.world, "link", "set", "lo", "up"),
            ("-n", self.robots, "link", "set", "lo", "up"),
        ]
        for step in steps:
            r = _ip(*step)
            if r.returncode != 0:
                return f"ip {' '.join(step)}: {r.stderr.strip()}"
        return None

    def remove(self) -> None:
        # deleting a namespace deletes the veth end in it, and with it its peer
        for ns in self.made:
            _ip("netns", "delete", ns)
        self.made.clear()


@pytest.fixture
def hosts() -> Iterator[Hosts]:
    if shutil.which("ip") is None:
        pytest.skip("no ip command (iproute2): cannot make network namespaces")
    if os.geteuid() != 0:
        pytest.skip("network namespaces need root (CI and the development machines are)")
    h = Hosts()
    try:
        why = h.make()
        if why is not None:
            pytest.skip(f"cannot make network namespaces here: {why}")
        yield h
    finally:
        h.remove()


class NsProcs(Procs):
    """The commands of the run, each in a namespace (``ip netns exec`` replaces itself with
    the command, so each pid is the command's own)."""

    def start_in(self, ns: str, *args: str) -> subprocess.Popen[str]:
        p = subprocess.Popen(["ip", "netns", "exec", ns, sys.executable, "-m", "fleet.cli",
                              *args], cwd=ROOT, stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True, start_new_session=True,
                             env=self.env)
        self.procs.append(p)
        return p


def test_world_and_controllers_in_two_namespaces_over_tls_equal_inprocess(hosts, tmp_path):
    certs = make_authority(tmp_path, "hosts", ips=(hosts.world_ip, hosts.robots_ip))
    tls = tls_sets(certs, mutual=True)
    ps = NsProcs()
    try:
        ep = f"tls/{hosts.world_ip}:{PORT}"
        run_id = f"hosts{uuid.uuid4().hex[:8]}"
        external = [a for r in ROBOTS for a in ("--external", r)]
        world = ps.start_in(hosts.world, "run", THREE, "--headless", "-q", "--mode",
                            "lockstep", "--out", str(tmp_path / "lockstep"), *external,
                            "--run-id", run_id, "--listen", ep, "--join-timeout", "60", *tls,
                            *sets(0.5))
        wait_line(world.stderr, "waiting for robot")
        robots = [ps.start_in(hosts.robots, "robot", THREE, "--name", r, "--run-id", run_id,
                              "--connect", ep, "--join-timeout", "60", *tls, *sets(0.5))
                  for r in ROBOTS]
        _, err = world.communicate(timeout=300)
        errs = [p.communicate(timeout=120)[1] for p in robots]
        assert world.returncode == 0, err + "".join(errs)
        assert all(p.returncode == 0 for p in robots), errs
        inproc = ps.run("run", THREE, "--headless", "-q", "--mode", "inprocess", "--out",
                        str(tmp_path / "inprocess"), *sets(0.5), timeout=300)
        assert inproc.returncode == 0, inproc.stderr
        lockstep = load_recording(tmp_path / "lockstep")
        assert lockstep.complete
        same_bits(lockstep, load_recording(tmp_path / "inprocess"))
        # the controllers reached the world only through the pair: the world listened on its
        # namespace's address, which is not the robots' own
        scenario = (tmp_path / "lockstep" / "scenario.yaml").read_text()
        assert ep in scenario
        ps.assert_none_left()
    finally:
        ps.kill_all()
