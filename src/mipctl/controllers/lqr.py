"""Baseline: LQR with integral action (LQI) about upright, gains scheduled over the tilt, and an
outer loop that turns to the goal heading without a mode — the LQR an engineer would deploy.

One LQR (the kernel :func:`mipctl._kernels.laws.lqr_controller`): the complete model
linearised in (α, α̇, v, θ̇) with inputs (τ_r, τ_l), with the position along the heading ``p``
(ṗ = v), the heading ``ψ`` (ψ̇ = θ̇) and their integrals (ξ̇_p = p, ξ̇_ψ = ψ); the gain of the
augmented system (:func:`lqi_gain`)::

    τ = −K [α, α̇, v, θ̇, p, ψ, ξ_p, ξ_ψ]

Near the goal ``p = −d`` (minus the distance to go along the heading) and ``ψ = e_θ`` (the
heading error of the approach): the law is that LQI, and at rest ``ξ̇ = 0`` only with p = 0
and ψ = 0 — wheel friction and parameter mismatch leave no offset in the position along the
heading nor in the heading.  Far from it the errors are saturated through references, as the
posture controller does: ``k_p p + k_v v = k_v (v − v_ref)`` with ``v_ref = φ(d)`` the
posture controller's speed profile with slope k_ρ = k_p/k_v at the goal
(:func:`~mipctl._kernels.laws.speed_profile`, braking demand a_max, cruise v_max), the velocity
error softly saturated at ``v_sat``; ``k_ψ ψ + k_ω θ̇ = k_ω (θ̇ − ω_ref)`` with
``ω_ref = −ω_max tanh((k_ψ/k_ω) e_θ/ω_max)``.

**Anti-windup: conditional integration and clamping** — the integrators integrate the saturated
errors (``p = −v_ref/k_ρ``, ``ψ = −ω_ref k_ω/k_ψ``) weighted by ``r_i²/(r_i² + e²)`` (near the
goal only: a long drive stores nothing) and are clamped at ±``xi_p_max`` [m s],
±``xi_psi_max`` [rad s].

**Gain scheduling over the tilt**: a second gain is solved on the model linearised at
α = α_s (:func:`tilted_linearization`: the frozen linearisation at the tilt with the torque
that holds it, i.e. accelerating at ≈ 1.5 m/s² for α_s = 0.35 rad, where the pitch stiffness
and the torque's effect are 15 % lower than upright); the law interpolates the two by
``min((α/α_s)², 1)``.  The linearisation does not depend on the speed, nor at α = 0 on the yaw
rate but for a centripetal term (4 % of the pitch stiffness at 3 rad/s), so the tilt is the
scheduling variable of this model.  ``alpha_sched = 0`` switches the scheduling off.

Outer loop (:func:`mipctl._kernels.laws.approach_errors`, in the goal frame):
``e_θ = −w cos γ_f (γ_f + h δ_f) + (1 − w) θ̃`` blended by ``w = e²/(e² + ε²)``: far away Astolfi's
go-to-pose error (the axis turns toward the goal, forward or backward, approaching along θ_d),
within about ε the heading error to θ_d.  No
latch on an exact position: friction or a mismatch that stops the robot a few millimetres off
does not prevent the final rotation, and the integral of the heading completes it against the
wheels' Coulomb friction.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .._kernels import laws as KL
from ..fields import check_fields
from ..models import FullModel
from ..params import Params
from . import register_controller
from .base import Controller, ControllerError, GoalFrame, place_goal
from .common import gains_dict, lqr_design, lqr_gain, make_gains

__all__ = ["LQRController", "LQRGains", "upright_lqr", "tilted_linearization", "lqi_gain"]

#: the states of the inner loop in the model's state vector: (α, α̇, v, θ̇)
INNER = [3, 4, 5, 6]


@dataclass(frozen=True)
class LQRGains:
    """Weights, scheduling, outer loop and integrator bounds of :class:`LQRController`.

    q_alpha, q_alpha_dot, q_v, q_omega, q_p, q_psi, q_xi_p, q_xi_psi, r : LQR weights of
        (α, α̇, v, θ̇, p, ψ, ξ_p, ξ_ψ) and of each torque
    alpha_sched [rad] : tilt of the second gain (0: no scheduling)
    a_max [m/s²], v_max [m/s] : braking demand and cruise of the speed profile φ
    v_sat [m/s] : soft saturation of the velocity error
    w_max [rad/s] : yaw-rate limit of the outer loop
    h : weight of the direction of approach (Astolfi's −k_β/k_α)
    eps [m] : radius of the blend to the goal heading
    r_int [m] : radius within which the integrators integrate
    xi_p_max [m s], xi_psi_max [rad s] : bounds of the integrators (anti-windup by clamping)
    tau_max [N m] : the torque limit of each wheel (the command is limited to it)
    """

    q_alpha: float = 1.0
    q_alpha_dot: float = 0.1
    q_v: float = 10.0
    q_omega: float = 0.3
    q_p: float = 300.0
    q_psi: float = 3.0
    q_xi_p: float = 300.0
    q_xi_psi: float = 0.3
    r: float = 1.0
    alpha_sched: float = 0.3
    a_max: float = 0.6
    v_max: float = 1.5
    v_sat: float = 0.15
    w_max: float = 3.0
    h: float = 0.3
    eps: float = 0.02
    r_int: float = 0.1
    xi_p_max: float = 0.2
    xi_psi_max: float = 0.3
    tau_max: float = 1.5
    band_p: float = 0.0
    band_psi: float = 0.004

    def __post_init__(self) -> None:
        check_fields(self, "", ControllerError, zero_ok=("alpha_sched", "q_alpha_dot", "h", "band_p", "band_psi"))


def upright_lqr(params: Params, Q: np.ndarray, R: np.ndarray) -> np.ndarray:
    """(2, 4) LQR gain on (α, α̇, v, θ̇) of the full model linearised about upright."""
    A, B = FullModel(params).linearize()
    return lqr_gain(A[np.ix_(INNER, INNER)], B[INNER], Q, R)


def tilted_linearization(params: Params, alpha: float, h: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """(A (4, 4), B (4, 2)) of the complete model in (α, α̇, v, θ̇) at the tilt ``alpha`` [rad],
    at rest, with the equal wheel torques that hold the tilt (α̈ = 0; the robot then
    accelerates): central differences of :meth:`FullModel.derivative` with step ``h``.
    At ``alpha = 0`` this is :meth:`FullModel.linearize` (the upright equilibrium)."""
    model = FullModel(params)
    s0 = np.array([0.0, 0.0, 0.0, float(alpha), 0.0, 0.0, 0.0])
    # α̈ is affine in the total torque: its zero from two evaluations
    a0 = model.derivative(s0, np.zeros(2))[4]
    a1 = model.derivative(s0, np.full(2, 0.5))[4] - a0
    u0 = np.full(2, -0.5 * a0 / a1)
    E7, E2 = np.eye(7), np.eye(2)
    A = np.array([model.derivative(s0 + h * E7[i], u0) - model.derivative(s0 - h * E7[i], u0) for i in INNER]).T
    B = np.array([model.derivative(s0, u0 + h * E2[j]) - model.derivative(s0, u0 - h * E2[j]) for j in range(2)]).T
    return A[INNER] / (2.0 * h), B[INNER] / (2.0 * h)


def lqi_gain(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray) -> np.ndarray:
    """(2, 8) LQR gain of (α, α̇, v, θ̇) of ``A`` (4, 4), ``B`` (4, 2) augmented with the
    position along the heading and the heading (ṗ = v, ψ̇ = θ̇) and their integrals
    (ξ̇_p = p, ξ̇_ψ = ψ): state order (α, α̇, v, θ̇, p, ψ, ξ_p, ξ_ψ), u = −K x."""
    Aa = np.zeros((8, 8))
    Aa[:4, :4] = A
    Aa[4, 2] = Aa[5, 3] = Aa[6, 4] = Aa[7, 5] = 1.0
    Ba = np.vstack([B, np.zeros((4, 2))])
    return lqr_gain(Aa, Ba, Q, R)


def wheel_gains(K: np.ndarray) -> np.ndarray:
    """The six per-wheel gains of the kernel, (k_ξp, k_v, k_α, k_α̇, k_ξψ, k_ω), from a (2, 8)
    gain of :func:`lqi_gain`: the model is symmetric, so the right wheel's row holds them all
    (the left wheel's is the same on (α, α̇, v, p, ξ_p), its opposite on (θ̇, ψ, ξ_ψ))."""
    return K[0, [6, 2, 0, 1, 7, 3]]


def _design(params: Params, g: LQRGains) -> np.ndarray:
    """(2, 2, 8): the LQI gains at α = 0 and at α = α_s (the first twice without scheduling)."""
    Q = np.diag([g.q_alpha, g.q_alpha_dot, g.q_v, g.q_omega, g.q_p, g.q_psi, g.q_xi_p, g.q_xi_psi])
    R = g.r * np.eye(2)
    K0 = lqi_gain(*tilted_linearization(params, 0.0), Q, R)
    return np.stack([K0, lqi_gain(*tilted_linearization(params, g.alpha_sched), Q, R) if g.alpha_sched > 0 else K0])


class LQRController(Controller):
    """LQI balance, speed and yaw-rate controller scheduled over the tilt, with a blended
    go-to-goal / goal-heading outer loop (module docstring).

    Parameters
    ----------
    params : Params or None
        The parameters the controller believes (None: Table 2).
    goal : (float, float, float)
        The goal pose (x_d [m], y_d [m], θ_d [rad]).
    gains : LQRGains or dict or None
        The gains (None: the defaults; a dict: overrides of them).
    **kw : float
        Single gains as keywords (``gains`` or these, each checked by LQRGains).

    Examples
    --------
    >>> c = LQRController(goal=(1.0, 0.0, 0.0))
    >>> c(0.0, [0, 0, 0, 0.0, 0, 0, 0]).shape
    (2,)
    """

    name = "lqr"
    law = "lqr"

    def __init__(self, params: Params | None = None, goal=(0.0, 0.0, 0.0),
                 gains: "LQRGains | dict | None" = None, **kw: float) -> None:
        self.params = params if params is not None else Params.paper()
        self.gains = make_gains(LQRGains, "lqr", gains, **kw)
        g = self.gains
        self.frame = GoalFrame(goal)
        self.K0, self.K1 = lqr_design("lqr controller", _design, self.params, g)
        #: slopes of the references at the goal: k_ρ = k_p/k_v [1/s], k_ψ/k_ω [1/s]
        self.k_rho = float(self.K0[0, 4] / self.K0[0, 2])
        self.k_psi = float(self.K0[0, 5] / self.K0[0, 3])
        self.reset()

    def law_params(self) -> np.ndarray:
        g = self.gains
        C = np.zeros(KL.LI_N)
        place_goal(C, self.law, self.goal)
        C[KL.LI_K0:KL.LI_K0 + 6] = wheel_gains(self.K0)
        C[KL.LI_K1:KL.LI_K1 + 6] = wheel_gains(self.K1)
        for idx, val in ((KL.LI_ASCH, g.alpha_sched if g.alpha_sched > 0 else 1.0), (KL.LI_KRHO, self.k_rho),
                         (KL.LI_KPSI, self.k_psi), (KL.LI_AMAX, g.a_max), (KL.LI_VMAX, g.v_max),
                         (KL.LI_VSAT, g.v_sat), (KL.LI_WMAX, g.w_max), (KL.LI_H, g.h), (KL.LI_EPS, g.eps),
                         (KL.LI_RINT, g.r_int), (KL.LI_XIP, g.xi_p_max), (KL.LI_XIS, g.xi_psi_max),
                         (KL.LI_TMAX, g.tau_max), (KL.LI_DBP, g.band_p), (KL.LI_DBS, g.band_psi)):
            C[idx] = val
        return C

    def describe(self) -> dict[str, Any]:
        return {"name": self.name, "goal": self.goal.tolist(), "gains": gains_dict(self.gains),
                "K0": self.K0.tolist(), "K1": self.K1.tolist(), "k_rho": self.k_rho, "k_psi": self.k_psi,
                "switching": False, "integral": True}


def _factory(params: Params | None = None, goal=(0.0, 0.0, 0.0), gains=None, **kw) -> LQRController:
    return LQRController(params=params, goal=goal, gains=gains, **kw)


register_controller("lqr", _factory)
