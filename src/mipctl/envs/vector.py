"""The vectorised ``mipctl/PointStabilize-v0``: N robots stepped at once, through the parts of
the single environment (:mod:`mipctl.envs.point_stabilize`): its configuration, task, realism
chain, random starts and frames, each owned here for the N robots."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ..errors import EnvError
from .chain import Chain
from .checks import check_actions, check_reset
from .point_stabilize import PointStabilizeEnv
from .render import Renderer
from .starts import StartDraws, starts_from_uniform
from .task import Task

__all__ = ["PointStabilizeVectorEnv"]


def _seeds(seed, n: int) -> list:
    """The seeds of the ``n`` robots of ``reset(seed=seed)``: an int gives ``seed + i``."""
    if seed is None:
        return [None] * n
    if isinstance(seed, (int, np.integer)):
        return [int(seed) + i for i in range(n)]
    seeds = list(seed)
    if len(seeds) != n:
        raise EnvError(f"seed: expected {n} seeds, got {len(seeds)}")
    return seeds


class PointStabilizeVectorEnv(VectorEnv):
    """``num_envs`` copies of :class:`~mipctl.envs.PointStabilizeEnv` stepped at once through
    the vectorised model on an (N, 7) state array.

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
        c = self.config = PointStabilizeEnv.configuration(**kwargs)
        self.task = Task(c.arena, c.torque_limit, c.alpha_limit, c.weights)
        self.single_observation_space = self.task.observation_space()
        self.single_action_space = self.task.action_space()
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.metadata = {**self.metadata, "render_fps": int(round(1.0 / c.dt))}
        self.chain = Chain(c, num_envs)
        self.task.prepare_rows()
        self.renderer = Renderer(c.params, c.start_radius, self.metadata["render_fps"])
        self.states = np.zeros((num_envs, 7))
        self.goals = np.tile(c.goal, (num_envs, 1))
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

    def _starts(self, rows: np.ndarray) -> np.ndarray:
        """New random starts of the robots ``rows`` toward their goals."""
        c = self.config
        return starts_from_uniform(self._draws.take(rows), self.goals[rows], c.start_radius, c.noise)

    def reset(self, *, seed: int | list[int] | None = None, options: dict[str, Any] | None = None):
        """Reset every robot.  ``seed``: an int (robot i gets ``seed + i``) or a list of N
        seeds; ``options``: ``{"state": (N, 7) or (7,), "goal": (N, 3) or (3,)}``."""
        seeds = _seeds(seed, self.num_envs)
        if seed is not None or not self._draws.rngs:
            self._draws = StartDraws([seeding.np_random(s)[0] for s in seeds])
            self._np_random, self._np_random_seed = seeding.np_random(seeds[0])
        self.goals, states = check_reset(options, self.config.goal, self.config.alpha_limit, self.num_envs)
        self.states = states if states is not None else self._starts(np.arange(self.num_envs))
        self.steps[:] = 0
        self._prev_done[:] = False
        self._started = True
        self.chain.reset_rows(np.arange(self.num_envs), None if seed is None else seeds)
        _, _, dist, eth = self.task.reward_end(self.states, self.goals, np.zeros((self.num_envs, 2)))
        return self.task.observe(self.chain.seen(self.states), self.goals), self._infos(dist, eth)

    def step(self, actions):
        if not self._started:
            raise gym.error.ResetNeeded("call reset() before step()")
        c = self.config
        tau = c.torque_limit * check_actions(actions, self.num_envs)
        self.states = self.chain.step(self.states, tau, active=~self._prev_done)
        self.steps += 1
        reward, terminated, dist, eth = self.task.reward_end(self.states, self.goals, tau)
        truncated = ~terminated & (self.steps >= c.max_episode_steps)
        reward = np.asarray(reward, dtype=np.float64)
        # next-step autoreset of the robots whose episode ended at the previous step
        done_before = np.flatnonzero(self._prev_done)
        if len(done_before):  # as PointStabilizeEnv.reset() without options: the default goal
            self.goals[done_before] = c.goal
            self.states[done_before] = self._starts(done_before)
            self.chain.reset_rows(done_before)
            self.steps[done_before] = 0
            reward[done_before] = 0.0
            terminated[done_before] = False
            truncated[done_before] = False
            _, _, d2, e2 = self.task.reward_end(self.states[done_before], self.goals[done_before],
                                                np.zeros((len(done_before), 2)))
            dist[done_before], eth[done_before] = d2, e2
        self._prev_done = terminated | truncated
        return (self.task.observe(self.chain.seen(self.states), self.goals), reward, terminated, truncated,
                self._infos(dist, eth))

    def render(self):
        """A tuple of the robots' frames (as :meth:`PointStabilizeEnv.render`, each with its
        current position as the trail)."""
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array'")
            return None
        dt = self.config.dt
        return tuple(self.renderer.rgb(float(self.steps[i] * dt), self.states[i], self.goals[i], [self.states[i, :2]])
                     for i in range(self.num_envs))

    def close_extras(self, **kwargs: Any) -> None:
        self.renderer.close()
