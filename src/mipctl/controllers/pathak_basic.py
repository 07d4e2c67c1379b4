"""Baseline, basic (the first pathak baseline, kept as ``pathak-basic``; :mod:`mipctl.controllers.pathak`
is the completed design): the two-level partial-feedback-linearisation controller of Pathak, Franch &
Agrawal (2005), "Velocity and position control of a wheeled inverted pendulum by partial
feedback linearization", IEEE Trans. Robotics 21(3) — switching.

Reconstructed from its structure as the paper under study describes it (§1: "separate two
level controllers ... one for tracking orientation and heading speed and the other for
position control ... the final orientation is achieved through an in place rotation using
another controller"); the gains and the exact laws of the 2005 paper are not transcribed.

Level 1 — partial feedback linearisation of the paper's model (eq. (5), the model of Pathak
et al.): θ̈ = u1, α̈ = u2, and

* heading tracking: ``u1 = −k1 wrap(θ − θ_ref) − k2 θ̇``;
* speed tracking through the pitch ("pedalling", §3.3 of the paper under study):
  ``α_ref = α_max tanh(k_v (v_ref − v)/α_max)``, ``u2 = −k3 (α − α_ref) − k4 α̇``.

Level 2 — position control, in the goal frame, with two modes (latched with hysteresis; the
mode is internal state):

* *drive*: θ_ref points the robot's axis at the goal, forward or backward whichever is closer
  (θ_ref = bearing folded by π, as in (16)), ``v_ref = v_max tanh(k_p d / v_max)`` with ``d``
  the distance to go along the heading;
* *rotate in place* once within ``r_in`` and slower than ``v_stop`` (back to *drive* beyond
  ``r_out``):
  θ_ref = θ_d, ``v_ref = k_p d`` holds the position along the heading.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .._kernels import laws as KL
from ..params import Params
from . import register_controller
from .base import Controller, ControllerError, GoalFrame, place_goal
from .common import gains_dict, make_gains
from ..fields import check_fields

__all__ = ["PathakBasicController", "PathakBasicGains"]


@dataclass(frozen=True)
class PathakBasicGains:
    k1: float = 4.0        # heading P [1/s²]
    k2: float = 4.0        # heading D [1/s]
    k3: float = 200.0      # pitch P [1/s²]
    k4: float = 28.0       # pitch D [1/s]
    k_v: float = 0.4       # speed error -> pitch reference [rad s/m]
    alpha_max: float = 0.3  # [rad]
    k_p: float = 0.8       # distance -> speed [1/s]
    v_max: float = 1.0     # [m/s]
    r_in: float = 0.005    # [m]
    r_out: float = 0.05    # [m]
    v_stop: float = 0.01   # [m/s] rotate only once nearly stopped

    def __post_init__(self) -> None:
        check_fields(self, "", ControllerError)


class PathakBasicController(Controller):
    """Two-level PFL controller with a final in-place rotation (switching).

    >>> c = PathakBasicController(goal=(1.0, 0.0, 0.0))
    >>> c(0.0, [0, 0, 0, 0.0, 0, 0, 0]).shape
    (2,)
    """

    name = "pathak-basic"
    law = "pathak-basic"

    def __init__(self, params: Params | None = None, goal=(0.0, 0.0, 0.0),
                 gains: "PathakBasicGains | dict | None" = None, **kw: float) -> None:
        self.params = params if params is not None else Params.paper()
        self.gains = make_gains(PathakBasicGains, "pathak-basic", gains, **kw)
        self.frame = GoalFrame(goal)
        self.reset()

    def law_params(self) -> np.ndarray:
        g = self.gains
        C = np.zeros(KL.PK_N)
        C[0:10] = self.params.as_array()
        place_goal(C, self.law, self.goal)
        for idx, val in ((KL.PK_K1, g.k1), (KL.PK_K2, g.k2), (KL.PK_K3, g.k3), (KL.PK_K4, g.k4),
                         (KL.PK_KV, g.k_v), (KL.PK_AMAX, g.alpha_max), (KL.PK_KP, g.k_p),
                         (KL.PK_VMAX, g.v_max), (KL.PK_RIN, g.r_in), (KL.PK_ROUT, g.r_out),
                         (KL.PK_VSTOP, g.v_stop)):
            C[idx] = val
        return C

    def describe(self) -> dict[str, Any]:
        return {"name": self.name, "goal": self.goal.tolist(), "gains": gains_dict(self.gains),
                "switching": True, "reconstructed": True}


def _factory(params: Params | None = None, goal=(0.0, 0.0, 0.0), gains=None, **kw) -> PathakBasicController:
    return PathakBasicController(params=params, goal=goal, gains=gains, **kw)


register_controller("pathak-basic", _factory)
