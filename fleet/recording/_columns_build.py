"""cffi build of the compiled column-block codec, ``fleet.recording._columns_c``, from
``fleet/recording/csrc/`` (see :mod:`fleet.recording.columns`, whose numpy code is the
reference: both give the same bytes).

Run by the package build (``setup.py``'s ``cffi_modules``), or by hand in a working tree:
``python fleet/recording/_columns_build.py``. ``-ffp-contract=off``: a fused multiply-add
would round the prediction differently from numpy's separate products and sums.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

CSRC = Path(__file__).resolve().with_name("csrc")
SOURCES = ("columns.cdef", "columns.c")
CFLAGS = ["-O2", "-ffp-contract=off", "-fno-fast-math", "-std=gnu11"]


def source_hash(csrc: Path = CSRC) -> str:
    """SHA-256 of the codec's C sources, in a fixed order."""
    h = hashlib.sha256()
    for name in SOURCES:
        h.update((csrc / name).read_bytes())
    return h.hexdigest()


def make_ffi():
    """The cffi builder of ``fleet.recording._columns_c``."""
    from cffi import FFI

    ffi = FFI()
    ffi.cdef((CSRC / "columns.cdef").read_text() + "\nconst char *fc_source_hash(void);\n")
    ffi.set_source(
        "fleet.recording._columns_c",
        '#include "columns.c"\n'
        f'const char *fc_source_hash(void) {{ return "{source_hash()}"; }}\n',
        include_dirs=[str(CSRC)],
        extra_compile_args=CFLAGS,
        libraries=["m"],
    )
    return ffi


ffibuilder = make_ffi

if __name__ == "__main__":
    make_ffi().compile(tmpdir=str(CSRC.parents[2]), verbose=False)
