"""Zenoh's TLS transport from the scenario (``zenoh.tls``): the block is checked before any
process starts, and a run over ``tls/127.0.0.1:PORT`` records what the in-process run records,
while a controller whose certificates come from another authority never joins.

The certificate authorities and certificates are made here, at test time, for ``localhost``
and 127.0.0.1 (throwaway, one day valid); every process stays on loopback."""

from __future__ import annotations

import datetime
import ipaddress
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from test_distributed import procs, same_bits, sets, wait_line  # noqa: F401
from test_scenario import MINIMAL

from fleet.recording import load as load_recording
from fleet.runtime.bus import Endpoints, free_tcp_port
from fleet.runtime.robot_process import RobotConfig
from fleet.scenario import ScenarioError, load, loads
from fleet.scenario.tls import TlsFiles

pytest.importorskip("cryptography", reason="the test extra installs cryptography (pip install "
                    "-e '.[test]'): it makes the test certificates")
from cryptography import x509  # noqa: E402
from cryptography.hazmat.primitives import hashes, serialization  # noqa: E402
from cryptography.hazmat.primitives.asymmetric import ec  # noqa: E402
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
TEST4 = str(ROOT / "scenarios" / "paper" / "test4.yaml")
THREE = str(ROOT / "scenarios" / "multi" / "three_lines.yaml")


# ------------------------------------------------------------------------- test certificates
def _name(cn: str) -> x509.Name:
    return x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, cn)])


def make_authority(folder: Path, tag: str, ips: tuple[str, ...] = ("127.0.0.1",)
                   ) -> dict[str, str]:
    """A new certificate authority and one certificate of it for localhost and ``ips``
    (server and client use); the PEM files in ``folder``, by scenario key."""
    now = datetime.datetime.now(datetime.UTC)
    valid = (now - datetime.timedelta(minutes=5), now + datetime.timedelta(days=1))
    ca_key = ec.generate_private_key(ec.SECP256R1())
    ca = (x509.CertificateBuilder().subject_name(_name(f"fleet-test-ca-{tag}"))
          .issuer_name(_name(f"fleet-test-ca-{tag}")).public_key(ca_key.public_key())
          .serial_number(x509.random_serial_number())
          .not_valid_before(valid[0]).not_valid_after(valid[1])
          .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
          .add_extension(x509.KeyUsage(digital_signature=True, key_cert_sign=True,
                                       crl_sign=True, content_commitment=False,
                                       key_encipherment=False, data_encipherment=False,
                                       key_agreement=False, encipher_only=False,
                                       decipher_only=False), critical=True)
          .sign(ca_key, hashes.SHA256()))
    key = ec.generate_private_key(ec.SECP256R1())
    cert = (x509.CertificateBuilder().subject_name(_name("localhost")).issuer_name(ca.subject)
            .public_key(key.public_key()).serial_number(x509.random_serial_number())
            .not_valid_before(valid[0]).not_valid_after(valid[1])
            .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
            .add_extension(x509.SubjectAlternativeName([
                x509.DNSName("localhost"),
                *(x509.IPAddress(ipaddress.ip_address(ip)) for ip in ips)]),
                critical=False)
            .add_extension(x509.ExtendedKeyUsage([ExtendedKeyUsageOID.SERVER_AUTH,
                                                  ExtendedKeyUsageOID.CLIENT_AUTH]),
                           critical=False)
            .sign(ca_key, hashes.SHA256()))
    files = {"root_ca_certificate": folder / f"ca_{tag}.pem",
             "certificate": folder / f"host_{tag}.pem", "private_key": folder / f"host_{tag}.key"}
    pem = serialization.Encoding.PEM
    files["root_ca_certificate"].write_bytes(ca.public_bytes(pem))
    files["certificate"].write_bytes(cert.public_bytes(pem))
    files["private_key"].write_bytes(key.private_bytes(
        pem, serialization.PrivateFormat.PKCS8, serialization.NoEncryption()))
    files["private_key"].chmod(0o600)
    return {k: str(v) for k, v in files.items()}


@pytest.fixture(scope="module")
def certs(tmp_path_factory):
    """Two unrelated authorities, ``good`` (the run's) and ``other``, each with a host
    certificate."""
    d = tmp_path_factory.mktemp("certs")
    return {"good": make_authority(d, "good"), "other": make_authority(d, "other")}


def tls_sets(files: dict[str, str], mutual: bool = False) -> list[str]:
    block = {**files, "mutual": mutual}
    return ["--set", f"zenoh.tls={json.dumps(block)}"]


# ------------------------------------------------------------------- checks before any run
BASE = MINIMAL  # one robot holding still


def _write_scenario(folder: Path, text: str) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    p = folder / "s.yaml"
    p.write_text(text)
    return p


def files_of(path: Path, overrides: list[str] | None = None) -> TlsFiles:
    tls = load(path, overrides or []).zenoh.tls_files
    assert tls is not None
    return tls


def test_relative_paths_are_relative_to_the_file_that_gives_them(certs, tmp_path,
                                                                  monkeypatch):
    good = {k: Path(v) for k, v in certs["good"].items()}
    here = tmp_path / "site"
    (here / "pki").mkdir(parents=True)
    for v in good.values():
        (here / "pki" / v.name).write_bytes(v.read_bytes())
    base = _write_scenario(here, BASE + "zenoh:\n  listen: [tls/127.0.0.1:7447]\n"
                           "  tls:\n    root_ca_certificate: pki/ca_good.pem\n"
                           "    certificate: pki/host_good.pem\n"
                           "    private_key: pki/host_good.key\n")
    # a file elsewhere that extends it: the base's keys stay relative to the base's folder
    child = _write_scenario(tmp_path / "elsewhere", f"extends: {base}\nduration: 5.0\n")
    for f in (base, child):
        tls = files_of(f)
        assert tls.root_ca_certificate == str(here / "pki" / "ca_good.pem")
        assert tls.certificate == str(here / "pki" / "host_good.pem")
        assert tls.private_key == str(here / "pki" / "host_good.key")
    # what the run's processes get (the resolved scenario, as JSON) names the same files
    again = loads(json.dumps(load(child).to_dict()))
    assert again.zenoh.tls_files == load(base).zenoh.tls_files
    # an override is relative to the working directory, as any command-line path
    monkeypatch.chdir(here / "pki")
    tls = files_of(base, ["zenoh.tls.private_key=host_good.key"])
    assert tls.private_key == str(here / "pki" / "host_good.key")


@pytest.mark.parametrize("change, where, words", [
    ({"zenoh.tls.private_key": "missing.key"}, "zenoh.tls.private_key",
     ["no file", "missing.key"]),
    ({"zenoh.tls.certificate": "@key"}, "zenoh.tls.certificate",
     ["is not a PEM certificate"]),
    ({"zenoh.tls.private_key": "@ca"}, "zenoh.tls.private_key", ["is not a PEM private key"]),
    ({"zenoh.tls.root_ca_certificate": "@dir"}, "zenoh.tls.root_ca_certificate",
     ["is a directory, not a regular file"]),
    ({"zenoh.listen": ["tcp/127.0.0.1:7447"]}, "zenoh.tls",
     ["no tls/ endpoint", "not be encrypted"]),
    ({"zenoh.tls": None}, "zenoh.listen[0]", ["tls/127.0.0.1:7447 needs a zenoh.tls block"]),
    ({"zenoh.tls.certificate": None, "zenoh.tls.private_key": None}, "zenoh.tls.certificate",
     ["listening on tls/127.0.0.1:7447 needs this host's certificate"]),
    ({"zenoh.tls.private_key": None}, "zenoh.tls.private_key", ["certificate is given"]),
    ({"zenoh.listen": [], "zenoh.connect": ["tls/127.0.0.1:7447"], "zenoh.tls.mutual": True,
      "zenoh.tls.certificate": None, "zenoh.tls.private_key": None},
     "zenoh.tls.certificate", ["mutual TLS needs"]),
])
def test_bad_tls_settings_name_the_file_the_key_and_what_is_wrong(certs, tmp_path, change,
                                                                   where, words):
    good = certs["good"]
    alias = {"@key": good["private_key"], "@ca": good["root_ca_certificate"],
             "@dir": str(tmp_path)}
    sc = _write_scenario(tmp_path, BASE + "zenoh:\n  listen: [tls/127.0.0.1:7447]\n"
                         f"  tls: {json.dumps(good)}\n")
    overrides = [f"{k}={json.dumps(alias.get(v, v) if isinstance(v, str) else v)}"
                 for k, v in change.items()]
    with pytest.raises(ScenarioError) as e:
        load(sc, overrides)
    text = str(e.value)
    assert text.startswith(f"{sc}:") and f": {where}: " in text, text
    assert all(w in text for w in words), text
    # fleet run says so and starts nothing: no world, no controller, no output folder
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "fleet.cli", "run", str(sc), "--headless", "-q",
                        "--out", str(out), *[a for o in overrides for a in ("--set", o)]],
                       cwd=ROOT, capture_output=True, text=True, timeout=120,
                       start_new_session=True)
    assert r.returncode == 2 and f": {where}: " in r.stderr, r.stderr
    assert not out.exists()


def test_every_process_config_carries_the_tls_settings_to_zenoh(certs):
    sc = load(TEST4, ["zenoh.listen=[tls/127.0.0.1:7447]", *tls_sets(certs["good"],
                                                                     True)[1::2]])
    ep = Endpoints.of(sc.zenoh, connect=["tls/127.0.0.1:7447"])
    # through the JSON a controller process reads on its standard input
    cfg = RobotConfig.from_json(RobotConfig(sc.to_dict(), "wmm", "r1", ep).to_json())
    assert cfg.endpoints == ep
    link = json.loads(cfg.endpoints.to_config().get_json("transport/link/tls"))
    good = certs["good"]
    assert link["root_ca_certificate"] == good["root_ca_certificate"]
    assert link["listen_certificate"] == link["connect_certificate"] == good["certificate"]
    assert link["listen_private_key"] == link["connect_private_key"] == good["private_key"]
    assert link["enable_mtls"] is True
    plain = Endpoints.of(load(TEST4).zenoh, connect=["tcp/127.0.0.1:7447"])
    assert plain.tls is None
    assert json.loads(plain.to_config().get_json("transport/link/tls"))[
        "root_ca_certificate"] is None


# --------------------------------------------------------------------------- runs over TLS
@pytest.mark.parametrize("file, dur, mutual, more", [
    (TEST4, 1.0, False, ()),
    (THREE, 0.5, True, ("time.controllers=grouped", "time.hosts=2")),
], ids=["test4", "three-mutual-hosts"])
def test_lockstep_over_tls_records_what_inprocess_records(procs, certs, tmp_path, file,  # noqa: F811
                                                           dur, mutual, more):
    port = free_tcp_port()
    tls = tls_sets(certs["good"], mutual)
    runs = {}
    for mode in ("lockstep", "inprocess"):
        r = procs.run("run", file, "--headless", "-q", "--mode", mode, "--out",
                      str(tmp_path / mode), "--listen", f"tls/127.0.0.1:{port}", *tls,
                      *sets(dur, *more))
        assert r.returncode == 0, r.stderr
        runs[mode] = load_recording(tmp_path / mode)
    assert runs["lockstep"].complete
    same_bits(runs["lockstep"], runs["inprocess"])
    scenario = (tmp_path / "lockstep" / "scenario.yaml").read_text()
    assert f"tls/127.0.0.1:{port}" in scenario and certs["good"]["certificate"] in scenario


def _robot_tls(certs: dict[str, dict[str, str]], which: str) -> list[str]:
    good, other = certs["good"], certs["other"]
    if which == "good":
        return tls_sets(good, True)
    if which == "other":  # another authority altogether
        return tls_sets(other)
    if which == "other-cert":  # trusts the run's authority, its own certificate is another's
        return tls_sets({**other, "root_ca_certificate": good["root_ca_certificate"]}, True)
    assert which == "no-cert"  # trusts the run's authority, has no certificate
    return tls_sets({"root_ca_certificate": good["root_ca_certificate"]})


@pytest.mark.parametrize("world_mutual, robot, joins", [
    (True, "good", True),  # the run's own certificates: it joins (the control case)
    (False, "other", False),  # it refuses the world's certificate
    (True, "other-cert", False),  # the world refuses its certificate
    (True, "no-cert", False),  # the world requires one
], ids=["the-runs-own", "distrusts-the-world", "untrusted-by-the-world", "no-certificate"])
def test_a_controller_without_the_runs_certificates_never_joins(procs, certs, tmp_path,  # noqa: F811
                                                                 world_mutual, robot, joins):
    port = free_tcp_port()
    ep = f"tls/127.0.0.1:{port}"
    run_id = f"tls{os.getpid()}{robot.replace('-', '')}"
    world = procs.start("run", TEST4, "--headless", "-q", "--mode", "lockstep", "--out",
                        str(tmp_path), "--external", "wmm", "--run-id", run_id, "--listen", ep,
                        "--join-timeout", "8", *tls_sets(certs["good"], world_mutual),
                        *sets(0.5))
    wait_line(world.stderr, "waiting for robot wmm")
    robot_p = procs.start("robot", TEST4, "--name", "wmm", "--run-id", run_id, "--connect", ep,
                          "--join-timeout", "8", *_robot_tls(certs, robot), *sets(0.5))
    _, err = world.communicate(timeout=60)
    _, rerr = robot_p.communicate(timeout=60)
    if joins:
        assert world.returncode == 0 and robot_p.returncode == 0, err + rerr
        assert load_recording(tmp_path).complete
        return
    assert world.returncode == 2, err
    assert "robot(s) wmm did not join" in err and "over TLS, check" in err, err
    assert robot_p.returncode != 0, rerr
    assert "no world of run" in rerr and "over TLS" in rerr, rerr
    assert not (tmp_path / "recording.mcap").exists()
