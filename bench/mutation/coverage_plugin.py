"""pytest plugin for ``bench/mutate.py --map``: one coverage context per test (its node id, set
before its setup so that the fixtures it makes count for it) and each test's wall time.

Loaded with ``-p coverage_plugin`` (this folder on ``PYTHONPATH``) inside ``coverage run``; the
durations go to the JSON file named by ``FLEET_MUTATION_DURATIONS``.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Iterator

import coverage
import pytest

_durations: dict[str, float] = {}


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item: pytest.Item, nextitem: pytest.Item | None) -> Iterator[None]:
    cov = coverage.Coverage.current()
    if cov is not None:
        cov.switch_context(item.nodeid)
    start = time.perf_counter()
    yield
    _durations[item.nodeid] = time.perf_counter() - start


def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    path = os.environ.get("FLEET_MUTATION_DURATIONS")
    if path:
        with open(path, "w") as f:
            json.dump(_durations, f, indent=0, sort_keys=True)
