"""Test helper: the kernel modules as the engine compiles them, on scalars.

:func:`compiled_kernels` returns the modules of :func:`mipctl.engine.compiled.variant`
``("exact")`` — every kernel function ``njit``-compiled with ``np`` rebound to a scalar shim
(``where`` a select), no fast-math, the C library's functions — so that a test holds the
compiled code the engine runs equal to the plain kernel.
"""

from __future__ import annotations

import types

import numpy as np

from mipctl.engine.compiled import variant


def compiled_kernels(modules=("dynamics", "sensors", "motors", "laws", "realism", "estimators",
                              "onboard")) -> dict[str, types.ModuleType]:
    """The engine's exact build of the kernel modules ``modules`` (compiled on first call)."""
    kernels = variant("exact").kernels
    return {m: kernels[m] for m in modules}


def as_float_tuple(out):
    """Flatten a kernel result (scalars, tuples, lists) into a list of floats."""
    flat: list[float] = []

    def rec(o):
        if isinstance(o, (list, tuple)):
            for x in o:
                rec(x)
        elif isinstance(o, np.ndarray):
            flat.extend(float(x) for x in o.ravel())
        else:
            flat.append(float(o))

    rec(out)
    return flat
