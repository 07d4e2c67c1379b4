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
from .params import Params
from .realism import Realism

__all__ = ["simulate", "Result", "SimulationError", "check_state", "CSV_COLUMNS", "removed_keyword"]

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


def removed_keyword(kw: dict[str, Any], where: str) -> None:
    """Raise a :class:`SimulationError` for the first keyword of ``kw`` (removed or unknown)."""
    for k in kw:
        hint = _REMOVED.get(k)
        if hint:
            raise SimulationError(f"{k}: not a keyword of {where} any more; {hint}")
        raise SimulationError(f"{k}: unknown keyword of {where}")


def simulate(
    x0,
    *,
    model="full",
    controller: "str | Callable" = "paper",
    goal=None,
    duration: float = 20.0,
    dt: float = 1e-3,
    control_period: float | None = None,
    realism: Realism | None = None,
    params: Params | None = None,
    controller_params: Params | None = None,
    method: str = "rk4",
    record_every: int = 1,
    compiled: bool | None = None,
    rtol: float = 1e-10,
    atol: float = 1e-12,
    **removed: Any,
) -> Result:
    """Simulate the closed loop from ``x0``.

    Parameters
    ----------
    x0 : 7 numbers (x, y, θ, α, α̇, v, θ̇), |α| < π/2
    model : "full" (default), "paper", "mujoco", or a plant object (see
        :class:`~mipctl.engine.ClosedLoop`)
    controller : "paper" (default: the paper's integrated controller (28) with Table 3 gains),
        another name ("posture", "lqr", "pathak", "nmpc", ...), a controller object, or any
        callable ``(t, state) -> (τ_r, τ_l)``
    goal : (x_d, y_d, θ_d): the goal of a controller given by name (or replacing a built-in
        controller's goal), and the reference of the metrics
    duration, dt : horizon and RK4 step [s] (the duration a whole multiple of dt)
    control_period : sample-and-hold period [s] (a whole multiple of dt); None = continuous
    realism : a :class:`~mipctl.Realism` (sensor noise, sampling, delay, torque limit,
        friction, mismatch); None = the ideal loop
    params : plant parameters for a model given by name (Table 2 by default)
    controller_params : parameters a controller given by name is built on (default ``params``)
    method : "rk4" (fixed step) or "adaptive" (SciPy DOP853, the accuracy reference; needs
        continuous control)
    record_every : keep every n-th step
    compiled : force (True) or forbid (False) the compiled loop; default: when possible

    Returns
    -------
    Result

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
    removed_keyword(removed, "simulate")
    if isinstance(model, (list, tuple)):
        raise SimulationError("model: one run takes one plant (lists are for simulate_batch)")
    loop = ClosedLoop(model, controller, realism, params=params, controller_params=controller_params)
    return loop.response(check_state(x0), duration, dt, goal=goal, control_period=control_period, method=method,
                         record_every=record_every, compiled=compiled, rtol=rtol, atol=atol)
