"""``t_star``: the minimum time of a manoeuvre, cached per input (for tables)."""

from __future__ import annotations

import functools

import numpy as np

from .bounds import PlanFailed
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


def t_star(x0, goal=(0.0, 0.0, 0.0), torque_limit: float = 1.5, alpha_limit: float = 0.35,
           v_max: float = 1.5, omega_max: float = 3.0, *, N: int = 60, substeps: int = 6,
           starts: int = 3, motor=None) -> float | None:
    """T* [s] of :func:`min_time` from ``x0`` to ``goal`` with these bounds (Table 2
    parameters; the best of ``starts`` warm starts), or ``None`` when the planner finds no plan (IPOPT fails or the
    consistency check does not pass).  ``motor``: a :class:`mipctl.actuators.DCMotor` whose
    voltage and current limits bound the torque too (:func:`min_time`).  Bad input raises
    :class:`~mipctl.plan.PlanError`.

    Cached per input (rounded to 12 digits): a table that asks again for the same scenario
    does not solve again.

    >>> t_star((0, 0, 0, 0, 0, 0, 0), (0, 0, 1.0), N=20, starts=1) == t_star([0, 0, 0, 0, 0, 0, 0], [0, 0, 1.0], N=20, starts=1)
    True
    """  # noqa: E501 - a doctest line, kept as it is
    key = lambda a: tuple(round(float(v), 12) for v in np.asarray(a, dtype=float).ravel())  # noqa: E731
    mk = None
    if motor is not None:
        from dataclasses import asdict

        mk = tuple(sorted(asdict(motor).items()))
    return _t_star(key(x0), key(goal), key((torque_limit, alpha_limit, v_max, omega_max)), N, substeps, starts, mk)
