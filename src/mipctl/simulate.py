"""One closed-loop run: :func:`simulate`.

The default is the continuous-time loop the paper analyses: one ODE integrated with
fixed-step RK4, the controller evaluated at every RK4 stage; ``control_period`` samples the
controller and holds its output (zero-order hold), as a microcontroller would; a
:class:`~mipctl.Realism` adds sensor noise, delay, torque limits, wheel friction and
parameter mismatch.  The loop is :class:`mipctl.engine.ClosedLoop`'s: compiled for the
built-in controllers on the ODE models, NumPy otherwise, with the same results.  An adaptive
SciPy integrator (``method="adaptive"``) is the accuracy reference.
"""

from __future__ import annotations

from typing import Any, Callable

from .engine import CSV_COLUMNS, ClosedLoop, Result, SimulationError, check_state
from .engine.options import RunOptions, resolve_options
from .params import Params
from .realism import Realism

__all__ = ["simulate", "Result", "RunOptions", "SimulationError", "check_state", "CSV_COLUMNS"]


def simulate(
    x0,
    *,
    model="full",
    controller: "str | Callable" = "paper",
    goal=None,
    realism: Realism | None = None,
    params: Params | None = None,
    controller_params: Params | None = None,
    options: RunOptions | None = None,
    events=None,
    **run: Any,
) -> Result:
    """Simulate the closed loop from ``x0``.

    Parameters
    ----------
    x0 : array_like, (7,)
        Initial state (x, y, θ, α, α̇, v, θ̇) [m, m, rad, rad, rad/s, m/s, rad/s], |α| < π/2.
    model : str or plant object
        "full" (default), "paper", "mujoco", or a plant (see :class:`~mipctl.engine.ClosedLoop`).
    controller : str, Controller or callable
        "paper" (default: the paper's integrated controller (28) with Table 3 gains), another
        name ("posture", "lqr", "pathak", "nmpc", "plan"), a controller object, or any callable
        ``(t, state) -> (τ_r, τ_l)`` [N m].
    goal : array_like, (3,), optional
        (x_d [m], y_d [m], θ_d [rad]): the goal of a controller given by name (or replacing a
        built-in controller's goal), and the reference of the metrics.
    realism : Realism or str, optional
        The signal chain (:class:`~mipctl.Realism`: sensor noise, sampling, delay, torque
        limit, friction, mismatch, the robot as built); None: the ideal loop.
    params : Params, optional
        Plant parameters of a model given by name (Table 2 by default).
    controller_params : Params, optional
        Parameters a controller given by name is built on (default ``params``).
    options : RunOptions, optional
        How to run; or its fields as keywords (below), not both.
    events : list of Push and GoalChange, optional
        What happens during the run (:mod:`mipctl.engine.events`): a :class:`~mipctl.Push`
        (an impulse on the plant) or a :class:`~mipctl.GoalChange` (a new goal), each at the
        first step whose time is ≥ its ``t``; recorded in ``Result.meta["events"]``.
    **run
        Fields of :class:`~mipctl.RunOptions`: ``duration`` [s] (default 20), ``dt`` [s]
        (1e-3), ``control_period`` [s], ``method`` ("rk4" or "adaptive"), ``record_every``,
        ``compiled``, ``fastmath``, ``rtol``/``atol`` (adaptive), ``tolerances``,
        ``pose_tolerance``, ``stop_at_convergence``, ``convergence_tol``.

    Returns
    -------
    Result
        The recorded samples, the status ("ok", "fell", "diverged") and the run's metrics.

    Examples
    --------
    >>> r = simulate([1, -5, 0.3, -0.25, 0.25, 0.25, 0.25], duration=1.0)
    >>> r.status, r.states.shape
    ('ok', (1001, 7))
    >>> simulate([0] * 7, duration=1.0, stage="homing")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    mipctl.errors.SimulationError: stage: not a keyword of simulate any more; build the controller: ...
    """
    opts = resolve_options(options, run, "simulate")
    if isinstance(model, (list, tuple)):
        raise SimulationError("model: one run takes one plant (lists are for simulate_batch)")
    loop = ClosedLoop(model, controller, realism, params=params, controller_params=controller_params)
    return loop.response(check_state(x0), opts, goal=goal, events=events)
