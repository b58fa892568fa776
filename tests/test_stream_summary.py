"""The summary of a recording read a time window at a time (fleet.recording.stream,
fleet.recording.summary.stream_summary) equals, bit for bit, the summary of the whole recording
loaded at once; the exact sums it rests on equal math.fsum; the parts hold every row once."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from fleet.recording import RECORDING_FILE, load
from fleet.recording.stream import RecordingStream, load_events
from fleet.recording.summary import SUMMARY_FILE, _finite, compute_summary, stream_summary
from fleet.scenario import load as load_scenario
from fleet.sim.runner import run
from fleet.sim.timing import BINS_PER_DECADE, StepTimes
from payload.running import ExactSum, Mean, RmsMax

ROOT = Path(__file__).resolve().parents[1]
TRANSPORT = ROOT / "scenarios" / "transport" / "triangle_arc.yaml"  # 3 robots and a payload
ROBOTS = ROOT / "scenarios" / "multi" / "three_lines.yaml"  # 3 robots, no payload
PASSIVE = ROOT / "scenarios" / "transport" / "passive_disc.yaml"  # a payload, no robot
SETTLE = 0.5
CHUNK_S = 0.05  # s of simulation time per chunk: many chunks in a short run
CHUNK_BYTES = 6000  # small enough that a tick's rows are split between chunks


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, Path]:
    """Each scenario run once for 1.2 s in process, into a recording of many small chunks."""
    import fleet.sim.scene_setup as scene_setup

    options = scene_setup.recorder_options
    out = {}
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(scene_setup, "recorder_options", lambda sc: {
            **options(sc), "chunk_interval": CHUNK_S, "chunk_size": CHUNK_BYTES})
        for key, path in (("transport", TRANSPORT), ("robots", ROBOTS), ("passive", PASSIVE)):
            sc = load_scenario(path, ["duration=1.2", f"metrics.settle_time={SETTLE}"])
            folder = tmp_path_factory.mktemp(key)
            assert run(sc, folder, progress=False).complete
            out[key] = folder
    return out


def plain(summary: dict) -> dict:
    """As written to summary.json (numpy values plain, non-finite as None)."""
    return json.loads(json.dumps(_finite(summary)))


def chunk_count(folder: Path) -> int:
    return len(list(RecordingStream(folder, 0.0)))


@pytest.mark.parametrize("key", ["transport", "robots", "passive"])
@pytest.mark.parametrize("window", [0.0, 0.13, 0.5, math.inf])
def test_the_streamed_summary_equals_the_loaded_recordings(runs, key, window):
    whole = compute_summary(load(runs[key]), SETTLE)
    streamed, stream = stream_summary(runs[key], SETTLE, window)
    assert plain(streamed) == plain(whole)
    assert stream.complete and stream.events == load(runs[key]).events
    if key == "transport":
        assert whole["internal_force_rms"] is not None and whole["payload"]
    if key == "passive":  # it stops within the run: the stop times come from a part's seam
        assert whole["payload"]["stop_time_translation"] == pytest.approx(0.608)
    assert chunk_count(runs[key]) > (10 if key == "passive" else 20)  # read in many parts


@pytest.mark.parametrize("key", ["transport", "robots"])
def test_the_parts_hold_every_row_once_with_all_streams_of_a_tick_together(runs, key):
    rec = load(runs[key])
    parts = list(RecordingStream(runs[key], 0.0))
    assert len(parts) > 1
    starts = []
    for part in parts:
        streams = [*part.robots.values(), *part.tracks.values()]
        ticks = [tr.t.tobytes() for tr in streams]
        assert all(tk == ticks[0] for tk in ticks)  # every robot's and the payload's ticks
        assert len(streams[0])
        starts.append(streams[0].t[0])
    assert starts == sorted(starts)
    for name, track in [*rec.robots.items(), *rec.tracks.items()]:
        pieces = [p.robots[name] if name in p.robots else p.tracks[name] for p in parts]
        assert np.concatenate([p.t for p in pieces]).tobytes() == track.t.tobytes()
        for f in track.keys():
            assert np.concatenate([p[f] for p in pieces]).tobytes() == track[f].tobytes()


def test_a_part_spans_its_window_and_at_most_a_chunk_more(runs):
    """What keeps memory flat: a part holds a bounded stretch of the run, whatever its length."""
    for window in (0.0, 0.2):
        for part in RecordingStream(runs["robots"], window):
            t = part.robots[part.robot_names[0]].t
            assert t[-1] - t[0] <= window + 2 * CHUNK_S


def test_the_summary_json_of_a_run_is_the_summary_of_its_loaded_recording(runs):
    for folder in runs.values():
        written = json.loads((folder / SUMMARY_FILE).read_text())
        whole = plain(compute_summary(load(folder), SETTLE))
        assert {k: written[k] for k in whole} == whole


def cut_copy(src: Path, dst: Path, keep: float) -> Path:
    shutil.copytree(src, dst)
    raw = (dst / RECORDING_FILE).read_bytes()
    (dst / RECORDING_FILE).write_bytes(raw[: int(len(raw) * keep)])
    return dst


@pytest.mark.parametrize("key", ["transport", "robots"])
def test_a_recording_cut_mid_run(runs, key, tmp_path):
    folder = cut_copy(runs[key], tmp_path / "cut", 0.55)
    rec = load(folder)
    assert not rec.complete and 0 < rec.ticks < load(runs[key]).ticks
    for window in (0.0, 0.3):
        streamed, stream = stream_summary(folder, SETTLE, window)
        assert plain(streamed) == plain(compute_summary(rec, SETTLE))
        assert not stream.complete


@pytest.mark.parametrize("key", ["transport", "robots"])
def test_a_recording_with_a_damaged_chunk(runs, key, tmp_path):
    folder = tmp_path / "damaged"
    shutil.copytree(runs[key], folder)
    path = folder / RECORDING_FILE
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    chunks = summary.chunk_indexes
    middle = chunks[len(chunks) // 2]
    at = middle.chunk_start_offset + middle.chunk_length // 2
    raw = bytearray(path.read_bytes())
    raw[at : at + 64] = bytes(64)  # zeroed: that chunk's data fails its CRC
    path.write_bytes(bytes(raw))
    rec = load(folder)
    assert rec.lost and not rec.complete
    assert 0 < rec.ticks < load(runs[key]).ticks
    for window in (0.0, 0.3, math.inf):
        streamed, stream = stream_summary(folder, SETTLE, window)
        assert plain(streamed) == plain(compute_summary(rec, SETTLE))
        assert stream.lost == rec.lost and stream.problems == rec.problems
        assert not stream.complete


def test_load_events_reads_the_events_as_load_does(runs):
    events = load_events(runs["transport"])
    assert events == load(runs["transport"]).events
    assert [e["kind"] for e in events][:1] == ["started"] and events[-1]["kind"] == "finished"


# ------------------------------------------------------------------ exact running statistics
def values(rng: np.random.Generator, n: int) -> np.ndarray:
    """Floats over the whole range: ordinary, huge, tiny and subnormal, both signs."""
    x = rng.standard_normal(n) * 10.0 ** rng.integers(-300, 300, n)
    return np.concatenate([x, [5e-324, -1.5e-323, 1e308, -1e308, 0.0, -0.0, 1.0, -1.0]])


def test_an_exact_sum_in_any_batches_and_order_is_fsum_of_all():
    rng = np.random.default_rng(7)
    for _ in range(50):
        x = values(rng, int(rng.integers(1, 400)))
        expected = math.fsum(x.tolist())
        s = ExactSum()
        perm = rng.permutation(len(x))
        for part in np.array_split(x[perm], int(rng.integers(1, 12))):
            s.add(part)
        assert s.value() == expected


def test_an_exact_sum_of_non_finite_values_follows_float_arithmetic():
    for xs, expected in (([1.0, math.inf], math.inf), ([-math.inf, 2.0], -math.inf),
                         ([math.inf, -math.inf], math.nan), ([1.0, math.nan], math.nan)):
        s = ExactSum()
        for x in xs:
            s.add(np.array([x]))
        assert s.value() == expected or (math.isnan(expected) and math.isnan(s.value()))
    big = ExactSum()
    big.add(np.full(4, 1.7e308))  # exact sum beyond the largest float
    assert big.value() == math.inf


def test_rms_max_and_mean_in_batches_equal_their_definition_on_all_values():
    rng = np.random.default_rng(3)
    x = rng.standard_normal(1000) * 3.0
    r, m = RmsMax(), Mean()
    for part in np.array_split(x, 7):
        r.add(part)
        m.add(np.concatenate([part, [math.nan]]))  # a mean is over the finite values
    assert r.rms() == math.sqrt(math.fsum((x * x).tolist()) / len(x))
    assert r.max() == float(x.max())
    assert m.value() == math.fsum(x.tolist()) / len(x)
    assert RmsMax().rms() is None and Mean().value() is None


def test_step_times_quantiles_are_within_half_a_bin_of_numpys():
    rng = np.random.default_rng(5)
    bound = 10 ** (0.5 / BINS_PER_DECADE) - 1
    for d in (rng.lognormal(-10, 0.7, 20000), 2e-5 + rng.exponential(1e-4, 3000)):
        st = StepTimes()
        for x in d.tolist():
            st.add(x)
        for q in (0.5, 0.99):
            exact = float(np.quantile(d, q, method="lower"))
            got = st.quantile(q)
            assert got is not None and abs(got / exact - 1) <= bound
        assert st.max == float(d.max()) and st.n == len(d)
    assert StepTimes().quantile(0.5) is None
