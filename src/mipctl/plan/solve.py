"""``min_time``: the minimum-time manoeuvre from a state to a goal pose at rest."""

from __future__ import annotations

import math
import time

import numpy as np

from ..errors import MipctlError
from ..limits import check_memory
from ..params import Params
from .bounds import Bounds, PlanError, PlanFailed, check_x0, goal_state
from .result import Plan
from .transcription import transcription
from .warmstart import POSTURE_STARTS, posture_guess, resample_plan

__all__ = ["min_time", "CONSISTENCY_TOL", "BYTES_PER_STEP", "check_size"]

#: the dynamic-consistency requirement: re-integration reproduces each next node within this
CONSISTENCY_TOL = 1e-4
#: memory of the NLP per RK4 step of the grid (N intervals x substeps): CasADi's expression graph,
#: its derivatives and IPOPT's solver, measured by ``python benchmarks/plan_size.py``
#: (benchmarks/results/plan_size.json: 1.15-1.22 MB per step from N x substeps = 120 to 5760)
BYTES_PER_STEP = 1.25e6


def _positive_int(val, name: str, least: int) -> int:
    if isinstance(val, bool) or not isinstance(val, (int, np.integer)) or val < least:
        raise PlanError(f"{name} = {val!r}: must be an integer >= {least}")
    return int(val)


def check_size(N: int, substeps: int, names: tuple[str, str] = ("N", "substeps"),
               error: type[MipctlError] = PlanError) -> None:
    """Refuse a grid of ``N`` intervals of ``substeps`` RK4 steps whose NLP would not fit in
    memory (:func:`mipctl.limits.check_memory`, :data:`BYTES_PER_STEP` per step), before CasADi
    builds anything.

    Parameters
    ----------
    N, substeps : intervals of the plan's grid and RK4 steps per interval
    names : how the caller calls N and substeps in the message (e.g. the CLI's options)
    error : the error raised (:class:`PlanError` by default)

    Raises
    ------
    error
        saying the estimate [bytes] and the available memory.
    """
    steps = N * substeps
    check_memory(BYTES_PER_STEP * steps, f"{names[0]} = {N} with {names[1]} = {substeps} ({steps:.3g} RK4 steps): "
                 "the plan's NLP", f"use fewer {names[0]} or {names[1]}", error)


def min_time(x0, goal=(0.0, 0.0, 0.0), torque_limit: float = Bounds.torque_limit,
             alpha_limit: float = Bounds.alpha_limit, v_max: float = Bounds.v_max,
             omega_max: float = Bounds.omega_max, *, alpha_dot_max: float = Bounds.alpha_dot_max,
             motor=None, params: Params | None = None,
             N: int = 60, substeps: int = 6, wrap: bool = True, warm_start="posture", starts: int = 1,
             alpha_ramp: int = 0,
             reg: float = 1e-4, reg_omega: float = 0.0, max_iter: int = 1000, max_wall_time: float = 60.0,
             tol: float = 1e-8, raise_on_failure: bool = True, verbose: bool = False) -> Plan:
    """Minimum-time trajectory of the complete model from ``x0`` to ``goal`` at rest.

    Multiple shooting (see :mod:`mipctl.plan.transcription`): N intervals of h = T/N with T
    free, torques held over each interval, ``substeps`` RK4 steps of the shared kernel per
    interval; the bounds hold at every node.

    Parameters
    ----------
    x0 : start state (x, y, θ, α, α̇, v, θ̇), inside the bounds
    goal : goal pose (x_d, y_d, θ_d); the plan ends there upright at rest (α = α̇ = v = θ̇ = 0)
    torque_limit, alpha_limit, v_max, omega_max : |τ_r|, |τ_l| ≤ torque_limit [N m],
        |α| ≤ alpha_limit [rad], |v| ≤ v_max [m/s], |θ̇| ≤ omega_max [rad/s]
    alpha_dot_max : optional |α̇| bound [rad/s] (not one of the task's bounds; default none)
    motor : a :class:`mipctl.actuators.DCMotor`: the motors' voltage limit at its battery
        voltage (the torque a full duty makes falls with wheel speed, :meth:`Bounds.with_motor`)
        and its current limit, on top of ``torque_limit`` (default None: torque bounds only)
    params : physical parameters (Table 2 by default)
    N, substeps : intervals and RK4 steps per interval
    wrap : plan to the representative of θ_d modulo 2π nearest to x0's heading (default);
        ``False``: to θ_d exactly as given
    warm_start : "posture" (a posture-controller run, :func:`mipctl.simulate`) or a
        :class:`Plan` (e.g. one on a coarser grid), resampled on this grid
    starts : with "posture", the number of warm starts (posture gain sets of
        :data:`~mipctl.plan.warmstart.POSTURE_STARTS`, 1 to 4); the plan with the least T
        among the successful solves is returned (IPOPT finds local optima: T is the best
        one found, an upper bound on the true minimum)
    alpha_ramp : 0 (default): x0 must respect the tilt bound; k > 0: x0 may start tilted
        beyond it (up to π/2) and the bound is relaxed at the first k intervals, linearly from
        1.02 |α0| at the start down to alpha_limit at node k (a tracker planning with a margin
        from a tilted start)
    reg_omega : weight ε_ω of a yaw-rate term ε_ω·h·Σθ̇²/ω_max² (default 0: pure minimum
        time; see :mod:`mipctl.plan.transcription`)
    reg : weight ε of the energy term ε·h·Σ|U|²/τ_max² added to T (T moves by less than
        2ε·T; a tracker may ask for a larger ε to get smoother torques off the critical path)
    max_iter, max_wall_time, tol : IPOPT's limits and tolerance
    raise_on_failure : raise :class:`PlanFailed` (one line, IPOPT's status) when IPOPT fails
        or the consistency check does not pass; ``False`` returns the plan with
        ``success = False`` instead

    Returns
    -------
    Plan

    Examples
    --------
    >>> import math
    >>> p = min_time([0, 0, 0, 0, 0, 0, 0], (0, 0, math.pi / 2), N=20)   # turn in place by 90°
    >>> p.success, round(p.T, 2), p.consistency_error() < 1e-4
    (True, 0.55, True)
    """
    bounds = _bounds(Bounds(torque_limit, alpha_limit, v_max, omega_max, alpha_dot_max), motor)
    params = params if params is not None else Params.paper()
    if not isinstance(params, Params):
        raise PlanError(f"params {params!r}: must be a mipctl.Params")
    N = _positive_int(N, "N", 4)
    substeps = _positive_int(substeps, "substeps", 1)
    check_size(N, substeps)
    _check_weights(reg=reg, reg_omega=reg_omega)
    alpha_ramp = _positive_int(alpha_ramp, "alpha_ramp", 0)
    s0, alpha_nodes = _start(x0, bounds, N, alpha_ramp)
    xf = goal_state(goal, float(s0[2]), wrap=bool(wrap))
    guesses = _guesses(warm_start, starts, s0, goal, xf, N, params)
    t_all = time.perf_counter()
    nlp = transcription(params, N, substeps, motor=bool(np.isfinite(bounds.motor_stall)))
    plan = _best_plan(nlp, guesses, s0, xf, np.asarray(goal, dtype=float), bounds, N, substeps, params,
                      dict(max_iter=max_iter, max_wall_time=max_wall_time, tol=tol, verbose=verbose,
                           alpha_nodes=alpha_nodes, reg=reg, reg_omega=reg_omega), bool(wrap), alpha_ramp)
    plan.meta["total_wall_time_s"] = time.perf_counter() - t_all
    if not plan.success and raise_on_failure:
        raise PlanFailed(f"min_time: no plan from x0 = {np.round(s0, 4).tolist()} to goal = "
                         f"{np.asarray(goal, float).round(4).tolist()}: {plan.status}", plan)
    return plan


def _best_plan(nlp, guesses: list, s0: np.ndarray, xf: np.ndarray, goal: np.ndarray, bounds: Bounds, N: int,
               substeps: int, params: Params, solve: dict, wrap: bool, alpha_ramp: int) -> Plan:
    """Solve the NLP from each warm start; the plan of least T among the successful ones (else
    the first), with every start's outcome in ``meta["starts"]``."""
    best, tried = None, []
    for source, make in guesses:
        t_start = time.perf_counter()
        T0, X0, U0 = make()
        t_guess = time.perf_counter() - t_start
        out = nlp.solve(s0, xf, bounds, T0, X0, U0, **solve)
        plan = Plan(out.T, np.linspace(0.0, out.T, N + 1), out.states, out.torques, s0,
                    goal, bounds, substeps, params, out.status, out.success,
                    {"iterations": out.iterations, "solve_time_s": out.solve_time, "guess_time_s": t_guess,
                     "wall_time_s": time.perf_counter() - t_start, "warm_start": source, "T_guess": T0,
                     "reg": solve["reg"], "reg_omega": solve["reg_omega"], "wrap": wrap,
                     "max_defect": out.max_defect, "alpha_ramp": alpha_ramp})
        _check_consistency(plan)
        tried.append({"warm_start": source, "T": plan.T, "status": plan.status, "success": plan.success})
        if best is None or (plan.success and (not best.success or plan.T < best.T)):
            best = plan
    best.meta["starts"] = tried
    return best


def _check_weights(**weights: float) -> None:
    """Refuse a weight of the cost that is not a finite number >= 0."""
    for name, val in weights.items():
        if isinstance(val, bool) or not (isinstance(val, (int, float)) and np.isfinite(val) and val >= 0):
            raise PlanError(f"{name} = {val!r}: must be a finite number >= 0")


def _bounds(bounds: Bounds, motor) -> Bounds:
    """``bounds`` with the limits of ``motor`` (a :class:`~mipctl.actuators.DCMotor`) on top, if any."""
    if motor is None:
        return bounds
    from ..actuators import DCMotor

    if not isinstance(motor, DCMotor):
        raise PlanError(f"motor {motor!r}: must be a mipctl.actuators.DCMotor or None")
    return bounds.with_motor(motor)


def _start(x0, bounds: Bounds, N: int, alpha_ramp: int) -> tuple[np.ndarray, np.ndarray | None]:
    """The checked start state and the tilt bound of each node (None: ``bounds.alpha_limit``
    throughout; with ``alpha_ramp`` = k > 0, relaxed at the first k intervals, linearly from
    1.02 |α0| down to the limit)."""
    if alpha_ramp > N:
        raise PlanError(f"alpha_ramp = {alpha_ramp}: must be at most N = {N}")
    if not alpha_ramp:
        return check_x0(x0, bounds), None
    from dataclasses import replace

    s0 = check_x0(x0, replace(bounds, alpha_limit=math.pi / 2 - 1e-9))
    extra = max(0.0, 1.02 * abs(float(s0[3])) - bounds.alpha_limit)
    return s0, bounds.alpha_limit + extra * np.clip(1.0 - np.arange(N + 1) / alpha_ramp, 0.0, 1.0)


def _guesses(warm_start, starts, s0: np.ndarray, goal, xf: np.ndarray, N: int, params: Params) -> list:
    """The warm starts to solve from: (name, function returning (T0, X0, U0)) pairs."""
    if isinstance(warm_start, Plan):
        if starts != 1:
            raise PlanError(f"starts = {starts!r}: only with warm_start='posture'")
        return [("plan", lambda: resample_plan(warm_start, N))]
    if isinstance(warm_start, str) and warm_start == "posture":
        starts = _positive_int(starts, "starts", 1)
        if starts > len(POSTURE_STARTS):
            raise PlanError(f"starts = {starts}: must be at most {len(POSTURE_STARTS)}")
        return [(f"posture{'' if g is None else ' ' + str(g)}",
                 lambda g=g: posture_guess(s0, np.asarray(goal, dtype=float), xf, N, params, g))
                for g in POSTURE_STARTS[:starts]]
    raise PlanError(f"warm_start {warm_start!r}: must be 'posture' or a Plan")


def _check_consistency(plan: Plan) -> None:
    """A successful solve passes only if re-integration reproduces each next node within
    :data:`CONSISTENCY_TOL`; else it is marked failed, with the error in its status."""
    if not plan.success:
        return
    err = plan.consistency_error()
    plan.meta["consistency_error"] = err
    if not err <= CONSISTENCY_TOL:
        plan.success = False
        plan.status = f"consistency check failed ({err:.2e} > {CONSISTENCY_TOL:g})"
