"""How a closed loop is run: :class:`RunOptions`, validated once.

Every entry point (:func:`mipctl.simulate`, :func:`mipctl.simulate_batch`,
:meth:`mipctl.ClosedLoop.response` and the engine under them) takes one ``RunOptions``, or
its fields as keywords (the convenient surface: ``simulate(x0, duration=5.0)`` is
``simulate(x0, options=RunOptions(duration=5.0))``); giving both is an error, as is a
keyword that is not a field.

>>> opts = RunOptions(duration=2.0, dt=1e-3, control_period=5e-3)
>>> opts.n_steps, opts.hold_steps
(2000, 5)
>>> opts.replace(duration=0.5).n_steps
500
>>> RunOptions(duration=1.0, dt=0.3)  # doctest: +ELLIPSIS
Traceback (most recent call last):
...
mipctl.errors.SimulationError: duration = 1.0: must be a whole multiple of dt = 0.3 (3.33333 steps)
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from .._kernels import metrics as KM
from ..errors import SimulationError
from ..limits import finite_positive, run_length

__all__ = ["RunOptions", "resolve_options", "METHODS", "MODES", "BUILDS"]

METHODS = ("rk4", "adaptive")
MODES = ("metrics", "trajectories")
#: the compiled builds by name (``fastmath`` True is "fast", False "poly")
BUILDS = ("fast", "poly", "exact")

#: keywords of the first release that objects now carry, with what to use instead
_REMOVED = {
    "stage": "build the controller: controller=PaperController(stage=...)",
    "gains": "build the controller: controller=get_controller(name, gains=...) or PostureController(gains=...)",
    "torque_limit": "use realism=Realism.ideal().replace(saturation=LIMIT)",
    "delay": "use realism=Realism(...).replace(delay=SECONDS)",
    "noise_std": "use realism=Realism(...).replace(noise=STD)",
    "seed": "use realism=Realism(..., seed=SEED)",
    "friction": "use realism=Realism(...).replace(friction=(viscous, coulomb)) or FrictionPlant",
    "mismatch": "use realism=Realism(...).replace(mismatch=REL)",
}


def _integer(name: str, value, least: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < least:
        raise SimulationError(f"{name} = {value!r}: must be an integer >= {least}")
    return int(value)


def _flag(name: str, value) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise SimulationError(f"{name} = {value!r}: must be True or False")
    return bool(value)


def _tolerances(value) -> tuple[float, ...]:
    try:
        tols = tuple(float(t) for t in np.atleast_1d(np.asarray(value, dtype=float)))
    except (TypeError, ValueError):
        raise SimulationError(f"tolerances = {value!r}: must be numbers > 0") from None
    if not tols or not all(math.isfinite(t) and t > 0 for t in tols):
        raise SimulationError(f"tolerances = {value!r}: must be finite numbers > 0")
    return tols


def _pose_tolerance(value) -> tuple[float, float]:
    try:
        ptol = tuple(float(v) for v in value)
    except (TypeError, ValueError):
        raise SimulationError(f"pose_tolerance = {value!r}: must be (distance, angle) > 0") from None
    if len(ptol) != 2 or not all(v > 0 for v in ptol):
        raise SimulationError(f"pose_tolerance = {value!r}: must be (distance [m], angle [rad]) > 0")
    return ptol


def _runaway(value) -> tuple[float, float] | None:
    if value is None:
        return None
    try:
        pair = tuple(float(v) for v in value)
    except (TypeError, ValueError):
        pair = ()
    if len(pair) != 2 or not all(v > 0 and not math.isnan(v) for v in pair):
        raise SimulationError(f"runaway = {value!r}: must be None or (distance [m], speed [m/s]) > 0 (inf: no bound)")
    return pair


@dataclass(frozen=True)
class RunOptions:
    """How a closed loop is run (frozen; every field checked when it is made).

    Parameters
    ----------
    duration, dt : float
        Horizon and RK4 step [s]; the duration a whole multiple of dt (at most 2³¹ − 2 steps).
    control_period : float or None
        Sample-and-hold period of the controller [s], a whole multiple of dt, when the realism
        has no sampler; None: continuous-time control (the law at every RK4 stage).
    method : {"rk4", "adaptive"}
        Fixed-step RK4, or SciPy's DOP853 (one run, continuous control: the accuracy reference).
    record_every : int or None
        Keep every n-th step of the recorded samples (None: every step of a single run, at most
        1001 samples of a batch).
    mode : {"metrics", "trajectories"} or None
        Batches: metrics only (memory O(N), the default) or also the samples.
    tolerances : sequence of float
        Position tolerances [m] of ``t_reach`` / ``t_settle``.
    pose_tolerance : (float, float)
        (distance [m], heading [rad]) of ``t_reach_pose`` / ``t_settle_pose`` (1 cm, 1°).
    stop_at_convergence : bool
        Stop a run once within min(tolerances) of the goal with |α|, |α̇|, |v|, |θ̇| ≤
        ``convergence_tol``.
    convergence_tol : float
        Rate tolerance of convergence [rad, rad/s, m/s].
    runaway : (float, float) or None
        A run that drives off stops with status "ran away": farther from its goal than its start
        was by more than ``runaway[0]`` [m] (50 m), or faster than ``runaway[1]`` [m/s] (10 m/s;
        :func:`mipctl._kernels.metrics.ran_away`); None: no bound.
    compiled : bool or None
        Force (True) or forbid (False) the compiled loop; None: whenever it can run the loop.
    fastmath : bool or {"fast", "poly", "exact"}
        The compiled build: True "fast" (polynomial functions, fast-math), False "poly", or
        "exact" (the C library's functions: the NumPy path's numbers with the robot chain).
    threads : int or None
        Cores for a compiled batch (None: all; 1: the serial kernel).
    rtol, atol : float
        Tolerances of ``method="adaptive"`` (only there).
    progress : bool or None
        Batches: progress lines on stderr from the start (True), never (False), or once the
        batch is going to take more than 15 s (None).
    """

    duration: float = 20.0
    dt: float = 1e-3
    control_period: float | None = None
    method: str = "rk4"
    record_every: int | None = None
    mode: str | None = None
    tolerances: tuple = (0.05, 0.01)
    pose_tolerance: tuple = (KM.TOL_POS, KM.TOL_ANG)
    stop_at_convergence: bool = False
    convergence_tol: float = 1e-3
    runaway: tuple | None = (50.0, 10.0)
    compiled: bool | None = None
    fastmath: bool | str = True
    threads: int | None = None
    rtol: float = 1e-10
    atol: float = 1e-12
    progress: bool | None = None

    def __post_init__(self) -> None:
        put = object.__setattr__
        d, h, _ = run_length(self.duration, self.dt)
        put(self, "duration", d)
        put(self, "dt", h)
        if self.control_period is not None:
            finite_positive("control_period", self.control_period)
            put(self, "control_period", float(self.control_period))
            self.hold_steps   # a whole multiple of dt (raises)
        if self.method not in METHODS:
            raise SimulationError(f"method = {self.method!r}: must be 'rk4' or 'adaptive'")
        if self.record_every is not None:
            put(self, "record_every", _integer("record_every", self.record_every, 1))
        if self.mode is not None and self.mode not in MODES:
            raise SimulationError(f"mode = {self.mode!r}: must be 'metrics' or 'trajectories'")
        if self.mode == "metrics" and self.record_every is not None:
            raise SimulationError(f"record_every = {self.record_every!r}: only with mode='trajectories' "
                                  "(mode='metrics' records no samples)")
        put(self, "tolerances", _tolerances(self.tolerances))
        put(self, "pose_tolerance", _pose_tolerance(self.pose_tolerance))
        put(self, "stop_at_convergence", _flag("stop_at_convergence", self.stop_at_convergence))
        ct = self.convergence_tol
        put(self, "convergence_tol", 0.0 if ct == 0 else finite_positive("convergence_tol", ct))
        put(self, "runaway", _runaway(self.runaway))
        if self.compiled is not None:
            put(self, "compiled", _flag("compiled", self.compiled))
        if isinstance(self.fastmath, str):
            if self.fastmath not in BUILDS:
                raise SimulationError(f"fastmath = {self.fastmath!r}: must be True, False, 'fast', 'poly' or 'exact'")
        else:
            put(self, "fastmath", _flag("fastmath", self.fastmath))
        if self.threads is not None:
            put(self, "threads", _integer("threads", self.threads, 1))
        for name in ("rtol", "atol"):
            put(self, name, finite_positive(name, getattr(self, name)))
        if self.method == "adaptive":
            if self.compiled:
                raise SimulationError("compiled = True: not with method = 'adaptive'")
            if self.control_period is not None:
                raise SimulationError("method = 'adaptive': needs continuous control (no control_period)")
        elif (self.rtol, self.atol) != (RunOptions.rtol, RunOptions.atol):
            raise SimulationError("rtol, atol: only with method = 'adaptive'")
        if self.progress is not None:
            if not isinstance(self.progress, (bool, np.bool_)):
                raise SimulationError(f"progress = {self.progress!r}: must be True, False or None")
            put(self, "progress", bool(self.progress))

    @property
    def n_steps(self) -> int:
        """Number of RK4 steps of the run."""
        return run_length(self.duration, self.dt)[2]

    @property
    def hold_steps(self) -> int:
        """Steps of dt per control period (0: continuous control)."""
        if self.control_period is None:
            return 0
        return run_length(self.control_period, self.dt, ("control_period", "dt"))[2]

    @property
    def build(self) -> str:
        """The compiled build's name ("fast", "poly" or "exact")."""
        return self.fastmath if isinstance(self.fastmath, str) else ("fast" if self.fastmath else "poly")

    def replace(self, **changes: Any) -> "RunOptions":
        """A copy with ``changes`` (validated again)."""
        _unknown(changes, "RunOptions.replace")
        return dataclasses.replace(self, **changes)

    def check_single(self) -> None:
        """The options that make sense for one run only (raises for batch-only ones)."""
        if self.mode is not None:
            raise SimulationError("mode: only for batches (X0 of shape (N, 7))")
        if self.progress is not None:
            raise SimulationError("progress: only for batches (X0 of shape (N, 7))")
        if self.threads is not None:
            raise SimulationError("threads: only for batches (one run runs on one core)")

    def check_batch(self) -> None:
        """The options that make sense for a batch (raises for single-run-only ones)."""
        if self.method == "adaptive":
            raise SimulationError("method = 'adaptive': one run at a time (X0 of shape (7,))")
        if self.mode != "trajectories" and self.record_every is not None:
            raise SimulationError(f"record_every = {self.record_every!r}: only with mode='trajectories' "
                                  "(mode='metrics' records no samples)")


_FIELDS = tuple(f.name for f in dataclasses.fields(RunOptions))


def _unknown(keywords: Mapping[str, Any], where: str) -> None:
    for k in keywords:
        if k in _FIELDS:
            continue
        hint = _REMOVED.get(k)
        if hint:
            raise SimulationError(f"{k}: not a keyword of {where} any more; {hint}")
        raise SimulationError(f"{k}: unknown keyword of {where} (the run options are {', '.join(_FIELDS)})")


def resolve_options(options: RunOptions | None, keywords: Mapping[str, Any], where: str) -> RunOptions:
    """The :class:`RunOptions` of a call that took ``options`` or its fields as ``keywords``
    (not both; an unknown or removed keyword is an error naming ``where``)."""
    _unknown(keywords, where)
    if options is None:
        return RunOptions(**keywords)
    if not isinstance(options, RunOptions):
        raise SimulationError(f"options = {options!r}: must be a mipctl.RunOptions")
    if keywords:
        raise SimulationError(f"{next(iter(keywords))}: give the run options either as options= or as keywords, "
                              "not both (options.replace(...) changes a field)")
    return options
