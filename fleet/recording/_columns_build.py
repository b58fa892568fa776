"""cffi build of the compiled column-block codec, ``fleet.recording._columns_c``, from
``fleet/recording/csrc/`` (see :mod:`fleet.recording.columns`, whose numpy code is the
reference: both give the same bytes).

Run by the package build (``setup.py``'s ``cffi_modules``), or by hand in a working tree:
``python fleet/recording/_columns_build.py``. ``-ffp-contract=off``: a fused multiply-add
would round the prediction differently from numpy's separate products and sums.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path
from typing import Any

CSRC = Path(__file__).resolve().with_name("csrc")
SOURCES = ("columns.cdef", "columns.c")
CFLAGS = ["-O2", "-ffp-contract=off", "-fno-fast-math", "-std=gnu11"]


def _load_kernel_build() -> Any:
    """``robot/_kernel_build.py``, whose source hash and cffi set-up this build shares, loaded
    by its path: the package build runs this file by its path too (``setup.py``'s
    ``cffi_modules``), before the project can be imported."""
    path = Path(__file__).resolve().parents[2] / "robot" / "_kernel_build.py"
    spec = importlib.util.spec_from_file_location("_fleet_kernel_build", path)
    assert spec is not None and spec.loader is not None, path
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


_KERNEL_BUILD = _load_kernel_build()


def source_hash(csrc: Path = CSRC) -> str:
    """SHA-256 of the codec's C sources, in a fixed order."""
    return str(_KERNEL_BUILD.source_hash(csrc, SOURCES))


def make_ffi() -> Any:
    """The cffi builder of ``fleet.recording._columns_c``."""
    return _KERNEL_BUILD.cffi_builder("fleet.recording._columns_c", CSRC, ("columns.cdef",),
                                      ("columns.c",), "fc_source_hash", SOURCES, CFLAGS)


ffibuilder = make_ffi

if __name__ == "__main__":
    make_ffi().compile(tmpdir=str(CSRC.parents[2]), verbose=False)
