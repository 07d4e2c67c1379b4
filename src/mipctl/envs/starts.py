"""The random starts of ``mipctl/PointStabilize-v0``: one generator per robot, so that a robot
draws the same starts alone (:class:`~mipctl.envs.point_stabilize.PointStabilizeEnv`) and as one
copy of the vector environment."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["sample_starts", "starts_from_uniform", "StartDraws"]


def sample_starts(rngs, goals: np.ndarray, start_radius: float, noise: float) -> np.ndarray:
    """Random initial states (k, 7), one per generator of ``rngs``: position uniform in the disc
    of ``start_radius`` about its goal (``goals`` (k, 3)), heading uniform in [−π, π), α, α̇, v,
    θ̇ uniform in ±``noise``.  Draws 7 numbers from each generator (the same numbers whether
    drawn for one robot or for many)."""
    u = np.array([rng.uniform(size=7) for rng in rngs]).reshape(-1, 7)
    return starts_from_uniform(u, goals, start_radius, noise)


def starts_from_uniform(u: np.ndarray, goals: np.ndarray, start_radius: float, noise: float) -> np.ndarray:
    """:func:`sample_starts` from its draws ``u`` (k, 7), uniform in [0, 1)."""
    r = start_radius * np.sqrt(u[:, 0])
    phi = 2.0 * math.pi * u[:, 1]
    out = np.empty((u.shape[0], 7))
    out[:, 0] = goals[:, 0] + r * np.cos(phi)
    out[:, 1] = goals[:, 1] + r * np.sin(phi)
    out[:, 2] = -math.pi + 2.0 * math.pi * u[:, 2]
    out[:, 3:] = noise * (2.0 * u[:, 3:] - 1.0)
    return out


class StartDraws:
    """The seven uniform numbers of each robot's next start (:func:`sample_starts`), drawn from
    the robot's own generator ``block`` starts at a time: the same numbers as one
    ``uniform(size=7)`` per start (a generator hands out its doubles in order, whatever the
    size of the request), without a Python call per robot that restarts.

    >>> from gymnasium.utils import seeding
    >>> d = StartDraws([seeding.np_random(1)[0], seeding.np_random(2)[0]], block=2)
    >>> u = np.vstack([d.take([0, 1]), d.take([1]), d.take([1]), d.take([0])])
    >>> g1, g2 = seeding.np_random(1)[0], seeding.np_random(2)[0]
    >>> bool(np.array_equal(u, [g1.uniform(size=7), g2.uniform(size=7), g2.uniform(size=7),
    ...                         g2.uniform(size=7), g1.uniform(size=7)]))
    True
    """

    def __init__(self, rngs, block: int = 32):
        self.rngs = list(rngs)
        self.block = int(block)
        self.buf = np.empty((len(self.rngs), self.block, 7))
        self.next = np.full(len(self.rngs), self.block)

    def take(self, idx) -> np.ndarray:
        """(k, 7) draws of the robots ``idx`` (distinct indices), one start each."""
        idx = np.asarray(idx, dtype=np.int64)
        for i in idx[self.next[idx] == self.block]:
            self.buf[i] = self.rngs[i].uniform(size=(self.block, 7))
            self.next[i] = 0
        u = self.buf[idx, self.next[idx]]
        self.next[idx] += 1
        return u
