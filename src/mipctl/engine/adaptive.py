"""The accuracy reference: one run integrated by SciPy's adaptive DOP853, continuous control.

The same plant (kernel derivative, friction, per-run parameters) and controller as the RK4
loop; statuses: "fell" (|α| reaches π/2, an event), "diverged" (non-finite state or a
non-finite torque, which stops the integration at once instead of letting the step-size
control shrink forever).
"""

from __future__ import annotations

import math

import numpy as np

from .._kernels import realism as KR
from . import numpy_loop
from .results import Result
from ..errors import MipctlError
from .spec import LoopSpec, SimulationError

__all__ = ["run_adaptive"]


class _NonFinite(MipctlError):
    """The state left the finite numbers (ends the integration: status "diverged")."""


def run_adaptive(spec: LoopSpec, rtol: float, atol: float) -> Result:
    from scipy.integrate import solve_ivp

    if spec.hold or spec.n_delay or spec.noise is not None:
        raise SimulationError("method = 'adaptive': needs continuous control (no control_period, sampling, "
                              "delay or noise)")
    if spec.stepped is not None:
        raise SimulationError("method = 'adaptive': not with a stepped engine")
    ctrl = numpy_loop.controller_of(spec, 1)
    if spec.controller is not None and hasattr(spec.controller, "reset"):
        spec.controller.reset()
    first = [True]

    def torque(t, s):
        u = KR.saturate(ctrl(t, s.reshape(1, 7), first[0]), spec.limit)
        first[0] = False
        return u

    def rhs(t, s):
        u = torque(t, s)
        if not np.all(np.isfinite(u)):
            raise _NonFinite
        return numpy_loop.plant_derivative(spec, s.reshape(1, 7), u)[0]

    def fell(t, s):
        return math.pi / 2 - abs(s[3])
    fell.terminal = True
    gx, gy = spec.G[0, 0], spec.G[0, 1]

    def away(t, s):   # the run-away rule (_kernels.metrics.ran_away) as an event
        d2 = (s[0] - gx) ** 2 + (s[1] - gy) ** 2
        return min(spec.away[0] - d2, spec.away[1] - abs(s[5]))
    away.terminal = True
    events = [fell] if spec.away == (np.inf, np.inf) else [fell, away]
    duration = spec.n_steps * spec.dt
    dt_out = spec.dt * spec.record_every
    n_out = spec.n_steps // spec.record_every
    t_eval = np.arange(n_out + 1) * dt_out
    status = "ok"
    with np.errstate(all="ignore"):
        try:
            sol = solve_ivp(rhs, (0.0, duration), spec.X[0], method="DOP853", t_eval=t_eval, rtol=rtol,
                            atol=atol, events=events)
        except _NonFinite:
            sol = None
    if sol is None:
        # the controller produced a non-finite torque: rerun up to the last good point is not
        # possible with solve_ivp; report the divergence at the start
        T, S = np.array([0.0]), spec.X[:1].copy()
        status, t_end = "diverged", 0.0
    else:
        S = sol.y.T
        T = sol.t
        t_end = float(T[-1]) if len(T) else 0.0
        hit = [k for k in range(len(events)) if sol.status == 1 and len(sol.t_events[k])]
        if hit:
            status = ("fell", "runaway")[hit[0]]
            t_end = float(sol.t_events[hit[0]][0])
            T = np.append(T, t_end)
            S = np.vstack([S, sol.y_events[hit[0]][0]])
        elif sol.status < 0 or not np.all(np.isfinite(S)):
            status = "diverged"
    ctrl = numpy_loop.controller_of(spec, 1)
    if spec.controller is not None and hasattr(spec.controller, "reset"):
        spec.controller.reset()
    with np.errstate(all="ignore"):
        U = np.array([KR.saturate(ctrl(t, s.reshape(1, 7), i == 0), spec.limit)[0]
                      for i, (t, s) in enumerate(zip(T, S))]).reshape(-1, 2)
    meta = {**spec.meta, "method": "adaptive", "engine": "scipy-DOP853", "rtol": rtol, "atol": atol}
    return Result(T, S, U, None, None, status, t_end, meta, {"final_state": S[-1].tolist()})
