"""A fuzzer of scenario files and ``--set`` values (tests/fuzz_cases.py): every case ends in
a clean error or a valid scenario, within a time bound, without a traceback. The longer
campaign is ``python bench/fuzz.py`` (counts in bench/README.md)."""

from __future__ import annotations

import signal
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

sys.path.insert(0, str(Path(__file__).resolve().parent))
from fuzz_cases import check_case, make_case  # noqa: E402

TIME_BOUND = 30.0  # s per case (a hang is a failure); a case takes milliseconds


class _HangError(Exception):
    pass


def _alarm(signum, frame):
    raise _HangError()


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                  HealthCheck.function_scoped_fixture])
@given(seed=st.integers(min_value=0, max_value=2**32 - 1))
def test_every_fuzzed_scenario_ends_in_a_clean_error_or_a_valid_scenario(seed, tmp_path):
    text, overrides, kind = make_case(seed)
    old = signal.signal(signal.SIGALRM, _alarm)
    signal.setitimer(signal.ITIMER_REAL, TIME_BOUND)
    try:
        outcome, err = check_case(text, overrides, tmp_path / "case.yaml")
    except _HangError:
        pytest.fail(f"case {seed} ({kind}) ran past {TIME_BOUND} s")
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)
    assert outcome in ("ok", "error"), f"case {seed} ({kind}): {err}"


@pytest.mark.parametrize("seed", range(40))
def test_fuzzed_cases_of_every_kind(seed, tmp_path):
    """Fixed seeds: the same cases on every run."""
    text, overrides, kind = make_case(seed)
    outcome, err = check_case(text, overrides, tmp_path / "case.yaml")
    assert outcome in ("ok", "error"), f"case {seed} ({kind}): {err}"
