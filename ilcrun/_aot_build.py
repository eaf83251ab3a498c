"""Compiling the loop kernels ahead of time (numba.pycc), when the package is built.

``setup.py`` calls :func:`compile_kernels` while it builds the package. The result is
the extension module ``ilcrun._aot``: one function per declared variant of every
kernel made by :func:`ilcrun._jit.compiled` with ``aot=`` argument types, named by
:func:`ilcrun._jit.aot_name`. It is machine code for the CPU family (no instructions
of the building machine's particular CPU, so a wheel built here runs on any machine
of the family), needs neither numba nor a compiler at run time, and imports in about
a millisecond where importing numba and loading its cached kernels takes half a
second. Like the JIT's (``nogil``), each compiled call releases the GIL while it runs,
so a kernel in one thread (the run-file writer, a threaded Dask worker) lets the
others go on. Calls whose arguments do not fit a variant, and installs without the
module, use numba's JIT as before (:mod:`ilcrun._jit`).

Only numpy, numba and the kernel modules (which need numpy alone) are imported here:
a package build has no other dependency installed.
"""

from __future__ import annotations

import importlib
import warnings

#: the modules whose kernels are compiled ahead of time
KERNEL_MODULES = ("ilcrun.drivers.kernel", "ilcrun.drivers.stepper", "ilcrun.controllers.waveform_enhancement", "ilcrun.bases")


def _numba_type(code: str):
    from numba import types

    base = {"f8": types.float64, "i8": types.int64, "b1": types.boolean}[code[:2]]
    if code == code[:2]:
        return base
    return types.Array(base, 1 + code.count(","), "C")


def exports() -> list:
    """``[(exported name, numba signature, python function, error model)]`` of every variant."""
    import numba

    from ilcrun import _jit

    for m in KERNEL_MODULES:
        importlib.import_module(m)
    out = []
    for k in _jit.KERNELS:
        for i, codes in enumerate(k.aot_signatures):
            args = tuple(_numba_type(c) for c in codes)
            disp = numba.njit(k.py_func, error_model=k._options["error_model"])
            disp.compile(args)                  # for the return type pycc wants spelled out
            ret = disp.overloads[args].signature.return_type
            out.append((_jit.aot_name(k.py_func, i), ret(*args), k.py_func, k._options["error_model"]))
        if k.aot_signatures:
            # a function returning the fingerprint of the definition compiled here
            fp = eval(f"lambda: {_jit.kernel_fingerprint(k.py_func)}")
            out.append((f"{k.py_func.__name__}__fingerprint", numba.types.int64(), fp, "python"))
    return out


def compile_kernels(output_dir: str, output_file: str | None = None) -> str:
    """Compile every variant into the extension module ``output_dir/output_file``; returns its path."""
    import os

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")         # pycc's pending-deprecation notice
        from numba.pycc import CC, compiler

    cc = CC("_aot", source_module=__name__)     # __name__ is ilcrun._aot_build: the module is ilcrun._aot
    cc.output_dir = output_dir
    if output_file:
        cc.output_file = output_file
    models = {}
    for name, sig, fn, error_model in exports():
        cc.export(name, sig)(fn)
        models[fn] = error_model

    # pycc compiles every function with the "python" error model; give each kernel its own, as
    # the JIT does ("numpy" lets loops that divide vectorise: the RBF matrix takes half the time)
    real = compiler.compile_extra
    applied = []

    def compile_extra(typingctx, targetctx, func, args, return_type, flags, *a, **kw):
        flags = flags.copy()
        flags.error_model = models.get(func, flags.error_model)
        flags.release_gil = True    # as the JIT's nogil: a kernel lets other threads run meanwhile
        applied.append(func)
        return real(typingctx, targetctx, func, args, return_type, flags, *a, **kw)

    compiler.compile_extra = compile_extra
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            cc.compile()
    finally:
        compiler.compile_extra = real
    if not applied:   # another numba: the module is right, only its dividing loops are not vectorised
        import sys

        print("ilcrun: the kernels' error models could not be set for numba.pycc", file=sys.stderr)

    return os.path.join(cc.output_dir, cc.output_file)
