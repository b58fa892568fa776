"""Every scenario records the same bits as the committed digests (tests/golden/digests.json).

A change that alters a recording on purpose rewrites the digests
(``python -m tests.golden.digests``) and says in its commit which fields changed and why.

Every scenario runs on both robot kernels (``FLEET_KERNEL``): the compiled one and the generated
Python it replaces must record the same bits."""

from __future__ import annotations

import json

import pytest
from golden.digests import FILE, key, run_digest, scenario_files

from robot import kernel

GOLDEN = json.loads(FILE.read_text())


@pytest.mark.parametrize("kernel_mode", ["c", "python"])
@pytest.mark.parametrize("path", scenario_files(), ids=key)
def test_scenario_records_the_committed_bits(path, kernel_mode, monkeypatch):
    if kernel_mode == "c" and not kernel.available():
        pytest.skip("compiled kernel not built")
    monkeypatch.setenv(kernel.ENV, kernel_mode)
    assert key(path) in GOLDEN, f"no digest for {key(path)}: run python -m tests.golden.digests"
    want, got = GOLDEN[key(path)], run_digest(path)
    changed = sorted(k for k in set(want) | set(got) if want.get(k) != got.get(k))
    assert not changed, f"{key(path)}: recorded fields changed: {', '.join(changed)}"


def test_every_digest_belongs_to_a_scenario():
    assert sorted(GOLDEN) == sorted(key(p) for p in scenario_files())


def test_the_recorded_bits_do_not_depend_on_the_cpus_vector_code():
    """The recording is the same on any x86-64 CPU: nothing recorded goes through code whose
    order of operations is the CPU's (BLAS and LAPACK kernels, numpy's vector code). Here, in a
    process whose OpenBLAS runs its oldest kernels and whose numpy runs no vector code beyond
    its baseline, transports (the grasp pseudo-inverse, the floor support, placements, the
    waypoint spline) record the committed bits."""
    import os
    import subprocess
    import sys

    from golden.digests import ROOT

    names = ["scenarios/transport/l_shape.yaml", "scenarios/transport/box_corridor.yaml",
             "scenarios/transport/disc_ring.yaml"]
    code = ("import json, sys; sys.path.insert(0, 'tests'); from golden.digests import "
            "run_digest, ROOT; print(json.dumps({n: run_digest(ROOT / n) for n in "
            f"{names!r}}}))")
    env = {**os.environ, "OPENBLAS_CORETYPE": "Prescott", "NPY_DISABLE_CPU_FEATURES": "X86_V3"}
    r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True,
                       text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    got = json.loads(r.stdout.strip().splitlines()[-1])
    for n in names:
        changed = sorted(k for k in GOLDEN[n] if GOLDEN[n][k] != got[n].get(k))
        assert not changed, f"{n}: {', '.join(changed)}"
