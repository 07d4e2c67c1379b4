"""Metrics of a closed-loop run, computed from its recorded trajectory.

Every function takes plain arrays (times ``t`` of shape (N,), states of shape (N, 7) in the
order (x, y, θ, α, α̇, v, θ̇), torques of shape (N, 2)) so that it can be checked on
synthetic trajectories; :func:`summarize` applies them all to a
:class:`~mipctl.simulate.Result`.

Conventions
-----------
* "first entry" below a threshold: the first recorded time with value < threshold;
* "settle" (stays below): the first recorded time from which the value stays < threshold
  to the end of the run; ``t[0]`` if it is below throughout, ``None`` if the last sample is not
  below or (in :func:`summarize`) if it has stayed below for less than ``min_hold`` (5 %) of
  the run;
* the *residual window* is the last ``fraction`` of the recorded run (default 20 %);
* angles are wrapped into [−π, π) (the kernels' one wrap); the alignment error with the line through the target is
  taken modulo π (the homing reference (16) lets the robot face the target or turn its back
  on it), and is not tested within ``near`` of the target, where θ_ref is ill-defined;
* the *settled* oscillation after first coming within ``near`` of the goal (at ``t5``) is measured
  over the second half of the remaining time, ``[t5 + (T − t5)/2, T]``: the overshoot just after
  arrival is left out, and the window always lies after the arrival;
* peaks and total variations are over the recorded samples (the simulator keeps every
  ``record_every``-th step), so they are as fine as the recording.

Times are returned as ``float`` or ``None`` (never reached), so the values go straight into
JSON.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from . import _kernels as K
from ._kernels import laws as KL
from ._kernels import metrics as KM
from .errors import SimulationError

__all__ = [
    "distance", "goal_frame_states", "first_entry_time", "settle_time", "pose_settle_time", "wrap_angle",
    "heading_error", "line_error", "align_time", "residual_window", "residual_motion",
    "peak_abs", "total_variation", "count_sign_changes", "relay_switches", "summarize",
    "DEFAULTS",
]

#: default thresholds of :func:`summarize`
DEFAULTS: dict[str, float] = {
    "near": 0.05,          # [m] "within 5 cm"
    "close": 0.01,         # [m] "within 1 cm"
    "align_z3": 0.01,      # [m] |z3| tolerance of "aligned with the line to the target"
    "align_angle": 0.01,   # [rad] |θ − θ_ref| (mod π) tolerance of "aligned"
    "fraction": 0.2,       # residual window: last 20 % of the run
    "min_hold": 0.05,      # "stays below" must hold for at least this fraction of the run
}


def _f(x) -> float | None:
    """A JSON-friendly float (``None`` for NaN/None)."""
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


# --------------------------------------------------------------------------- geometry
def goal_frame_states(states: np.ndarray, goal=(0.0, 0.0, 0.0)) -> np.ndarray:
    """States seen from the goal frame (the goal becomes the origin with heading 0)."""
    s = np.array(states, dtype=float, copy=True)
    g = np.asarray(goal, dtype=float)
    s[..., 0], s[..., 1], s[..., 2] = K.to_goal_frame(s[..., 0], s[..., 1], s[..., 2], g[0], g[1], g[2])
    return s


def distance(states: np.ndarray, goal=(0.0, 0.0, 0.0)) -> np.ndarray:
    """Distance of the axle centre to the goal point [m]."""
    s = np.asarray(states, dtype=float)
    return np.hypot(s[..., 0] - goal[0], s[..., 1] - goal[1])


def wrap_angle(a):
    """Angle [rad] wrapped into [−π, π): the package's one wrap
    (:func:`mipctl._kernels.laws.wrap_angle`), on arrays."""
    return KL.wrap_angle(np.asarray(a, dtype=float))


def heading_error(theta, goal_theta: float = 0.0):
    """θ − θ_d [rad] wrapped into [−π, π)."""
    return wrap_angle(np.asarray(theta, dtype=float) - goal_theta)


def line_error(states: np.ndarray, goal=(0.0, 0.0, 0.0)) -> np.ndarray:
    """θ − θ_ref of the homing law (16), in the goal frame, folded modulo π to [−π/2, π/2).

    Zero when the robot's heading lies along the line through the target (either way).
    """
    r = goal_frame_states(states, goal)
    e = r[..., 2] - K.theta_ref(r[..., 0], r[..., 1])
    return e - np.pi * np.floor((e + 0.5 * np.pi) / np.pi)


def _z3(states: np.ndarray, goal) -> np.ndarray:
    r = goal_frame_states(states, goal)
    return K.to_z(*(r[..., i] for i in range(7)))[2]


# --------------------------------------------------------------------------- crossing times
def first_entry_time(t, value, threshold: float) -> float | None:
    """First time with ``value < threshold`` (``None`` if never)."""
    t = np.asarray(t, dtype=float)
    below = np.asarray(value, dtype=float) < threshold
    idx = np.flatnonzero(below)
    return _f(t[idx[0]]) if idx.size else None


def settle_time(t, value, threshold: float, min_hold: float = 0.0) -> float | None:
    """First time from which ``value < threshold`` holds to the end of the record.

    ``t[0]`` if it holds throughout; ``None`` if the last sample is not below (NaN counts as
    not below) or if it has held for less than ``min_hold`` seconds at the end of the record
    (a run that happens to end during a brief visit below the threshold has not settled).
    """
    t = np.asarray(t, dtype=float)
    below = np.asarray(value, dtype=float) < threshold
    if below.size == 0 or not below[-1]:
        return None
    bad = np.flatnonzero(~below)
    ts = t[0] if bad.size == 0 else t[bad[-1] + 1]
    if t[-1] - ts < min_hold:
        return None
    return _f(ts)


def pose_settle_time(t, states, goal=(0.0, 0.0, 0.0), tol_pos: float = KM.TOL_POS,
                     tol_ang: float = KM.TOL_ANG) -> float | None:
    """First time [s] from which the run stays within ``tol_pos`` [m] and ``tol_ang`` [rad]
    of the goal pose to the end of the record (the loop's own "inside" rule,
    :func:`mipctl._kernels.metrics.inside`); ``None`` if it is not inside at the end."""
    s = np.asarray(states, dtype=float)
    d2, dth = KM.pose_errors(s[:, 0], s[:, 1], s[:, 2], goal[0], goal[1], goal[2])
    ins = KM.inside(d2, dth, tol_pos, tol_ang)
    return settle_time(t, np.where(ins, 0.0, 1.0), 0.5)


def align_time(t, states, goal=(0.0, 0.0, 0.0), z3_tol: float = 0.01,
               angle_tol: float = 0.01, min_hold: float = 0.0, exclude_radius: float = 0.0) -> float | None:
    """First time from which the robot stays aligned with the line through the target:
    |z3| < ``z3_tol`` and |θ − θ_ref| (mod π) < ``angle_tol`` (see :func:`settle_time`).

    Samples closer than ``exclude_radius`` to the target count as aligned: there θ_ref of (16)
    is ill-defined (it jumps when the robot passes over the target).
    """
    s = np.asarray(states, dtype=float)
    worst = np.maximum(np.abs(_z3(s, goal)) / z3_tol, np.abs(line_error(s, goal)) / angle_tol)
    worst = np.where(distance(s, goal) < exclude_radius, 0.0, worst)
    return settle_time(t, worst, 1.0, min_hold)


# --------------------------------------------------------------------------- residual motion
def residual_window(t, fraction: float = 0.2) -> np.ndarray:
    """Boolean mask of the last ``fraction`` of the time span (at least one sample)."""
    t = np.asarray(t, dtype=float)
    if not 0.0 < fraction <= 1.0:
        raise SimulationError(f"fraction = {fraction!r}: must be in (0, 1]")
    start = t[-1] - fraction * (t[-1] - t[0])
    mask = t >= start
    mask[-1] = True
    return mask


def residual_motion(t, states, goal=(0.0, 0.0, 0.0), fraction: float = 0.2) -> dict[str, Any]:
    """Amplitude and speed of the motion left over the last ``fraction`` of the run.

    Returns ``window_start`` [s], ``amplitude`` = max distance to the goal [m],
    ``z2_amplitude`` = max |z2| (along the robot's heading, goal frame) [m],
    ``speed_max`` = max |v| and ``speed_rms`` [m/s], ``alpha_max`` = max |α| [rad],
    ``theta_dot_max`` = max |θ̇| [rad/s], ``heading_span`` = max − min of θ [rad].
    """
    t = np.asarray(t, dtype=float)
    s = np.asarray(states, dtype=float)
    m = residual_window(t, fraction)
    w = s[m]
    r = goal_frame_states(w, goal)
    z2 = r[:, 0] * np.cos(r[:, 2]) + r[:, 1] * np.sin(r[:, 2])
    return {
        "window_start": _f(t[m][0]),
        "amplitude": _f(np.max(distance(w, goal))),
        "z2_amplitude": _f(np.max(np.abs(z2))),
        "speed_max": _f(np.max(np.abs(w[:, 5]))),
        "speed_rms": _f(np.sqrt(np.mean(w[:, 5] ** 2))),
        "alpha_max": _f(np.max(np.abs(w[:, 3]))),
        "theta_dot_max": _f(np.max(np.abs(w[:, 6]))),
        "heading_span": _f(np.ptp(w[:, 2])),
    }


# --------------------------------------------------------------------------- effort
def peak_abs(x) -> float | None:
    """max |x| ignoring NaN (the torque after a fall is NaN)."""
    a = np.abs(np.asarray(x, dtype=float))
    a = a[np.isfinite(a)]
    return _f(a.max()) if a.size else None


def total_variation(x) -> float | None:
    """Σ |x[k+1] − x[k]| over the finite samples."""
    a = np.asarray(x, dtype=float)
    a = a[np.isfinite(a)]
    return _f(np.sum(np.abs(np.diff(a)))) if a.size else None


def count_sign_changes(x) -> int:
    """Number of sign changes of ``x`` (zeros are skipped)."""
    s = np.sign(np.asarray(x, dtype=float))
    s = s[s != 0]
    return int(np.count_nonzero(s[1:] != s[:-1]))


def relay_switches(z2, z5, k5: float, k6: float) -> int:
    """Switches of the discontinuous term k5·sign(z2) + k6·sign(z5) of (27)/(28), counted
    on the recorded samples."""
    term = k5 * np.sign(np.asarray(z2, dtype=float)) + k6 * np.sign(np.asarray(z5, dtype=float))
    return int(np.count_nonzero(np.diff(term) != 0))


# --------------------------------------------------------------------------- all of them
def _goal_and_gains(result, goal, gains) -> tuple[np.ndarray, list[float]]:
    """The goal (x_d, y_d, θ_d) and the gains k1..k6 of a run: as given, else the controller's
    in ``result.meta``."""
    ctrl = (getattr(result, "meta", None) or {}).get("controller")
    ctrl = ctrl if isinstance(ctrl, dict) else {}
    goal = np.asarray(goal if goal is not None else ctrl.get("goal", (0.0, 0.0, 0.0)), dtype=float)
    if gains is None:
        g = ctrl.get("gains") or {}
        gains = [g.get(k, 0.0) for k in ("k1", "k2", "k3", "k4", "k5", "k6")]
    return goal, gains


def _after_arrival(t, d, s, z, t_near, gains) -> dict[str, Any]:
    """The motion after the first entry within ``near`` (at ``t_near``; None: never): how far it
    comes back out, and the oscillation it settles into (the second half of the time after that
    first entry)."""
    if t_near is None:
        return {"max_distance_after_5cm": None, "relay_switches_after_5cm": None, "settled_window_start": None,
                "settled_amplitude": None, "settled_speed_max": None}
    after = t >= t_near
    late = t >= t_near + 0.5 * (t[-1] - t_near)
    return {"max_distance_after_5cm": _f(d[after].max()),
            "relay_switches_after_5cm": relay_switches(z[after, 1], z[after, 4], gains[4], gains[5]),
            "settled_window_start": _f(t[late][0]),
            "settled_amplitude": _f(d[late].max()),
            "settled_speed_max": _f(np.abs(s[late, 5]).max())}


def _at_alignment(t, d, z, t_align) -> dict[str, Any]:
    """At the alignment time: is the robot facing the target (z2 < 0: the target lies ahead),
    and how far from it."""
    if t_align is None:
        return {"align_facing_target": None, "align_distance": None}
    ia = int(np.searchsorted(t, t_align))
    return {"align_facing_target": bool(z[ia, 1] < 0), "align_distance": _f(d[ia])}


def summarize(result, goal=None, gains=None, **thresholds) -> dict[str, Any]:
    """Every metric of one run (a :class:`~mipctl.simulate.Result` or anything with ``t``,
    ``states``, ``torques``, ``status``, ``t_end`` and ``meta``).

    ``goal`` defaults to the controller's goal in ``result.meta``; ``gains`` (k1...k6) to the
    controller's gains there (used to count the switches of the relay term).
    Thresholds: see :data:`DEFAULTS`.
    """
    opts = {**DEFAULTS, **thresholds}
    unknown = set(thresholds) - set(DEFAULTS)
    if unknown:
        raise SimulationError(f"unknown threshold {sorted(unknown)[0]!r}: expected one of {sorted(DEFAULTS)}")
    goal, gains = _goal_and_gains(result, goal, gains)
    t = np.asarray(result.t, dtype=float)
    s = np.asarray(result.states, dtype=float)
    tau = np.asarray(result.torques, dtype=float)
    ok = np.all(np.isfinite(s), axis=1)
    t, s, tau_ok = t[ok], s[ok], tau[ok]
    d = distance(s, goal)
    r = goal_frame_states(s, goal)
    z = np.stack(K.to_z(*(r[:, i] for i in range(7))), axis=-1)
    near, close = opts["near"], opts["close"]
    hold = opts["min_hold"] * (t[-1] - t[0]) if t.size else 0.0
    t_near = first_entry_time(t, d, near)
    out: dict[str, Any] = {
        "status": str(result.status),
        "t_end": _f(result.t_end),
        "n_samples": int(t.size),
        "record_interval": _f(t[1] - t[0]) if t.size > 1 else None,
        "goal": [float(v) for v in goal],
        "initial_distance": _f(d[0]),
        "max_distance": _f(d.max()),
        "min_distance": _f(d.min()),
        "t_min_distance": _f(t[int(np.argmin(d))]),
        "t_align": align_time(t, s, goal, opts["align_z3"], opts["align_angle"], hold, near),
        "t_first_5cm": t_near,
        "t_stay_5cm": settle_time(t, d, near, hold),
        "t_first_1cm": first_entry_time(t, d, close),
        "t_stay_1cm": settle_time(t, d, close, hold),
        "final_position_error": _f(d[-1]),
        "final_heading": _f(s[-1, 2]),
        "final_heading_error": _f(heading_error(s[-1, 2], goal[2])),
        "final_line_error": _f(line_error(s[-1:], goal)[0]),
        "final_alpha": _f(s[-1, 3]),
        "final_speed": _f(s[-1, 5]),
        "peak_alpha": peak_abs(s[:, 3]),
        "peak_tau_r": peak_abs(tau_ok[:, 0]),
        "peak_tau_l": peak_abs(tau_ok[:, 1]),
        "tv_tau_r": total_variation(tau_ok[:, 0]),
        "tv_tau_l": total_variation(tau_ok[:, 1]),
        "residual": residual_motion(t, s, goal, opts["fraction"]),
        "relay_switches": relay_switches(z[:, 1], z[:, 4], gains[4], gains[5]),
        "lyapunov_V0": _f(0.5 * (z[0, 0] ** 2 + z[0, 1] ** 2 + z[0, 4] ** 2)),
        "lyapunov_Vend": _f(0.5 * (z[-1, 0] ** 2 + z[-1, 1] ** 2 + z[-1, 4] ** 2)),
    }
    out.update(_after_arrival(t, d, s, z, t_near, gains))
    out.update(_at_alignment(t, d, z, out["t_align"]))
    # at the end: does the heading point at the target (z2 < 0), and d(distance)/dt = v z2 / d
    out["final_facing_target"] = bool(z[-1, 1] < 0)
    out["final_radial_speed"] = _f(z[-1, 4] * z[-1, 1] / d[-1]) if d[-1] > 0 else 0.0
    return out
