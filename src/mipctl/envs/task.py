"""The task of ``mipctl/PointStabilize-v0``: its spaces, observation, reward and episode end.

The formulas are the kernels of :mod:`mipctl._kernels.task` (the state in the goal frame,
``r = exp(−cost)``, the fall and arena rules); :class:`Task` evaluates them on one robot
through their compiled copies (a few microseconds) and on arrays of robots through the
compiled passes once :meth:`Task.prepare_rows` has run (the vector environment), else with
NumPy.  The single and the vector environment each own one.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from .._kernels import task as KT

__all__ = ["OBS_NAMES", "Task", "obs_bounds"]

#: observation components, in order
OBS_NAMES = ("x_goal", "y_goal", "sin_heading_error", "cos_heading_error", "alpha", "alpha_dot", "v",
             "theta_dot")


def obs_bounds(arena: float) -> np.ndarray:
    """Upper bounds (8,) of the observation (the lower ones are their negatives), those of
    :func:`mipctl._kernels.task.observation_bounds`: ``arena`` [m], 1, 1, π/2 [rad], 50
    [rad/s], 10 [m/s], 50 [rad/s]."""
    return np.array(KT.observation_bounds(float(arena)), dtype=np.float32)


def _rows(a: np.ndarray) -> np.ndarray:
    """``a`` as C-contiguous float64 (the compiled passes' one signature)."""
    return np.ascontiguousarray(a, dtype=np.float64)


class Task:
    """Observation, reward and end of an episode of the task.

    Parameters
    ----------
    arena : distance to the goal that ends an episode [m] (also the bound of the position)
    torque_limit : torque of action ±1 [N m] (the effort's scale)
    alpha_limit : fall threshold on |α| [rad]
    weights : cost weights ``distance``, ``heading``, ``tilt``, ``effort``
    compiled : the compiled kernels (default) or NumPy
    """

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

    def observation_space(self) -> spaces.Box:
        """The observation space: ``Box(-high, high, (8,), float32)`` with ``high = obs_bounds(arena)``."""
        high = obs_bounds(self.arena)
        return spaces.Box(-high, high, dtype=np.float32)

    @staticmethod
    def action_space() -> spaces.Box:
        """The action space: the torques in units of the torque limit, ``Box(-1, 1, (2,), float32)``."""
        return spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)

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
        """(reward, terminated, distance [m], heading error [rad]), each (N,), after the
        torques ``tau`` (N, 2) [N m]."""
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
