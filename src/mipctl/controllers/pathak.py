"""Baseline: the two-level partial-feedback-linearisation controller of Pathak, Franch &
Agrawal (2005), "Velocity and position control of a wheeled inverted pendulum by partial
feedback linearization", IEEE Trans. Robotics 21(3), with the robustness an engineer would
add: disturbance observers on both PFL channels, integral action with anti-windup (off by
default, see below) and a final-heading phase without a mode.

What comes from the 2005 design (as the paper under study describes it, §1 and §3.3; the
2005 paper's own equations and gains are not transcribed in this repository): partial
feedback linearisation of the paper's model (5) — Pathak et al.'s model — which makes
θ̈ = u1 and α̈ = u2 exactly (:func:`mipctl._kernels.dynamics.pfl_torques`, ``extra = 0``);
a first level that tracks a heading and a speed, the speed through the pitch ("pedalling":
the tilt reference is a saturated function of the speed error, so that |α| stays bounded);
a second level that gives the first its references from the position, driving the axis to
the goal and turning to the goal heading there.  What is ours: the gains, the speed profile,
the observers, the integrators and the blend of the second level.

Level 1 (the kernel :func:`mipctl._kernels.laws.pathak_controller`)::

    u1 = −k1 e_θ − k2 θ̇ − k_i ξ_θ − ŵ_θ,                  ξ̇_θ = e_θ
    α_ref = α_max tanh((k_v e_v + k_iv ξ_v)/α_max),       ξ̇_v = e_v = v_ref − v
    u2 = −k3 (α − α_ref) − k4 α̇ − ŵ_α

ŵ_θ, ŵ_α: the posture controller's disturbance observers
(:func:`mipctl._kernels.laws.disturbance_observer`) on θ̈ = u1 + w_θ and α̈ = u2 + w_α, bandwidth
``l_dob``: they cancel what (5) leaves out — the wheels' Coulomb friction, the ±20 % parameter
mismatch, the terms of the complete model.  Without them the pitch/speed loop under
``Realism()`` hunts ±10 cm about the goal with a period of about 5 s (the basic design does the
same), and the friction's yaw torque leaves the heading off.  The integrators (PID heading, PI
speed; **anti-windup: conditional integration near the goal and clamping**, |ξ_θ| ≤ ``xi_th_max``,
|ξ_v| ≤ ``xi_v_max``, held while a wheel saturates) are kept but off (k_i = k_iv = 0): with the
observers they only slowed the final heading (wound up during the approach) and made it hunt.

Level 2 (:func:`mipctl._kernels.laws.approach_errors`, in the goal frame): ``v_ref = φ(d)``,
the posture controller's speed profile of the distance to go along the heading, and
Astolfi's go-to-pose heading error far away blended to the goal heading error within about
ε = 5 mm (3 cm left a lateral offset of about 1.4 cm) — the 2005 design's in-place rotation,
here without a latch on an exact position, so that it happens wherever friction stops the robot.

Numbers and the tuning that led to these gains: ``docs/baselines.md``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .._kernels import laws as KL
from ..fields import check_fields
from ..params import Params
from . import register_controller
from .base import Controller, ControllerError, GoalFrame, place_goal
from .common import gains_dict, make_gains

__all__ = ["PathakController", "PathakGains"]


@dataclass(frozen=True)
class PathakGains:
    """Gains of :class:`PathakController`.

    k1 [1/s²], k2 [1/s], k_i [1/s³] : heading PID (on θ̈ = u1)
    k3 [1/s²], k4 [1/s] : pitch PD (on α̈ = u2)
    k_v [rad s/m], k_iv [rad/m], alpha_max [rad] : speed PI to the tilt reference, its bound
    k_p [1/s], a_max [m/s²], v_max [m/s] : the speed profile φ (slope, braking demand, cruise)
    h : weight of the direction of approach (Astolfi's −k_β/k_α)
    eps [m] : radius of the blend to the goal heading
    r_int [m] : radius within which the integrators integrate
    xi_th_max [rad s], xi_v_max [m] : bounds of the integrators (anti-windup by clamping)
    tau_max [N m] : the torque limit of each wheel (the command is limited to it)
    l_dob [1/s] : bandwidth of the disturbance observers (0: none); w_max [rad/s²] their clamp
    """

    k1: float = 16.0
    k2: float = 6.0
    k_i: float = 0.0
    k3: float = 200.0
    k4: float = 28.0
    k_v: float = 0.4
    k_iv: float = 0.0
    alpha_max: float = 0.3
    k_p: float = 0.8
    a_max: float = 0.6
    v_max: float = 1.5
    h: float = 0.3
    eps: float = 0.005
    r_int: float = 0.1
    xi_th_max: float = 1.0
    xi_v_max: float = 0.5
    tau_max: float = 1.5
    l_dob: float = 120.0
    w_max: float = 20.0

    def __post_init__(self) -> None:
        check_fields(self, "", ControllerError, zero_ok=("h", "l_dob", "k_i", "k_iv"))


class PathakController(Controller):
    """Two-level PFL controller with integral action and a blended final heading (module
    docstring).

    Parameters
    ----------
    params : Params or None
        The parameters the controller believes (None: Table 2).
    goal : (float, float, float)
        The goal pose (x_d [m], y_d [m], θ_d [rad]).
    gains : PathakGains or dict or None
        The gains (None: the defaults; a dict: overrides of them).
    **kw : float
        Single gains as keywords (``gains`` or these, each checked by PathakGains).

    Examples
    --------
    >>> c = PathakController(goal=(1.0, 0.0, 0.0))
    >>> c(0.0, [0, 0, 0, 0.0, 0, 0, 0]).shape
    (2,)
    """

    name = "pathak"
    law = "pathak"

    def __init__(self, params: Params | None = None, goal=(0.0, 0.0, 0.0),
                 gains: "PathakGains | dict | None" = None, **kw: float) -> None:
        self.params = params if params is not None else Params.paper()
        self.gains = make_gains(PathakGains, "pathak", gains, **kw)
        self.frame = GoalFrame(goal)
        self.reset()

    def law_params(self) -> np.ndarray:
        g = self.gains
        C = np.zeros(KL.PN_N)
        C[0:10] = self.params.as_array()
        place_goal(C, self.law, self.goal)
        for idx, val in ((KL.PN_K1, g.k1), (KL.PN_K2, g.k2), (KL.PN_KI, g.k_i), (KL.PN_K3, g.k3),
                         (KL.PN_K4, g.k4), (KL.PN_KV, g.k_v), (KL.PN_KIV, g.k_iv), (KL.PN_AMAX, g.alpha_max),
                         (KL.PN_KP, g.k_p), (KL.PN_ACC, g.a_max), (KL.PN_VMAX, g.v_max), (KL.PN_H, g.h),
                         (KL.PN_EPS, g.eps), (KL.PN_RINT, g.r_int), (KL.PN_XIT, g.xi_th_max),
                         (KL.PN_XIV, g.xi_v_max), (KL.PN_TMAX, g.tau_max),
                         (KL.PN_LDOB, g.l_dob), (KL.PN_WMAX, g.w_max)):
            C[idx] = val
        return C

    def describe(self) -> dict[str, Any]:
        return {"name": self.name, "goal": self.goal.tolist(), "gains": gains_dict(self.gains),
                "switching": False, "integral": True, "reconstructed": True}


def _factory(params: Params | None = None, goal=(0.0, 0.0, 0.0), gains=None, **kw) -> PathakController:
    return PathakController(params=params, goal=goal, gains=gains, **kw)


register_controller("pathak", _factory)
