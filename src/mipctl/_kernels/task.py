"""The Gymnasium task ``mipctl/PointStabilize-v0`` as kernels: the observation, the reward and
the end of an episode (:mod:`mipctl.envs.point_stabilize`; the vector environment calls them on
arrays of robots, the single one compiled on scalars).

Task vector ``W = (w_distance, w_heading, w_tilt, w_effort, torque_limit, alpha_limit, arena)``.
"""

from __future__ import annotations

import numpy as np

from .dynamics import to_goal_frame
from .laws import wrap_angle
from .metrics import finite7

W_DIST, W_HEAD, W_TILT, W_EFF, W_TAU, W_ALPHA, W_ARENA, W_N = 0, 1, 2, 3, 4, 5, 6, 7


def _bounded(value, high):
    """``value`` clipped to ±high, 0 where it is not finite."""
    return np.where(np.isfinite(value), np.minimum(np.maximum(value, 0.0 - high), high), 0.0)


def observation_bounds(arena):
    """The bounds of the observation's eight components (the lower ones are their negatives):
    ``arena`` [m] for the position in the goal frame, 1 for sin and cos e_θ, π/2 [rad] for α,
    50 [rad/s] for α̇, 10 [m/s] for v, 50 [rad/s] for θ̇."""
    return arena, arena, 1.0, 1.0, 0.5 * np.pi, 50.0, 10.0, 50.0


def observation(x, y, th, al, ald, v, thd, gx, gy, gth, arena):
    """(x_g, y_g, sin e_θ, cos e_θ, α, α̇, v, θ̇): the state in the goal frame, each component
    clipped to its bound (:func:`observation_bounds`), non-finite components 0."""
    xg, yg, eth = to_goal_frame(x, y, th, gx, gy, gth)
    b = observation_bounds(arena)
    return (_bounded(xg, b[0]), _bounded(yg, b[1]), _bounded(np.sin(eth), b[2]), _bounded(np.cos(eth), b[3]),
            _bounded(al, b[4]), _bounded(ald, b[5]), _bounded(v, b[6]), _bounded(thd, b[7]))


def reward_end(x, y, th, al, ald, v, thd, gx, gy, gth, tau_r, tau_l, W):
    """(reward, terminated, distance, heading error) after a step with torques (τ_r, τ_l):
    ``r = exp(−cost)``, ``cost = w_d·d + w_h·(1 − cos e_θ) + w_t·α² + w_e·|τ/τ_max|²``;
    terminated when the state is not finite, |α| ≥ alpha_limit or d > arena."""
    xg, yg, eth = to_goal_frame(x, y, th, gx, gy, gth)
    dist = np.sqrt(xg * xg + yg * yg)
    ur = tau_r / W[W_TAU]
    ul = tau_l / W[W_TAU]
    cost = (W[W_DIST] * dist + W[W_HEAD] * (1.0 - np.cos(eth)) + W[W_TILT] * al * al
            + W[W_EFF] * (ur * ur + ul * ul))
    finite = finite7(x, y, th, al, ald, v, thd)
    terminated = np.logical_or(np.logical_not(finite),
                               np.logical_or(np.abs(al) >= W[W_ALPHA], dist > W[W_ARENA]))
    reward = np.where(finite, np.exp(0.0 - np.where(finite, cost, 0.0)), 0.0)
    return reward, terminated, dist, wrap_angle(eth)
