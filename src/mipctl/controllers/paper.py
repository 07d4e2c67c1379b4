"""The paper's controllers: homing (17), moving toward the target (24) and the integrated
controller (28) = (17a) with the stopping law (27), applied through the exact inverse of the
input transformation (5)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .._kernels import laws as KL
from .._kernels import paper_law
from ..params import Params
from .base import Controller, ControllerError, GoalFrame, place_goal
from .common import gains_dict, make_gains
from ..fields import check_fields

__all__ = ["PaperGains", "PaperController", "STAGES"]

#: stage name -> code used by :func:`mipctl._kernels.paper_law`
STAGES = {"homing": 0, "toward": 1, "integrated": 2}


@dataclass(frozen=True)
class PaperGains:
    """Gains k1...k6 of (17), (24), (27), (28); defaults are Table 3.

    Parameters
    ----------
    k1, k2 : float
        Heading gains of (17): u1 = −k1 (z1 − θ_ref) − k2 z4 [1/s², 1/s]; > 0.
    k3, k4 : float
        Tilt gains of (17): u2 = −k3 z6 − k4 z7 [1/s², 1/s]; > 0.
    k5 : float
        Relay gain of (24) on sign(z2) [rad/s²]; ≥ 0.
    k6 : float
        Relay gain of the stopping law (27) on sign(z5) [rad/s²]; ≥ 0.
    """

    k1: float = 1.0
    k2: float = 1.0
    k3: float = 1.0
    k4: float = 1.0
    k5: float = 0.001
    k6: float = 0.001

    def __post_init__(self) -> None:
        # k1..k4 > 0: the paper requires it; the relay gains k5, k6 may be 0
        check_fields(self, "", ControllerError, zero_ok=("k5", "k6"))

    def as_array(self) -> np.ndarray:
        return np.array([self.k1, self.k2, self.k3, self.k4, self.k5, self.k6])


class PaperController(Controller):
    """The paper's controller, callable as ``controller(t, state) -> [τ_r, τ_l]``.

    Parameters
    ----------
    params : Params, optional
        Parameters the controller believes (Table 2 by default).
    gains : PaperGains or mapping, optional
        k1...k6 (Table 3 by default); a dict like ``{"k5": 0.01}`` overrides single gains.
    stage : {"homing", "toward", "integrated"}
        (17), (24) or the integrated controller (28).
    goal : (x_d, y_d, θ_d)
        Goal pose.  The paper stabilises the origin; any goal is reached by a change of
        frame (the laws act on the state seen from the goal).
    pfl_model : {"paper", "full"}
        Which model the torque law inverts: ``"paper"`` is (5) as published (and (29));
        ``"full"`` inverts the complete model.

    Examples
    --------
    >>> c = PaperController(stage="integrated")
    >>> s = [1.0, -5.0, 0.3, -0.25, 0.25, 0.25, 0.25]
    >>> c.inputs(0.0, s).round(4)
    array([-1.9234,  0.    ])
    >>> c(0.0, s).shape
    (2,)
    """

    name = "paper"
    law = "paper"

    def __init__(self, params: Params | None = None, gains: "PaperGains | dict[str, float] | None" = None,
                 stage: str = "integrated", goal=(0.0, 0.0, 0.0), pfl_model: str = "paper") -> None:
        self.params = params if params is not None else Params.paper()
        self.gains = make_gains(PaperGains, "paper", gains)
        if stage not in STAGES:
            raise ControllerError(f"stage {stage!r}: must be one of {', '.join(STAGES)}")
        self.stage = stage
        if pfl_model not in ("paper", "full"):
            raise ControllerError(f"pfl_model {pfl_model!r}: must be 'paper' or 'full'")
        self.pfl_model = pfl_model
        self.frame = GoalFrame(goal)
        self.reset()

    def law_params(self) -> np.ndarray:
        C = np.zeros(KL.PA_N)
        C[KL.PA_P:KL.PA_P + 10] = self.params.as_array()
        C[KL.PA_K:KL.PA_K + 6] = self.gains.as_array()
        C[KL.PA_STAGE] = STAGES[self.stage]
        place_goal(C, self.law, self.goal)
        C[KL.PA_EXTRA] = 0.0 if self.pfl_model == "paper" else 1.0
        return C

    def inputs(self, t: float, state: np.ndarray) -> np.ndarray:
        """(u1, u2) of the selected law, computed in the goal frame."""
        s = self.frame.relative(state)
        u1, u2 = paper_law(*(s[..., i] for i in range(7)), self.gains.as_array(), STAGES[self.stage])
        return np.stack(np.broadcast_arrays(u1, u2), axis=-1)

    def describe(self) -> dict[str, Any]:
        return {"name": self.name, "stage": self.stage, "gains": gains_dict(self.gains),
                "goal": self.goal.tolist(), "pfl_model": self.pfl_model}
