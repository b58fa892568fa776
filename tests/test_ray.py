"""Sweeps on Ray as clusters are used: a two-node cluster on this machine
(``ray.cluster_utils.Cluster``), a cluster started by ``ray start --head`` and named by
``RAY_ADDRESS``, and a plain run beside a stale ``ray_current_cluster`` file all give the table
of local workers, with the run folders written into the driver's ``--out``.

Every Ray instance here is private (:mod:`tests.ray_private`)."""

from __future__ import annotations

import csv
import json
import os
import signal
import socket
import subprocess
import sys
import textwrap
import time
import warnings
from pathlib import Path

import pytest

pytest.importorskip("ray", reason="the Ray backend needs ray (pip install 'fleet-wmm[ray]')")

from fleet.study import load_sweep, run_sweep  # noqa: E402
from fleet.study.sweep import metric_columns  # noqa: E402
from tests.ray_private import private_ray, ray_logs  # noqa: E402

ray_tmp = pytest.fixture(private_ray, name="ray_tmp")

ROOT = Path(__file__).resolve().parents[1]
EQUAL = ROOT / "scenarios" / "transport" / "strategies" / "equal_share.yaml"
GRASP = ROOT / "docs" / "studies" / "grasp.yaml"
SHORT = ["duration=0.4", "metrics.settle_time=0.2"]


def small_sweep(tmp: Path) -> Path:
    """2 strategies x 2 grasp errors x 1 seed, short runs, wrist noise so the seed matters."""
    path = tmp / "small.yaml"
    path.write_text(textwrap.dedent(f"""\
        name: small
        scenarios: [{EQUAL}]
        set: [duration=0.4, metrics.settle_time=0.2, "robots.rear.anchor_belief=[-0.7, 0.0]",
              "robots.*.sensors=[{{kind: wrist_noise, std: [0.5, 0.5]}}]"]
        grid:
          robots.*.strategy.kind: [equal_share, motion]
          grasp_error: {{path: robots.rear.anchor_belief.0, relative: true,
                        values: [0.0, 0.01]}}
        """))
    return path


def table(rows: list[dict], keys: list[str]) -> list[tuple]:
    return [(r["point"], r["seed"], r["status"], r["digest"], r["run"], *[r[k] for k in keys])
            for r in rows]


def csv_rows(out: Path) -> list[dict]:
    with (out / "results.csv").open() as f:
        return list(csv.DictReader(f))


def free_ports(n: int) -> list[int]:
    socks = []
    try:
        for _ in range(n):
            s = socket.socket()
            s.bind(("127.0.0.1", 0))
            socks.append(s)
        return [s.getsockname()[1] for s in socks]
    finally:
        for s in socks:
            s.close()


def test_a_sweep_on_a_two_node_cluster_gives_the_local_table_with_the_run_folders_here(
        ray_tmp, tmp_path):
    import ray
    from ray.cluster_utils import Cluster

    spec = small_sweep(tmp_path)
    sweep = load_sweep(spec)
    local = run_sweep(sweep, tmp_path / "local", jobs=0, keep="all", progress=False)
    cluster = Cluster(initialize_head=True, head_node_args={
        "num_cpus": 1, "node_ip_address": "127.0.0.1", "include_dashboard": False})
    try:
        cluster.add_node(num_cpus=1, node_ip_address="127.0.0.1")
        cluster.wait_for_nodes(timeout=180)
        got = run_sweep(sweep, tmp_path / "ray", backend="ray", address=cluster.address,
                        keep="all", progress=False)
        assert not ray.is_initialized()  # the driver left the cluster
    finally:
        cluster.shutdown()
    keys = metric_columns(sweep)
    assert table(got, keys) == table(local, keys)  # bit for bit in the metrics
    for r in got:  # every run folder is in the driver's --out, whole
        run = tmp_path / "ray" / r["run"]
        assert {"summary.json", "scenario.yaml", "recording.mcap"} <= {
            f.name for f in run.iterdir()}
        same = tmp_path / "local" / r["run"]
        assert (run / "scenario.yaml").read_bytes() == (same / "scenario.yaml").read_bytes()
        a, b = (json.loads((d / "summary.json").read_text()) for d in (run, same))
        assert a["internal_force_rms"] == b["internal_force_rms"]
        from fleet.recording import load

        assert load(run).robots["rear"].q.tobytes() == load(same).robots["rear"].q.tobytes()


def test_fleet_sweep_joins_the_cluster_of_ray_start_named_by_ray_address(ray_tmp, tmp_path):
    """``ray start --head`` on 127.0.0.1 with its own ports and folder; ``fleet sweep
    docs/studies/grasp.yaml --backend ray`` with ``RAY_ADDRESS`` (no num_cpus passed to a
    cluster that has its own) gives the table of ``--jobs 0``, and so does a sweep through
    Ray's client (``--address ray://...``)."""
    gcs, client, nm, om, agent, agent_grpc, env_agent, metrics, *workers = free_ports(12)
    env = {**os.environ, "PYTHONPATH": str(ROOT), "RAY_TMPDIR": ray_tmp}
    head = subprocess.Popen(
        [sys.executable, "-m", "ray.scripts.scripts", "start", "--head", "--block",
         "--node-ip-address=127.0.0.1", f"--port={gcs}", f"--ray-client-server-port={client}",
         f"--node-manager-port={nm}", f"--object-manager-port={om}",
         f"--dashboard-agent-listen-port={agent}", f"--dashboard-agent-grpc-port={agent_grpc}",
         f"--runtime-env-agent-port={env_agent}", f"--metrics-export-port={metrics}",
         f"--worker-port-list={','.join(map(str, workers))}", "--include-dashboard=false",
         f"--temp-dir={ray_tmp}", "--num-cpus=2", f"--object-store-memory={80 << 20}",
         "--disable-usage-stats"],
        cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
        start_new_session=True)
    try:
        said = []
        deadline = time.monotonic() + 300
        while time.monotonic() < deadline:
            line = head.stdout.readline()
            if not line:
                break
            said.append(line)
            if "Ray runtime started" in line:
                break
        assert "Ray runtime started" in "".join(said), "".join(said)
        sets = [a for s in SHORT for a in ("--set", s)]
        r = subprocess.run([sys.executable, "-m", "fleet", "sweep", str(GRASP), "--backend",
                            "ray", "--out", str(tmp_path / "ray"), "-q", *sets],
                           cwd=tmp_path, env={**env, "RAY_ADDRESS": f"127.0.0.1:{gcs}"},
                           capture_output=True, text=True, timeout=600, start_new_session=True)
        assert r.returncode == 0, r.stderr[-3000:]
        assert "(30 rows, 0 not ok)" in r.stdout, r.stdout
        # the same cluster through Ray's client (ray[client]), named by --address
        small = small_sweep(tmp_path)
        for attempt in range(3):
            r = subprocess.run([sys.executable, "-m", "fleet", "sweep", str(small), "--backend",
                                "ray", "--address", f"ray://127.0.0.1:{client}", "-q",
                                "--out", str(tmp_path / "client")],
                               cwd=tmp_path, env=env, capture_output=True, text=True,
                               timeout=600, start_new_session=True)
            # Ray's client proxy starts a server process for each client; on a loaded machine
            # that process has once died before it served (Ray's own start-up, before any of
            # fleet runs; seen in the whole suite, not alone): its log is shown, and the client
            # tries again, up to three times.
            if r.returncode == 0 or "Starting Ray client server failed" not in r.stderr:
                break
            said = ray_logs(ray_tmp, "ray_client_server")
            warnings.warn(f"Ray's client server failed to start (attempt {attempt + 1}):\n"
                          f"{said}", stacklevel=1)
        assert r.returncode == 0, r.stderr[-3000:] + ray_logs(ray_tmp, "ray_client_server")
        assert "(4 rows, 0 not ok)" in r.stdout, r.stdout
    finally:
        head.send_signal(signal.SIGTERM)
        try:
            head.wait(timeout=60)
        except subprocess.TimeoutExpired:
            head.kill()
            head.wait(timeout=30)
        head.stdout.close()
    r = subprocess.run([sys.executable, "-m", "fleet", "sweep", str(GRASP), "--jobs", "0",
                        "--out", str(tmp_path / "local"), "-q",
                        *[a for s in SHORT for a in ("--set", s)]],
                       cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    keys = metric_columns(load_sweep(GRASP, SHORT))
    got, want = csv_rows(tmp_path / "ray"), csv_rows(tmp_path / "local")
    assert len(got) == 30
    assert table(got, keys) == table(want, keys)
    for row in got:
        assert (tmp_path / "ray" / row["run"] / "summary.json").is_file()
    sweep = load_sweep(small)
    want = run_sweep(sweep, tmp_path / "small-local", jobs=0, progress=False)
    keys = metric_columns(sweep)
    assert [tuple(map(str, t)) for t in table(want, keys)] == table(
        csv_rows(tmp_path / "client"), keys)


def test_a_stale_ray_current_cluster_file_does_not_stop_a_plain_ray_sweep(ray_tmp, tmp_path):
    gone = f"127.0.0.1:{free_ports(1)[0]}"  # a cluster that has gone: nobody listens there
    stale = Path(ray_tmp) / "ray" / "ray_current_cluster"
    stale.parent.mkdir(parents=True)
    stale.write_text(gone)
    env = {**os.environ, "PYTHONPATH": str(ROOT), "RAY_TMPDIR": ray_tmp}
    env.pop("RAY_ADDRESS", None)
    # what the file does to a plain ray.init: it tries to join the cluster named there
    probe = subprocess.run([sys.executable, "-c", "import ray; ray.init(num_cpus=1)"],
                           cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300,
                           start_new_session=True)
    assert probe.returncode != 0
    assert "When connecting to an existing cluster" in probe.stderr, probe.stderr[-2000:]
    spec = small_sweep(tmp_path)
    r = subprocess.run([sys.executable, "-m", "fleet", "sweep", str(spec), "--backend", "ray",
                        "--jobs", "2", "--out", str(tmp_path / "ray"), "-q"],
                       cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600,
                       start_new_session=True)
    assert r.returncode == 0, r.stderr[-3000:]
    sweep = load_sweep(spec)
    local = run_sweep(sweep, tmp_path / "local", jobs=0, progress=False)
    keys = metric_columns(sweep)
    got = csv_rows(tmp_path / "ray")
    assert [(r["point"], r["seed"], r["status"], r["digest"], *[r[k] for k in keys])
            for r in got] == [(str(r["point"]), str(r["seed"]), r["status"], r["digest"],
                               *[str(r[k]) for k in keys]) for r in local]
