"""``t_star``: the minimum time of a manoeuvre, cached per input (for tables)."""

from __future__ import annotations

import functools

import numpy as np

from .bounds import Bounds, PlanFailed
from .solve import min_time

__all__ = ["t_star"]


@functools.lru_cache(maxsize=4096)
def _t_star(x0: tuple, goal: tuple, bounds: tuple, N: int, substeps: int, starts: int,
            motor: tuple | None = None) -> float | None:
    from ..actuators import DCMotor

    try:
        plan = min_time(np.array(x0), np.array(goal), *bounds, N=N, substeps=substeps, starts=starts,
                        motor=None if motor is None else DCMotor(**dict(motor)))
    except PlanFailed:
        return None
    return float(plan.T)


def t_star(x0, goal=(0.0, 0.0, 0.0), torque_limit: float = Bounds.torque_limit,
           alpha_limit: float = Bounds.alpha_limit, v_max: float = Bounds.v_max, omega_max: float = Bounds.omega_max,
           *, N: int = 60, substeps: int = 6, starts: int = 3, motor=None) -> float | None:
    """T* [s]: the minimum time of :func:`min_time` from ``x0`` to ``goal`` (Table 2 parameters).

    Cached per input (rounded to 12 digits): a table that asks again for the same scenario
    does not solve again.

    Parameters
    ----------
    x0 : array_like, (7,)
        Start state (x, y, θ, α, α̇, v, θ̇).
    goal : (float, float, float)
        Goal pose (x_d [m], y_d [m], θ_d [rad]).
    torque_limit, alpha_limit, v_max, omega_max : float
        The bounds of :class:`~mipctl.plan.Bounds` (its defaults): |τ| [N m], |α| [rad],
        |v| [m/s], |θ̇| [rad/s].
    N, substeps : int
        Intervals of the plan and RK4 steps per interval (:func:`min_time`).
    starts : int
        Warm starts tried; the best plan counts.
    motor : DCMotor or None
        A motor whose voltage and current limits bound the torque too.

    Returns
    -------
    float or None
        T* [s], or None when the planner finds no plan (IPOPT fails or the consistency check
        does not pass).

    Raises
    ------
    PlanError
        Bad input.

    Examples
    --------
    >>> t_star((0, 0, 0, 0, 0, 0, 0), (0, 0, 1.0), N=20, starts=1) == t_star([0, 0, 0, 0, 0, 0, 0], [0, 0, 1.0], N=20, starts=1)
    True
    """  # noqa: E501 - a doctest line, kept as it is
    key = lambda a: tuple(round(float(v), 12) for v in np.asarray(a, dtype=float).ravel())  # noqa: E731
    mk = None
    if motor is not None:
        from dataclasses import asdict

        mk = tuple(sorted(asdict(motor).items()))
    return _t_star(key(x0), key(goal), key((torque_limit, alpha_limit, v_max, omega_max)), N, substeps, starts, mk)
