"""Builds the compiled robot kernel (``robot._kernel_c``, see ``robot/_kernel_build.py``) and
the recordings' column-block codec (``fleet.recording._columns_c``, see
``fleet/recording/_columns_build.py``) with the package. Everything else is in
``pyproject.toml``.

Both are optional: where they cannot be compiled (no C compiler), the install goes on without
them and the Python runs instead (the generated Python kernel, the numpy codec), which gives
the same bits."""

import sys
from pathlib import Path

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
        if self.inplace:
            self._compile_sources()

    @classmethod
    def _compile_sources(cls):
        """An editable install (``pip install -e .``, the extensions built in place) imports
        the packages from this tree, where nothing has compiled them: bytecode for them here,
        as pip writes it for the files of a regular install. Without it a process whose
        environment sets ``PYTHONDONTWRITEBYTECODE`` compiles fleet's 1 MB of source at every
        start (about 0.2-0.3 s of a run's start-up on the development machine); Python
        checks the bytecode against its source's time stamp and size, so a file edited later
        is compiled anew, never taken stale."""
        import compileall

        root = Path(__file__).resolve().parent
        for package in ("fleet", "robot", "payload", "web"):
            try:
                compileall.compile_dir(str(root / package), quiet=2)
            except Exception as e:  # noqa: BLE001 - bytecode only saves time
                print(f"fleet: no bytecode written for {package}/ ({e})", file=sys.stderr)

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
