"""payload.running.batched: the exact sums added together at the end of the block are the
sums added one by one, bit for bit (NaN, infinities, subnormals, empty adds included)."""

from __future__ import annotations

import math

import numpy as np

from payload.running import ExactSum, RmsMax, batched


def _arrays(seed: int) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    out = [rng.normal(size=n) * 10.0 ** rng.integers(-300, 300) for n in (0, 1, 7, 100)]
    out.append(np.array([5e-324, -5e-324, 1e-310, 0.0, -0.0]))
    out.append(np.array([1.0, np.inf, 2.0]))
    out.append(np.array([-np.inf, 3.0]))
    out.append(np.array([np.nan, 1.0]))
    out.append(rng.normal(size=1000))
    return out


def test_batched_sums_are_the_sums_one_by_one() -> None:
    for seed in range(5):
        arrays = _arrays(seed)
        one = [ExactSum() for _ in arrays]
        together = [ExactSum() for _ in arrays]
        for s, x in zip(one, arrays, strict=True):
            s.add(x)
            s.add(x[::-1] * 0.5)
        with batched():
            with batched():  # nested: the outer block adds
                for s, x in zip(together, arrays, strict=True):
                    s.add(x)
            for s, x in zip(together, arrays, strict=True):
                s.add(x[::-1] * 0.5)
        for a, b in zip(one, together, strict=True):
            va, vb = a.value(), b.value()
            assert (math.isnan(va) and math.isnan(vb)) or va == vb, (va, vb)
            assert math.copysign(1.0, va) == math.copysign(1.0, vb)


def test_value_within_a_block_adds_what_waits() -> None:
    r, s = RmsMax(), RmsMax()
    x = np.linspace(-3.0, 5.0, 17)
    r.add(x)
    with batched():
        s.add(x)
        assert s.rms() == r.rms()
        s.add(x)
    r.add(x)
    assert s.rms() == r.rms() and s.max() == r.max()


def test_a_flush_that_raises_leaves_the_thread_adding_at_once(monkeypatch) -> None:
    import payload.running as running

    def boom() -> None:
        raise MemoryError("flush")

    s = ExactSum()
    monkeypatch.setattr(running, "_flush", boom)
    try:
        with batched():
            s.add(np.array([1.0]))
    except MemoryError:
        pass
    monkeypatch.undo()
    later = ExactSum()
    later.add(np.array([0.5, 0.25]))  # not deferred: the block is over
    assert getattr(running._DEFERRED, "adds", None) is None
    assert later._total != 0 and later.value() == 0.75


def test_a_flush_in_runs_of_sums_under_the_table_bound_gives_the_same_totals(monkeypatch):
    """Many sums, one with a subnormal (a wide exponent range): the flush cuts the sums into
    runs whose tables and values stay under their bounds (here made small too, so there are
    many runs), and every total is the one added on its own."""
    import payload.running as running

    rng = np.random.default_rng(11)
    values = [rng.standard_normal(int(rng.integers(0, 40))) * 10.0 ** rng.integers(-5, 5)
              for _ in range(300)]
    values[17] = np.r_[values[17], 5e-324, -2.5e-310, 1e300]
    values[40] = np.r_[values[40], np.nan]
    values[41] = np.r_[values[41], np.inf]
    alone = []
    for v in values:
        s = ExactSum()
        s.add(v)
        alone.append(s.value())
    for bins, values_at_once in ((1 << 20, 1 << 18), (4096, 1 << 18), (64, 1 << 18),
                                 (1 << 20, 50), (1 << 20, 1)):
        monkeypatch.setattr(running, "_BINS", bins)
        monkeypatch.setattr(running, "_VALUES", values_at_once)
        sums = [ExactSum() for _ in values]
        with batched():
            for s, v in zip(sums, values):
                s.add(v)
        got = [s.value() for s in sums]
        assert [repr(x) for x in got] == [repr(x) for x in alone], bins
        assert math.isnan(got[40]) and got[41] == math.inf
