"""``mipctl/PointStabilize-v0``: drive the mobile inverted pendulum to a goal pose while balancing.

The plant is :class:`mipctl.FullModel` advanced by the engine's loop (:class:`mipctl.engine.stepper.Stepper`:
fixed-step RK4, compiled, the torques held over each environment step), with the realism
chain of :class:`mipctl.Realism` (observation noise, action delay, torque limit, wheel friction,
parameter mismatch).  The single environment and the vectorised one share every function of
this module, so they agree step for step.
"""

from __future__ import annotations

import math
import os
import sys
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from .._kernels import task as KT
from .._kernels.realism import state_noise
from ..engine.stepper import Stepper
from ..params import Params
from ..realism import Realism
from .checks import DEFAULT_WEIGHTS, check_actions, check_config, check_options, check_realism
from .starts import StartDraws, sample_starts, starts_from_uniform
from ..errors import EnvError

__all__ = ["PointStabilizeEnv", "PointStabilizeVectorEnv", "OBS_NAMES", "DEFAULT_WEIGHTS"]

#: observation components, in order
OBS_NAMES = ("x_goal", "y_goal", "sin_heading_error", "cos_heading_error", "alpha", "alpha_dot", "v",
             "theta_dot")


# ---------------------------------------------------------------------------- shared kernels
def obs_bounds(arena: float) -> np.ndarray:
    """Upper bounds of the observation (the lower ones are their negatives)."""
    return np.array([arena, arena, 1.0, 1.0, math.pi / 2, 50.0, 10.0, 50.0], dtype=np.float32)


def _rows(a: np.ndarray) -> np.ndarray:
    """``a`` as C-contiguous float64 (the compiled passes' one signature)."""
    return np.ascontiguousarray(a, dtype=np.float64)


class _Task:
    """Observation and reward of the task (the kernels of :mod:`mipctl._kernels.task`): on one
    robot through their compiled copies (a few microseconds), on arrays of robots through the
    compiled passes once :meth:`prepare_rows` has run (the vector environment), else with NumPy."""

    def __init__(self, arena: float, torque_limit: float, alpha_limit: float, weights: dict[str, float],
                 compiled: bool = True) -> None:
        self.arena = float(arena)
        self.W = np.array([weights["distance"], weights["heading"], weights["tilt"], weights["effort"],
                           torque_limit, alpha_limit, arena], dtype=float)
        self._Wt = tuple(float(w) for w in self.W)
        self._obs1 = self._rew1 = self._obs_n = self._rew_n = None
        self.compiled = compiled
        if compiled:
            from ..engine.compiled import variant

            v = variant("fast").compiled
            self._obs1, self._rew1 = v["observation"], v["reward_end"]

    def prepare_rows(self) -> None:
        """Load (or compile) the compiled passes over arrays of robots now, not at the first step."""
        if not self.compiled or self._obs_n is not None:
            return
        from ..engine.compiled import shared_pass

        self._obs_n, self._rew_n = shared_pass("observation_pass"), shared_pass("reward_pass")
        one = np.zeros((1, 7))
        self.observe(one, np.zeros((1, 3)))
        self.reward_end(one, np.zeros((1, 3)), np.zeros((1, 2)))

    def observe(self, states: np.ndarray, goals: np.ndarray) -> np.ndarray:
        """(N, 8) float32 observations of states (N, 7) toward goals (N, 3)."""
        if self._obs_n is not None:
            out = np.empty((states.shape[0], 8), dtype=np.float32)
            self._obs_n(_rows(states), _rows(goals), self.arena, out)
            return out
        o = KT.observation(*(states[:, i] for i in range(7)), goals[:, 0], goals[:, 1], goals[:, 2], self.arena)
        return np.stack(o, axis=-1).astype(np.float32)

    def reward_end(self, states: np.ndarray, goals: np.ndarray, tau: np.ndarray):
        """(reward, terminated, distance, heading error), each (N,)."""
        if self._rew_n is not None:
            n = states.shape[0]
            out = (np.empty(n), np.empty(n, dtype=bool), np.empty(n), np.empty(n))
            self._rew_n(_rows(states), _rows(goals), _rows(tau), self.W, *out)
            return out
        r = KT.reward_end(*(states[:, i] for i in range(7)), goals[:, 0], goals[:, 1], goals[:, 2],
                          tau[:, 0], tau[:, 1], self.W)
        return np.asarray(r[0], float), np.asarray(r[1], bool), np.asarray(r[2], float), np.asarray(r[3], float)

    def observe1(self, state: np.ndarray, goal: np.ndarray) -> np.ndarray:
        """The observation (8,) of one robot."""
        if self._obs1 is None:
            return self.observe(state[None], goal[None])[0]
        s = state.tolist()
        return np.array(self._obs1(*s, float(goal[0]), float(goal[1]), float(goal[2]), self.arena), dtype=np.float32)

    def reward_end1(self, state: np.ndarray, goal: np.ndarray, tau: np.ndarray):
        """(reward, terminated, distance, heading error) of one robot, as Python scalars."""
        if self._rew1 is None:
            r = self.reward_end(state[None], goal[None], tau[None])
            return float(r[0][0]), bool(r[1][0]), float(r[2][0]), float(r[3][0])
        s = state.tolist()
        r = self._rew1(*s, float(goal[0]), float(goal[1]), float(goal[2]), float(tau[0]), float(tau[1]), self._Wt)
        return float(r[0]), bool(r[1]), float(r[2]), float(r[3])


class _Chain:
    """The realism chain of an environment of ``n`` robots, around the engine's :class:`Stepper`:
    the action delayed by whole steps, the torque limited, the plant with wheel friction and
    (per episode) parameter mismatch, the observation seen through sensor noise.  Row ``i``
    is run id ``i`` — or, once reset with a seed, run id = that seed (so that a vector of
    environments seeded ``s, s+1, ...`` equals single environments seeded so): its noise is
    drawn from the run id (one draw per environment step), the parameters of its ``e``-th
    episode from (run id, e)."""

    def __init__(self, realism, n: int, dt: float, h: float, substeps: int, model: str, params: Params) -> None:
        self.realism, self.nd = check_realism(realism, dt)
        rl = self.realism
        self.n = n
        self.params = params
        self.stepper = Stepper(n, h, substeps, model, params, rl.friction if rl is not None else None)
        self.std = np.asarray(rl.noise.std) if rl is not None and rl.noise is not None else None
        self.keys = rl.noise_keys(np.arange(n)) if self.std is not None else None
        self.limit = rl.saturation.limit if rl is not None and rl.saturation is not None else np.inf
        self.ring = np.zeros((max(self.nd, 1), n, 2))
        self.count = np.zeros(n, dtype=np.uint64)
        self.episode = np.zeros(n, dtype=np.int64)
        self.run_ids = np.arange(n, dtype=np.int64)

    def reset_rows(self, rows, seeds=None) -> None:
        """Start new episodes in ``rows`` (run ids from ``seeds`` when given)."""
        rows = np.atleast_1d(rows)
        rl = self.realism
        if seeds is not None:
            self.run_ids[rows] = seeds
            self.episode[rows] = 0
            self.count[rows] = 0
            if self.std is not None:
                self.keys = rl.noise_keys(self.run_ids)
        self.ring[:, rows] = 0.0
        if rl is not None and rl.mismatch is not None:
            for i in rows:
                p = rl.plant_params(self.params, [int(self.run_ids[i])], episode=int(self.episode[i]))[0]
                self.stepper.set_params(int(i), p)
        self.episode[rows] += 1

    def step(self, states: np.ndarray, tau: np.ndarray, active=None) -> np.ndarray:
        """States after one environment step with the commanded torques ``tau`` (N, 2);
        rows not ``active`` (being reset instead) do not count the step."""
        tau = np.minimum(np.maximum(tau, -self.limit), self.limit)
        if self.nd:
            slot = self.count % np.uint64(self.nd)
            applied = self.ring[slot.astype(np.int64), np.arange(self.n)].copy()
            self.ring[slot.astype(np.int64), np.arange(self.n)] = tau
            tau = np.where((self.count >= np.uint64(self.nd))[:, None], applied, 0.0)
        out, _ = self.stepper.advance(states, tau)
        self.count += np.uint64(1) if active is None else np.asarray(active, dtype=np.uint64)
        return out

    def seen(self, states: np.ndarray) -> np.ndarray:
        """The states as the agent observes them (with sensor noise)."""
        if self.std is None:
            return states
        z = state_noise(self.keys, self.count)
        return np.stack([states[:, i] + self.std[i] * z[i] for i in range(7)], axis=-1)


def _has_display() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")) or sys.platform in ("darwin", "win32")


# ---------------------------------------------------------------------------- single robot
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
    metadata = {"render_modes": (["human", "rgb_array"] if _has_display() else ["rgb_array"]), "render_fps": 50}

    def __init__(self, render_mode: str | None = None, *, goal=(0.0, 0.0, 0.0), params: Params | None = None,
                 dt: float = 0.02, substeps: int = 10, max_episode_seconds: float = 10.0,
                 torque_limit: float = 1.5, alpha_limit: float = 1.0, arena: float = 10.0,
                 start_radius: float = 2.0, noise: float = 0.05, weights: dict[str, float] | None = None,
                 model: str = "full", realism: Realism | None = None) -> None:
        if render_mode == "human" and not _has_display():
            raise gym.error.Error("render_mode='human': no display found; use render_mode='rgb_array'")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise EnvError(f"render_mode {render_mode!r}: must be None or one of {self.metadata['render_modes']}")
        self.render_mode = render_mode
        self.goal, self.max_episode_steps, self.weights = check_config(
            goal, start_radius, dt, substeps, max_episode_seconds, torque_limit, alpha_limit, arena, noise, weights)
        self._default_goal = self.goal.copy()
        self.params = params if params is not None else Params.paper()
        if model not in ("full", "paper"):
            raise EnvError(f"model {model!r}: must be 'full' or 'paper'")
        self.model = model
        self.dt, self.substeps, self.h = float(dt), int(substeps), float(dt) / int(substeps)
        self.realism = realism
        self._chain = _Chain(realism, 1, self.dt, self.h, self.substeps, model, self.params)
        self.torque_limit, self.alpha_limit, self.arena = float(torque_limit), float(alpha_limit), float(arena)
        self.start_radius, self.noise = float(start_radius), float(noise)
        self.metadata = {**self.metadata, "render_fps": int(round(1.0 / self.dt))}
        self._high = obs_bounds(self.arena)
        self._task = _Task(self.arena, self.torque_limit, self.alpha_limit, self.weights)
        self.observation_space = spaces.Box(-self._high, self._high, dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self.state: np.ndarray | None = None
        self.steps = 0
        self.t = 0.0
        self._trail: list[np.ndarray] = []
        self._scene = None
        self._human_fig = None

    # ------------------------------------------------------------------ API
    def action_from_torque(self, torque) -> np.ndarray:
        """The action that applies ``torque = (τ_r, τ_l)`` [N m] (clipped to the limit)."""
        return np.clip(np.asarray(torque, dtype=float) / self.torque_limit, -1.0, 1.0).astype(np.float32)

    def _info(self, dist=None, eth=None) -> dict[str, Any]:
        if dist is None:
            _, _, dist, eth = self._task.reward_end1(self.state, self.goal, np.zeros(2))
        return {"state": self.state.copy(), "goal": self.goal.copy(), "distance": float(dist),
                "heading_error": float(eth)}

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        options = check_options(options)
        self.goal = np.asarray(options.get("goal", self._default_goal), dtype=float)
        if self.goal.shape != (3,) or not np.all(np.isfinite(self.goal)):
            raise EnvError(f"options['goal'] = {options.get('goal')!r}: must be three finite numbers")
        if "state" in options:
            s = np.asarray(options["state"], dtype=float)
            if s.shape != (7,) or not np.all(np.isfinite(s)) or abs(s[3]) >= self.alpha_limit:
                raise EnvError(f"options['state']: must be 7 finite numbers with |alpha| < {self.alpha_limit}")
            self.state = s.copy()
        else:
            self.state = sample_starts([self.np_random], self.goal[None], self.start_radius, self.noise)[0]
        self.steps, self.t = 0, 0.0
        self._chain.reset_rows(0, None if seed is None else [seed])
        self._trail = [self.state[:2].copy()]
        if self.render_mode == "human":
            self.render()
        return self._task.observe1(self._chain.seen(self.state[None])[0], self.goal), self._info()

    def step(self, action):
        if self.state is None:
            raise gym.error.ResetNeeded("call reset() before step()")
        tau = self.torque_limit * check_actions(action, None)
        self.state = self._chain.step(self.state[None], tau[None])[0]
        self.steps += 1
        self.t = self.steps * self.dt
        reward, terminated, dist, eth = self._task.reward_end1(self.state, self.goal, tau)
        truncated = (not terminated) and self.steps >= self.max_episode_steps
        self._trail.append(self.state[:2].copy())
        if self.render_mode == "human":
            self.render()
        return (self._task.observe1(self._chain.seen(self.state[None])[0], self.goal), reward, terminated,
                bool(truncated), self._info(dist, eth))

    # ------------------------------------------------------------------ rendering
    def _frame(self, figure=None):
        from ..animate import Scene

        if self._scene is None or not np.array_equal(self._scene.goal, self.goal) or figure is not None:
            r = self.start_radius + 0.5
            ext = (self.goal[0] - r, self.goal[0] + r, self.goal[1] - r, self.goal[1] + r)
            if self._scene is not None and figure is None:
                self._scene.close()
            self._scene = Scene(self.params, self.goal, extent=ext, size=(600, 300), figure=figure)
        trail = np.asarray(self._trail) if self._trail else None
        self._scene.update(self.t, self.state, 0.0, trail)
        return self._scene

    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array' or 'human'")
            return None
        if self.state is None:
            raise gym.error.ResetNeeded("call reset() before render()")
        if self.render_mode == "rgb_array":
            return self._frame().to_array()
        import matplotlib.pyplot as plt

        if self._human_fig is None or not plt.fignum_exists(self._human_fig.number):
            self._human_fig = plt.figure(figsize=(6, 3))
            self._scene = None
            self._frame(self._human_fig)
        else:
            self._frame()
        self._human_fig.canvas.draw_idle()
        plt.pause(1.0 / self.metadata["render_fps"])
        return None

    def close(self):
        if self._human_fig is not None:
            import matplotlib.pyplot as plt

            plt.close(self._human_fig)
            self._human_fig = None
        if self._scene is not None:
            self._scene.close()
            self._scene = None


# ---------------------------------------------------------------------------- N robots
class PointStabilizeVectorEnv(VectorEnv):
    """``num_envs`` copies of :class:`PointStabilizeEnv` stepped at once through the vectorised
    :meth:`mipctl.FullModel.derivative` on an (N, 7) state array.

    Same arguments as the single environment plus ``num_envs``.  Autoreset mode: next step
    (an episode that ends at step k is reset at step k + 1, whose action is ignored and
    whose reward is 0).  Sub-environment ``i`` has its own random generator, seeded
    ``seed + i`` by ``reset(seed=seed)``, so the batch equals N single environments seeded
    ``seed, seed + 1, ...`` (as :class:`gymnasium.vector.SyncVectorEnv` seeds them).
    Infos: ``state`` (N, 7), ``goal`` (N, 3), ``distance`` and ``heading_error`` (N,), each
    with its ``_key`` mask.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 50, "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int = 1, render_mode: str | None = None, **kwargs: Any) -> None:
        if not (isinstance(num_envs, int) and num_envs >= 1):
            raise EnvError(f"num_envs = {num_envs!r}: must be an integer >= 1")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise EnvError(f"render_mode {render_mode!r}: must be None or 'rgb_array'")
        steps = kwargs.pop("max_episode_steps", None)
        if steps is not None:  # as gymnasium.make_vec may pass it: the same limit in seconds
            kwargs["max_episode_seconds"] = int(steps) * float(kwargs.get("dt", 0.02))
        self.num_envs = num_envs
        self.render_mode = render_mode
        self._proto = PointStabilizeEnv(None, **kwargs)  # validated configuration, spaces, plant
        e = self._proto
        self.single_observation_space = e.observation_space
        self.single_action_space = e.action_space
        self.observation_space = batch_space(e.observation_space, num_envs)
        self.action_space = batch_space(e.action_space, num_envs)
        self.metadata = {**self.metadata, "render_fps": e.metadata["render_fps"]}
        self._kwargs = kwargs
        self._chain = _Chain(e.realism, num_envs, e.dt, e.h, e.substeps, e.model, e.params)
        e._task.prepare_rows()
        self.states = np.zeros((num_envs, 7))
        self.goals = np.tile(e.goal, (num_envs, 1))
        self.steps = np.zeros(num_envs, dtype=np.int64)
        self._prev_done = np.zeros(num_envs, dtype=bool)
        self._draws = StartDraws([])   # each robot's generator of start draws (set by reset)
        self._started = False

    def __repr__(self) -> str:
        return f"PointStabilizeVectorEnv(num_envs={self.num_envs})"

    def _infos(self, dist, eth) -> dict[str, Any]:
        ones = np.ones(self.num_envs, dtype=bool)
        return {"state": self.states.copy(), "_state": ones, "goal": self.goals.copy(), "_goal": ones.copy(),
                "distance": np.asarray(dist, dtype=float), "_distance": ones.copy(),
                "heading_error": np.asarray(eth, dtype=float), "_heading_error": ones.copy()}

    def reset(self, *, seed: int | list[int] | None = None, options: dict[str, Any] | None = None):
        """Reset every robot.  ``seed``: an int (robot i gets ``seed + i``) or a list of N
        seeds; ``options``: ``{"state": (N, 7) or (7,), "goal": (N, 3) or (3,)}``."""
        if seed is None:
            seeds = [None] * self.num_envs
        elif isinstance(seed, (int, np.integer)):
            seeds = [int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise EnvError(f"seed: expected {self.num_envs} seeds, got {len(seeds)}")
        if seed is not None or not self._draws.rngs:
            self._draws = StartDraws([seeding.np_random(s)[0] for s in seeds])
            self._np_random, self._np_random_seed = seeding.np_random(seeds[0])
        options = check_options(options)
        e = self._proto
        goals = np.broadcast_to(np.asarray(options.get("goal", e._default_goal), dtype=float),
                                (self.num_envs, 3)).copy()
        if not np.all(np.isfinite(goals)):
            raise EnvError("options['goal']: must be finite")
        self.goals = goals
        if "state" in options:
            s = np.broadcast_to(np.asarray(options["state"], dtype=float), (self.num_envs, 7)).copy()
            if not np.all(np.isfinite(s)) or np.any(np.abs(s[:, 3]) >= e.alpha_limit):
                raise EnvError(f"options['state']: must be finite with |alpha| < {e.alpha_limit}")
            self.states = s
        else:
            self.states = starts_from_uniform(self._draws.take(np.arange(self.num_envs)), self.goals,
                                              e.start_radius, e.noise)
        self.steps[:] = 0
        self._prev_done[:] = False
        self._started = True
        self._chain.reset_rows(np.arange(self.num_envs), None if seed is None else seeds)
        _, _, dist, eth = e._task.reward_end(self.states, self.goals, np.zeros((self.num_envs, 2)))
        return e._task.observe(self._chain.seen(self.states), self.goals), self._infos(dist, eth)

    def step(self, actions):
        if not self._started:
            raise gym.error.ResetNeeded("call reset() before step()")
        e = self._proto
        tau = e.torque_limit * check_actions(actions, self.num_envs)
        self.states = self._chain.step(self.states, tau, active=~self._prev_done)
        self.steps += 1
        reward, terminated, dist, eth = e._task.reward_end(self.states, self.goals, tau)
        truncated = ~terminated & (self.steps >= e.max_episode_steps)
        reward = np.asarray(reward, dtype=np.float64)
        # next-step autoreset of the robots whose episode ended at the previous step
        done_before = np.flatnonzero(self._prev_done)
        if len(done_before):  # as PointStabilizeEnv.reset() without options: the default goal
            self.goals[done_before] = e._default_goal
            self.states[done_before] = starts_from_uniform(self._draws.take(done_before), self.goals[done_before],
                                                           e.start_radius, e.noise)
            self._chain.reset_rows(done_before)
            self.steps[done_before] = 0
            reward[done_before] = 0.0
            terminated[done_before] = False
            truncated[done_before] = False
            _, _, d2, e2 = e._task.reward_end(self.states[done_before], self.goals[done_before],
                                              np.zeros((len(done_before), 2)))
            dist[done_before], eth[done_before] = d2, e2
        self._prev_done = terminated | truncated
        return (e._task.observe(self._chain.seen(self.states), self.goals), reward, terminated, truncated,
                self._infos(dist, eth))

    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array'")
            return None
        frames = []
        e = self._proto
        for i in range(self.num_envs):
            e.state, e.goal, e.t = self.states[i], self.goals[i], float(self.steps[i] * e.dt)
            e._trail = [self.states[i, :2]]
            frames.append(e._frame().to_array())
        return tuple(frames)

    def close_extras(self, **kwargs: Any) -> None:
        self._proto.close()
