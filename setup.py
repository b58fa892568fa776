"""Builds the compiled robot kernel (``robot._kernel_c``, see ``robot/_kernel_build.py``) with
the package. Everything else is in ``pyproject.toml``.

The kernel is optional: where it cannot be compiled (no C compiler), the install goes on
without it and ``robot.kernel`` runs the generated Python, which gives the same bits."""

import sys

from setuptools import setup
from setuptools.command.build_ext import build_ext


class OptionalBuildExt(build_ext):
    """``build_ext`` that turns a failed compilation into a one-line notice."""

    noticed = False

    def run(self):
        try:
            super().run()
        except Exception as e:  # noqa: BLE001 - any compiler failure leaves the Python path
            self._notice(e)

    def build_extension(self, ext):
        try:
            super().build_extension(ext)
        except Exception as e:  # noqa: BLE001
            self._notice(e)

    @classmethod
    def _notice(cls, e):
        if cls.noticed:  # the failed copy of the missing extension after a failed compile
            return
        cls.noticed = True
        msg = str(e).splitlines()[0] if str(e) else type(e).__name__
        print(f"fleet: the compiled robot kernel was not built ({msg}); the generated Python "
              "kernel will be used", file=sys.stderr)


setup(
    cffi_modules=["robot/_kernel_build.py:ffibuilder"],
    cmdclass={"build_ext": OptionalBuildExt},
)
