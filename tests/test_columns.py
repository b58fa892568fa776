"""The column blocks of the recordings' per-tick channels (fleet.recording.columns): lossless
for every float64, the compiled codec byte for byte the numpy reference, and small for the
smooth signals a simulation records."""

from __future__ import annotations

import numpy as np
import pytest
import zstandard

from fleet.recording import columns
from fleet.recording.columns import decode_blocks, decode_blocks_py, encode_block, encode_block_py

SPECIAL = [np.nan, -np.nan, np.inf, -np.inf, 0.0, -0.0, 5e-324, -5e-324, 1.7976931348623157e308,
           -1.7976931348623157e308, 2.2250738585072014e-308]


def random_rows(rng: np.random.Generator, n: int, width: int) -> np.ndarray:
    """Random walks over many magnitudes, with special values sprinkled in."""
    x = rng.standard_normal((n, width)).cumsum(axis=0)
    x *= 10.0 ** rng.integers(-300, 300, size=width)
    specials = rng.random((n, width)) < 0.15
    x[specials] = rng.choice(SPECIAL, size=int(specials.sum()))
    return x


def test_every_value_comes_back_bit_for_bit():
    rng = np.random.default_rng(3)
    for _ in range(60):
        n, width = int(rng.integers(1, 70)), int(rng.integers(1, 9))
        x = random_rows(rng, n, width)
        for encode, decode in ((encode_block, decode_blocks), (encode_block_py, decode_blocks_py)):
            block = encode(x)
            assert decode([block], width).tobytes() == x.tobytes()
            # several blocks of different lengths at once, each on its own
            y = random_rows(rng, 3, width)
            got = decode([block, encode(y), block], width)
            assert got.tobytes() == np.vstack([x, y, x]).tobytes()


@pytest.mark.skipif(not columns.compiled(), reason="the compiled codec is not built")
def test_compiled_codec_gives_the_reference_bytes():
    rng = np.random.default_rng(4)
    for _ in range(60):
        x = random_rows(rng, int(rng.integers(1, 300)), int(rng.integers(1, 12)))
        assert encode_block(x) == encode_block_py(x)
    t = np.arange(777)[:, None] * 1e-3
    smooth = np.hstack([t, np.sin(3 * t), t**3 - t, np.exp(-t)])
    assert encode_block(smooth) == encode_block_py(smooth)


def test_python_switch_runs_the_reference(monkeypatch):
    monkeypatch.setenv("FLEET_KERNEL", "python")
    assert not columns.compiled()
    x = np.linspace(0.0, 1.0, 50).reshape(25, 2)
    assert encode_block(x) == encode_block_py(x)


def test_a_cubic_is_predicted_to_its_rounding():
    """The order-4 extrapolation is exact for polynomials of degree 3: what is left is the
    rounding of the values, a few low bits, so residuals have at most 2 significant bytes
    (except where a value crosses a power of two and its exponent bits change: a handful of
    ticks) and zstd makes the block a fraction of the raw rows."""
    t = np.arange(1000) * 1e-3
    x = np.stack([1.5 + t * (0.25 + t * (-0.5 + 0.125 * t)), 2.0 - 3.0 * t], axis=1)
    block = encode_block(x)
    orders = np.frombuffer(block, np.uint8, count=2, offset=12)
    assert orders[0] >= 3 and orders[1] >= 2  # a cubic needs order 3 or 4, a line 2 or more
    planes = np.frombuffer(block, np.uint8, offset=14).reshape(2, 8, 1000)
    wide = planes[:, 2:, 4:].any(axis=1)  # past the first rows, whose history starts at zero
    assert wide.sum() <= 0.01 * wide.size
    zstd = zstandard.ZstdCompressor(level=1).compress
    assert len(zstd(block)) < len(zstd(x.tobytes())) / 4


def test_damaged_blocks_are_refused():
    block = encode_block(np.ones((10, 3)))
    with pytest.raises(ValueError, match="not a column block"):
        decode_blocks([b"XXXX" + block[4:]], 3)
    with pytest.raises(ValueError, match="width"):
        decode_blocks([block], 4)
    with pytest.raises(ValueError, match="bytes"):
        decode_blocks([block[:-1]], 3)
    bad = bytearray(block)
    bad[12] = 9  # a predictor order that does not exist
    with pytest.raises(ValueError, match="order"):
        decode_blocks([bytes(bad)], 3)
    assert decode_blocks([], 3).shape == (0, 3)
