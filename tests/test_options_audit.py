"""The options audit (``bench/options_audit.py``): it finds every flag and key, and every flag
of the ``fleet`` command and key of a scenario file is mentioned by some test. A new option
with no test fails here; a mention is not yet a test that fails when the option is ignored
(bench/README.md, options_audit.py, says how those were checked)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

ROOT = Path(__file__).resolve().parents[1]
# mentioned only far from the command's name, tested all the same
KNOWN = {("compare", "--csv"): "tests/test_study.py::test_fleet_run_and_compare_take_the_same_"
                               "override_paths"}


def audit() -> ModuleType:
    spec = importlib.util.spec_from_file_location("options_audit",
                                                  ROOT / "bench" / "options_audit.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("options_audit", module)
    spec.loader.exec_module(module)
    return module


def test_the_audit_walks_every_subcommand_and_the_schema_s_depths():
    a = audit()
    flags = a.cli_flags()
    assert ("sweep", ("--retry-failed",)) in flags and ("run", ("--quiet", "-q")) in flags
    assert {c for c, _ in flags} >= {"run", "robot", "control", "check", "schema", "sweep",
                                     "export", "view", "render", "compare", "new"}
    keys = set(a.scenario_keys())
    assert {"robots.*.belief.mass", "payload.belief.mu", "robots.*.anchor_belief",
            "recording.every", "time.physics_dt", "robots.*.strategy.v_min",
            "environment.walls.*.stiffness", "robots.*.members.*.strategy.mass_std"} <= keys
    # a key is found by its path or its name in a scenario's forms, not by a longer name
    assert a.key_mentioned("robots.*.belief.mass", 'set: ["robots.rear.belief.mass=3"]')
    assert a.key_mentioned("recording.every", "recording: {every: 3}")
    assert not a.key_mentioned("recording.every", "for every robot: everyone")
    assert a.flag_mentioned("sweep", ("--keep",), 'main(["sweep", spec, "--keep", "all"])')
    assert not a.flag_mentioned("sweep", ("--keep",), 'main(["run", f, "--keep"])' + " " * 500
                                + '"sweep"')


def test_every_flag_and_key_is_mentioned_by_a_test():
    a = audit()
    text = a.test_sources(ROOT / "tests")
    flags = [(c, f) for c, f in a.cli_flags()
             if (c, f[0]) not in KNOWN and not a.flag_mentioned(c, f, text)]
    keys = [k for k in a.scenario_keys() if not a.key_mentioned(k, text)]
    assert flags == [] and keys == []
