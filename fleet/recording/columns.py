"""The column blocks of a recording's per-tick channels: lossless, several times smaller.

A robot's (or track's) ticks of one chunk are written as one message: the rows ``(n, width)``
of float64 (``t`` and the flattened fields, as a row message would hold them) turned into
columns, each column predicted from its previous values by a polynomial extrapolation of order
0 to 4 (chosen per column and block: the one that leaves the fewest significant bits), the
prediction's bits XOR-ed with the value's, and the residuals' bytes grouped by significance
(the eight byte planes of a column after one another) so that the chunk's zstd finds the long
runs of zero bytes that smooth signals leave. Decoding runs the same prediction from the values
already decoded, so the result is the written values bit for bit (NaN, inf and -0.0 included):
the prediction is computed by the same float64 operations in the same order on both sides, and
a prediction that is not finite is replaced by 0 on both sides.

A block's bytes: ``"FCB1"``, ``uint32 n`` (rows), ``uint32 width`` (columns), ``width`` bytes
of predictor orders, then for each column its 8 byte planes of ``n`` bytes (the residual's
least significant byte first), little-endian. Every block is decodable on its own (the
prediction starts from zeros), so a chunk lost to damage takes nothing else with it.

Measured on the demo (``scenarios/transport/box_corridor.yaml``, 30 s, four robots and the
payload at 1 kHz): the per-tick channels take 4-7x less space than the same rows under the same
zstd.
"""

from __future__ import annotations

import json
import os
import struct
from collections.abc import Sequence
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["ENCODING", "MAX_ORDER", "SCHEMA", "SCHEMA_ENCODING", "SCHEMA_NAME", "decode_blocks",
           "decode_blocks_py", "encode_block", "encode_block_after", "encode_block_py",
           "compiled"]

ENCODING = "fleet.columns/1"  # the channels' MCAP message encoding
# The channels' MCAP schema record: the specification's name and version (its text:
# docs/recording-format.md, "Column blocks"); a channel's fields are its metadata's fleet.fields.
SCHEMA_NAME = ENCODING
SCHEMA_ENCODING = "fleet.columns"
SCHEMA = json.dumps({
    "specification": "fleet.columns", "version": 1, "magic": "FCB1",
    "document": "docs/recording-format.md, Column blocks",
    "rows": "float64 t, then the fields of the channel metadata fleet.fields ([key, shape] "
            "in order, flattened row-major)",
}, indent=1).encode()
MAX_ORDER = 4
_MAGIC = b"FCB1"
_HEAD = struct.Struct("<4sII")
_TRY_EVERY = 8
_BYTE_STEPS = [np.uint64(1) << np.uint64(8 * b) for b in range(8)]
_U64 = np.dtype("<u8")
_F64 = np.dtype("<f8")
# The extrapolation x[k] ~ sum_j c_j x[k-j] of order p: the binomial coefficients of
# (1 - (1 - z))^p, i.e. the p-th difference of the sequence is taken as zero.
_COEFFS = np.array(
    [[0, 0, 0, 0], [1, 0, 0, 0], [2, -1, 0, 0], [3, -3, 1, 0], [4, -6, 4, -1]], dtype=np.float64
)


@cache
def _load() -> Any:
    """The compiled codec (``fleet.recording._columns_c``, built with the package) if it is
    built from the sources beside it, else None."""
    try:
        from fleet.recording import _columns_c  # type: ignore[attr-defined]  # built at install
    except ImportError:
        return None
    csrc = Path(__file__).with_name("csrc")
    if (csrc / "columns.c").exists():  # a working tree: the build must match the sources
        from fleet.recording._columns_build import source_hash

        if _columns_c.ffi.string(_columns_c.lib.fc_source_hash()).decode() != source_hash(csrc):
            return None
    return _columns_c


def _compiled() -> Any:
    # the robot kernel's switch: FLEET_KERNEL=python runs every compiled path's reference
    if os.environ.get("FLEET_KERNEL", "").strip().lower() == "python":
        return None
    return _load()


def compiled() -> bool:
    """Whether blocks are encoded and decoded by the compiled codec."""
    return _compiled() is not None


def _predict(h1: np.ndarray, h2: np.ndarray, h3: np.ndarray, h4: np.ndarray,
             c: np.ndarray) -> np.ndarray:
    """The prediction from the four previous values; the same float64 operations in the same
    order for the encoder (an order's scalar coefficients, all rows at once) and the decoder
    (each column's coefficients, a row at a time), so both give the same bits. All four terms
    are always taken (a zero coefficient still turns an inf into NaN and a -0.0 into +0.0, on
    both sides alike)."""
    p = ((c[0] * h1 + c[1] * h2) + c[2] * h3) + c[3] * h4
    np.copyto(p, 0.0, where=~np.isfinite(p))
    return p


def encode_block(rows: np.ndarray) -> bytes:
    """The block of ``rows`` (``(n, width)`` float64, one row per tick): compiled when built
    (and ``FLEET_KERNEL`` is not ``python``), else :func:`encode_block_py`; the same bytes."""
    return bytes(encode_block_after(rows, 0))


def encode_block_after(rows: np.ndarray, reserve: int) -> bytearray:
    """:func:`encode_block` of ``rows`` after ``reserve`` bytes left for the caller (a
    record's header, zeros until it writes them): the record in one buffer, with no copy of
    the block."""
    a = np.ascontiguousarray(rows, dtype=_F64)
    n, width = a.shape
    lib = _compiled()
    if lib is None:
        return bytearray(reserve) + encode_block_py(a)
    out = bytearray(reserve + _HEAD.size + width + 8 * n * width)
    at = reserve + _HEAD.size
    _HEAD.pack_into(out, reserve, _MAGIC, n, width)
    ffi, c = lib.ffi, lib.lib
    buf = ffi.from_buffer("uint8_t[]", out)
    c.fc_encode(ffi.from_buffer("double[]", a), n, width, buf + at, buf + at + width)
    return out


def encode_block_py(rows: np.ndarray) -> bytes:
    """:func:`encode_block` in numpy: the reference."""
    a = np.asarray(rows, dtype=_F64)
    n, width = a.shape
    hist = np.zeros((n + MAX_ORDER, width), dtype=_F64)  # zeros before the first value
    hist[MAX_ORDER:] = a
    bits = hist[MAX_ORDER:].view(_U64)
    with np.errstate(invalid="ignore", over="ignore"):
        # Each order tried on every 8th row (a column keeps its character within a block):
        # the residuals' significant bytes, summed, are what zstd cannot squeeze.
        rows_tried = np.arange(0, n, _TRY_EVERY)
        h1, h2, h3, h4 = (hist[MAX_ORDER - j + rows_tried] for j in range(1, MAX_ORDER + 1))
        cost = np.empty((MAX_ORDER + 1, width), dtype=np.int64)
        for order in range(MAX_ORDER + 1):
            resid = bits[rows_tried] ^ _predict(h1, h2, h3, h4, _COEFFS[order]).view(_U64)
            cost[order] = sum((resid >= _BYTE_STEPS[b]).sum(axis=0) for b in range(8))
        orders = np.argmin(cost, axis=0).astype(np.uint8)
        h1, h2, h3, h4 = (hist[MAX_ORDER - j : MAX_ORDER - j + n] for j in range(1, MAX_ORDER + 1))
        best = bits ^ _predict(h1, h2, h3, h4, _COEFFS[orders].T).view(_U64)
    planes = best.T.copy().view(np.uint8).reshape(width, n, 8).transpose(0, 2, 1)
    return _HEAD.pack(_MAGIC, n, width) + orders.tobytes() + planes.tobytes()


def _parse(block: bytes | memoryview) -> tuple[int, int, np.ndarray, np.ndarray]:
    """``n, width``, the orders and the residuals ``(width, 8, n)`` bytes of a block."""
    if len(block) < _HEAD.size:
        raise ValueError("column block cut short")
    magic, n, width = _HEAD.unpack_from(block, 0)
    if magic != _MAGIC:
        raise ValueError(f"not a column block (magic {bytes(magic)!r})")
    if len(block) != _HEAD.size + width + 8 * n * width:
        raise ValueError(f"column block of {len(block)} bytes, not {n} x {width} values")
    orders = np.frombuffer(block, dtype=np.uint8, count=width, offset=_HEAD.size)
    if np.any(orders > MAX_ORDER):
        raise ValueError("column block with an unknown predictor order")
    planes = np.frombuffer(block, dtype=np.uint8, offset=_HEAD.size + width)
    return n, width, orders, planes.reshape(width, 8, n)


def decode_blocks(blocks: Sequence[bytes | memoryview], width: int) -> np.ndarray:
    """The rows ``(sum n, width)`` of ``blocks`` (each ``width`` columns wide), in their order:
    compiled when built, else :func:`decode_blocks_py`; the same values."""
    lib = _compiled()
    if lib is None:
        return decode_blocks_py(blocks, width)
    parsed = [_parse(b) for b in blocks]
    total = sum(p[0] for p in parsed)
    out = np.empty((total, width), dtype=_F64)
    ffi, c = lib.ffi, lib.lib
    at = 0
    for (n, w, _, _), block in zip(parsed, blocks, strict=True):
        if w != width:
            raise ValueError(f"column block of width {w}, the channel's is {width}")
        src = ffi.from_buffer("uint8_t[]", block)
        c.fc_decode(src + _HEAD.size, src + _HEAD.size + w, n, w,
                    ffi.from_buffer("double[]", out[at : at + n]))
        at += n
    return out


def decode_blocks_py(blocks: Sequence[bytes | memoryview], width: int) -> np.ndarray:
    """The rows ``(sum n, width)`` of ``blocks`` (each ``width`` columns wide), in their order.

    All blocks are decoded side by side (their columns one wide row of predictions per tick),
    so the cost is a few numpy calls per row of the longest block, not per block.
    """
    parsed = [_parse(b) for b in blocks]
    for _, w, _, _ in parsed:
        if w != width:
            raise ValueError(f"column block of width {w}, the channel's is {width}")
    if not parsed:
        return np.empty((0, width), dtype=_F64)
    n_max = max(p[0] for p in parsed)
    total = width * len(parsed)
    # residuals as bytes (row, column, byte): a row of every block's columns at a time
    resid = np.zeros((n_max, total, 8), dtype=np.uint8)
    coeffs = np.empty((4, total), dtype=np.float64)
    for i, (n, _, orders, planes) in enumerate(parsed):
        resid[:n, i * width : (i + 1) * width] = planes.transpose(2, 0, 1)
        coeffs[:, i * width : (i + 1) * width] = _COEFFS[orders].T
    rt = resid.view(_U64)[:, :, 0]
    out = np.zeros((n_max + MAX_ORDER, total), dtype=_F64)
    bits = out.view(_U64)
    with np.errstate(invalid="ignore", over="ignore"):
        for k in range(MAX_ORDER, n_max + MAX_ORDER):
            p = _predict(out[k - 1], out[k - 2], out[k - 3], out[k - 4], coeffs)
            np.bitwise_xor(p.view(_U64), rt[k - MAX_ORDER], out=bits[k])
    vals = out[MAX_ORDER:].reshape(n_max, len(parsed), width)
    return np.concatenate([vals[:n, i] for i, (n, _, _, _) in enumerate(parsed)])
