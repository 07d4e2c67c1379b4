"""``mipctl/PointStabilize-v0``: drive the mobile inverted pendulum to a goal pose while balancing.

The plant is :class:`mipctl.FullModel` advanced by the engine's loop (:class:`mipctl.engine.stepper.Stepper`:
fixed-step RK4, compiled, the torques held over each environment step), with the realism
chain of :class:`mipctl.Realism` (observation noise, action delay, torque limit, wheel friction,
parameter mismatch).  The environment is made of parts that the vectorised one
(:mod:`mipctl.envs.vector`) uses too, so that they agree step for step: the validated
configuration (:class:`~mipctl.envs.checks.EnvConfig`), the task (:class:`~mipctl.envs.task.Task`:
spaces, observation, reward, episode end), the realism chain (:class:`~mipctl.envs.chain.Chain`),
the random starts (:mod:`mipctl.envs.starts`) and the frames (:class:`~mipctl.envs.render.Renderer`).
"""

from __future__ import annotations

import inspect
from typing import Any

import gymnasium as gym
import numpy as np

from ..errors import EnvError
from ..params import Params
from ..realism import Realism
from .chain import Chain
from .checks import DEFAULT_WEIGHTS, EnvConfig, check_actions, check_config, check_reset
from .render import Renderer, has_display
from .starts import sample_starts
from .task import OBS_NAMES, Task

__all__ = ["PointStabilizeEnv", "OBS_NAMES", "DEFAULT_WEIGHTS"]


class PointStabilizeEnv(gym.Env):
    """
    ## Description

    The mobile inverted pendulum (MIP, a two-wheeled self-balancing robot) of Table 2 of
    *Nonlinear control of mobile inverted pendulum* must drive to a goal pose
    ``(x_d, y_d, θ_d)`` in the plane and stay there, balancing.  The robot is non-holonomic
    (it cannot move sideways) and under-actuated (two wheel torques for the position, the
    heading and the pendulum's tilt).  The plant is the complete model
    :class:`mipctl.FullModel` (rolling without slip, the paper's model plus the two
    terms it omits), integrated with RK4 (``substeps`` steps per environment step, the
    torques held).

    State (not observed directly; in ``info["state"]``): ``(x, y, θ, α, α̇, v, θ̇)`` =
    position of the axle midpoint [m], heading [rad], pendulum tilt from the vertical
    (> 0 leaning forward) [rad], its rate [rad/s], forward speed [m/s], yaw rate [rad/s].

    ## Action Space

    ``Box(-1, 1, (2,), float32)``: the motor torques in units of ``torque_limit``
    (default 1.5 N m), ``(τ_r, τ_l) = torque_limit · action`` (a normalised box, as
    Gymnasium's checker recommends); actions outside the box are clipped; a non-finite action
    or one of another size is refused (``ValueError``).
    :meth:`action_from_torque` converts torques [N m] to an action.

    | Num | Action                                        | Min | Max |
    |-----|-----------------------------------------------|-----|-----|
    | 0   | τ_r / torque_limit, torque of the right wheel | -1  | 1   |
    | 1   | τ_l / torque_limit, torque of the left wheel  | -1  | 1   |

    ``τ_r = τ_l > 0`` accelerates forward (and tilts the body back); ``τ_r > τ_l`` turns left.

    ## Observation Space

    ``Box(-high, high, (8,), float32)``, the state relative to the goal; every component is
    clipped to its bounds (so the observation is always in the space).

    | Num | Observation                                      | Min    | Max   |
    |-----|--------------------------------------------------|--------|-------|
    | 0   | x of the robot in the goal frame [m]             | -arena | arena |
    | 1   | y of the robot in the goal frame [m]             | -arena | arena |
    | 2   | sin(θ − θ_d)                                      | -1     | 1     |
    | 3   | cos(θ − θ_d)                                      | -1     | 1     |
    | 4   | α, tilt [rad]                                    | -π/2   | π/2   |
    | 5   | α̇ [rad/s]                                        | -50    | 50    |
    | 6   | v, forward speed [m/s]                           | -10    | 10    |
    | 7   | θ̇, yaw rate [rad/s]                              | -50    | 50    |

    The goal frame has its origin at ``(x_d, y_d)`` and its x axis along ``θ_d``, so the
    goal is the origin of the observation with ``sin = 0, cos = 1`` and zero velocities.

    ## Rewards

    Every step gives ``r = exp(−cost) ∈ (0, 1]`` with
    ``cost = w_distance·d + w_heading·(1 − cos(θ − θ_d)) + w_tilt·α² + w_effort·|τ/τ_max|²``,
    ``d`` the distance to the goal, evaluated after the step (defaults
    ``w = {"distance": 0.5, "heading": 0.5, "tilt": 2.0, "effort": 0.1}``).  The reward is
    1 at the goal, upright, at rest with no effort; because it is positive, falling
    (which ends the episode) forfeits the rest of the episode's reward.

    ## Starting State

    The goal is ``goal`` (default ``(0, 0, 0)``).  The robot starts uniformly in the disc of
    radius ``start_radius`` (default 2 m) about the goal, with a heading uniform in
    ``[−π, π)`` and ``α, α̇, v, θ̇`` uniform in ``±noise`` (default 0.05).
    ``reset(options={"state": x0, "goal": (x_d, y_d, θ_d)})`` sets either exactly.

    ## Episode End

    1. Termination: the robot falls, ``|α| ≥ alpha_limit`` (default 1.0 rad, < π/2).
    2. Termination: it leaves the arena, distance to the goal ``> arena`` (default 10 m),
       or the state becomes non-finite.
    3. Truncation: ``max_episode_seconds`` (default 10 s, i.e. 500 steps of 0.02 s) elapse.

    ## Arguments

    ```python
    >>> import gymnasium as gym
    >>> import mipctl.envs
    >>> env = gym.make("mipctl/PointStabilize-v0", goal=(1.0, 0.5, 0.0))
    >>> obs, info = env.reset(seed=0)
    >>> obs.shape, sorted(info)
    ((8,), ['distance', 'goal', 'heading_error', 'state'])
    >>> obs, reward, terminated, truncated, info = env.step([0.0, 0.0])
    >>> 0.0 < reward <= 1.0
    True

    ```

    | Parameter             | Type          | Default       | Description                                          |
    |-----------------------|---------------|---------------|------------------------------------------------------|
    | `render_mode`         | str or None   | None          | "rgb_array" (top + side view), "human" (a window, where a display exists) |
    | `goal`                | 3 floats      | (0, 0, 0)     | goal pose x_d, y_d, θ_d                              |
    | `params`              | Params        | Table 2       | physical parameters of the robot                     |
    | `dt`                  | float         | 0.02          | seconds per environment step                         |
    | `substeps`            | int           | 10            | RK4 steps per environment step                       |
    | `max_episode_seconds` | float         | 10.0          | truncation time                                      |
    | `torque_limit`        | float         | 1.5           | torque of action ±1 [N m]                            |
    | `alpha_limit`         | float         | 1.0           | fall threshold on α [rad]                            |
    | `arena`               | float         | 10.0          | leaving this distance from the goal terminates [m]   |
    | `start_radius`        | float         | 2.0           | initial distance from the goal is at most this [m]   |
    | `noise`               | float         | 0.05          | initial α, α̇, v, θ̇ uniform in ±noise                |
    | `weights`             | dict          | see Rewards   | cost weights                                         |
    | `model`               | str           | "full"        | ODE plant: "full" or "paper"                         |
    | `realism`             | Realism       | None          | observation noise, action delay, torque limit, wheel friction, per-episode parameter mismatch (:class:`mipctl.Realism`; the environment's step is its sampling) |

    ## Vectorized environment

    ``gymnasium.make_vec("mipctl/PointStabilize-v0", num_envs=N,
    vectorization_mode="vector_entry_point")`` gives :class:`PointStabilizeVectorEnv`, which
    steps N robots at once through the vectorised model (next-step autoreset); seeded
    with ``seed`` it matches N single environments seeded ``seed, seed + 1, ...``.

    ## Version History

    * v0: initial version.
    """  # noqa: E501 - Markdown table rows cannot be wrapped

    #: "human" (a Matplotlib window) is offered only where a display exists
    metadata = {"render_modes": (["human", "rgb_array"] if has_display() else ["rgb_array"]), "render_fps": 50}

    def __init__(self, render_mode: str | None = None, *, goal=(0.0, 0.0, 0.0), params: Params | None = None,
                 dt: float = 0.02, substeps: int = 10, max_episode_seconds: float = 10.0,
                 torque_limit: float = 1.5, alpha_limit: float = 1.0, arena: float = 10.0,
                 start_radius: float = 2.0, noise: float = 0.05, weights: dict[str, float] | None = None,
                 model: str = "full", realism: Realism | None = None) -> None:
        if render_mode == "human" and not has_display():
            raise gym.error.Error("render_mode='human': no display found; use render_mode='rgb_array'")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise EnvError(f"render_mode {render_mode!r}: must be None or one of {self.metadata['render_modes']}")
        self.render_mode = render_mode
        c = self.config = check_config(
            goal=goal, params=params, dt=dt, substeps=substeps, max_episode_seconds=max_episode_seconds,
            torque_limit=torque_limit, alpha_limit=alpha_limit, arena=arena, start_radius=start_radius,
            noise=noise, weights=weights, model=model, realism=realism)
        self.goal, self.max_episode_steps, self.weights = c.goal.copy(), c.max_episode_steps, c.weights
        self.params, self.model, self.realism = c.params, c.model, c.realism
        self.dt, self.substeps, self.h = c.dt, c.substeps, c.h
        self.torque_limit, self.alpha_limit, self.arena = c.torque_limit, c.alpha_limit, c.arena
        self.start_radius, self.noise = c.start_radius, c.noise
        self.metadata = {**self.metadata, "render_fps": int(round(1.0 / self.dt))}
        self.task = Task(c.arena, c.torque_limit, c.alpha_limit, c.weights)
        self.chain = Chain(c, 1)
        self.renderer = Renderer(c.params, c.start_radius, self.metadata["render_fps"])
        self.observation_space = self.task.observation_space()
        self.action_space = self.task.action_space()
        self.state: np.ndarray | None = None
        self.steps = 0
        self.t = 0.0
        self._trail: list[np.ndarray] = []

    @classmethod
    def configuration(cls, **kwargs: Any) -> EnvConfig:
        """The validated configuration of ``PointStabilizeEnv(**kwargs)`` (the defaults of its
        arguments for those not given; ``render_mode`` is not part of it)."""
        bound = inspect.signature(cls.__init__).bind_partial(**kwargs)
        bound.apply_defaults()
        args = {k: v for k, v in bound.arguments.items() if k not in ("self", "render_mode")}
        return check_config(**args)

    # ------------------------------------------------------------------ API
    def action_from_torque(self, torque) -> np.ndarray:
        """The action that applies ``torque = (τ_r, τ_l)`` [N m] (clipped to the limit)."""
        return np.clip(np.asarray(torque, dtype=float) / self.torque_limit, -1.0, 1.0).astype(np.float32)

    def _info(self, dist=None, eth=None) -> dict[str, Any]:
        if dist is None:
            _, _, dist, eth = self.task.reward_end1(self.state, self.goal, np.zeros(2))
        return {"state": self.state.copy(), "goal": self.goal.copy(), "distance": float(dist),
                "heading_error": float(eth)}

    def _observe(self) -> np.ndarray:
        return self.task.observe1(self.chain.seen(self.state[None])[0], self.goal)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        self.goal, state = check_reset(options, self.config.goal, self.alpha_limit)
        if state is None:
            state = sample_starts([self.np_random], self.goal[None], self.start_radius, self.noise)[0]
        self.state = state
        self.steps, self.t = 0, 0.0
        self.chain.reset_rows(0, None if seed is None else [seed])
        self._trail = [self.state[:2].copy()]
        if self.render_mode == "human":
            self.render()
        return self._observe(), self._info()

    def step(self, action):
        if self.state is None:
            raise gym.error.ResetNeeded("call reset() before step()")
        tau = self.torque_limit * check_actions(action, None)
        self.state = self.chain.step(self.state[None], tau[None])[0]
        self.steps += 1
        self.t = self.steps * self.dt
        reward, terminated, dist, eth = self.task.reward_end1(self.state, self.goal, tau)
        truncated = (not terminated) and self.steps >= self.max_episode_steps
        self._trail.append(self.state[:2].copy())
        if self.render_mode == "human":
            self.render()
        return self._observe(), reward, terminated, bool(truncated), self._info(dist, eth)

    # ------------------------------------------------------------------ rendering
    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array' or 'human'")
            return None
        if self.state is None:
            raise gym.error.ResetNeeded("call reset() before render()")
        if self.render_mode == "rgb_array":
            return self.renderer.rgb(self.t, self.state, self.goal, self._trail)
        self.renderer.show(self.t, self.state, self.goal, self._trail)
        return None

    def close(self):
        self.renderer.close()


def __getattr__(name: str):
    """``PointStabilizeVectorEnv``, at home in :mod:`mipctl.envs.vector`, is still found here."""
    if name == "PointStabilizeVectorEnv":
        from .vector import PointStabilizeVectorEnv

        return PointStabilizeVectorEnv
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
