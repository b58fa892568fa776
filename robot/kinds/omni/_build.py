"""cffi build of the omnidirectional kind's generated C terms (``csrc/omni_terms.h`` behind the
entry points of ``csrc/omni_eval.c``), with the compiled robot kernel's flags (contraction
off, libm's ``sin``, ``cos``, ``pow``), so that it gives the generated Python's bits.

Nothing runs it at install yet: the tests build it in a temporary folder and compare it with
the Python (``tests/test_omni_model.py``); the kind's wiring into the simulator's kernel
(``docs/robot-kinds.md``) adds it to the package build beside ``robot/_kernel_build.py``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

CSRC = Path(__file__).resolve().with_name("csrc")
SOURCES = ("omni_eval.cdef", "omni_eval.c", "omni_terms.h")


def make_ffi(module: str = "robot.kinds.omni._omni_c") -> Any:
    """The cffi builder of extension ``module`` (cffi is needed only here, at build time)."""
    from robot._kernel_build import CFLAGS, cffi_builder

    return cffi_builder(module, CSRC, ("omni_eval.cdef",), ("omni_eval.c",),
                        "omni_source_hash", SOURCES, CFLAGS)
