"""Plan and track: a minimum-time plan followed by a time-varying LQR (``controller="plan"``).

1. **Plan** (on the first call, from the first state seen, or given): the minimum-time
   manoeuvre of :func:`mipctl.plan.min_time` to the goal, computed with a *margin* on the
   bounds — by default 85 % of the torque limit, 65 % of the tilt limit, 95 % of the speed
   limit and 85 % of the yaw-rate limit — so that the feedback keeps authority to correct
   errors without saturating (with ±20 % parameter error the true plant needs markedly
   more tilt than planned for the planned accelerations: ``docs/planning.md``).
2. **Track**: the plan's states are re-integrated on a fine grid (steps of at most
   ``dt_track`` = 5 ms, each plan interval cut into equal steps so the planned torque is
   constant over each), the complete model's RK4 step over each grid step is linearised
   along it (CasADi Jacobians of the shared kernel, :func:`~mipctl.symbolic.symbolic_rk4`)
   and the discrete Riccati recursion is run backward from a terminal weight, giving gains
   ``K_i``; then ``τ = τ_plan(t) − K_i (x − x_plan(t))`` (heading error wrapped), clipped to the
   full torque limit.  ``x_plan(t)`` is interpolated linearly between grid points.  A
   torque-disturbance observer (:class:`TorqueObserver`) estimates wheel friction and model
   error as a torque offset, which is cancelled.
3. **Hold the goal** once the plan has ended: an LQR at the goal on the controllable part
   of the upright linearisation — distance along the goal heading, heading, α, α̇, v, θ̇
   (:meth:`mipctl.models.Model.linearize`; the lateral direction of a nonholonomic robot is
   not controllable there, and the plan has brought it within a few millimetres).  If the
   robot is found more than ``r_recover`` from the goal after the plan (a large disturbance),
   the posture controller (``docs/posture.md``, started fresh) takes over for good: it
   reaches the goal pose from anywhere.

If planning fails the controller runs the posture controller from the start (and says so in
:meth:`describe`), never an unchecked plan.  Internal state: the plans, the gains, the time of
the first call and the posture controllers taking over; :meth:`reset` clears what was computed on a first
call (a given plan is kept).  Called with a batch (n, 7) it plans for every row on the first
call (rows are planned one after the other; a given plan is used for every row), so
:func:`mipctl.simulate_batch` can run it on a scenario set.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from typing import Any, Callable

import numpy as np

from ..integrators import rk4_step
from ..models import FullModel
from ..params import Params
from . import register_controller
from .base import Controller, GoalFrame
from .common import make_gains, wrap_angle
from .posture import PostureController
from ..errors import ControllerError, PlanError, PlanFailed
from ..fields import check_fields

__all__ = ["PlanTracker", "TrackOptions", "TorqueObserver", "tvlqr_gains"]


class TorqueObserver:
    """Input-disturbance observer: a torque offset ``d`` (per wheel) from the measured rates.

    Wheel friction and model error enter like a torque offset (friction acts exactly where the
    motors do), so ``(α̈, v̇, θ̈) = a(x, τ + d)``.  Second-order observer on the measured rates
    y = (α̇, v, θ̇) with the complete model's accelerations (the shared kernel through
    :meth:`mipctl.models.FullModel.derivative`)::

        ŷ' = a(x, τ + d̂) + 2λ (y − ŷ),      d̂' = λ² B⁺ (y − ŷ)

    with B⁺ the pseudo-inverse of the upright torque-to-acceleration map (a double pole at −λ
    in its range), Euler-advanced between calls, d̂ clamped to ±d_max.  The controller cancels
    d̂ (τ − d̂) and reports the torque it applied with :meth:`applied`.  Vectorised over rows.
    """

    def __init__(self, params: Params, bandwidth: float, d_max: float) -> None:
        self.model = FullModel(params)
        _, B = self.model.linearize()
        self.B_pinv = np.linalg.pinv(B[[4, 5, 6]])
        self.bandwidth, self.d_max = float(bandwidth), float(d_max)
        self._t = None

    def update(self, t: float, rows: np.ndarray) -> np.ndarray:
        """Advance to time ``t`` with the measured states ``rows`` (n, 7); return d̂ (n, 2)."""
        y = rows[:, [4, 5, 6]]
        if self._t is None or t < self._t or len(rows) != len(self._d):
            self._t, self._yh = float(t), y.copy()
            self._d, self._tau = np.zeros((len(rows), 2)), np.zeros((len(rows), 2))
            return self._d
        h = float(t) - self._t
        if h > 0.0 and self.bandwidth > 0.0:
            lam = self.bandwidth
            err = y - self._yh
            acc = self.model.derivative(rows, self._tau + self._d)[:, [4, 5, 6]]
            self._yh += h * (acc + 2.0 * lam * err)
            self._d = np.clip(self._d + h * lam * lam * err @ self.B_pinv.T, -self.d_max, self.d_max)
            self._t = float(t)
        return self._d

    def applied(self, tau: np.ndarray) -> None:
        """The torque (n, 2) applied from now on (what the observer's model is driven with)."""
        self._tau = np.array(tau, dtype=float).reshape(-1, 2)


@dataclass(frozen=True)
class TrackOptions:
    """Options of :class:`PlanTracker`.

    torque_limit, alpha_limit, v_max, omega_max : the bounds of the task (the run's limits)
    margin_torque, margin_alpha, margin_v, margin_omega : fractions of them the plan may use
    alpha_dot_max [rad/s] : bound on |α̇| of the plan (slower tilt flips are tracked more
        closely under parameter error)
    q_pos, q_theta, q_alpha, q_alpha_dot, q_v, q_omega, r : LQR weights (per second) of the
        tracking error and of the torque correction [N m]
    q_final : terminal weight of the lateral error, as a multiple of q_pos (the other terminal
        weights are the hold law's cost-to-go)
    q_hold_pos : weight of the distance along the goal heading in the hold law
    r_recover [m] : distance from the goal beyond which the posture controller takes over
        after the plan
    dt_track [s] : largest step of the tracking grid
    N, substeps, starts, plan_reg, plan_reg_omega : the planner's grid, warm starts, energy
        weight ε and yaw-rate weight ε_ω (both larger than the planner's defaults for T*: the
        plan does not spin the yaw back and forth where it gains little time)
    l_dob [1/s] : bandwidth of the input-disturbance observer (0: none); d_max [N m] its clamp
    """

    torque_limit: float = 1.5
    alpha_limit: float = 0.35
    v_max: float = 1.5
    omega_max: float = 3.0
    margin_torque: float = 0.85
    margin_alpha: float = 0.65
    margin_v: float = 0.95
    margin_omega: float = 0.85
    alpha_dot_max: float = 2.5
    q_pos: float = 1000.0
    q_theta: float = 100.0
    q_alpha: float = 10.0
    q_alpha_dot: float = 0.1
    q_v: float = 5.0
    q_omega: float = 1.0
    r: float = 1.0
    q_final: float = 10.0
    q_hold_pos: float = 5000.0
    r_recover: float = 0.03
    dt_track: float = 0.005
    N: int = 60
    substeps: int = 6
    starts: int = 1
    plan_reg: float = 1e-2
    plan_reg_omega: float = 0.05
    l_dob: float = 20.0
    d_max: float = 0.5

    def __post_init__(self) -> None:
        check_fields(self, "plan", ControllerError, zero_ok=("l_dob", "plan_reg", "plan_reg_omega"),
                     integers=("N", "substeps", "starts"))
        for f in fields(self):
            if f.name.startswith("margin_") and getattr(self, f.name) > 1.0:
                raise ControllerError(f"plan.{f.name} = {getattr(self, f.name)!r}: must be in (0, 1]")


def tvlqr_gains(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray, P_final: np.ndarray) -> np.ndarray:
    """Discrete Riccati recursion backward along a trajectory: gains (M, 2, 7).

    ``A`` (M, 7, 7), ``B`` (M, 7, 2) the step maps' Jacobians; minimises
    Σ (eᵢᵀ Q eᵢ + δuᵢᵀ R δuᵢ) + e_Mᵀ P_final e_M with δuᵢ = −Kᵢ eᵢ.
    """
    M = A.shape[0]
    K = np.empty((M, B.shape[2], A.shape[1]))
    P = P_final
    for i in range(M - 1, -1, -1):
        Ai, Bi = A[i], B[i]
        BtP = Bi.T @ P
        K[i] = np.linalg.solve(R + BtP @ Bi, BtP @ Ai)
        P = Q + Ai.T @ P @ (Ai - Bi @ K[i])
        P = 0.5 * (P + P.T)
    return K


class PlanTracker(Controller):
    """Minimum-time plan + time-varying LQR + goal hold (module docstring).

    Parameters
    ----------
    params : parameters the controller (plan, gains) is built on
    goal : goal pose (x_d, y_d, θ_d)
    plan : a :class:`mipctl.plan.Plan` to track (from ``x0`` = its start); default: plan on
        the first call
    planner : callable ``(x0, goal, torque_limit, alpha_limit, v_max, omega_max, **kw) -> Plan``
        used on the first call (default :func:`mipctl.plan.min_time`)
    options : :class:`TrackOptions` or dict; single options may be keywords
    posture_gains : gains of the hand-over posture controller (dict)

    Examples
    --------
    >>> c = PlanTracker(goal=(0.0, 0.0, 1.0), N=8, substeps=2)
    >>> c(0.0, [0, 0, 0, 0, 0, 0, 0]).shape, round(c.plan.T, 2)
    ((2,), 0.45)
    """

    name = "plan"

    def __init__(self, params: Params | None = None, goal=(0.0, 0.0, 0.0), plan=None,
                 planner: Callable | None = None, options: "TrackOptions | dict | None" = None,
                 posture_gains: dict | None = None, gains=None, **kw) -> None:
        self.params = params if params is not None else Params.paper()
        if gains is not None and not isinstance(gains, dict):
            raise ControllerError(f"gains {gains!r}: must be a dict of plan tracker options")
        self.options = make_gains(TrackOptions, "plan tracker", options, "option", **{**(gains or {}), **kw})
        self.frame = GoalFrame(goal)
        self.planner = planner
        self.posture_gains = dict(posture_gains or {})
        self._given = plan
        self._given_grid = None
        self.K_hold = self._hold_gain()
        self.reset()

    @property
    def goal(self) -> np.ndarray:
        return self.frame.goal

    def reset(self) -> None:
        """Forget the run: the start time, the hand-overs, and the plans made on a first call
        (a given plan is kept, with its tracking gains)."""
        self._t0 = None
        self._posture_rows: dict[int, PostureController] = {}
        self.plans: list = []
        self.plan_errors: list[str | None] = []
        self._stack = None
        self._dob = TorqueObserver(self.params, self.options.l_dob, self.options.d_max)
        if self._given is not None and self._given_grid is None:
            self._given_grid = self._track_grid(self._given)

    @property
    def plan(self):
        """The plan of the first row (``None`` before the first call or if planning failed)."""
        return self.plans[0] if self.plans else None

    @property
    def plan_error(self) -> str | None:
        return self.plan_errors[0] if self.plan_errors else None

    # ------------------------------------------------------------------ set-up
    def _plan_bounds(self, x0: np.ndarray) -> dict[str, float]:
        """The bounds the plan may use: the margins, widened to contain the start speed and
        yaw rate if needed (a start tilted beyond the margin is handled by ``alpha_ramp``)."""
        o = self.options
        out = {}
        for name, i, m in (("torque_limit", None, o.margin_torque), ("alpha_limit", None, o.margin_alpha),
                           ("v_max", 5, o.margin_v), ("omega_max", 6, o.margin_omega)):
            full = getattr(o, name)
            b = m * full
            if i is not None:
                b = min(full, max(b, 1.02 * abs(float(x0[i]))))
            out[name] = b
        out["alpha_dot_max"] = max(o.alpha_dot_max, 1.02 * abs(float(x0[4])))
        return out

    def _make_plan(self, x0: np.ndarray):
        """(plan, grid, error) for a start ``x0``; plan and grid are None if planning failed."""
        if self._given is not None:
            return self._given, self._given_grid, None
        o = self.options
        planner = self.planner
        if planner is None:
            # the planner warm-starts from a closed-loop run, so it lives above the controllers;
            # it is imported when a plan is first needed
            from ..plan import min_time as planner
        try:
            plan = planner(x0, tuple(self.goal), **self._plan_bounds(x0), params=self.params,
                           N=o.N, substeps=o.substeps, starts=o.starts, alpha_ramp=max(1, o.N // 10),
                           reg=o.plan_reg, reg_omega=o.plan_reg_omega)
        except (PlanError, PlanFailed) as exc:      # no plan: the posture law instead
            return None, None, str(exc)
        return plan, self._track_grid(plan), None

    def _start(self, rows: np.ndarray) -> None:
        """Plan for every row and stack the tracking grids (padded to the longest)."""
        made = [self._make_plan(r) for r in rows]
        self.plans = [m[0] for m in made]
        self.plan_errors = [m[2] for m in made]
        n = len(rows)
        grids = [m[1] for m in made]
        Mmax = max([len(g["U"]) for g in grids if g is not None], default=1)
        X = np.zeros((n, Mmax + 1, 7))
        U = np.zeros((n, Mmax, 2))
        K = np.zeros((n, Mmax, 2, 7))
        dt = np.ones(n)
        M = np.zeros(n, dtype=int)
        for r, g in enumerate(grids):
            if g is None:
                self._posture_rows[r] = self._new_posture()
                continue
            m = len(g["U"])
            X[r, :m + 1], U[r, :m], K[r, :m], dt[r], M[r] = g["X"], g["U"], g["K"], float(g["dt"]), m
        self._stack = {"X": X, "U": U, "K": K, "dt": dt, "M": M, "n": n}

    def _track_grid(self, plan) -> dict[str, np.ndarray]:
        """Reference states, torques and TV-LQR gains on the tracking grid of ``plan``."""
        from ..symbolic import require_casadi, symbolic_model, symbolic_rk4

        o = self.options
        m = max(1, int(np.ceil(plan.h / o.dt_track - 1e-9)))
        dt = plan.h / m
        f = FullModel(self.params).derivative
        X = np.empty((plan.N * m + 1, 7))
        U = np.repeat(plan.torques, m, axis=0)
        for k in range(plan.N):      # each plan interval from its node (no drift across nodes)
            s = plan.states[k].copy()
            X[k * m] = s
            for j in range(1, m + 1):
                s = rk4_step(f, s, plan.torques[k], dt)
                if j < m:
                    X[k * m + j] = s
        X[-1] = plan.states[-1]
        ca = require_casadi()
        F = symbolic_rk4(symbolic_model(self.params, extra=1.0), 1)
        xs, us = ca.SX.sym("x", 7), ca.SX.sym("u", 2)
        Fx = F(xs, us, dt)
        jac = ca.Function("AB", [xs, us], [ca.jacobian(Fx, xs), ca.jacobian(Fx, us)]).map(len(U))
        Aj, Bj = jac(X[:-1].T, U.T)
        # map() concatenates the (7, 7) and (7, 2) blocks side by side
        A = np.asarray(Aj).reshape(7, len(U), 7).transpose(1, 0, 2)
        B = np.asarray(Bj).reshape(7, len(U), 2).transpose(1, 0, 2)
        Q = dt * np.diag([o.q_pos, o.q_pos, o.q_theta, o.q_alpha, o.q_alpha_dot, o.q_v, o.q_omega])
        R = dt * o.r * np.eye(2)
        K = tvlqr_gains(A, B, Q, R, self._final_weight())
        return {"dt": np.asarray(dt), "X": X, "U": U, "K": K}

    def _final_weight(self) -> np.ndarray:
        """Terminal weight of the recursion: the hold law's cost-to-go (its Riccati solution),
        plus ``q_final · q_pos`` on the lateral error, in world coordinates."""
        P = np.zeros((7, 7))
        P[np.ix_(self._hold_idx, self._hold_idx)] = self._hold_P
        P[1, 1] = self.options.q_final * self.options.q_pos
        c, s = np.cos(self.goal[2]), np.sin(self.goal[2])
        Tm = np.eye(7)
        Tm[0:2, 0:2] = [[c, s], [-s, c]]      # world (dx, dy) -> goal frame
        return Tm.T @ P @ Tm

    def _hold_gain(self) -> np.ndarray:
        """(2, 7) LQR gain at the goal on (x, θ, α, α̇, v, θ̇) of the goal frame (zero on y),
        with the weight ``q_hold_pos`` on x.  The same design with ``q_pos`` gives the
        cost-to-go used as the tracking recursion's terminal weight (a stiffer hold must not
        stiffen the last tracking gains)."""
        from scipy.linalg import solve_continuous_are

        o = self.options
        A, B = FullModel(self.params).linearize()
        idx = [0, 2, 3, 4, 5, 6]
        Ar, Br = A[np.ix_(idx, idx)], B[idx]
        R = o.r * np.eye(2)
        rest = [o.q_theta, o.q_alpha, o.q_alpha_dot, o.q_v, o.q_omega]
        self._hold_idx = idx
        self._hold_P = solve_continuous_are(Ar, Br, np.diag([o.q_pos] + rest), R)
        X = solve_continuous_are(Ar, Br, np.diag([o.q_hold_pos] + rest), R)
        K = np.zeros((2, 7))
        K[:, idx] = np.linalg.solve(R, Br.T @ X)
        return K

    # ------------------------------------------------------------------ control
    def _new_posture(self) -> PostureController:
        return PostureController(self.params, tuple(self.goal), gains=self.posture_gains or None)

    def torque(self, t: float, state: np.ndarray) -> np.ndarray:
        s = np.asarray(state, dtype=float)
        rows = s.reshape(-1, 7)
        n = len(rows)
        if self._t0 is None:
            self._t0 = float(t)
            self._start(rows)
        st = self._stack
        if n != st["n"]:
            raise ControllerError(f"controller 'plan': planned for {st['n']} rows, called with {n} (reset first)")
        tau = float(t) - self._t0
        d = self._dob.update(t, rows)
        out = np.zeros((n, 2))
        free = np.ones(n, dtype=bool)
        free[list(self._posture_rows)] = False
        track = free & (tau < st["M"] * st["dt"] - 1e-12)
        if track.any():
            r = np.flatnonzero(track)
            pos = tau / st["dt"][r]
            i = np.minimum(pos.astype(int), st["M"][r] - 1)
            a = (pos - i)[:, None]
            ref = (1.0 - a) * st["X"][r, i] + a * st["X"][r, i + 1]
            err = rows[r] - ref
            err[:, 2] = wrap_angle(err[:, 2])
            out[r] = st["U"][r, i] - np.einsum("nij,nj->ni", st["K"][r, i], err)
        hold = free & ~track
        if hold.any():
            r = np.flatnonzero(hold)
            rel = self.frame.relative(rows[r])
            rel[:, 2] = wrap_angle(rel[:, 2])
            far = np.hypot(rel[:, 0], rel[:, 1]) > self.options.r_recover
            for j in r[far]:           # pushed away after the plan: the posture law for good
                self._posture_rows[int(j)] = self._new_posture()
            out[r[~far]] = -rel[~far] @ self.K_hold.T
        out[free] -= d[free]                   # cancel the estimated torque offset
        for j, ctrl in self._posture_rows.items():
            out[j] = ctrl(t, rows[j])          # (the posture law has observers of its own)
        out = np.clip(out, -self.options.torque_limit, self.options.torque_limit)
        self._dob.applied(out)
        return out.reshape(s.shape[:-1] + (2,))

    def describe(self) -> dict[str, Any]:
        d: dict[str, Any] = {"name": self.name, "goal": self.goal.tolist(), "options": asdict(self.options),
                             "switching": "once (plan → goal hold at T; posture law if pushed away)",
                             "internal_state": ["plans", "TV-LQR gains", "start time", "disturbance observer",
                                                "posture controllers"]}
        if self.plans:
            d["plans"] = [None if p is None else {"T": float(p.T), "N": int(p.N), "status": p.status}
                          for p in self.plans]
        if any(self.plan_errors):
            d["plan_errors"] = self.plan_errors
        d["posture_rows"] = sorted(self._posture_rows)
        return d


def _factory(params: Params | None = None, goal=(0.0, 0.0, 0.0), gains=None, **kw) -> PlanTracker:
    return PlanTracker(params=params, goal=goal, gains=gains, **kw)


register_controller("plan", _factory)
