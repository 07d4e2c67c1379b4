"""The input checks of ``mipctl/PointStabilize-v0`` (:mod:`mipctl.envs.point_stabilize`): its
configuration, its realism, the actions of a step and the options of a reset.  Each refuses a
bad value with a ``ValueError`` naming the field and the rule."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..realism import Realism
from ..errors import EnvError

__all__ = ["DEFAULT_WEIGHTS", "check_realism", "check_config", "check_actions", "check_options"]

#: cost weights of the reward (see the docstring of PointStabilizeEnv)
DEFAULT_WEIGHTS = {"distance": 0.5, "heading": 0.5, "tilt": 2.0, "effort": 0.1}


def check_realism(realism, dt: float) -> tuple[Realism | None, int]:
    """(realism, action delay in environment steps); the environment's step is its sampling."""
    if realism is None:
        return None, 0
    if realism == "robot" or (isinstance(realism, Realism) and realism.is_robot):
        raise EnvError("realism 'robot': not in the environment (its action is the wheel torque and its "
                         "observation the state; the robot chain's controller runs on board: mipctl.simulate)")
    if not isinstance(realism, Realism):
        raise EnvError(f"realism {realism!r}: must be a mipctl.Realism or None")
    if realism.sampling is not None and abs(realism.sampling.period - dt) > 1e-12:
        raise EnvError(f"realism.sampling.period = {realism.sampling.period!r}: the environment samples every "
                         f"dt = {dt!r}; use sampling=None or period = dt")
    nd = 0
    if realism.delay is not None:
        m = realism.delay.seconds / dt
        nd = int(round(m))
        if abs(m - nd) > 1e-9 * max(1.0, m):
            raise EnvError(f"realism.delay.seconds = {realism.delay.seconds!r}: "
                             f"must be a whole multiple of dt = {dt!r}")
    return realism, nd


def check_config(goal, start_radius, dt, substeps, max_episode_seconds, torque_limit, alpha_limit, arena,
                  noise, weights):
    g = np.asarray(goal, dtype=float)
    if g.shape != (3,) or not np.all(np.isfinite(g)):
        raise EnvError(f"goal {goal!r}: must be three finite numbers x_d, y_d, theta_d")
    for name, val in (("start_radius", start_radius), ("dt", dt), ("max_episode_seconds", max_episode_seconds),
                      ("torque_limit", torque_limit), ("alpha_limit", alpha_limit), ("arena", arena)):
        if not (isinstance(val, (int, float)) and math.isfinite(val) and val > 0):
            raise EnvError(f"{name} = {val!r}: must be a finite number > 0")
    if not (isinstance(noise, (int, float)) and math.isfinite(noise) and noise >= 0):
        raise EnvError(f"noise = {noise!r}: must be a finite number >= 0")
    if not (isinstance(substeps, int) and substeps >= 1):
        raise EnvError(f"substeps = {substeps!r}: must be an integer >= 1")
    if alpha_limit >= math.pi / 2:
        raise EnvError(f"alpha_limit = {alpha_limit!r}: must be < pi/2")
    if start_radius >= arena:
        raise EnvError(f"start_radius = {start_radius!r}: must be < arena = {arena!r}")
    w = {**DEFAULT_WEIGHTS, **(weights or {})}
    unknown = sorted(set(w) - set(DEFAULT_WEIGHTS))
    if unknown:
        raise EnvError(f"weights: unknown key {unknown[0]!r}, expected {sorted(DEFAULT_WEIGHTS)}")
    for k, v in w.items():
        if not (math.isfinite(float(v)) and float(v) >= 0):
            raise EnvError(f"weights[{k!r}] = {v!r}: must be finite and >= 0")
    steps = int(round(max_episode_seconds / dt))
    return g, max(steps, 1), {k: float(v) for k, v in w.items()}


def check_actions(action, n: int | None) -> np.ndarray:
    """Normalised actions (τ_r, τ_l) / torque_limit as floats of shape (2,) (``n`` None) or
    (n, 2), clipped to [−1, 1].  A wrong size or a non-finite entry is refused: a NaN would
    reach the plant and end the episode as if the robot had fallen."""
    shape = (2,) if n is None else (n, 2)
    try:
        a = np.asarray(action, dtype=float)
    except (TypeError, ValueError):
        raise EnvError(f"action {action!r}: must be numbers (tau_r, tau_l) / torque_limit") from None
    if a.size != math.prod(shape):
        raise EnvError(f"action: must have shape {shape} ((tau_r, tau_l) / torque_limit), got {a.shape}")
    a = a.reshape(shape)
    bad = ~np.isfinite(a)
    if bad.any():
        where = "" if n is None else f" of robot {int(np.nonzero(bad.any(axis=1))[0][0])}"
        raise EnvError(f"action{where}: must be finite, got {a if n is None else a[bad.any(axis=1)][0]}")
    return np.clip(a, -1.0, 1.0)


def check_options(options) -> dict[str, Any]:
    """``reset``'s options: a dict with the keys ``state`` and ``goal`` (either may be left out)."""
    if options is None:
        return {}
    if not isinstance(options, dict):
        raise EnvError(f"options {options!r}: must be a dict with the keys 'state' and/or 'goal'")
    unknown = sorted(str(k) for k in options if k not in ("state", "goal"))
    if unknown:
        raise EnvError(f"options[{unknown[0]!r}]: not an option of reset (they are 'state' and 'goal')")
    return options
