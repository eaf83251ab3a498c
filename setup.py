"""Build step beyond pyproject.toml: the loop kernels compiled ahead of time.

``ilcrun._aot`` is made by numba.pycc from the kernels' Python definitions
(``ilcrun/_aot_build.py``), so that runs import neither numba nor its cache. It is
optional: without a C compiler, with a numba that has no pycc, or with
``ILCRUN_AOT=never`` in the environment of the build, the package installs without
it and the kernels are compiled by numba's JIT on first use (same numbers).
"""

import os
import sys

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

HERE = os.path.dirname(os.path.abspath(__file__))


class BuildKernels(build_ext):
    """Builds ``ilcrun._aot`` with numba.pycc instead of a C compiler run on sources."""

    def build_extension(self, ext):
        if ext.name != "ilcrun._aot":
            return super().build_extension(ext)
        path = self.get_ext_fullpath(ext.name)
        sys.path.insert(0, HERE)
        try:
            from ilcrun._aot_build import compile_kernels

            os.makedirs(os.path.dirname(path), exist_ok=True)
            compile_kernels(os.path.dirname(path), os.path.basename(path))
        except Exception as exc:  # optional: the JIT takes over
            print(f"ilcrun: kernels not compiled ahead of time ({type(exc).__name__}: {exc}); "
                  f"numba compiles them on first use instead", file=sys.stderr)
        finally:
            sys.path.remove(HERE)
            for name in [m for m in sys.modules if m == "ilcrun" or m.startswith("ilcrun.")]:
                del sys.modules[name]

    def copy_extensions_to_source(self):
        # editable installs: copy only what was built
        self.extensions = [e for e in self.extensions
                           if os.path.exists(os.path.join(self.build_lib, self.get_ext_filename(e.name)))]
        super().copy_extensions_to_source()


ext_modules = [] if os.environ.get("ILCRUN_AOT") == "never" else [Extension("ilcrun._aot", sources=[])]
setup(ext_modules=ext_modules, cmdclass={"build_ext": BuildKernels})
