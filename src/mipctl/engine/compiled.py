"""Compiled builds of the kernels and of the closed loop, from the same source as the NumPy path.

Every kernel module of :mod:`mipctl._kernels` is executed again as a private module with
``np`` rebound, and each of its functions is replaced there by a compiled copy of itself
(:func:`mipctl.engine.jit.jit`); a kernel that imports a sibling's function gets the sibling's
compiled copy.  Inlining is left to LLVM, with its threshold raised for mipctl's functions
(:data:`mipctl.engine.jit.LLVM_INLINE_THRESHOLD`) so that a whole control law and the model
end up in the loop over trajectories, where they vectorise: numba's own inlining gives the
same machine code but costs five to seven times the compile time.

The loop's functions (:mod:`~mipctl.engine.passes`, :mod:`~mipctl.engine.robot_passes`,
:mod:`~mipctl.engine.row`, :mod:`~mipctl.engine.block`) call the kernels by the names of
:mod:`mipctl.engine.bound`; :func:`bind_loop` compiles copies of them with those names bound to
one build (a :class:`~mipctl.engine.bound.BuildKernels`): the law-independent passes once per
build (:func:`variant`), the rest once per control law (:func:`law_loop`, ``LAW`` bound to
that law's kernel) and once per estimator for the robot as built (``"robot-ekf"``,
``"robot-cf"``: ``ROBOT`` true and the on-board pipeline's kernels bound; numba prunes the
robot's branches from every other build).  No formula and no loop exists twice.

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
a hash of all kernel sources, of the loop and of the compile options (:data:`SOURCE_TAG`):
editing any formula can never reuse stale machine code.  The cache itself is
:mod:`mipctl.engine.cache` (``MIPCTL_CACHE_DIR``, every entry checked before use).

Compiling a law's loop cold takes tens of seconds; :func:`prepare` compiles (or loads from
the cache) the kernel a call runs up front — and loads the other batch kernel with it when the
cache holds it — and says so on stderr when it takes more than a second.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import importlib.util
import sys
import threading
import time
import types
from pathlib import Path

from numba import prange

from .. import _kernels
from .._kernels import laws as _laws_py
from ..errors import SimulationError
from . import block as _block_py
from . import bound as _bound_py
from . import fastmath as _fm
from . import jit as _jit_py
from . import layout as _layout_py
from . import passes as _passes_py
from . import robot_passes as _robot_py
from . import row as _row_py
from .bound import BuildKernels
from .jit import NOMINAL_VECTORISER, jit
from .kernel_args import KernelArgs

__all__ = ["variant", "law_loop", "bind_loop", "shared_pass", "prepare", "Loop", "VARIANTS", "FAST_FLAGS",
           "SOURCE_TAG", "KERNEL_MODULES", "ROBOT_BUILDS", "threads"]

#: fast-math flags of the "fast" build
FAST_FLAGS = frozenset({"nsz", "arcp", "contract", "afn"})
VARIANTS = ("exact", "poly", "fast")
#: kernel modules in dependency order
KERNEL_MODULES = ("dynamics", "motors", "laws", "realism", "metrics", "task", "mlp", "sensors", "imperfect",
                  "estimators",
                  "safety", "onboard", "robot", "fix")

_KDIR = Path(_kernels.__file__).parent
#: the loop's modules (their functions call each other by global name, and the kernels by the
#: names of :mod:`mipctl.engine.bound`)
_LOOP_MODULES = (_layout_py, _passes_py, _robot_py, _row_py, _block_py)
#: the loop's functions by name (each defined in one of _LOOP_MODULES)
_LOOP_FUNCS = {k: fn for m in _LOOP_MODULES for k, fn in vars(m).items()
               if isinstance(fn, types.FunctionType) and fn.__module__ == m.__name__}
#: every source of the machine code: the kernels, the loop, the polynomial functions, how they
#: are bound and compiled (LLVM's options: engine/jit.py); not the cache's file format
#: (engine/cache.py: its entries carry their own version)
_SOURCES = [*(_KDIR / f"{m}.py" for m in KERNEL_MODULES), *(Path(m.__file__) for m in _LOOP_MODULES),
            *(Path(m.__file__) for m in (_fm, _bound_py, _jit_py)), Path(__file__)]
#: hash of every source the compiled code is built from (part of every compiled name)
SOURCE_TAG = hashlib.sha256(b"".join(p.read_bytes() for p in _SOURCES)).hexdigest()[:12]

_LOOP_HELPERS = ("ld7", "st7", "ldZ", "stZ", "ldC", "ldP", "ldPR", "col7", "col10", "col11", "colC", "ax7",
                 "unpack_icfg", "unpack_cfg", "ld4", "st4", "ldSS", "stSS", "ax4", "kx7", "kx4")
_LOOP_SHARED = ("goal_trig_pass", "event_pass", "row_event", "noise_pass", "deriv_pass",
                "deriv_friction_pass", "axpy_pass", "update_pass", "status_pass", "tolerance_pass", "observation_pass",
                "reward_pass")
_LOOP_PER_LAW = ("init_pass", "law_pass", "stage_pass", "deriv", "row_stage", "row_later_stages", "run_block",
                 "run_row", "run_rows", "run_serial")
#: the robot chain's parts of the loop, compiled in the robot builds only
_LOOP_ROBOT = ("rderiv", "sense", "sensor_clocks", "pipe_start", "pipe", "robot_start_pass", "robot_sense_pass",
               "robot_pipe_pass", "robot_deriv_pass", "axpy_aux_pass", "update_aux_pass", "fix_begin", "fix_sample",
               "fix_pipe", "robot_fix_start_pass", "robot_fix_pass", "robot_fix_pipe_pass")
#: the nominal loop's functions compiled with LLVM's own vectoriser, not 8 lanes, because their
#: own code library has a loop LLVM leaves scalar (at a forced width it prints a remark on stderr
#: for each): the drivers (their loops call the block or the row out of line) and three passes
#: whose loop over lanes vectorises only once inlined into the block; and the environment's passes
_AUTO_WIDTH = frozenset({"run_rows", "run_serial", "run_parallel", "deriv_pass", "deriv_friction_pass",
                         "update_pass", "observation_pass", "reward_pass", "event_pass", "row_event"})
#: a law's loop functions compiled with LLVM's own vectoriser in that law's loop only: the learned
#: policy's units stay calls (not inlined), so its loops over lanes stay scalar (and at a forced
#: width LLVM prints a remark on stderr for each)
_AUTO_WIDTH_LAW = {"rl": frozenset({"law_pass", "stage_pass", "run_block"})}
_ROBOT_KERNELS = ("robot_derivative", "sensors_start", "imu_read", "encoders_read", "fix_start", "fix_capture",
                  "fix_deliver", "fix_init", "fix_update", "pipeline_pose")
#: the robot builds: estimator -> (pipeline init, pipeline step, pipeline state size)
ROBOT_BUILDS = {"ekf": ("init_ekf", "step_ekf", "NP_EKF"), "cf": ("init_cf", "step_cf", "NP_CF")}
_KERNEL_NAMES = ("derivative", "derivative_friction", "saturate", "state_noise", "status_step", "tolerance_step",
                 "goal_trig", "observation", "reward_end", "impulse_jump")

#: a law's name + this: its loop with the code of the events (:mod:`mipctl.engine.events`),
#: which every other loop prunes (``bound.EVENTS`` false): a run without events runs the same
#: machine code as before events existed, and pays nothing for them
EVENTS_SUFFIX = "+events"
#: a robot build's name + this (before ``EVENTS_SUFFIX``): the plant through the gearbox's play
#: (``robot_derivative`` bound to :func:`mipctl._kernels.robot.geared_derivative`), so that a robot
#: without backlash runs the machine code of before
BACKLASH_SUFFIX = "+backlash"

_lock = threading.RLock()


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
    """The compiled kernels of one build (``kernels[module].function``, ``compiled[function]``),
    its :class:`BuildKernels` (``bound``), its loop namespace (``loop_globals``: the loop's
    module globals, the kernels, the law-independent passes) and its laws' loops (``loops``)."""


@dataclasses.dataclass
class Loop:
    """The compiled loop of one law (or robot build) in one build: the kernels, each taking
    :class:`~mipctl.engine.kernel_args.KernelArgs`; ``block``, ``row`` what they call out of line;
    ``trig`` the goal pass; ``ready`` the kernels compiled or loaded (:func:`prepare`)."""

    law: str
    variant: str
    rows: object       #: row.run_rows of this build: the runs one after the other, fused
    serial: object     #: block.run_serial: SIMD blocks one after the other
    parallel: object   #: block.run_parallel: SIMD blocks on numba's threads
    block: object      #: block.run_block
    row: object        #: row.run_row
    trig: object       #: passes.goal_trig_pass
    ready: set = dataclasses.field(default_factory=set)


_built: dict[str, Variant] = {}


def _build(name: str) -> Variant:
    np_like = _fm.SCALAR_NP if name == "exact" else _fm.POLY_NP
    fm = FAST_FLAGS if name == "fast" else False
    tag = f"{name}_{SOURCE_TAG}"
    # nogil: a compiled run lets other Python threads go on (the playground's server runs its
    # sessions' segments on worker threads beside its event loop)
    opts = dict(error_model="numpy", fastmath=set(fm) if fm else False, nogil=True)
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
                setattr(mod, fname, jit(fn, **opts))
            else:  # imported from a sibling kernel module: its compiled copy
                setattr(mod, fname, compiled[fname])
        for fname, fn in vars(plain).items():
            if isinstance(fn, types.FunctionType) and fn.__module__ == plain.__name__:
                compiled[fname] = getattr(mod, fname)
        kernels[mname] = mod
    bound = BuildKernels(np=np_like, **{k: compiled[k] for k in _KERNEL_NAMES})
    v = Variant(name=name, tag=tag, opts=opts, np=np_like, kernels=kernels, compiled=compiled, bound=bound, loops={})
    # the loop's law-independent functions, compiled once per build
    v.loop_globals = bind_loop(bound, (*_LOOP_HELPERS, *_LOOP_SHARED), tag, opts, nominal=True)
    return v


def bind_loop(kernels: BuildKernels, names, tag: str, opts: dict, nominal: bool, namespace: dict | None = None,
              auto: frozenset = frozenset()):
    """The loop's functions ``names`` bound to the build ``kernels``: a namespace (the loop
    modules' globals, ``namespace`` if given, ``kernels``' names) in which each function is a
    compiled copy (qualified name ``<function>__<tag>``) whose globals are that namespace, so
    that the loop's calls resolve, at compile time, to the build's kernels and to each other.
    ``nominal``: the nominal loop (8 lanes, :data:`~mipctl.engine.jit.NOMINAL_VECTORISER`, for
    all but :data:`_AUTO_WIDTH` and ``auto``), else the robot builds (LLVM's own width)."""
    if namespace is None:
        namespace = {k: val for m in _LOOP_MODULES for k, val in vars(m).items()}
        namespace["prange"] = prange
    namespace.update(kernels._asdict())
    for fname in names:
        vec = NOMINAL_VECTORISER if nominal and fname not in _AUTO_WIDTH and fname not in auto else None
        parallel = fname == "run_parallel"
        copy = _renamed(_LOOP_FUNCS[fname], namespace, tag + ("_par" if parallel else ""))
        namespace[fname] = jit(copy, vectoriser=vec, **({"parallel": True} if parallel else {}), **opts)
    return namespace


def variant(name: str = "fast") -> Variant:
    """The compiled build ``name`` (one of :data:`VARIANTS`), built on first use (functions
    compile on their first call, or load from the cache)."""
    if name not in VARIANTS:
        raise SimulationError(f"variant {name!r}: must be one of {VARIANTS}")
    with _lock:
        if name not in _built:
            _built[name] = _build(name)
        return _built[name]


def shared_pass(fname: str, name: str = "fast"):
    """The law-independent pass ``fname`` of the loop (one of ``_LOOP_SHARED``, e.g.
    ``"observation_pass"``) in build ``name``: compiled on its first call or loaded from
    the cache."""
    if fname not in _LOOP_SHARED:
        raise SimulationError(f"pass {fname!r}: must be one of {_LOOP_SHARED}")
    return variant(name).loop_globals[fname]


def law_loop(law: str, name: str = "fast") -> Loop:
    """The compiled loop of control law ``law`` (a key of :data:`mipctl._kernels.laws.LAWS`), or
    of the robot chain with the estimator ``e`` for ``law = "robot-e"`` (its pipeline runs every
    law of :func:`mipctl._kernels.onboard.law_step`): ``rows(...)`` (fused, one trajectory
    after the other), ``serial(...)`` (SIMD blocks) and ``parallel(...)`` (blocks on threads),
    each taking :class:`~mipctl.engine.kernel_args.KernelArgs`."""
    v = variant(name)
    with _lock:
        if law in v.loops:
            return v.loops[law]
        events = law.endswith(EVENTS_SUFFIX)   # the loop with the events' code (else pruned)
        base = law[:-len(EVENTS_SUFFIX)] if events else law
        backlash = base.endswith(BACKLASH_SUFFIX)
        base = base.removesuffix(BACKLASH_SUFFIX)
        robot = base[6:] if base.startswith("robot-") else None
        if robot is None and base not in _laws_py.LAWS:
            raise SimulationError(f"law {law!r}: must be one of {sorted(_laws_py.LAWS)} or robot-ekf, robot-cf")
        if (robot is not None and robot not in ROBOT_BUILDS) or (backlash and robot is None):
            raise SimulationError(f"law {law!r}: the robot builds are robot-ekf, robot-cf")
        fn_law, fn_init, _ = _laws_py.LAWS["held" if robot else base]
        law_fn, wtag = _policy_law(v) if base == "rl" else (v.compiled[fn_law], "")
        kernels = v.bound._replace(LAW=law_fn, LAW_INIT=v.compiled[fn_init], EVENTS=events)
        tag = f"{base.replace('-', '_')}{wtag}{'_bl' if backlash else ''}{'_ev' if events else ''}_{v.tag}"
        names = (*_LOOP_PER_LAW, "run_parallel")
        if robot is not None:
            fi, fs, npz = ROBOT_BUILDS[robot]
            kernels = kernels._replace(ROBOT=True, NPZ=int(getattr(v.kernels["onboard"], npz)),
                                       PIPE_INIT=v.compiled[fi], PIPE_STEP=v.compiled[fs],
                                       **{k: v.compiled[k] for k in _ROBOT_KERNELS})
            if backlash:
                kernels = kernels._replace(robot_derivative=v.compiled["geared_derivative"])
            # copies of their own of the loop's shared functions (LLVM's own vector width there)
            names = (*_LOOP_HELPERS, *_LOOP_SHARED, *_LOOP_ROBOT, *names)
        ns = bind_loop(kernels, names, tag, v.opts, nominal=robot is None, namespace=dict(v.loop_globals),
                       auto=_AUTO_WIDTH_LAW.get(base, frozenset()))
        loop = Loop(law=law, variant=name, rows=ns["run_rows"], serial=ns["run_serial"], parallel=ns["run_parallel"],
                    block=ns["run_block"], row=ns["run_row"], trig=ns["goal_trig_pass"])
        v.loops[law] = loop
        return loop


def _rl_law(t, x, y, th, al, ald, v, thd, C, Z):
    """The law "rl": the policy's kernel with the shipped weights, a constant of the build."""
    return RL_POLICY(t, x, y, th, al, ald, v, thd, C, Z, RL_W)  # noqa: F821 - bound per build (_policy_law)


def _policy_law(v: Variant):
    """(the compiled law "rl" of build ``v``, the tag of its weights): the kernel
    :func:`mipctl._kernels.mlp.rl_policy` with the shipped weights bound as a constant array
    (numba freezes a global array into the machine code; the weights' hash is part of every
    compiled name of the law, so a new policy file never reuses the old machine code)."""
    from ..controllers.rl import shipped_weights, weights_digest

    W = shipped_weights()
    tag = f"_{weights_digest(W)}"
    if "rl_law" not in v.compiled or v.compiled["rl_law"][1] != tag:
        fn = _renamed(_rl_law, {"RL_POLICY": v.compiled["rl_policy"], "RL_W": W}, f"{tag[1:]}_{v.tag}")
        v.compiled["rl_law"] = (jit(fn, **v.opts), tag)
    return v.compiled["rl_law"]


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


def _tiny_call(loop: Loop, which: str) -> None:
    """Run a kernel on a two-row, one-step problem, which compiles it or loads it from cache."""
    args = KernelArgs.blank(2)
    loop.trig(args.QC[:, :1].copy(), 2, 3)   # (one function for all nominal laws, one per robot build: cheap)
    if which == "block":
        loop.block(0, 2, *args)
    elif which == "row":
        loop.row(0, *args)
    else:
        getattr(loop, which)(*args)


def _cached(loop: Loop, which: str) -> bool:
    """Whether the compile cache holds entries of ``loop``'s kernel ``which`` and of its callee."""
    def has(kernel) -> bool:
        files = getattr(getattr(kernel, "_cache", None), "files", None)
        return bool(files and files())
    return all(c in loop.ready or has(getattr(loop, c)) for c in (_CALLEE[which], which))


def prepare(law: str, name: str = "fast", kernels=("serial", "parallel"), quiet: bool = False,
            cached_too=()) -> Loop:
    """The loop of ``law`` with ``kernels`` ("rows", "serial", "parallel") compiled or loaded
    now, and those of ``cached_too`` loaded too if the compile cache holds them (never compiled
    here), so that no later call pays a hidden compile; says so on stderr when that takes more
    than a second."""
    loop = law_loop(law, name)
    kernels = [*kernels, *(w for w in cached_too if w not in kernels and _cached(loop, w))]
    todo = [w for w in kernels if w not in loop.ready]
    todo = [*dict.fromkeys(c for w in todo for c in (_CALLEE[w], w) if c not in loop.ready)]
    if not todo:
        return loop
    t0 = time.perf_counter()
    msg_shown = False

    def notice():
        nonlocal msg_shown
        if not quiet:
            base = law.removesuffix(EVENTS_SUFFIX)
            what = (f"the robot chain's ({base[6:]}) closed loop" if base.startswith("robot-")
                    else f"the {base} controller's closed loop") + (" with events" if base != law else "")
            print(f"mipctl: compiling {what} ({name} build) — once, then cached", file=sys.stderr, flush=True)
        msg_shown = True

    timer = threading.Timer(1.0, notice)
    timer.daemon = True
    timer.start()
    try:
        with _lock:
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
