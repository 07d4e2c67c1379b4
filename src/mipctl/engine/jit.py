"""mipctl's numba dispatchers: its own functions compiled with its own LLVM options, and no
other function of the process.

mipctl compiles a control law and the model into the loop over trajectories with LLVM's
inlining threshold raised (:data:`LLVM_INLINE_THRESHOLD`), and the nominal block loop with the
loop vectoriser at 8 lanes (:data:`NOMINAL_VECTORISER`).  numba has no per-function setting for
either (llvmlite 0.50's ``PipelineTuningOptions.inlining_threshold`` keeps only the low byte of
the value: 20000 reads back as 32), and both exist only as process-wide LLVM options
(``llvm.set_option``), so they are set around the optimisation of mipctl's own code libraries
only, while numba's global compiler lock is held:

* every function of mipctl is a :class:`Dispatcher` (made by :func:`jit`), whose compile runs
  under ``numba.core.compiler_lock.global_compiler_lock`` (the re-entrant lock every numba
  compile takes, and under which numba optimises every library) and, for its duration, wraps
  numba's two optimisation steps of a code library (``CPUCodeLibrary._optimize_functions`` and
  ``_optimize_final_module``);
* the wrappers act on the library of a mipctl function only (numba names a function's library
  by its qualified name, which :func:`jit` registers; mipctl's carry the build and
  :data:`~mipctl.engine.compiled.SOURCE_TAG`): LLVM's options are set for its optimisation and
  set back right after it;
* the library of any other function is optimised as numba would have done: numba's own
  implementations compiled on the way (``np.zeros``, ``min``, a parfor's gufunc), which numba
  shares between every function of the process, and any function compiled later.

Before the lock is released the wrappers are gone.  LLVM's command-line options cannot be
read back, nor unset: "set back" means LLVM's defaults, ``-inline-threshold`` at the value
LLVM uses at numba's optimisation level (:func:`llvm_default_inline_threshold`: 250 at -O3)
and the vectoriser's ``-force-vector-width=0 -force-vector-interleave=0`` (no forced width or
interleave count).  Code that set those options itself would find them at these values
after a compile of mipctl; with the threshold option once given, LLVM also stops lowering
the threshold for callers marked ``optsize``/``minsize`` (numba emits none).
``tests/test_host.py`` holds the rest of the process to the machine code of a process
without mipctl.
"""

from __future__ import annotations

import contextlib

from llvmlite import binding as llvm
from numba.core import codegen as _codegen
from numba.core import config as _config
from numba.core.compiler_lock import global_compiler_lock
from numba.core.registry import CPUDispatcher

from . import cache as _cache

__all__ = ["Dispatcher", "jit", "LLVM_INLINE_THRESHOLD", "NOMINAL_VECTORISER", "LLVM_DEFAULT_VECTORISER"]

#: LLVM's inlining threshold for mipctl's functions (LLVM's default at -O3: 250): large enough
#: to inline a control law and the model into the loops over trajectories, where they vectorise
LLVM_INLINE_THRESHOLD = 20000

#: LLVM's loop vectoriser for the nominal loop (:func:`mipctl.engine.compiled.bind_loop`): 8 lanes of
#: double, which AVX2 runs as two registers per operation, i.e. two independent 4-lane chains
#: side by side.  A control law's stage is a long dependent chain (about 1,000 instructions per
#: 4-lane iteration, a reorder window of 256), so interleaving two of them keeps the cores
#: busy (``docs/performance.md``).  Interleave 1: 8 lanes an iteration on every machine, a
#: divisor of :data:`~mipctl.engine.layout.LANE_GROUP`.
NOMINAL_VECTORISER = ("-force-vector-width=8", "-force-vector-interleave=1")
#: what the vectoriser's options are set back to after each optimisation under
#: :data:`NOMINAL_VECTORISER`: LLVM's defaults (no forced width, no forced interleave count)
LLVM_DEFAULT_VECTORISER = ("-force-vector-width=0", "-force-vector-interleave=0")

#: qualified name of each mipctl function (= the name of its code library) -> its vectoriser
#: options (None: LLVM's own choice)
_LIBRARIES: dict[str, tuple | None] = {}
_depth = 0                    # nesting of mipctl compiles (only changed under the compiler lock)
_ORIGINAL = {}                # numba's methods while they are wrapped


class Dispatcher(CPUDispatcher):
    """A numba CPU dispatcher of mipctl's: compiles under :func:`mipctl_compile` (mipctl's
    LLVM options for mipctl's code libraries only) and caches through
    :func:`mipctl.engine.cache.function_cache` (checked entries, ``MIPCTL_CACHE_DIR``)."""

    def enable_caching(self):
        self._cache = _cache.function_cache(self.py_func)

    def compile(self, sig):
        with mipctl_compile():
            return super().compile(sig)


def jit(fn, *, vectoriser: tuple | None = None, cache: bool = True, **options) -> Dispatcher:
    """``numba.njit(cache=cache, **options)(fn)`` as a :class:`Dispatcher`: ``fn``'s machine
    code optimised with :data:`LLVM_INLINE_THRESHOLD` and the LLVM options ``vectoriser``
    (None: LLVM's own choice)."""
    if _config.DISABLE_JIT:      # (NUMBA_DISABLE_JIT: the plain function, as numba.njit does)
        return fn
    _LIBRARIES[fn.__qualname__] = vectoriser
    disp = Dispatcher(py_func=fn, locals={}, targetoptions={**options, "nopython": True, "boundscheck": None})
    if cache:
        disp.enable_caching()
    return disp


@contextlib.contextmanager
def mipctl_compile():
    """numba's global compiler lock, held, with numba's library optimisation wrapped so that
    mipctl's code libraries get mipctl's LLVM options (re-entrant: the outermost installs the
    wrappers and removes them before the lock is released)."""
    global _depth
    with global_compiler_lock:
        if _depth == 0:
            _install()
        _depth += 1
        try:
            yield
        finally:
            _depth -= 1
            if _depth == 0:
                _uninstall()


def _install() -> None:
    lib = _codegen.CPUCodeLibrary
    _ORIGINAL["functions"] = lib.__dict__["_optimize_functions"]
    _ORIGINAL["final"] = lib.__dict__["_optimize_final_module"]

    def _optimize_functions(self, ll_module):
        with _options_for(self):
            return _ORIGINAL["functions"](self, ll_module)

    def _optimize_final_module(self):
        with _options_for(self):
            return _ORIGINAL["final"](self)

    lib._optimize_functions = _optimize_functions
    lib._optimize_final_module = _optimize_final_module


def _uninstall() -> None:
    lib = _codegen.CPUCodeLibrary
    lib._optimize_functions = _ORIGINAL.pop("functions")
    lib._optimize_final_module = _ORIGINAL.pop("final")


@contextlib.contextmanager
def _options_for(library):
    """mipctl's LLVM options while ``library`` is optimised, if it is a mipctl function's."""
    name = library.name
    if name not in _LIBRARIES:
        yield
        return
    vectoriser = _LIBRARIES[name]
    options = (f"-inline-threshold={LLVM_INLINE_THRESHOLD}", *(vectoriser or ()))
    for opt in options:
        llvm.set_option("", opt)
    try:
        yield
    finally:
        for opt in (f"-inline-threshold={llvm_default_inline_threshold()}",
                    *(LLVM_DEFAULT_VECTORISER if vectoriser else ())):
            llvm.set_option("", opt)


def llvm_default_inline_threshold() -> int:
    """LLVM's inlining threshold at numba's optimisation level (``NUMBA_OPT``, 3 by default):
    250 at -O3, 225 at -O1 and -O2 (``llvm::getInlineParams``)."""
    return 250 if int(_config.OPT) > 2 else 225
