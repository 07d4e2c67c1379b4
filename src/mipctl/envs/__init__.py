"""Gymnasium environments of the MIP.  Importing this package registers:

* ``mipctl/PointStabilize-v0``: drive to a goal pose while balancing
  (:class:`~mipctl.envs.point_stabilize.PointStabilizeEnv`; vectorised:
  :class:`~mipctl.envs.vector.PointStabilizeVectorEnv` through
  ``gymnasium.make_vec(..., vectorization_mode="vector_entry_point")``).

Modules: :mod:`.point_stabilize` (the environment, its docstring the specification),
:mod:`.vector` (N robots at once), and the parts both are made of — :mod:`.checks` (the
validated configuration and inputs), :mod:`.task` (spaces, observation, reward, episode end),
:mod:`.chain` (the realism chain around the engine's stepper), :mod:`.starts` (random
starts), :mod:`.render` (frames).

Layer: an application of the models (beside :mod:`mipctl.simulate`); rendering borrows
:class:`mipctl.animate.Scene`.
"""

from __future__ import annotations

import gymnasium

from .point_stabilize import PointStabilizeEnv
from .task import OBS_NAMES
from .vector import PointStabilizeVectorEnv

__all__ = ["PointStabilizeEnv", "PointStabilizeVectorEnv", "OBS_NAMES", "ENV_IDS"]

ENV_IDS = ("mipctl/PointStabilize-v0",)

if "mipctl/PointStabilize-v0" not in gymnasium.registry:
    gymnasium.register(
        id="mipctl/PointStabilize-v0",
        entry_point="mipctl.envs.point_stabilize:PointStabilizeEnv",
        vector_entry_point="mipctl.envs.vector:PointStabilizeVectorEnv",
        max_episode_steps=None,  # the environment truncates itself at max_episode_seconds
    )
