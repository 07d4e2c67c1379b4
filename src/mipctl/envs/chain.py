"""The realism chain of ``mipctl/PointStabilize-v0`` around the engine's
:class:`~mipctl.engine.stepper.Stepper`, made of the engine's own parts: the torque limit
(:func:`~mipctl._kernels.realism.saturate`), the action delay (the delay ring of
:func:`~mipctl._kernels.realism.delayed_slot`, sampled at every environment step), the plant
with wheel friction and per-episode parameter mismatch (:meth:`mipctl.Realism.plant_params`),
and the observation seen through sensor noise (:func:`~mipctl._kernels.realism.state_noise`).
"""

from __future__ import annotations

import numpy as np

from .._kernels.realism import delayed_slot, ring_slot, saturate, state_noise
from ..engine.stepper import Stepper
from .checks import EnvConfig

__all__ = ["Chain"]


class Chain:
    """The realism chain of an environment of ``n`` robots (configuration ``config``).

    Row ``i`` is run id ``i`` — or, once reset with a seed, run id = that seed (so that a
    vector of environments seeded ``s, s+1, ...`` equals single environments seeded so): its
    noise is drawn from the run id (one draw per environment step), the parameters of its
    ``e``-th episode from (run id, e).  Without realism the chain is the plant alone.
    """

    def __init__(self, config: EnvConfig, n: int) -> None:
        rl = self.realism = config.realism
        self.nd, self.n, self.params = config.n_delay, int(n), config.params
        self.stepper = Stepper(self.n, config.h, config.substeps, config.model, config.params,
                               rl.friction if rl is not None else None)
        self.std = np.asarray(rl.noise.std) if rl is not None and rl.noise is not None else None
        self.keys = rl.noise_keys(np.arange(self.n)) if self.std is not None else None
        self.limit = rl.saturation.limit if rl is not None and rl.saturation is not None else np.inf
        # the delay ring: every environment step is a control sample (hold = 1)
        self.cap = self.nd + 2 if self.nd else 1
        self.ring = np.zeros((self.cap, self.n, 2))
        self.rows = np.arange(self.n)
        self.count = np.zeros(self.n, dtype=np.uint64)   # environment steps of each row: its sample index
        self.episode = np.zeros(self.n, dtype=np.int64)
        self.run_ids = np.arange(self.n, dtype=np.int64)

    def reset_rows(self, rows, seeds=None) -> None:
        """Start new episodes in ``rows`` (run ids from ``seeds`` when given): the delay ring
        emptied, the parameters of the episode drawn."""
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
        """States (N, 7) after one environment step with the commanded torques ``tau`` (N, 2)
        [N m]; rows not ``active`` (being reset instead) do not count the step."""
        tau = saturate(tau, self.limit)
        if self.nd:
            k = self.count.astype(np.float64)
            self.ring[ring_slot(k, self.cap).astype(np.int64), self.rows] = tau
            slot, arrived = delayed_slot(k, self.nd, 1, self.cap)
            tau = np.where(arrived[:, None], self.ring[slot.astype(np.int64), self.rows], 0.0)
        out, _ = self.stepper.advance(states, tau)
        self.count += np.uint64(1) if active is None else np.asarray(active, dtype=np.uint64)
        return out

    def seen(self, states: np.ndarray) -> np.ndarray:
        """The states (N, 7) as the agent observes them (with sensor noise)."""
        if self.std is None:
            return states
        z = state_noise(self.keys, self.count)
        return np.stack([states[:, i] + self.std[i] * z[i] for i in range(7)], axis=-1)
