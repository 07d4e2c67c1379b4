"""Baseline, basic: LQR about upright with a simple go-to-goal outer loop (switching) — the first
lqr baseline, kept as ``lqr-basic`` (:mod:`mipctl.controllers.lqr` is the one an engineer would deploy).

Inner loop: LQR on the model linearised about the upright equilibrium at rest
(:meth:`mipctl.models.Model.linearize`), reduced to the states it controls (α, α̇, v, θ̇)
with inputs (τ_r, τ_l)::

    τ = −K [α, α̇, v − v_ref, θ̇ − ω_ref]

(:func:`mipctl.controllers.common.lqr_gain`).

Outer loop (a textbook go-to-goal law, in the goal frame; it switches): far from the goal,
``v_ref = sat(k_v · d)`` with ``d`` the distance to go along the heading and
``ω_ref = sat(k_w · γ)`` with ``γ`` the bearing of the goal folded into (−π/2, π/2] (so the
robot turns its axis toward the goal and drives to it, forward or backward); within ``r_in``
of the goal it switches to holding the position along the heading and turning to the goal
heading, ``ω_ref = −sat(k_w · θ̃)`` (once slower than ``v_stop``), and back beyond ``r_out``
(hysteresis; the mode is internal state, cleared by :meth:`reset`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .._kernels import laws as KL
from ..params import Params
from . import register_controller
from .base import Controller, ControllerError, GoalFrame, place_goal
from .common import gains_dict, lqr_design, make_gains
from .lqr import upright_lqr
from ..fields import check_fields

__all__ = ["LQRBasicController", "LQRBasicGains"]


@dataclass(frozen=True)
class LQRBasicGains:
    """Weights and outer-loop gains of :class:`LQRBasicController`."""

    q_alpha: float = 1.0
    q_alpha_dot: float = 0.1
    q_v: float = 1.0
    q_omega: float = 1.0
    r: float = 5.0
    k_v: float = 1.5          # [1/s] distance to go -> speed
    v_max: float = 1.0        # [m/s]
    k_w: float = 3.0          # [1/s] bearing / heading -> yaw rate
    w_max: float = 2.0        # [rad/s]
    r_in: float = 0.005       # [m] switch to the final rotation
    r_out: float = 0.05       # [m] switch back to go-to-goal
    v_stop: float = 0.01      # [m/s] switch to the final rotation only once nearly stopped

    def __post_init__(self) -> None:
        check_fields(self, "", ControllerError)


def _design(params: Params, g: LQRBasicGains) -> np.ndarray:
    return upright_lqr(params, np.diag([g.q_alpha, g.q_alpha_dot, g.q_v, g.q_omega]), g.r * np.eye(2))


class LQRBasicController(Controller):
    """LQR balance/velocity controller with a switching go-to-goal outer loop.

    >>> c = LQRBasicController(goal=(1.0, 0.0, 0.0))
    >>> c(0.0, [0, 0, 0, 0.0, 0, 0, 0]).shape
    (2,)
    """

    name = "lqr-basic"
    law = "lqr-basic"

    def __init__(self, params: Params | None = None, goal=(0.0, 0.0, 0.0),
                 gains: "LQRBasicGains | dict | None" = None, **kw: float) -> None:
        self.params = params if params is not None else Params.paper()
        self.gains = make_gains(LQRBasicGains, "lqr-basic", gains, **kw)
        self.frame = GoalFrame(goal)
        self.K = lqr_design("lqr-basic controller", _design, self.params, self.gains)
        self.reset()

    def law_params(self) -> np.ndarray:
        g = self.gains
        C = np.zeros(KL.LQ_N)
        place_goal(C, self.law, self.goal)
        C[KL.LQ_K:KL.LQ_K + 8] = self.K.reshape(8)
        for idx, val in ((KL.LQ_KV, g.k_v), (KL.LQ_VMAX, g.v_max), (KL.LQ_KW, g.k_w), (KL.LQ_WMAX, g.w_max),
                         (KL.LQ_RIN, g.r_in), (KL.LQ_ROUT, g.r_out), (KL.LQ_VSTOP, g.v_stop)):
            C[idx] = val
        return C

    def describe(self) -> dict[str, Any]:
        return {"name": self.name, "goal": self.goal.tolist(), "gains": gains_dict(self.gains),
                "K": self.K.tolist(), "switching": True}


def _factory(params: Params | None = None, goal=(0.0, 0.0, 0.0), gains=None, **kw) -> LQRBasicController:
    return LQRBasicController(params=params, goal=goal, gains=gains, **kw)


register_controller("lqr-basic", _factory)
