"""cffi build of the compiled robot kernel, ``robot._kernel_c``, from ``robot/csrc/`` (the
robots' plant and controller, ``fk_kernel``, and the payload side of a physics step,
``fk_payload``).

Run by the package build (``setup.py``'s ``cffi_modules``), or by hand for a quick rebuild in a
working tree: ``python robot/_kernel_build.py`` (writes the extension next to this file).

Bit-for-bit equality with the Python path needs IEEE double arithmetic exactly as written:
``-ffp-contract=off`` (a fused multiply-add rounds once where Python rounds twice: results
drift by up to 2e-11), no ``-ffast-math``, and ``sin``, ``cos``, ``pow`` called from the C
library, as Python's ``math`` does (``-fno-builtin-*``: no folding into ``sincos``, no
inline expansions of another precision). ``source_hash`` is built into the extension so
that :mod:`robot.kernel` can refuse a build that is older than its sources.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

CSRC = Path(__file__).resolve().with_name("csrc")
SOURCES = ("fk_kernel.cdef", "fk_kernel.c", "fk_terms.h", "fk_payload.cdef", "fk_payload.c")
CFLAGS = ["-O2", "-ffp-contract=off", "-fno-fast-math", "-fno-builtin-sin", "-fno-builtin-cos",
          "-fno-builtin-sincos", "-fno-builtin-pow", "-std=gnu11"]


def source_hash(csrc: Path = CSRC) -> str:
    """SHA-256 of the kernel's C sources, in a fixed order."""
    h = hashlib.sha256()
    for name in SOURCES:
        h.update((csrc / name).read_bytes())
    return h.hexdigest()


def make_ffi():
    """The cffi builder of ``robot._kernel_c`` (cffi is needed only here, at build time)."""
    from cffi import FFI

    ffi = FFI()
    ffi.cdef((CSRC / "fk_kernel.cdef").read_text() + (CSRC / "fk_payload.cdef").read_text()
             + "\nconst char *fk_source_hash(void);\n")
    ffi.set_source(
        "robot._kernel_c",
        '#include "fk_kernel.c"\n#include "fk_payload.c"\n'
        f'const char *fk_source_hash(void) {{ return "{source_hash()}"; }}\n',
        include_dirs=[str(CSRC)],
        extra_compile_args=CFLAGS,
        libraries=["m"],
    )
    return ffi


ffibuilder = make_ffi  # what setup.py's cffi_modules names (a callable returning the builder)

if __name__ == "__main__":
    make_ffi().compile(tmpdir=str(CSRC.parents[1]), verbose=False)
