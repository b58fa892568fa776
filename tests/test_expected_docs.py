"""What the docs claim, checked against what the code does: every correction of
docs/paper-errata.md names tests that exist; the distances the scenarios' descriptions give are
the plans' own; a run stopped by a fault with ``faults.on_fault: stop`` exits 1 in process, as
the README says (130 is for an interruption only)."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from fleet.scenario import load

ROOT = Path(__file__).resolve().parents[1]
ERRATA = ROOT / "docs" / "paper-errata.md"


def errata_entries() -> dict[str, str]:
    """``{"E1": text, ...}``: each correction's section."""
    text = ERRATA.read_text()
    parts = re.split(r"^## (E\d+)\.", text, flags=re.M)
    out = {}
    for name, body in zip(parts[1::2], parts[2::2]):
        out[name] = body.split("\n## ")[0]
    return out


def test_the_errata_list_has_its_entries():
    assert list(errata_entries()) == [f"E{i}" for i in range(1, len(errata_entries()) + 1)]
    assert len(errata_entries()) >= 5


@pytest.mark.parametrize("entry", sorted(errata_entries()))
def test_every_errata_entry_names_its_proof_and_the_tests_exist(entry):
    """Each entry has a ``Proof:`` naming test files and tests (``tests/f.py::name``, or
    ``::name`` after a file), and each named test is defined in its file."""
    body = errata_entries()[entry]
    assert "Proof:" in body, f"{entry} has no proof"
    proof = body[body.index("Proof:"):]
    named = 0
    current: Path | None = None
    for m in re.finditer(r"(tests/[\w/]+\.py)?::(\w+)|(tests/[\w/]+\.py)", proof):
        path = m.group(1) or m.group(3)
        if path:
            current = ROOT / path
            assert current.exists(), f"{entry}: {path} does not exist"
        if m.group(2):
            assert current is not None, f"{entry}: ::{m.group(2)} names no file"
            assert re.search(rf"^def {m.group(2)}\(", current.read_text(), re.M), (
                f"{entry}: no test {m.group(2)} in {current.name}")
        named += 1
    assert named, f"{entry}: its proof names no test"


CARRIED = re.compile(r"carried ([\d.]+) m along x at ([\d.]+) m/s")


def _close(claimed: str, value: float) -> bool:
    """``value`` rounds to ``claimed`` at the digits it is written with."""
    decimals = len(claimed.split(".")[1]) if "." in claimed else 0
    return abs(float(claimed) - value) <= 0.5 * 10.0**-decimals + 1e-9


def described() -> list[Path]:
    return [p for p in sorted((ROOT / "scenarios").rglob("*.yaml"))
            if CARRIED.search(" ".join(p.read_text().split()))]


@pytest.mark.parametrize("path", described(), ids=lambda p: p.stem)
def test_the_distance_a_description_gives_is_the_plans(path):
    sc = load(path)
    m = CARRIED.search(" ".join(path.read_text().split()))
    plan = sc.setup.plan
    assert m is not None and plan is not None
    claimed, speed = m.groups()
    start, end = plan.sample(0.0)[0], plan.sample(sc.duration)[0]
    assert _close(claimed, end[0] - start[0]), (claimed, end[0] - start[0])
    assert abs(end[1] - start[1]) < 1e-12
    assert _close(speed, plan.sample(sc.duration)[1][0])


def test_the_strategy_comparison_task_is_as_docs_transport_describes_it():
    text = " ".join((ROOT / "docs" / "transport.md").read_text().split())
    m = re.search(r"a ([\d.]+) kg beam towed ([\d.]+) m on a floor with friction "
                  r"`mu = ([\d.]+)`", text)
    assert m is not None
    mass, dist, mu = m.groups()
    for path in sorted((ROOT / "scenarios" / "transport" / "strategies").glob("*.yaml")):
        sc = load(path)
        plan, body = sc.setup.plan, sc.setup.payload
        assert plan is not None and body is not None and sc.payload is not None
        start, end = plan.sample(0.0)[0], plan.sample(sc.duration)[0]
        assert _close(dist, end[0] - start[0]), path.name
        assert body.mass == float(mass)
        assert sc.payload.friction.mu == float(mu)


@pytest.mark.parametrize("on_fault, code", [("stop", 1), ("continue", 0)])
def test_an_in_process_run_stopped_by_a_fault_exits_1(tmp_path, on_fault, code):
    """README: "1 the run failed or was stopped before its end (a fault with
    faults.on_fault: stop ...)"; an injected crash at 0.1 s of a 0.3 s run."""
    r = subprocess.run(
        [sys.executable, "-m", "fleet.cli", "run", str(ROOT / "scenarios" / "paper" /
                                                     "test4.yaml"),
         "--mode", "inprocess", "--headless", "-q", "--out", str(tmp_path / "run"),
         "--set", "duration=0.3", "--set", "metrics.settle_time=0.1",
         "--set", f"faults.on_fault={on_fault}",
         "--set", "faults.inject=[{robot: wmm, kind: crash, t: 0.1}]"],
        cwd=ROOT, capture_output=True, text=True, timeout=180, start_new_session=True)
    assert r.returncode == code, r.stderr
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["complete"] is (on_fault == "continue")
    assert summary["faults"][0]["reason"] == "injected_crash"
    if on_fault == "stop":
        assert "run stopped before the end" in r.stderr
