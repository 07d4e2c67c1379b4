"""Test helper: the kernel modules compiled with plain ``numba.njit`` on scalars.

The kernel package is loaded again as a private package (so that the sibling imports
``from .dynamics import ...`` resolve inside it), ``np`` is rebound in every module to a shim
where ``where`` is a scalar select and ``minimum``/``maximum`` scalar min/max (what the
compiled builds of :mod:`mipctl.engine.compiled` do), and every function is replaced by its
``njit`` dispatcher, in every module that refers to it.
"""

from __future__ import annotations

import importlib
import itertools
import sys
import types
from pathlib import Path

import numpy as np
from numba import njit

import mipctl._kernels as _pkg

KERNEL_DIR = Path(_pkg.__file__).parent
_count = itertools.count()


@njit(inline="always")
def _where(c, a, b):
    return a if c else b


@njit(inline="always")
def _minimum(a, b):
    return min(a, b)


@njit(inline="always")
def _maximum(a, b):
    return max(a, b)


class _ScalarNumpy(types.ModuleType):
    """numpy for scalar code: selects and min/max replaced, everything else numpy."""

    def __getattr__(self, name):
        return getattr(np, name)


_shim = _ScalarNumpy("mipctl_tests_scalar_numpy")
_shim.where = _where
_shim.minimum = _minimum
_shim.maximum = _maximum


def compiled_kernels(modules=("dynamics", "sensors", "motors", "laws", "realism", "estimators", "onboard")) -> dict[str, types.ModuleType]:
    """Fresh copies of the kernel modules with every function ``njit``-compiled (lazily)."""
    name = f"_mipctl_kernels_numba_{next(_count)}"
    pkg = types.ModuleType(name)
    pkg.__path__ = [str(KERNEL_DIR)]
    sys.modules[name] = pkg
    mods = {m: importlib.import_module(f"{name}.{m}") for m in modules}
    jitted: dict[int, object] = {}
    for mod in mods.values():
        mod.np = _shim
        for fname, fn in list(vars(mod).items()):
            if isinstance(fn, types.FunctionType) and fn.__module__ == mod.__name__:
                jitted[id(fn)] = njit(fn)
    for mod in mods.values():  # rebind in every module (imports bound the plain functions)
        for fname, fn in list(vars(mod).items()):
            if isinstance(fn, types.FunctionType) and id(fn) in jitted:
                setattr(mod, fname, jitted[id(fn)])
    return mods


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
