"""A posture controller of our own: any goal pose (x_d, y_d, θ_d), one law, no switching.

Design and stability argument: ``docs/posture.md``.  Three parts:

1. **Kinematic posture law** (Aicardi, Casalino, Bicchi & Balestrino 1995) in the polar
   coordinates of the goal frame — distance ``e``, bearing ``γ`` of the goal seen from the
   robot, direction of approach ``δ`` — giving a desired speed and yaw rate::

       v_d = σ · φ(d),   d = e cosγ  (distance to go along the heading)
       ω_d = σ · [ w(e) · Ω(γ, δ) − (1 − w(e)) k_θ θ̃ ]
       Ω   = k_γ γ + γ1 cosγ sinγ (γ + h δ)/γ,   γ1 = φ(d)/d ∈ (0, k_ρ]

   ``φ`` is a speed profile (slope k_ρ at the goal, braking demand ≤ a_max, cruise ≤ v_max);
   ``σ ∈ (0, 1]`` scales (v_d, ω_d) jointly so that |ω_d| ≲ ω_max — a change of time scale
   along the kinematic paths, which leaves Aicardi's Lyapunov argument intact;
   ``Ω`` is blended smoothly (width κ in cosγ) with the same law written for the robot
   driven backwards, so the robot backs onto a goal behind it instead of turning round
   (and an overshoot at the goal does not make it spin); ``w(e) = e²/(e² + ε²)`` hands the
   last centimetres to heading regulation (θ̃ = heading error), where the bearing is
   undefined and dominated by sensor noise.

2. **Balance and speed/yaw-rate tracking** on the complete model: partial feedback
   linearisation by the exact inverse of the complete model (``pfl_torques`` with
   ``extra = 1``: θ̈ = u1, α̈ = u2), then::

       u1 = k_ω (ω_d − θ̇) − ŵ_θ
       u2 = −K_v sat(v − v_d) − K_α α − K_α̇ α̇ − ŵ_α

   with (K_p, K_v, K_α, K_α̇) the LQR gain of the linearised (p, v, α, α̇) subsystem, ṗ = v,
   and k_ρ = K_p/K_v, so that near the goal the longitudinal loop *is* that LQR.

3. **Observers** (internal state, advanced whenever the controller is called at a later
   time, cleared by :meth:`~PostureController.reset`): a disturbance observer on each of
   θ̈ = u1 + w_θ and α̈ = u2 + w_α, which estimates and cancels wheel friction and model
   error (matched disturbances), and a kinematic pose observer of (x, y, θ) driven by the
   measured v and θ̇, which filters position noise.

Vectorised: ``torque(t, state)`` accepts any batch shape (..., 7).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .._kernels import laws as KL
from .._kernels import pfl_torques
from .._kernels.laws import distance_to_go, posture_references, speed_profile
from ..models import FullModel
from ..params import Params
from . import register_controller
from .base import Controller, ControllerError, GoalFrame, place_goal
from .common import gains_dict, lqr_design, lqr_gain, make_gains
from ..fields import check_fields

__all__ = ["PostureController", "PostureGains", "pitch_velocity_model", "speed_profile"]


def pitch_velocity_model(params: Params) -> tuple[np.ndarray, np.ndarray]:
    """Linearised longitudinal subsystem after partial feedback linearisation.

    State (v, α, α̇), input u2 = α̈.  From :meth:`Model.linearize` (torque inputs) composed
    with the linearisation of the torque law :func:`~mipctl._kernels.dynamics.pfl_torques` at rest
    (central differences of the kernel; no formula retyped): τ = c_α α + c_u u2 per wheel.
    """
    A, B = FullModel(params).linearize()
    P = params.as_array()
    h = 1e-6

    def tau_sum(al, u2):
        tr, tl = pfl_torques(al, 0.0, 0.0, 0.0, 0.0, u2, P, 1.0)
        return tr + tl

    c_al = (tau_sum(h, 0.0) - tau_sum(-h, 0.0)) / (2 * h)
    c_u = (tau_sum(0.0, h) - tau_sum(0.0, -h)) / (2 * h)
    # rows of the torque-input model: α̈ (row 4) and v̇ (row 5); B columns act on τ_r and τ_l
    b_v = B[5, 0]  # dv̇/dτ_r (= dv̇/dτ_l)
    A_l = np.array([[0.0, A[5, 3] + b_v * c_al, 0.0],
                    [0.0, 0.0, 1.0],
                    [0.0, 0.0, 0.0]])
    B_l = np.array([[b_v * c_u], [0.0], [1.0]])
    return A_l, B_l


def _design_model(params: Params) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of the LQR design model (p, v, α, α̇), ṗ = v, input u2 = α̈
    (:func:`pitch_velocity_model` with the position)."""
    A_l, B_l = pitch_velocity_model(params)
    A4 = np.zeros((4, 4))
    A4[0, 1] = 1.0
    A4[1:, 1:] = A_l
    return A4, np.vstack([[0.0], B_l])


def _lqr(params: Params, g: "PostureGains") -> np.ndarray:
    """The LQR gain (K_p, K_v, K_α, K_α̇) of the design model with the gains' weights."""
    A4, B4 = _design_model(params)
    return lqr_gain(A4, B4, np.diag([g.q_p, g.q_v, g.q_alpha, g.q_alpha_dot]), np.array([[g.r_u]]))[0]


@dataclass(frozen=True)
class PostureGains:
    """Gains of :class:`PostureController` (defaults: ``docs/posture.md``).

    q_p, q_v, q_alpha, q_alpha_dot, r_u : LQR weights of (p, v, α, α̇) and u2 = α̈
    v_max [m/s], a_max [m/s²] : cruise speed and braking demand of the speed profile
    v_sat [m/s] : saturation of the velocity error (caps the lean the loop asks for)
    k_gamma [1/s], h : Aicardi's bearing gain and weight of the approach direction
    omega_max [rad/s] : yaw-rate scale of the joint scaling σ
    kappa : width (in cosγ) of the forward/backward blend (0: forward only)
    eps [m] : radius of the hand-over to heading regulation (0: Aicardi's law exactly)
    k_theta [1/s] : heading gain inside that radius
    k_omega [1/s] : yaw-rate loop gain
    l_dob [1/s] : bandwidth of the disturbance observers (0: none); w_max [rad/s²] clamp
    l_pose [1/s] : gain of the pose observer (0: use the measured pose)
    r_final [m] : radius of the final mode (0: none, the default): within it the bearing terms fade out over
        t_final [s] and the law holds the position along the heading and turns to the goal heading, until the
        distance exceeds final_hysteresis (> 1) × r_final (for a robot with a position fix: docs/robot.md)
    """

    q_p: float = 30.0
    q_v: float = 3.0
    q_alpha: float = 1.0
    q_alpha_dot: float = 0.1
    r_u: float = 1e-3
    v_max: float = 1.5
    a_max: float = 0.6
    v_sat: float = 0.35
    k_gamma: float = 6.0
    h: float = 4.0
    omega_max: float = 3.0
    kappa: float = 0.1
    eps: float = 0.03
    k_theta: float = 2.0
    k_omega: float = 10.0
    l_dob: float = 40.0
    w_max: float = 20.0
    l_pose: float = 2.0
    r_final: float = 0.0
    final_hysteresis: float = 2.0
    t_final: float = 0.5

    def __post_init__(self) -> None:
        check_fields(self, "", ControllerError,
                     zero_ok=("kappa", "eps", "l_dob", "l_pose", "q_alpha", "q_alpha_dot", "r_final"))
        if self.final_hysteresis <= 1.0:
            raise ControllerError(f"final_hysteresis = {self.final_hysteresis!r}: must be > 1 (the final mode is left "
                                  "beyond final_hysteresis × r_final, entered within r_final)")


class PostureController(Controller):
    """Posture stabilisation of the MIP to any goal pose (see the module docstring).

    Parameters
    ----------
    params : Params the controller is built on (Table 2 by default)
    goal : (x_d, y_d, θ_d)
    gains : PostureGains or dict of overrides; single gains may also be passed as keywords

    The observers make the controller dynamic: it advances them whenever it is called at a
    later time than before (once per sample with sampled control, at the RK4 stages with
    continuous control) and :meth:`reset` clears them (the simulators call it before a run).
    The internal state takes the batch shape of the first call after a reset.

    Examples
    --------
    >>> c = PostureController(goal=(1.0, 2.0, 0.5))
    >>> c(0.0, [0, 0, 0, 0.1, 0, 0, 0]).shape
    (2,)
    >>> c.reset(); c(0.0, np.zeros((4, 3, 7))).shape
    (4, 3, 2)
    >>> round(c.k_rho, 3)
    1.3
    """

    name = "posture"
    law = "posture"

    def __init__(self, params: Params | None = None, goal=(0.0, 0.0, 0.0),
                 gains: "PostureGains | dict[str, float] | None" = None, **gain_kw: float) -> None:
        self.params = params if params is not None else Params.paper()
        self.gains = make_gains(PostureGains, "posture", gains, **gain_kw)
        self.frame = GoalFrame(goal)
        self.design_model = _design_model(self.params)
        self.K_lqr = lqr_design("posture controller", _lqr, self.params, self.gains)
        self.k_rho = float(self.K_lqr[0] / self.K_lqr[1])
        self.reset()

    def law_params(self) -> np.ndarray:
        g = self.gains
        C = np.zeros(KL.PO_N)
        C[0:10] = self.params.as_array()
        place_goal(C, self.law, self.goal)
        for idx, val in ((KL.PO_VMAX, g.v_max), (KL.PO_AMAX, g.a_max), (KL.PO_VSAT, g.v_sat),
                         (KL.PO_KGAM, g.k_gamma), (KL.PO_H, g.h), (KL.PO_OMAX, g.omega_max),
                         (KL.PO_KAPPA, g.kappa), (KL.PO_EPS, g.eps), (KL.PO_KTH, g.k_theta),
                         (KL.PO_KOM, g.k_omega), (KL.PO_LDOB, g.l_dob), (KL.PO_WMAX, g.w_max),
                         (KL.PO_LPOSE, g.l_pose), (KL.PO_KRHO, self.k_rho), (KL.PO_RFIN, g.r_final),
                         (KL.PO_FHYS, g.final_hysteresis), (KL.PO_RATE, 1.0 / g.t_final)):
            C[idx] = val
        C[KL.PO_KLQR:KL.PO_KLQR + 4] = self.K_lqr
        return C

    def references(self, state: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(v_d, ω_d, d) of the kinematic posture law for states (..., 7) in the world frame;
        ``d`` is the distance to go along the heading.  Stateless (outside the final mode)."""
        s = np.asarray(state, dtype=float)
        C = self.law_params()
        v_d, w_d = posture_references(s[..., 0], s[..., 1], s[..., 2], 0.0, C)
        r = self.frame.relative(s)
        return v_d, w_d, distance_to_go(r[..., 0], r[..., 1], r[..., 2])

    def describe(self) -> dict[str, Any]:
        return {"name": self.name, "goal": self.goal.tolist(), "gains": gains_dict(self.gains),
                "K_lqr": self.K_lqr.tolist(), "k_rho": self.k_rho, "switching": self.gains.r_final > 0.0,
                "internal_state": ["pose observer", "disturbance observers"]
                + (["final mode (weight, latch)"] if self.gains.r_final > 0.0 else [])}


def _factory(params: Params | None = None, goal=(0.0, 0.0, 0.0), gains=None, **kw) -> PostureController:
    return PostureController(params=params, goal=goal, gains=gains, **kw)


register_controller("posture", _factory)
