"""The sweep file's rarely used options (fleet/study/spec.py), each checked on the runs a sweep
resolves to (nothing is run): ``zip`` against ``grid``, ``seeds`` as a list, the draws' ``seed``
and their common random numbers, the ``normal``, ``uniform``, ``lognormal`` and ``choice``
distributions against their definitions, a parameter with several ``path``\\ s, ``relative``
values, and ``mode``."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from fleet.study import load_sweep

ROOT = Path(__file__).resolve().parents[1]
EQUAL = ROOT / "scenarios" / "transport" / "strategies" / "equal_share.yaml"
SHORT = "set: [duration=0.3, metrics.settle_time=0.1]"


def sweep(tmp_path: Path, body: str, name: str = "s"):
    path = tmp_path / f"{name}.yaml"
    path.write_text(f"name: {name}\nscenarios: [{EQUAL}]\n{SHORT}\n{body}")
    return load_sweep(path)


def robot(run, name: str) -> dict:
    return next(r for r in run.scenario["robots"] if r["name"] == name)


def test_zip_varies_its_lists_together_and_the_grid_inside_each_item(tmp_path):
    s = sweep(tmp_path, "zip:\n  payload.mass: [10.0, 14.0]\n  payload.friction.mu: [0.1, 0.3]\n"
                        "grid:\n  robots.*.pin.damping: [50.0, 80.0]\n")
    got = [(r.scenario["payload"]["mass"], r.scenario["payload"]["friction"]["mu"],
            robot(r, "rear")["pin"]["damping"]) for r in s.runs]
    assert got == [(10.0, 0.1, 50.0), (10.0, 0.1, 80.0), (14.0, 0.3, 50.0), (14.0, 0.3, 80.0)]
    assert [r.point for r in s.runs] == [0, 1, 2, 3]


def test_seeds_as_a_list_are_the_runs_seeds(tmp_path):
    s = sweep(tmp_path, "seeds: [0, 4, 7]\n")
    assert [r.seed for r in s.runs] == [0, 4, 7]
    assert [r.scenario["seed"] for r in s.runs] == [0, 4, 7]


def test_the_draws_seed_changes_the_draws_and_every_point_shares_them(tmp_path):
    body = ("grid:\n  robots.*.pin.damping: [50.0, 80.0]\nrandom:\n"
            "  payload.mass: {uniform: {low: 8.0, high: 9.0}}\nseeds: 3\n")

    def draws(seed: int | None, name: str) -> dict[tuple[int, int], float]:
        s = sweep(tmp_path, body + ("" if seed is None else f"seed: {seed}\n"), name)
        return {(r.point, r.seed): r.scenario["payload"]["mass"] for r in s.runs}

    a, a2, b = draws(None, "a"), draws(0, "a2"), draws(5, "b")
    assert a == a2  # seed 0 is the default
    assert all(8.0 <= v <= 9.0 for v in a.values())
    for seed in range(3):  # common random numbers: both points see the seed's draw
        assert a[0, seed] == a[1, seed]
        assert a[0, seed] != b[0, seed]  # another sweep seed, other draws
    assert len({a[0, s] for s in range(3)}) == 3  # each seed its own


N = 200  # seeds for the statistics (the draws are seeded: these are fixed numbers)


def drawn(tmp_path: Path, dist: str) -> np.ndarray:
    s = sweep(tmp_path, f"random:\n  payload.mass: {dist}\nseeds: {N}\n")
    return np.array([r.params["payload.mass"] for r in s.runs], float)


def test_a_normal_draw_has_its_mean_and_std(tmp_path):
    x = drawn(tmp_path, "{normal: {mean: 12.0, std: 0.5}}")
    assert abs(x.mean() - 12.0) < 4 * 0.5 / math.sqrt(N)
    assert x.std() == pytest.approx(0.5, rel=0.2)


def test_a_lognormal_draw_has_its_logarithm_s_mean_and_sigma(tmp_path):
    x = drawn(tmp_path, "{lognormal: {mean: 2.3, sigma: 0.1}}")
    assert (x > 0).all()
    assert abs(np.log(x).mean() - 2.3) < 4 * 0.1 / math.sqrt(N)
    assert np.log(x).std() == pytest.approx(0.1, rel=0.2)


def test_a_uniform_draw_covers_its_interval(tmp_path):
    x = drawn(tmp_path, "{uniform: {low: 9.0, high: 13.0}}")
    assert x.min() >= 9.0 and x.max() <= 13.0
    assert x.min() < 9.2 and x.max() > 12.8 and abs(x.mean() - 11.0) < 0.3


def test_a_choice_draws_each_item_and_nothing_else(tmp_path):
    x = drawn(tmp_path, "{choice: [10.0, 12.0, 15.0]}")
    counts = {v: int((x == v).sum()) for v in (10.0, 12.0, 15.0)}
    assert sum(counts.values()) == N and min(counts.values()) > N / 6


def test_a_parameter_with_several_paths_sets_them_all_relative_or_not(tmp_path):
    s = sweep(tmp_path, "grid:\n  stiff: {path: [robots.rear.pin.stiffness, "
                        "robots.front.pin.stiffness], values: [40000.0, 60000.0]}\n"
                        "  nudge: {path: robots.front.anchor.0, relative: true, "
                        "values: [0.0, 0.01]}\n")
    base = robot(s.runs[0], "front")["anchor"][0]
    got = [(robot(r, "rear")["pin"]["stiffness"], robot(r, "front")["pin"]["stiffness"])
           for r in s.runs]
    assert got == [(4e4, 4e4), (4e4, 4e4), (6e4, 6e4), (6e4, 6e4)]
    nudged = [robot(r, "front")["anchor"][0] - base for r in s.runs]
    assert nudged == pytest.approx([0.0, 0.01, 0.0, 0.01], abs=1e-12)
    assert [json.dumps(r.params["stiff"]) for r in s.runs] == ["40000.0", "40000.0", "60000.0",
                                                               "60000.0"]


@pytest.mark.parametrize("mode", [None, "lockstep"])
def test_the_sweep_s_mode_is_every_run_s_time_mode(tmp_path, mode):
    s = sweep(tmp_path, "" if mode is None else f"mode: {mode}\n")
    assert [r.scenario["time"]["mode"] for r in s.runs] == [mode or "inprocess"]
