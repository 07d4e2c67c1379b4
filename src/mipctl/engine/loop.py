"""The closed loop as an object: plant + controller + realism, and its response.

>>> import mipctl
>>> loop = mipctl.ClosedLoop("full", mipctl.PostureController(goal=(1.0, 0.5, 0.0)), mipctl.Realism())
>>> r = loop.response(mipctl.PAPER_X0, duration=0.5)
>>> r.status, r.states.shape
('ok', (501, 7))
>>> b = loop.response([mipctl.PAPER_X0] * 3, duration=0.5)
>>> b.status.tolist()
['ok', 'ok', 'ok']
"""

from __future__ import annotations

import dataclasses
import signal
import threading
import time
from typing import Any

import numpy as np

from .._kernels.laws import GOAL_SLOTS
from ..params import Params
from ..progress import Progress
from ..realism import Realism
from ..safety import reason_name
from . import layout as B
from . import numpy_loop
from .results import STATUS_NAMES, BatchInterrupted, BatchResult, Result
from .events import final_goals
from .kernel_args import KernelArgs, choose_kernel, kernels_to_load
from .options import RunOptions, resolve_options
from .spec import LoopSpec, SimulationError, build, check_parts, check_state, check_states

__all__ = ["ClosedLoop", "run_spec"]


class ClosedLoop:
    """A plant, a controller and the signal chain between them.

    Parameters
    ----------
    plant : "full" (default), "paper", "mujoco", a model object (:class:`~mipctl.FullModel`,
        :class:`~mipctl.realism.FrictionPlant`, a MuJoCo plant, any object with a vectorised
        ``derivative(states, torques)``), or a list of ODE models (one per row of a batch)
    controller : a name ("paper", "posture", "lqr", "pathak", "nmpc", ...), a
        :class:`~mipctl.controllers.Controller`, a list of them (one per row), or any callable
        ``(t, states) -> torques``
    realism : a :class:`~mipctl.Realism` (None: the ideal loop)
    params : physical parameters of a plant given by name (Table 2 by default)
    controller_params : parameters a controller given by name is built on (default: ``params``)

    Raises :class:`~mipctl.engine.spec.SimulationError` at once for a part that cannot be one
    (an unknown plant or controller name, a realism that is not a :class:`~mipctl.Realism` or a
    preset name); what depends on the run (states, goals, durations) is checked by
    :meth:`response`.
    """

    def __init__(self, plant="full", controller="paper", realism: Realism | None = None, *,
                 params: Params | None = None, controller_params: Params | None = None) -> None:
        check_parts(plant, controller, realism, params, controller_params)   # a wrong part fails here
        self.plant = plant
        self.controller = controller
        self.realism = realism
        self.params = params
        self.controller_params = controller_params

    def __repr__(self) -> str:
        return f"ClosedLoop({self.plant!r}, {self.controller!r}, {self.realism!r})"

    def response(self, X0, options: RunOptions | None = None, *, goal=None, run_ids=None, events=None,
                 **run: Any) -> Result | BatchResult:
        """Simulate from one state (7,) → :class:`Result`, or from N states (N, 7) →
        :class:`BatchResult`.

        Parameters
        ----------
        X0 : array_like, (7,) or (N, 7)
            Initial state(s) (x, y, θ, α, α̇, v, θ̇) [m, m, rad, rad, rad/s, m/s, rad/s], |α| < π/2.
        options : RunOptions, optional
            How to run (horizon, step, sampling, recording, the compiled build, ...); or give
            its fields as keywords (``duration=5.0, dt=1e-3, ...``), not both.
        goal : array_like, (3,) or (N, 3), optional
            Goal poses (x_d [m], y_d [m], θ_d [rad]): the controller's goal (a name or a
            built-in controller) and the reference of the metrics.
        run_ids : array_like of int, (N,), optional
            The runs' ids (default 0..N−1): they seed each run's noise and mismatch.
        events : list, optional
            :class:`~mipctl.Push` and :class:`~mipctl.GoalChange` events (:mod:`mipctl.engine.events`):
            one list (every row), or for N states a list of N lists (one per row).
        **run
            Fields of :class:`RunOptions`.

        Returns
        -------
        Result or BatchResult

        Raises
        ------
        MipctlError
            For any input that cannot be run (one line naming the field), before any work.
        BatchInterrupted
            Ctrl-C during a batch that reports progress: after the chunk in flight, with the
            runs finished before it in ``partial``.
        """
        spec, opts, single = self._spec(X0, options, goal, run_ids, events, run, "ClosedLoop.response")
        if opts.method == "adaptive":
            from .adaptive import run_adaptive

            return run_adaptive(spec, opts.rtol, opts.atol)
        try:
            out, engine, wall = run_spec(spec, opts.compiled, opts.fastmath, opts.threads, fused=single,
                                         progress=False if single else opts.progress)
        except _Partial as stop:
            meta = {**spec.meta, "method": "rk4", "engine": stop.engine, "interrupted": True}
            part = dataclasses.replace(spec, G=spec.G[:stop.rows], meta=meta,
                                       events=None if spec.events is None else spec.events[:stop.rows])
            raise BatchInterrupted(_batch_result(part, stop.outputs, float("nan")), spec.n) from None
        spec = dataclasses.replace(spec, meta={**spec.meta, "method": "rk4", "engine": engine})
        if single:
            return _result(spec, out, wall)
        return _batch_result(spec, out, wall)

    def check(self, X0, options: RunOptions | None = None, *, goal=None, run_ids=None, events=None,
              **run: Any) -> None:
        """Check a run as :meth:`response` would, without running it: the same arguments, the
        same errors (:class:`~mipctl.MipctlError`, one line naming the field); None if it can run."""
        self._spec(X0, options, goal, run_ids, events, run, "ClosedLoop.check")

    def _spec(self, X0, options, goal, run_ids, events, run: dict, where: str):
        """(the loop's :class:`LoopSpec`, its :class:`RunOptions`, whether one state was given)."""
        opts = resolve_options(options, run, where)
        single = np.ndim(X0) <= 1
        X = check_state(X0)[None, :] if single else check_states(X0)
        if single:
            opts.check_single()
        else:
            opts.check_batch()
        spec = build(self.plant, self.controller, self.realism, X, opts, goal=goal, run_ids=run_ids, single=single,
                     params=self.params, controller_params=self.controller_params, events=events)
        return spec, opts, single


def run_spec(spec: LoopSpec, compiled: bool | None = None, fastmath: bool = True, threads: int | None = None,
             fused: bool = False, progress: bool | None = False):
    """(outputs, engine name, wall time) of the loop ``spec`` on the compiled or NumPy path;
    ``fused``: the compiled single-trajectory loop (latency) instead of SIMD blocks
    (throughput; a row's numbers then do not depend on the batch it is in); ``progress``: as
    :class:`BatchProgress` (the compiled batch then runs in chunks of rows, the NumPy path
    reports its steps)."""
    why = spec.compilable
    if compiled and why is not None:
        raise SimulationError(f"compiled = True: not possible here, {why}")
    use = why is None if compiled is None else bool(compiled)
    t0 = time.perf_counter()
    if use:
        variant = fastmath if isinstance(fastmath, str) else ("fast" if fastmath else "poly")
        out = _run_compiled(spec, variant, threads, fused, progress)
        engine = f"compiled-{variant}"
    else:
        if spec.controller is not None and hasattr(spec.controller, "reset"):
            spec.controller.reset()
        report = None
        if progress is not False:
            report = BatchProgress(spec.n_steps + 1, f"steps of {spec.n} runs", progress).to
        if spec.stepped is not None:
            out = numpy_loop.run_stepped(spec, spec.stepped, report)
            engine = "numpy-stepped"
        else:
            out = numpy_loop.run_rows(spec, report)
            engine = "numpy"
    return out, engine, time.perf_counter() - t0


def _run_compiled(spec: LoopSpec, variant: str, threads: int | None, fused: bool,
                  progress: bool | None = False) -> numpy_loop.Outputs:
    from . import compiled as CP

    n = spec.n
    kernel = choose_kernel(n, spec.n_steps, threads, fused)
    build = spec.law if spec.robot is None else f"robot-{spec.robot.estimator}"
    if spec.robot is not None and spec.robot.backlash:
        build += CP.BACKLASH_SUFFIX
    if spec.events is not None:
        build += CP.EVENTS_SUFFIX
    now, cached = kernels_to_load(kernel)
    loop = CP.prepare(build, variant, now, cached_too=cached)
    args = KernelArgs.from_spec(spec)
    if spec.law in GOAL_SLOTS:   # cos θ_d, sin θ_d of the goals into the parameter vectors
        gi, ti = GOAL_SLOTS[spec.law]
        loop.trig(args.QC, gi + 2, ti)
    chunk = n if fused or progress is False else chunk_rows(spec.n_steps, threads)
    if chunk >= n:
        _call(loop, kernel, threads, args)
    else:
        # chunks of rows (a row's numbers do not depend on the rows it runs with), a progress
        # line after each
        report = BatchProgress(n, "runs", progress)
        done = 0
        stop = _CtrlC()
        try:
            for a in range(0, n, chunk):
                b = min(n, a + chunk)
                part = args.rows(a, b)
                _call(loop, choose_kernel(b - a, spec.n_steps, threads), threads, part)
                args.store(part, a, b)
                done = b
                report.to(b)
                if stop.pressed:   # (also after the last chunk: the caller asked to stop)
                    raise KeyboardInterrupt
        except KeyboardInterrupt:
            if done == 0:
                raise
            # Ctrl-C (acted on between two chunks: numba does not stop inside one): keep what finished
            raise _Partial(_outputs(spec, done, fused, *args[10:]), done, f"compiled-{variant}") from None
        finally:
            stop.restore()
    return _outputs(spec, n, fused, *args[10:])


def _outputs(spec: LoopSpec, k: int, fused: bool, F, O, RE, LA, TRAJ, TTRQ, TEST) -> numpy_loop.Outputs:
    """The outputs of the first ``k`` rows of the compiled loop's arrays (all of them: ``k = n``)."""
    if spec.record and not fused:
        _nan_tails(TRAJ[:k], TTRQ[:k], O[B.O_TE, :k], spec.record_every)
    rec = spec.record
    return numpy_loop.Outputs(F[:, :k].T.copy(), O[:, :k], RE[:, :k], LA[:, :k], TRAJ[:k] if rec else None,
                              TTRQ[:k] if rec else None, TEST[:k] if spec.robot is not None and rec else None)


class _CtrlC:
    """Ctrl-C noted, not raised, while a chunked batch runs (in the main thread, where Python's
    own handler is in place): the batch stops after the chunk it is in, with that chunk kept."""

    def __init__(self) -> None:
        self.pressed = False
        self._prev = None
        if (threading.current_thread() is threading.main_thread()
                and signal.getsignal(signal.SIGINT) is signal.default_int_handler):
            self._prev = signal.signal(signal.SIGINT, self._note)

    def _note(self, signum, frame) -> None:
        self.pressed = True

    def restore(self) -> None:
        if self._prev is not None:
            signal.signal(signal.SIGINT, self._prev)
            self._prev = None


class _Partial(KeyboardInterrupt):
    """Raised through :func:`run_spec` when a chunked batch is interrupted: the outputs of its
    first ``rows`` rows."""

    def __init__(self, outputs, rows: int, engine: str) -> None:
        super().__init__(rows)
        self.outputs = outputs
        self.rows = rows
        self.engine = engine


def _call(loop, kernel: str, threads: int | None, args: KernelArgs) -> None:
    """Run compiled ``kernel`` ("rows", "serial", "parallel") of ``loop`` on ``args``."""
    if kernel == "parallel":
        from .compiled import threads as on_threads

        with on_threads(threads):
            loop.parallel(*args)
    else:
        getattr(loop, kernel)(*args)


#: rows × steps of one chunk of a compiled batch that reports progress (a few seconds of the
#: posture law on two cores)
CHUNK_WORK = 40_000_000


def chunk_rows(n_steps: int, threads: int | None) -> int:
    """Rows of one chunk of a batch of runs of ``n_steps``: about :data:`CHUNK_WORK` of work,
    whole blocks, and at least two blocks for each thread."""
    import numba

    nt = numba.get_num_threads() if threads is None else max(1, int(threads))
    per = -(-CHUNK_WORK // max(n_steps, 1))
    return max(2 * nt * B.BLOCK, -(-per // B.BLOCK) * B.BLOCK)


class BatchProgress:
    """Progress lines of a long batch on stderr (:class:`mipctl.progress.Progress`, prefix
    ``mipctl batch``): with ``progress=True`` from the start; with ``None`` only once the batch
    is going to take :data:`LONG` seconds or more (elapsed + ETA); with False none."""

    #: seconds from which a batch run with ``progress=None`` reports
    LONG = 15.0

    def __init__(self, total: int, unit: str, progress: bool | None) -> None:
        self.p = Progress(total, "mipctl batch", unit, enabled=progress is True)
        self.auto = progress is None

    def to(self, done: int) -> None:
        """``done`` items of the total are finished."""
        p = self.p
        if done <= p.done:
            return
        if self.auto and not p.enabled:
            elapsed = time.perf_counter() - p.t0
            p.enabled = elapsed * p.total / done >= self.LONG
        p.update(done - p.done)


def _nan_tails(traj: np.ndarray, ttrq: np.ndarray, te: np.ndarray, record_every: int) -> None:
    """NaN in the samples after each run stopped (the loop records the running rows only)."""
    first_unwritten = te.astype(np.int64) // record_every + 1
    for i in np.flatnonzero(first_unwritten < traj.shape[1]):
        traj[i, first_unwritten[i]:] = np.nan
        ttrq[i, first_unwritten[i]:] = np.nan


def _times(spec: LoopSpec, out) -> dict[str, np.ndarray]:
    """Metric times [s] from the loop's step counters."""
    dt = spec.dt
    O = out.O
    code = O[B.O_STATUS].astype(np.int64)
    te = O[B.O_TE]
    reach = out.reach.T
    last = out.last.T
    t_reach = np.where(reach >= 0, reach * dt, np.nan)
    # settled from the step after the last one outside (from 0 if never outside); only for runs
    # that ended "ok" and were inside at the end
    settled = (code[:, None] == 0) & (last < te[:, None])
    t_settle = np.where(settled, np.where(last >= 0, (last + 1) * dt, 0.0), np.nan)
    rp, lp = O[B.O_REACH_POSE], O[B.O_LAST_POSE]
    t_reach_pose = np.where(rp >= 0, rp * dt, np.nan)
    t_settle_pose = np.where((code == 0) & (lp < te), np.where(lp >= 0, (lp + 1) * dt, 0.0), np.nan)
    return {"code": code, "t_end": te * dt, "t_reach": t_reach, "t_settle": t_settle,
            "t_reach_pose": t_reach_pose, "t_settle_pose": t_settle_pose}


def _disarm(spec: LoopSpec, O) -> dict[str, np.ndarray] | None:
    """The robot's last disarm per run: time [s] (NaN: none) and reason name."""
    if spec.robot is None:
        return None
    k = O[B.O_DIS_K]
    t = np.where(k >= 0, k * spec.dt * spec.hold, np.nan)
    return {"t": t, "reason": np.array([reason_name(c) for c in O[B.O_DIS_WHY]], dtype=object).astype(str)}


def _batch_result(spec: LoopSpec, out, wall: float) -> BatchResult:
    tm = _times(spec, out)
    O = out.O
    G = final_goals(spec.events, spec.G, O[B.O_TE])   # (the goal in force at the end)
    t = None
    if out.traj is not None:
        t = np.arange(out.traj.shape[1]) * spec.dt * spec.record_every
    test = out.test
    return BatchResult(out.final, tm["code"].astype(np.int8), tm["t_end"], O[B.O_CONV] > 0.5, G,
                       spec.tolerances, tm["t_reach"], tm["t_settle"], spec.pose_tol, tm["t_reach_pose"],
                       tm["t_settle_pose"], O[B.O_PEAK_A].copy(), O[B.O_PEAK_T].copy(), O[B.O_INT_T2].copy(),
                       np.maximum(O[B.O_TV_R], O[B.O_TV_L]), t, out.traj, out.ttrq, spec.meta, wall,
                       None if test is None else test[..., :7], None if test is None else test[..., 7:9],
                       None if test is None else test[..., 9], _disarm(spec, O))


def _result(spec: LoopSpec, out, wall: float) -> Result:
    """One run: the recorded samples up to the stop, and the state where it stopped."""
    b = _batch_result(spec, out, wall)
    status = STATUS_NAMES[int(b.status_code[0])]
    te_step = int(round(b.t_end[0] / spec.dt))
    n_rec = te_step // spec.record_every + 1
    t = np.arange(n_rec) * spec.dt * spec.record_every
    states = out.traj[0, :n_rec]          # views of the loop's fresh buffers
    torques = out.ttrq[0, :n_rec]
    rec = None if out.test is None else out.test[0, :n_rec]   # estimate, duty, safety state
    if status != "ok" and te_step % spec.record_every:
        # keep the state at which the run stopped (between two records)
        t = np.append(t, te_step * spec.dt)
        states = np.vstack([states, out.final[0]])
        torques = np.vstack([torques, [np.nan, np.nan]])
        if rec is not None:
            rec = np.vstack([rec, np.full(rec.shape[1], np.nan)])
    metrics = b.row(0)
    metrics["final_state"] = out.final[0].tolist()
    meta = spec.meta
    if b.disarm is not None:
        dis = {"t": float(b.disarm["t"][0]), "reason": str(b.disarm["reason"][0])}
        meta = {**meta, "disarm": dis if np.isfinite(dis["t"]) else None}
    if rec is None:
        return Result(t, states, torques, None, None, status, float(b.t_end[0]), meta, metrics)
    return Result(t, states, torques, None, None, status, float(b.t_end[0]), meta, metrics, rec[:, :7], rec[:, 7:9],
                  rec[:, 9])
