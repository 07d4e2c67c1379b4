"""The kernels on NumPy arrays with the C library's elementary functions.

NumPy computes ``tanh``, ``exp``, ``log``, ``arctan`` (and ``arctan2`` on scalars) with its own
implementations, which differ from the C library's in the last bit for a few per cent of
arguments; the exported C (:mod:`mipctl.export`) and the compiled build without fast-math
(:mod:`mipctl.engine.compiled`, ``"exact"``) call the C library.  The robot as built is
sensitive to the last bit: its readings are quantised, so two runs that differ by 1e-16 see
the same readings, get the same duty cycles, and drift apart at the rate of the pendulum's
open-loop instability (about 9/s) until a reading differs by one count.  :data:`LIBM_NP` is
NumPy with those functions taken from the C library (through :mod:`math`, element by
element), and :func:`kernels` the kernel modules executed again with ``np`` bound to it, so
that the NumPy path of the robot chain, the exported C in double precision and the compiled
exact build compute the same numbers bit for bit (``tests/test_robot_loop.py``).
"""

from __future__ import annotations

import importlib
import math
import sys
import threading
import types
from pathlib import Path

import numpy as np

from .. import _kernels

__all__ = ["LIBM_NP", "kernels"]


def _unary(fn):
    u = np.frompyfunc(fn, 1, 1)

    def f(x):
        if np.ndim(x) == 0:
            return np.float64(fn(float(x)))
        return np.asarray(u(x), dtype=float)

    f.__name__ = fn.__name__
    return f


def _binary(fn):
    u = np.frompyfunc(fn, 2, 1)

    def f(x, y):
        if np.ndim(x) == 0 and np.ndim(y) == 0:
            return np.float64(fn(float(x), float(y)))
        return np.asarray(u(x, y), dtype=float)

    f.__name__ = fn.__name__
    return f


def _c_like(fn):
    """``fn`` returning what the C function returns where Python's raises (log(0) = −inf,
    log(−1) = NaN, sin(inf) = NaN, exp overflow = inf)."""
    def g(x):
        try:
            return fn(x)
        except OverflowError:
            return math.inf
        except ValueError:
            return -math.inf if (fn is math.log and x == 0.0) else math.nan

    g.__name__ = fn.__name__
    return g


class _LibmNumpy(types.ModuleType):
    """NumPy, with the elementary functions of the C library."""

    def __getattr__(self, name):
        return getattr(np, name)


LIBM_NP = _LibmNumpy("mipctl._libm_numpy")
for _name, _fn in (("sin", math.sin), ("cos", math.cos), ("tan", math.tan), ("arctan", math.atan),
                   ("tanh", math.tanh), ("exp", math.exp), ("log", math.log)):
    setattr(LIBM_NP, _name, _unary(_c_like(_fn)))
LIBM_NP.arctan2 = _binary(math.atan2)

_lock = threading.Lock()
_mods: dict[str, types.ModuleType] = {}


def kernels() -> types.SimpleNamespace:
    """The kernel modules (``.robot``, ``.onboard``, ``.estimators``, ...) with ``np`` =
    :data:`LIBM_NP` (executed once per process)."""
    with _lock:
        if not _mods:
            name = "mipctl._kernels_libm"
            pkg = types.ModuleType(name)
            pkg.__path__ = [str(Path(_kernels.__file__).parent)]
            sys.modules[name] = pkg
            for m in ("dynamics", "motors", "laws", "realism", "sensors", "imperfect", "estimators", "safety",
                      "onboard", "robot", "fix"):
                mod = importlib.import_module(f"{name}.{m}")
                mod.np = LIBM_NP
                _mods[m] = mod
        return types.SimpleNamespace(**_mods)
