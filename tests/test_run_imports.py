"""What a headless in-process ``fleet run`` imports: none of the distributed runtime's code
(Zenoh, the bus, the process template, the supervisor, the viewer's process), no live view
(viser, ``web``) and not the code generator, which only writes the generated terms. Each of
them is start-up time of every in-process run (issue 24, item 4)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BEAM = ROOT / "scenarios" / "transport" / "beam_line.yaml"

NOT_IMPORTED = ("zenoh", "viser", "web", "fleet.runtime.bus", "fleet.runtime.template",
                "fleet.runtime.supervisor", "fleet.runtime.view_process",
                "fleet.runtime.world_process", "fleet.runtime.robot_process", "robot.codegen")

_SCRIPT = """
import contextlib, io, json, sys
from fleet.cli import main
with contextlib.redirect_stdout(io.StringIO()):
    code = main(sys.argv[1:])
print(json.dumps({"code": code, "modules": sorted(sys.modules)}))
"""


def test_a_headless_in_process_run_imports_no_distributed_runtime(tmp_path: Path) -> None:
    out = tmp_path / "run"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    p = subprocess.run([sys.executable, "-c", _SCRIPT, "run", str(BEAM), "--headless", "-q",
                        "--mode", "inprocess", "--out", str(out), "--set", "duration=0.01",
                        "--set", "metrics.settle_time=0.005"],
                       cwd=ROOT, capture_output=True, text=True, timeout=180, env=env)
    assert p.returncode == 0, p.stderr
    got = json.loads(p.stdout.strip().splitlines()[-1])
    assert got["code"] == 0
    assert (out / "recording.mcap").is_file()
    modules = set(got["modules"])
    assert "fleet.sim.runner" in modules  # it did run in process
    imported = [m for m in NOT_IMPORTED if m in modules]
    assert imported == [], f"a headless in-process run imported {imported}"
