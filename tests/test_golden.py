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
