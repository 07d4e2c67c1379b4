"""Initial guesses for the planner: a posture-controller run, or an earlier plan.

The posture controller (``docs/posture.md``) reaches any goal pose within the bounds, so its
closed-loop run is a feasible-looking path in the right homotopy class (which way round it
turns, whether it backs up); the NLP then shortens it.  The run is simulated with
:func:`mipctl.simulate` on the complete model (continuous loop, dt = 10 ms: a guess needs no
more) and resampled on the plan's grid over its time to 1 cm/1° (the whole run if it never
gets there).
"""

from __future__ import annotations

import numpy as np

from ..metrics import pose_settle_time
from ..params import Params

__all__ = ["posture_guess", "resample_plan", "POSTURE_STARTS"]

GUESS_DT = 0.01
GUESS_DURATION = 16.0   # the posture controller settles within 13.5 s on the 1000-run random set
#: posture gain sets of the successive warm starts (``min_time(..., starts=k)`` tries the
#: first k): the defaults, a harder-braking profile, and a wide forward/backward blend —
#: they lead IPOPT to different local optima (which way round, forward or backward)
POSTURE_STARTS = (None, {"a_max": 1.2, "v_sat": 0.6}, {"kappa": 1.0}, {"kappa": 0.0})


def _settle_time(t: np.ndarray, states: np.ndarray, xf: np.ndarray) -> float:
    """First time from which the run stays within 1 cm and 1° of the goal (the package's
    pose rule, :func:`mipctl.metrics.pose_settle_time`); the last time if never."""
    ts = pose_settle_time(t, states, xf)
    return float(t[-1]) if ts is None else ts


def posture_guess(x0: np.ndarray, goal, xf: np.ndarray, N: int, params: Params,
                  gains: dict | None = None) -> tuple[float, np.ndarray, np.ndarray]:
    """(T0, X (N+1, 7), U (N, 2)) from a posture-controller run (with ``gains``) from ``x0``
    to ``goal``.

    The run's heading is continuous; a ramp in time moves its end onto the plan's final
    heading ``xf[2]`` if the controller went round the other way.
    """
    from ..controllers import get_controller
    from ..simulate import simulate   # the closed-loop runner sits above the planner's core

    opts = {"params": params, "goal": tuple(goal)}
    if gains is not None:
        opts["gains"] = gains
    res = simulate(x0, model="full", controller=get_controller("posture", **opts), goal=tuple(goal), params=params,
                   duration=GUESS_DURATION, dt=GUESS_DT)
    T0 = max(_settle_time(res.t, res.states, xf), 0.2)
    tk = np.linspace(0.0, T0, N + 1)
    X = np.column_stack([np.interp(tk, res.t, res.states[:, i]) for i in range(7)])
    X[:, 2] += (xf[2] - X[-1, 2]) * tk / T0
    tm = 0.5 * (tk[1:] + tk[:-1])
    U = np.column_stack([np.interp(tm, res.t, res.torques[:, j]) for j in range(2)])
    return T0, X, U


def resample_plan(plan, N: int) -> tuple[float, np.ndarray, np.ndarray]:
    """(T, X, U) of an earlier plan on a grid of N intervals (linear in time)."""
    tk = np.linspace(0.0, plan.T, N + 1)
    X = np.column_stack([np.interp(tk, plan.t, plan.states[:, i]) for i in range(7)])
    tm = 0.5 * (tk[1:] + tk[:-1])
    idx = np.clip(np.searchsorted(plan.t, tm, side="right") - 1, 0, len(plan.torques) - 1)
    return float(plan.T), X, plan.torques[idx].copy()
