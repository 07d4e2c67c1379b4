"""Minimum-time manoeuvres of the MIP on the complete model (CasADi + IPOPT).

* :func:`min_time` — the minimum-time trajectory from a state to a goal pose at rest under
  torque, tilt, speed and yaw-rate bounds (multiple shooting, free final time);
* :func:`t_star` — its final time T*, cached per input (``None`` when there is no plan), for
  tables such as the comparison's *time / T** column;
* :class:`Plan` — the result (grid, states, torques; consistency check, files, plot).

Method and numbers: ``docs/planning.md``.  Needs ``casadi`` (``pip install "mipctl[nmpc]"``).
"""

from .bounds import Bounds, PlanError, PlanFailed, goal_state
from .result import PLAN_COLUMNS, Plan
from .solve import CONSISTENCY_TOL, min_time
from .tstar import t_star

__all__ = ["min_time", "t_star", "Plan", "Bounds", "PlanError", "PlanFailed", "goal_state",
           "PLAN_COLUMNS", "CONSISTENCY_TOL"]
