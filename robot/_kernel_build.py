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
from collections.abc import Sequence
from pathlib import Path
from typing import Any

CSRC = Path(__file__).resolve().with_name("csrc")
SOURCES = ("fk_kernel.cdef", "fk_kernel.c", "fk_terms.h", "fk_payload.cdef", "fk_payload.c")
CFLAGS = ["-O2", "-ffp-contract=off", "-fno-fast-math", "-fno-builtin-sin", "-fno-builtin-cos",
          "-fno-builtin-sincos", "-fno-builtin-pow", "-std=gnu11"]


def source_hash(csrc: Path = CSRC, sources: Sequence[str] = SOURCES) -> str:
    """SHA-256 of the C sources ``sources`` in ``csrc``, in that order (the kernel's by
    default)."""
    h = hashlib.sha256()
    for name in sources:
        h.update((csrc / name).read_bytes())
    return h.hexdigest()


def cffi_builder(module: str, csrc: Path, cdefs: Sequence[str], includes: Sequence[str],
                 hash_function: str, sources: Sequence[str], cflags: Sequence[str]) -> Any:
    """The cffi builder of extension ``module``: the declarations of files ``cdefs`` and the
    code of files ``includes`` (all in ``csrc``), compiled with ``cflags``, and a C function
    ``hash_function`` returning the :func:`source_hash` of ``sources`` at build time, so that
    the module using the extension can refuse one older than its sources. Shared with
    ``fleet/recording/_columns_build.py``, which loads this file by its path."""
    from cffi import FFI

    ffi = FFI()
    ffi.cdef("".join((csrc / name).read_text() for name in cdefs)
             + f"\nconst char *{hash_function}(void);\n")
    ffi.set_source(
        module,
        "".join(f'#include "{name}"\n' for name in includes)
        + f'const char *{hash_function}(void) {{ return "{source_hash(csrc, sources)}"; }}\n',
        include_dirs=[str(csrc)],
        extra_compile_args=list(cflags),
        libraries=["m"],
    )
    return ffi


def make_ffi() -> Any:
    """The cffi builder of ``robot._kernel_c`` (cffi is needed only here, at build time)."""
    return cffi_builder("robot._kernel_c", CSRC, ("fk_kernel.cdef", "fk_payload.cdef"),
                        ("fk_kernel.c", "fk_payload.c"), "fk_source_hash", SOURCES, CFLAGS)


ffibuilder = make_ffi  # what setup.py's cffi_modules names (a callable returning the builder)

if __name__ == "__main__":
    make_ffi().compile(tmpdir=str(CSRC.parents[1]), verbose=False)
