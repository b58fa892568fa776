"""web: tick labels that read at any magnitude, the camera that frames the robots, the
force-arrow scale, and the offline renderer's frame times (no browser)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from web.framing import ARROW_LENGTH, Camera, arrow_scale, fit, parse_camera, top
from web.render import frame_times
from web.ticks import axis_ticks, format_ticks, keep_range, nice_ticks


@pytest.mark.parametrize("unit", ["m", "N"])
@pytest.mark.parametrize("exp", range(-6, 4))
def test_tick_labels_are_distinct_and_carry_the_unit_at_every_magnitude(exp, unit):
    for lo, hi in ((1.0, 3.0), (4.0, 4.2), (0.0, 7.0)):
        v = np.array([lo, hi]) * 10.0**exp
        t = axis_ticks(v, unit)
        assert t is not None and t.lo <= v.min() and v.max() <= t.hi
        assert 3 <= len(t.labels) <= 8 and len(set(t.labels)) == len(t.labels), t.labels
        assert all(s.endswith(unit) for s in t.labels)
        # the label reads back as the tick's value, to the precision of the step
        prefix = {"µ": 1e-6, "m": 1e-3, "": 1.0, "k": 1e3}
        step = t.splits[1] - t.splits[0]
        for s, x in zip(t.labels, t.splits):
            num, p = s[: -len(unit)].split(" ")
            assert float(num) * prefix[p] == pytest.approx(x, abs=step * 1e-6)


def test_ticks_are_round_steps_that_hold_the_data():
    a, b, ticks = nice_ticks(0.0037, 0.0049)
    steps = np.diff(ticks)
    assert np.allclose(steps, steps[0])
    mant = steps[0] / 10 ** math.floor(math.log10(steps[0]))
    assert min(abs(mant - m) for m in (1, 2, 2.5, 5)) < 1e-9
    assert a <= 0.0037 and b >= 0.0049
    assert format_ticks([0.0, 0.5e-6, 1e-6], "m") == ["0.0 µm", "0.5 µm", "1.0 µm"]
    assert format_ticks([0.0, 0.25, 0.5], "-") == ["0.00", "0.25", "0.50"]
    assert len(set(format_ticks([1e-6, 2e-6, 3e-6], "-"))) == 3
    assert axis_ticks([np.array([np.nan])], "m") is None


def test_the_axis_holds_still_while_the_data_stays_in_it():
    t = axis_ticks([np.array([1.0, 9.0])], "N")
    assert keep_range(t, [np.array([2.0, 8.5])], "N") is t
    grown = keep_range(t, [np.array([2.0, 30.0])], "N")
    assert grown.hi >= 30.0
    shrunk = keep_range(t, [np.array([1e-3, 2e-3])], "N")
    assert shrunk.hi < 0.01


def test_the_fitted_camera_shows_every_point_with_its_margin():
    rng = np.random.default_rng(3)
    for _ in range(5):
        pts = rng.uniform(-3, 3, (6, 2)) + rng.uniform(-20, 20, 2)
        for cam, aspect in ((fit(pts, 1.5, margin=0.1), 1.5), (top(pts, 0.8, margin=0.1), 0.8)):
            w, h = int(1000 * aspect), 1000
            for z in (0.0, 0.3):
                px = cam.project(np.column_stack([pts, np.full(len(pts), z)]), w, h)
                assert (px[:, 0] > 0.05 * w).all() and (px[:, 0] < 0.95 * w).all()
                assert (px[:, 1] > 0.05 * h).all() and (px[:, 1] < 0.95 * h).all()
        # and not from far away: some point is near the frame's edge
        cam = fit(pts, 1.5, margin=0.1)
        px = cam.project(np.column_stack([pts, np.zeros(len(pts))]), 1500, 1000)
        edge = np.maximum(np.abs(px[:, 0] - 750) / 750, np.abs(px[:, 1] - 500) / 500)
        assert edge.max() > 0.55


def test_a_camera_kept_clear_of_the_corner_plot_shows_no_robot_under_it():
    """The render's start camera: every point (and the robots' bodies around them, at their
    heights) in the image and none in the bottom-right corner the plot covers; the camera
    without that corner would have put some there (so the test can fail)."""
    rng = np.random.default_rng(7)
    w, h = 960, 720
    corner = (0.36 + 8 / w, 0.24 + 8 / h)
    plain_under = 0
    for _ in range(8):
        # a team around its payload: the corners of a rectangle, and a robot or two between
        a, b = rng.uniform(0.4, 2.5, 2)
        pts = np.array([[-a, -b], [a, -b], [-a, b], [a, b], *rng.uniform(-1, 1, (2, 2))
                        * [a, b]]) + rng.uniform(-9, 9, 2)
        body = np.concatenate([pts + [dx, dy] for dx in (-0.15, 0.15) for dy in (-0.15, 0.15)])
        cam = fit(pts, w / h, keep_out=corner)
        plain = fit(pts, w / h)
        under = []
        for c in (cam, plain):
            px = np.concatenate([c.project(np.column_stack([body, np.full(len(body), z)]), w, h)
                                 for z in (0.0, 0.3)])
            assert ((px >= 0) & (px <= [w, h])).all()
            under.append(((px[:, 0] > w * (1 - corner[0]))
                          & (px[:, 1] > h * (1 - corner[1]))).any())
        assert not under[0]
        plain_under += under[1]
        # still the robots, not a view from afar: the box spans most of the image one way
        px = cam.project(np.column_stack([body, np.zeros(len(body))]), w, h)
        span = np.ptp(px, axis=0) / [w, h]
        assert span.max() > 0.45, span
    assert plain_under >= 6, "the plain framing would have left the corner free anyway"


def test_camera_projection_of_its_own_look_at_point_is_the_image_centre():
    cam = Camera((1.0, -3.0, 4.0), (1.0, 0.5, 0.0))
    np.testing.assert_allclose(cam.project(np.array([[1.0, 0.5, 0.0]]), 800, 600),
                               [[400, 300]])
    # a point above the look-at point is higher in the image (smaller row)
    assert cam.project(np.array([[1.0, 0.5, 0.5]]), 800, 600)[0, 1] < 300
    assert parse_camera("top") == "top"
    assert parse_camera("0,0,5,0,0,0").up == (0.0, 1.0, 0.0)
    with pytest.raises(ValueError, match="neither a preset"):
        parse_camera("1,2")


def test_a_typical_force_is_drawn_arrow_length_long():
    f = np.concatenate([np.full(95, 12.0), np.full(5, 300.0)])  # a few spikes: ignored
    assert arrow_scale(f) * 12.0 == pytest.approx(ARROW_LENGTH)
    assert arrow_scale(np.zeros(10), default=0.02) == 0.02


def test_frame_times_give_the_stated_number_of_frames():
    t = frame_times(1.0, 3.0, 12.5)
    assert len(t) == 25 and t[0] == 1.0 and np.allclose(np.diff(t), 1 / 12.5)
    assert len(frame_times(2.0, 2.0, 30)) == 1


def test_a_sweep_folder_opens_as_its_runs_chosen_by_row_or_name(tmp_path):
    from web.compare import runs_of

    sweep = tmp_path / "sweep"
    for name in ("kf=0", "kf=5", "kf=10"):
        (sweep / "runs" / name).mkdir(parents=True)
        (sweep / "runs" / name / "recording.mcap").write_bytes(b"")
    (sweep / "results.csv").write_text(
        "run_dir,strategy,internal_rms\nruns/kf=0,equal_share,0.1\n"
        "runs/kf=5,equal_share,0.2\nruns/kf=10,motion,3.0\n")
    got = runs_of([sweep])
    assert [r.label for r in got] == ["kf=0", "kf=5", "kf=10"]
    assert got[2].row["strategy"] == "motion"
    assert [r.label for r in runs_of([sweep], ["0", "kf=10"])] == ["kf=0", "kf=10"]
    with pytest.raises(ValueError, match="no run matches"):
        runs_of([sweep], ["7"])
    # without a table: its run folders, by name; a single run folder is itself
    (sweep / "results.csv").unlink()
    for d in (sweep / "runs").iterdir():
        d.rename(sweep / d.name)
    assert [r.label for r in runs_of([sweep])] == ["kf=0", "kf=10", "kf=5"]
    assert [r.path for r in runs_of([sweep / "kf=5"])] == [sweep / "kf=5"]
    with pytest.raises(FileNotFoundError):
        runs_of([tmp_path / "nope"])
