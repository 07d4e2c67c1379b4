"""Compiled builds of the kernels and of the closed loop, from the same source as the NumPy path.

Every kernel module of :mod:`mipctl._kernels` is executed again as a private module with
``np`` rebound, and each of its functions is replaced there by ``numba.njit`` of itself; a
kernel that imports a sibling's function gets the sibling's compiled copy.  Inlining is left
to LLVM, with its threshold raised (:data:`LLVM_INLINE_THRESHOLD`) so that a whole control
law and the model end up in the loop over trajectories, where they vectorise: numba's own
inlining gives the same machine code but costs five to seven times the compile time.  The
loop (:mod:`mipctl.engine.block`) is compiled the same way, once per control law, with
``LAW`` bound to that law's kernel, and once per estimator for the robot as
built (``"robot-ekf"``, ``"robot-cf"``: ``ROBOT`` true and the on-board pipeline's kernels
bound; numba prunes the robot's branches from every other build).  No formula and no loop
exists twice.

Builds ("variants"), chosen by what ``np`` means inside the kernels and by fast-math:

``"exact"``
    ``np`` is NumPy (with a scalar ``where``): the C library's ``sin``/``cos``/``arctan2``/
    ``tanh``, no fast-math.  The reference build (tests).
``"poly"``
    the polynomial ``sin``, ``cos``, ``arctan2``, ``tanh`` of :mod:`mipctl.engine.fastmath`
    (no calls, no branches: loops over trajectories vectorise), no fast-math.
``"fast"``
    ``"poly"`` with the fast-math flags :data:`FAST_FLAGS` (FMA contraction, reciprocals, no
    signed zeros, approximate functions).  Not ``reassoc`` (it would fold the three-part π/2
    of the argument reduction), not ``nnan``/``ninf`` (they would delete the ``isfinite``
    tests that detect divergence).  The default of every entry point; within 1e-9 of the
    NumPy path over the benchmarks' horizons (``docs/performance.md``).

numba caches compiled code by qualified name and source line and re-validates a cached
function only against its own file, so every compiled copy is renamed with the variant and
a hash of all kernel sources and of the loop (:data:`SOURCE_TAG`): editing any formula can
never reuse stale machine code.

Compiling a law's loop cold takes tens of seconds; :func:`prepare` compiles (or loads from
numba's cache) the serial and the threaded kernel of a law up front and says so on stderr
when it takes more than a second.
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib.util
import os
import sys
import threading
import time
import types
from pathlib import Path

import numpy as np
from llvmlite import binding as _llvm
from numba import njit, prange

from .. import _kernels
from .._kernels import laws as _laws_py
from . import block as _block_py
from . import fastmath as _fm
from . import layout as _layout_py
from . import passes as _passes_py
from . import robot_passes as _robot_py
from . import row as _row_py
from ..errors import SimulationError

__all__ = ["variant", "law_loop", "shared_pass", "prepare", "VARIANTS", "FAST_FLAGS", "SOURCE_TAG",
           "KERNEL_MODULES", "threads"]

#: fast-math flags of the "fast" build
FAST_FLAGS = frozenset({"nsz", "arcp", "contract", "afn"})
VARIANTS = ("exact", "poly", "fast")
#: kernel modules in dependency order
KERNEL_MODULES = ("dynamics", "motors", "laws", "realism", "metrics", "task", "sensors", "estimators", "safety",
                  "onboard", "robot")

_KDIR = Path(_kernels.__file__).parent
#: the loop's modules (their functions call each other by global name, rebound per build)
_LOOP_MODULES = (_layout_py, _passes_py, _robot_py, _row_py, _block_py)
#: the loop's functions by name (each defined in one of _LOOP_MODULES)
_LOOP_FUNCS = {k: fn for m in _LOOP_MODULES for k, fn in vars(m).items()
               if isinstance(fn, types.FunctionType) and fn.__module__ == m.__name__}
_SOURCES = [*(_KDIR / f"{m}.py" for m in KERNEL_MODULES), *(Path(m.__file__) for m in _LOOP_MODULES),
            Path(_fm.__file__), Path(__file__)]
#: hash of every source the compiled code is built from (part of every compiled name)
SOURCE_TAG = hashlib.sha256(b"".join(p.read_bytes() for p in _SOURCES)).hexdigest()[:12]

_LOOP_HELPERS = ("ld7", "st7", "ldZ", "stZ", "ldC", "ldP", "col7", "col10", "colC", "ax7", "unpack_icfg",
                 "unpack_cfg", "ld4", "st4", "ldSS", "stSS", "ax4", "kx7", "kx4")
_LOOP_SHARED = ("goal_trig_pass", "noise_pass", "deriv_pass", "deriv_friction_pass", "axpy_pass", "update_pass",
                "status_pass", "tolerance_pass", "observation_pass", "reward_pass")
_LOOP_PER_LAW = ("init_pass", "law_pass", "stage_pass", "deriv", "row_stage", "row_later_stages", "run_block",
                 "run_row", "run_rows", "run_serial")
#: the robot chain's parts of the loop, compiled in the robot builds only
_LOOP_ROBOT = ("rderiv", "sense", "sensor_clocks", "pipe_start", "pipe", "robot_start_pass", "robot_sense_pass",
               "robot_pipe_pass", "robot_deriv_pass", "axpy_aux_pass", "update_aux_pass")
_ROBOT_KERNELS = ("robot_derivative", "sensors_start", "imu_read", "encoders_read")
#: the robot builds: estimator -> (pipeline init, pipeline step, pipeline state size)
ROBOT_BUILDS = {"ekf": ("init_ekf", "step_ekf", "NP_EKF"), "cf": ("init_cf", "step_cf", "NP_CF")}
_KERNEL_NAMES = ("derivative", "derivative_friction", "saturate", "state_noise", "status_step", "tolerance_step",
                 "goal_trig", "observation", "reward_end")

_lock = threading.RLock()

#: LLVM's inlining threshold in this process (default 225): large enough to inline a control
#: law and the model into the loops (a process-wide LLVM option, set once on import)
LLVM_INLINE_THRESHOLD = 20000
try:
    _llvm.set_option("", f"-inline-threshold={LLVM_INLINE_THRESHOLD}")
except Exception:  # pragma: no cover - the option was set already in this process
    pass


#: LLVM's loop vectoriser while the nominal loops compile: 8 lanes of double, which AVX2 runs
#: as two registers per operation, i.e. two independent 4-lane chains side by side.  A control
#: law's stage is a long dependent chain (about 1,000 instructions per 4-lane iteration, a
#: reorder window of 256), so interleaving two of them keeps the cores busy: the posture batch
#: runs about 20 % faster (``docs/performance.md``), with the same numbers as LLVM's own choice
#: of 4 lanes up to the order of FMA contraction.  Interleave 1: 8 lanes an iteration, a
#: divisor of :data:`~mipctl.engine.layout.LANE_GROUP`.  The robot builds (their estimator's
#: 9 × 9 loops, their sensor chain) keep LLVM's own choice (:data:`_AUTO_VECTORISER`).
NOMINAL_VECTORISER = ("-force-vector-width=8", "-force-vector-interleave=1")
_AUTO_VECTORISER = ("-force-vector-width=0", "-force-vector-interleave=0")


@contextlib.contextmanager
def _vectoriser(law: str):
    """LLVM's vectoriser options for compiling the loop of ``law`` (process-wide options, set
    under :data:`_lock`, so that no other kernel of mipctl compiles meanwhile)."""
    if law.startswith("robot-"):
        yield
        return
    for opt in NOMINAL_VECTORISER:
        _llvm.set_option("", opt)
    try:
        with _llvm_remarks_dropped():
            yield
    finally:
        for opt in _AUTO_VECTORISER:
            _llvm.set_option("", opt)


@contextlib.contextmanager
def _llvm_remarks_dropped():
    """Standard error without LLVM's remarks: at a forced width LLVM prints one
    (``remark: ... loop not vectorized: ...``) for every loop it leaves scalar, straight to
    file descriptor 2.  Everything else written there meanwhile (the compile notice of
    :func:`prepare`) is passed on as it comes."""
    try:
        sys.stderr.flush()
        saved = os.dup(2)
    except (OSError, ValueError, AttributeError):  # pragma: no cover - no file descriptor 2
        saved = None
    if saved is None:  # pragma: no cover
        yield
        return
    r, w = os.pipe()
    os.dup2(w, 2)
    os.close(w)

    def forward(line: bytes) -> None:
        if not line.startswith(b"remark: "):
            with contextlib.suppress(OSError):   # a closed stderr: drop, keep draining the pipe
                os.write(saved, line)

    def pump():
        rest = b""
        with os.fdopen(r, "rb", buffering=0) as pipe:
            for chunk in iter(lambda: pipe.read(65536), b""):
                *lines, rest = (rest + chunk).split(b"\n")
                for line in lines:
                    forward(line + b"\n")
        if rest:
            forward(rest)

    thread = threading.Thread(target=pump, name="mipctl-stderr", daemon=True)
    thread.start()
    try:
        yield
    finally:
        with contextlib.suppress(Exception):
            sys.stderr.flush()
        os.dup2(saved, 2)      # the pipe's last writer closed: the pump drains it and ends
        thread.join()
        os.close(saved)


def _renamed(fn: types.FunctionType, globs: dict, tag: str) -> types.FunctionType:
    """A copy of ``fn`` with globals ``globs`` and a qualified name carrying ``tag``."""
    new = types.FunctionType(fn.__code__, globs, fn.__name__, fn.__defaults__, fn.__closure__)
    new.__qualname__ = f"{fn.__name__}__{tag}"
    new.__doc__ = fn.__doc__
    new.__module__ = fn.__module__
    return new


def _exec_module(path: Path, name: str) -> types.ModuleType:
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


class Variant(types.SimpleNamespace):
    """The compiled kernels of one build (``kernels[module].function``) and its loop builds."""


_built: dict[str, Variant] = {}


def _build(name: str) -> Variant:
    np_like = _fm.SCALAR_NP if name == "exact" else _fm.POLY_NP
    fm = FAST_FLAGS if name == "fast" else False
    tag = f"{name}_{SOURCE_TAG}"
    opts = dict(cache=True, error_model="numpy", fastmath=set(fm) if fm else False)
    compiled: dict[str, object] = {}        # function name -> compiled kernel (names are unique)
    kernels: dict[str, types.ModuleType] = {}
    for mname in KERNEL_MODULES:
        plain = sys.modules.get(f"mipctl._kernels.{mname}") or importlib.import_module(f"mipctl._kernels.{mname}")
        mod = _exec_module(_KDIR / f"{mname}.py", f"mipctl._kernels.{mname}__{name}")
        mod.np = np_like
        for fname, fn in list(vars(mod).items()):
            if not isinstance(fn, types.FunctionType):
                continue
            if fn.__module__ == mod.__name__:
                fn.__qualname__ = f"{fname}__{mname}__{tag}"
                setattr(mod, fname, njit(**opts)(fn))
            else:  # imported from a sibling kernel module: its compiled copy
                setattr(mod, fname, compiled[fname])
        for fname, fn in vars(plain).items():
            if isinstance(fn, types.FunctionType) and fn.__module__ == plain.__name__:
                compiled[fname] = getattr(mod, fname)
        kernels[mname] = mod
    v = Variant(name=name, tag=tag, opts=opts, np=np_like, kernels=kernels, compiled=compiled, loops={})
    # the loop's shared passes (law-independent), compiled once per build
    globs = {k: val for m in _LOOP_MODULES for k, val in vars(m).items()}
    globs["np"] = np_like
    globs["prange"] = prange
    for k in _KERNEL_NAMES:
        globs[k] = compiled[k]
    for fname in _LOOP_HELPERS:
        globs[fname] = njit(**opts)(_renamed(_LOOP_FUNCS[fname], globs, tag))
    for fname in _LOOP_SHARED:
        globs[fname] = njit(**opts)(_renamed(_LOOP_FUNCS[fname], globs, tag))
    v.loop_globals = globs
    return v


def variant(name: str = "fast") -> Variant:
    """The compiled build ``name`` (one of :data:`VARIANTS`), built on first use (functions
    compile on their first call, or load from numba's cache)."""
    if name not in VARIANTS:
        raise SimulationError(f"variant {name!r}: must be one of {VARIANTS}")
    with _lock:
        if name not in _built:
            _built[name] = _build(name)
        return _built[name]


def shared_pass(fname: str, name: str = "fast"):
    """The law-independent pass ``fname`` of the loop (one of ``_LOOP_SHARED``, e.g.
    ``"observation_pass"``) in build ``name``: compiled on its first call or loaded from
    numba's cache."""
    if fname not in _LOOP_SHARED:
        raise SimulationError(f"pass {fname!r}: must be one of {_LOOP_SHARED}")
    return variant(name).loop_globals[fname]


def law_loop(law: str, name: str = "fast") -> types.SimpleNamespace:
    """The compiled loop of control law ``law`` (a key of :data:`mipctl._kernels.laws.LAWS`), or
    of the robot chain with the estimator ``e`` for ``law = "robot-e"`` (its pipeline runs every
    law of :func:`mipctl._kernels.onboard.law_step`): ``rows(...)`` (fused, one trajectory
    after the other), ``serial(...)`` (SIMD blocks) and ``parallel(...)`` (blocks on threads),
    the signature of :func:`mipctl.engine.block.run_serial`."""
    v = variant(name)
    with _lock:
        if law in v.loops:
            return v.loops[law]
        robot = law[6:] if law.startswith("robot-") else None
        if robot is None and law not in _laws_py.LAWS:
            raise SimulationError(f"law {law!r}: must be one of {sorted(_laws_py.LAWS)} or robot-ekf, robot-cf")
        if robot is not None and robot not in ROBOT_BUILDS:
            raise SimulationError(f"law {law!r}: the robot builds are robot-ekf, robot-cf")
        fn_law, fn_init, _ = _laws_py.LAWS["held" if robot else law]
        globs = dict(v.loop_globals)
        globs["LAW"] = v.compiled[fn_law]
        globs["LAW_INIT"] = v.compiled[fn_init]
        tag = f"{law.replace('-', '_')}_{v.tag}"
        if robot is not None:
            fi, fs, npz = ROBOT_BUILDS[robot]
            globs["ROBOT"] = True
            globs["NPZ"] = int(getattr(v.kernels["onboard"], npz))
            globs["PIPE_INIT"] = v.compiled[fi]
            globs["PIPE_STEP"] = v.compiled[fs]
            for k in _ROBOT_KERNELS:
                globs[k] = v.compiled[k]
            # copies of their own of the loop's shared functions: compiled with the robot
            # builds' vectoriser, whichever build a process compiles first
            for fname in (*_LOOP_HELPERS, *_LOOP_SHARED):
                globs[fname] = njit(**v.opts)(_renamed(_LOOP_FUNCS[fname], globs, tag))
            for fname in _LOOP_ROBOT:
                globs[fname] = njit(**v.opts)(_renamed(_LOOP_FUNCS[fname], globs, tag))
        for fname in _LOOP_PER_LAW:
            globs[fname] = njit(**v.opts)(_renamed(_LOOP_FUNCS[fname], globs, tag))
        par = njit(parallel=True, **v.opts)(_renamed(_LOOP_FUNCS["run_parallel"], globs, tag + "_par"))
        loop = types.SimpleNamespace(law=law, variant=name, rows=globs["run_rows"], serial=globs["run_serial"],
                                     parallel=par, block=globs["run_block"], row=globs["run_row"],
                                     trig=globs["goal_trig_pass"], ready=set())
        v.loops[law] = loop
        return loop


@contextlib.contextmanager
def threads(n: int | None):
    """numba's thread count within the block (all cores by default); blocks handed out one
    at a time (chunk size 1)."""
    import numba

    old = numba.get_num_threads()
    old_chunk = numba.get_parallel_chunksize()
    try:
        if n is not None:
            numba.set_num_threads(max(1, min(int(n), numba.config.NUMBA_NUM_THREADS)))
        numba.set_parallel_chunksize(1)
        yield
    finally:
        numba.set_num_threads(old)
        numba.set_parallel_chunksize(old_chunk)


@contextlib.contextmanager
def _compile_lock(name: str):
    """An exclusive lock between processes (xdist workers, Dask workers, the reproduction's
    pool) around the compilation of one kernel; a no-op where file locks are unavailable."""
    try:
        import fcntl
        import tempfile

        path = Path(tempfile.gettempdir()) / f"mipctl-compile-{name}.lock"
        fh = open(path, "a+")
    except (ImportError, OSError):  # pragma: no cover - non-POSIX or no temp dir
        yield
        return
    try:
        fcntl.flock(fh, fcntl.LOCK_EX)
        yield
    finally:
        try:
            fcntl.flock(fh, fcntl.LOCK_UN)
        finally:
            fh.close()


#: what each driver calls out of line: the drivers' libraries hold weak copies of it, and the
#: process runs the first copy loaded (not necessarily the same machine code: the copy inside a
#: driver is optimised again with it).  A fresh process compiles the callee on its own first;
#: loading it first from the cache too makes every process run the same code, bit for bit
#: (``tests/test_engine.py``: a run in a fresh process equals one that loads the cache).
_CALLEE = {"rows": "row", "serial": "block", "parallel": "block"}


def _tiny_call(loop, which: str) -> None:
    """Run a kernel on a two-step problem, which compiles it or loads it from cache."""
    from . import layout as B

    n = 2
    X = np.zeros((7, n))
    QC = np.zeros((B.NC, n))
    QP = np.ones((10, n))
    G = np.zeros((3, n))
    keys = np.zeros(n, dtype=np.uint64)
    tol2 = np.array([1e-4])
    cfg = np.zeros(B.NCFG)
    cfg[B.F_DT] = 1e-3
    cfg[B.F_LIMIT] = np.inf
    cfg[B.F_FS] = 1.0
    icfg = np.zeros(B.NICFG, dtype=np.int64)
    icfg[B.I_NSTEPS] = 1
    icfg[B.I_REC_EVERY] = 1
    icfg[B.I_HOLD] = icfg[B.I_IMU_HOLD] = icfg[B.I_ENC_HOLD] = 1
    rv = np.ones(B.RV_IND + 1)
    rv[B.RV_IND] = 0.0
    F = np.empty((7, n))
    O = np.empty((B.NOUT, n))
    R = np.empty((1, n))
    L = np.empty((1, n))
    T = np.empty((0, 0, 7))
    U = np.empty((0, 0, 2))
    args = (X, QC, QP, G, keys, tol2, cfg, icfg, rv, F, O, R, L, T, U, T.copy())
    loop.trig(np.zeros((B.NC, 1)), 2, 3)   # (one function for all nominal laws, one per robot build: cheap)
    if which == "block":
        loop.block(0, n, *args)
    elif which == "row":
        loop.row(0, *args)
    else:
        getattr(loop, which)(*args)


def prepare(law: str, name: str = "fast", kernels=("serial", "parallel"), quiet: bool = False) -> types.SimpleNamespace:
    """The loop of ``law`` with ``kernels`` ("rows", "serial", "parallel") compiled or loaded
    now, so that no later call pays a hidden compile; says so on stderr when that takes more
    than a second."""
    loop = law_loop(law, name)
    todo = [w for w in kernels if w not in loop.ready]
    todo = [*dict.fromkeys(c for w in todo for c in (_CALLEE[w], w) if c not in loop.ready)]
    if not todo:
        return loop
    t0 = time.perf_counter()
    msg_shown = False

    def notice():
        nonlocal msg_shown
        if not quiet:
            what = (f"the robot chain's ({law[6:]}) closed loop" if law.startswith("robot-")
                    else f"the {law} controller's closed loop")
            print(f"mipctl: compiling {what} ({name} build) — once, then cached", file=sys.stderr, flush=True)
        msg_shown = True

    timer = threading.Timer(1.0, notice)
    timer.daemon = True
    timer.start()
    try:
        with _lock, _vectoriser(law):
            for which in todo:
                # one process compiles, the others wait and then load its cache entry
                with _compile_lock(f"{law}_{which}_{loop.variant}_{SOURCE_TAG}"):
                    _tiny_call(loop, which)
                loop.ready.add(which)
    finally:
        timer.cancel()
    if msg_shown and not quiet:
        print(f"mipctl: compiled in {time.perf_counter() - t0:.0f} s", file=sys.stderr, flush=True)
    return loop
