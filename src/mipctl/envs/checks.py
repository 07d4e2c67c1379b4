"""The input checks of ``mipctl/PointStabilize-v0`` (:mod:`mipctl.envs.point_stabilize`): its
configuration (:class:`EnvConfig`, with its realism), the actions of a step and the options of
a reset.  Each refuses a bad value with a ``ValueError`` of the error family naming the field
and the rule."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import EnvError, RealismError
from ..limits import finite_positive
from ..params import Params
from ..realism import Realism

__all__ = ["DEFAULT_WEIGHTS", "EnvConfig", "check_realism", "check_config", "check_actions", "check_options",
           "check_reset"]

#: cost weights of the reward (see the docstring of PointStabilizeEnv)
DEFAULT_WEIGHTS = {"distance": 0.5, "heading": 0.5, "tilt": 2.0, "effort": 0.1}


@dataclass(frozen=True, eq=False)
class EnvConfig:
    """The validated configuration of the environment (the arguments of
    :class:`~mipctl.envs.PointStabilizeEnv`, see its docstring), shared by the single and the
    vector environment.  Times in seconds, torques in N m, angles in rad, lengths in m."""

    goal: np.ndarray            # the default goal (x_d, y_d, θ_d), read-only
    params: Params
    dt: float                   # seconds per environment step (its control sample)
    substeps: int               # RK4 steps per environment step
    max_episode_steps: int      # truncation, in steps
    torque_limit: float         # torque of action ±1
    alpha_limit: float          # fall threshold on |α|
    arena: float                # distance to the goal that ends the episode
    start_radius: float
    noise: float                # initial α, α̇, v, θ̇ uniform in ±noise
    weights: dict[str, float]
    model: str                  # "full" or "paper"
    realism: Realism | None
    n_delay: int                # the action delay in environment steps

    @property
    def h(self) -> float:
        """The RK4 step [s]."""
        return self.dt / self.substeps


def check_realism(realism, dt: float) -> tuple[Realism | None, int]:
    """(realism, action delay in environment steps); the environment's step is its sampling.
    The delay's whole number of steps is :meth:`mipctl.realism.Delay.steps`'s."""
    if realism is None:
        return None, 0
    if realism == "robot" or (isinstance(realism, Realism) and realism.is_robot):
        raise EnvError("realism 'robot': not in the environment (its action is the wheel torque and its "
                       "observation the state; the robot chain's controller runs on board: mipctl.simulate)")
    if not isinstance(realism, Realism):
        raise EnvError(f"realism {realism!r}: must be a mipctl.Realism or None")
    if realism.sampling is not None:
        try:
            per_step = realism.sampling.steps(dt)
        except RealismError:
            per_step = None
        if per_step != 1:
            raise EnvError(f"realism.sampling.period = {realism.sampling.period!r}: the environment samples "
                           f"every dt = {dt!r}; use sampling=None or period = dt")
    return realism, realism.delay.steps(dt) if realism.delay is not None else 0


def check_config(*, goal, params, dt, substeps, max_episode_seconds, torque_limit, alpha_limit, arena,
                 start_radius, noise, weights, model, realism) -> EnvConfig:
    """The :class:`EnvConfig` of the environment's arguments (the defaults are
    :class:`~mipctl.envs.PointStabilizeEnv`'s)."""
    g = np.asarray(goal, dtype=float)
    if g.shape != (3,) or not np.all(np.isfinite(g)):
        raise EnvError(f"goal {goal!r}: must be three finite numbers x_d, y_d, theta_d")
    g.setflags(write=False)
    pos = {name: finite_positive(name, val, EnvError) for name, val in (
        ("start_radius", start_radius), ("dt", dt), ("max_episode_seconds", max_episode_seconds),
        ("torque_limit", torque_limit), ("alpha_limit", alpha_limit), ("arena", arena))}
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
    if model not in ("full", "paper"):
        raise EnvError(f"model {model!r}: must be 'full' or 'paper'")
    realism, n_delay = check_realism(realism, pos["dt"])
    steps = int(round(pos["max_episode_seconds"] / pos["dt"]))
    return EnvConfig(goal=g, params=params if params is not None else Params.paper(), dt=pos["dt"],
                     substeps=int(substeps), max_episode_steps=max(steps, 1), torque_limit=pos["torque_limit"],
                     alpha_limit=pos["alpha_limit"], arena=pos["arena"], start_radius=pos["start_radius"],
                     noise=float(noise), weights={k: float(v) for k, v in w.items()}, model=model,
                     realism=realism, n_delay=n_delay)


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


def _option_rows(options: dict[str, Any], key: str, default, width: int, n: int | None, rule: str) -> np.ndarray:
    """``options[key]`` (else ``default``) as finite floats (width,) (``n`` None) or broadcast to (n, width)."""
    value = options.get(key, default)
    try:
        a = np.asarray(value, dtype=float)
        a = a.copy() if n is None else np.broadcast_to(a, (n, width)).copy()
    except (TypeError, ValueError):
        a = None
    if a is None or a.shape[-1:] != (width,) or a.ndim != (1 if n is None else 2) or not np.all(np.isfinite(a)):
        shape = f"{width}" if n is None else f"{width} or ({n}, {width})"
        raise EnvError(f"options[{key!r}] = {value!r:.80}: must be {shape} finite numbers{rule}")
    return a


def check_reset(options, default_goal: np.ndarray, alpha_limit: float, n: int | None = None):
    """(goals, states or None) of ``reset``'s options for one robot (``n`` None:
    goal (3,), state (7,)) or ``n`` robots (each (3,) or (n, 3), (7,) or (n, 7)): the goal
    ``default_goal`` unless given; the states, if given, with |α| < ``alpha_limit``."""
    options = check_options(options)
    goals = _option_rows(options, "goal", default_goal, 3, n, " (x_d, y_d, theta_d)")
    states = None
    if "state" in options:
        rule = f" with |alpha| < {alpha_limit}"
        states = _option_rows(options, "state", None, 7, n, rule)
        if np.any(np.abs(states[..., 3]) >= alpha_limit):
            raise EnvError(f"options['state']: must be 7 finite numbers{rule}")
    return goals, states
