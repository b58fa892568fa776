"""Builds the compiled robot kernel (``robot._kernel_c``, see ``robot/_kernel_build.py``) and
the recordings' column-block codec (``fleet.recording._columns_c``, see
``fleet/recording/_columns_build.py``) with the package. Everything else is in
``pyproject.toml``.

Both are optional: where they cannot be compiled (no C compiler), the install goes on without
them and the Python runs instead (the generated Python kernel, the numpy codec), which gives
the same bits."""

import sys

from setuptools import setup
from setuptools.command.build_ext import build_ext


class OptionalBuildExt(build_ext):
    """``build_ext`` that turns a failed compilation into a one-line notice."""

    noticed: set = set()

    def run(self):
        try:
            super().run()
        except Exception as e:  # noqa: BLE001 - any compiler failure leaves the Python path
            self._notice(e, "extensions")

    def build_extension(self, ext):
        try:
            super().build_extension(ext)
        except Exception as e:  # noqa: BLE001
            self._notice(e, ext.name)

    @classmethod
    def _notice(cls, e, name):
        if name in cls.noticed:  # the failed copy of the missing extension after a failed compile
            return
        cls.noticed.add(name)
        msg = str(e).splitlines()[0] if str(e) else type(e).__name__
        print(f"fleet: {name} was not compiled ({msg}); its Python equivalent will be used "
              "(the same bits)", file=sys.stderr)


setup(
    cffi_modules=["robot/_kernel_build.py:ffibuilder",
                  "fleet/recording/_columns_build.py:ffibuilder"],
    cmdclass={"build_ext": OptionalBuildExt},
)
