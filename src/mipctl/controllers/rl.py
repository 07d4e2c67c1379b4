"""The learned policy ``"rl"``: a small network trained with PPO on ``mipctl/PointStabilize-v0``
(``mipctl train``, ``docs/learned.md``), shipped as NumPy weights (``mipctl/data/rl_policy.npz``).

Its observation is the environment's (:func:`mipctl._kernels.task.observation`: the state in
the goal frame), its network and law the kernels of :mod:`mipctl._kernels.mlp`; no torch at
run time.  The shipped policy is the kernel law ``"rl"`` (compiled like every built-in
controller: batches, sweeps, the comparison); a policy of another file runs the same kernel on
the NumPy path.

A weights file holds the arrays of :data:`ARRAYS` (floating point, finite, of those shapes)
and, optionally, ``meta`` (a JSON string: how it was trained).
"""

from __future__ import annotations

import json
import os
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from .._kernels import mlp as KM
from ..params import Params
from . import register_controller
from .base import Controller, ControllerError, GoalFrame, place_goal

__all__ = ["RLController", "load_weights", "pack_weights", "SHIPPED_WEIGHTS", "ARRAYS", "shipped_weights",
           "weights_digest", "numpy_law", "random_weights"]

#: the shipped policy's weights
SHIPPED_WEIGHTS = Path(__file__).resolve().parent.parent / "data" / "rl_policy.npz"
#: the arrays of a weights file and their shapes: the input scale, then each layer's weights
#: (units × inputs) and biases
ARRAYS = {"obs_scale": (KM.N_IN,), "w1": (KM.N_H, KM.N_IN), "b1": (KM.N_H,), "w2": (KM.N_H, KM.N_H),
          "b2": (KM.N_H,), "w3": (KM.N_OUT, KM.N_H), "b3": (KM.N_OUT,)}
#: the environment's torque of action ±1 [N m] and arena [m] (the defaults of the policy's law)
TORQUE_LIMIT, ARENA = 1.5, 10.0

_SHIPPED: dict[str, np.ndarray] = {}


def pack_weights(arrays: dict[str, np.ndarray], where: str = "weights") -> np.ndarray:
    """The kernel's weight vector W (:data:`mipctl._kernels.mlp.N_W`) from the arrays of
    :data:`ARRAYS`, each checked (present, floating point, of its shape, finite); an error
    names ``where`` (the file) and the array."""
    net = f"the network: {KM.N_IN} inputs, 2 hidden layers of {KM.N_H}, {KM.N_OUT} outputs"
    checked = {}
    for name, shape in ARRAYS.items():
        if name not in arrays:
            raise ControllerError(f"{where}: array {name!r} is missing (a policy holds {', '.join(ARRAYS)})")
        a = np.asarray(arrays[name])
        if a.dtype.kind != "f":
            raise ControllerError(f"{where}: array {name!r} has dtype {a.dtype}: must be floating point")
        if a.shape != shape:
            raise ControllerError(f"{where}: array {name!r} has shape {a.shape}: must be {shape} ({net})")
        if not np.all(np.isfinite(a)):
            bad = tuple(int(i) for i in np.argwhere(~np.isfinite(a))[0])
            raise ControllerError(f"{where}: array {name!r} has a non-finite entry at {bad}: must be finite")
        checked[name] = a.astype(np.float64)
    W = np.empty(KM.N_W)
    W[KM.W_SCALE:KM.W_SCALE + KM.N_IN] = checked["obs_scale"]
    for off, w, b in ((KM.W_L1, "w1", "b1"), (KM.W_L2, "w2", "b2"), (KM.W_L3, "w3", "b3")):
        units = np.hstack([checked[b][:, None], checked[w]])   # each unit: its bias, then its weights
        W[off:off + units.size] = units.ravel()
    return W


def load_weights(path: str | os.PathLike | None = None) -> tuple[np.ndarray, dict[str, Any]]:
    """(W, meta) of the weights file ``path`` (None: the shipped policy): the kernel's weight
    vector and the file's training metadata ({} if none).

    Raises
    ------
    ControllerError
        Not a NumPy ``.npz`` archive, or an array that does not match the network (named).
    OSError
        The file cannot be read.
    """
    p = Path(SHIPPED_WEIGHTS if path is None else path)
    try:
        with np.load(p, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except (zipfile.BadZipFile, EOFError) as exc:
        raise ControllerError(f"{p}: not a NumPy .npz archive ({exc})") from None
    except ValueError as exc:
        raise ControllerError(f"{p}: not a NumPy .npz archive of numbers ({exc})".splitlines()[0]) from None
    W = pack_weights(arrays, str(p))
    meta: dict[str, Any] = {}
    if "meta" in arrays:
        try:
            meta = json.loads(str(arrays["meta"]))
        except ValueError:
            raise ControllerError(f"{p}: array 'meta' must be a JSON string") from None
    return W, meta if isinstance(meta, dict) else {}


def shipped_weights() -> np.ndarray:
    """The shipped policy's weight vector W (read once per process; a copy)."""
    if "W" not in _SHIPPED:
        _SHIPPED["W"], _SHIPPED["meta"] = load_weights(None)
    return _SHIPPED["W"].copy()


def numpy_law():
    """(law, init) of the law ``"rl"`` on the NumPy path: :func:`mipctl._kernels.mlp.rl_policy`
    with the shipped weights bound, and :func:`~mipctl._kernels.mlp.rl_init`."""
    W = shipped_weights()

    def law(t, x, y, th, al, ald, v, thd, C, Z):
        return KM.rl_policy(t, x, y, th, al, ald, v, thd, C, Z, W)

    return law, KM.rl_init


def weights_digest(W: np.ndarray) -> str:
    """A short hash of a weight vector (the compiled builds of the shipped policy carry it)."""
    import hashlib

    return hashlib.sha256(np.ascontiguousarray(W, dtype=np.float64).tobytes()).hexdigest()[:12]


def random_weights(seed: int = 0) -> dict[str, np.ndarray]:
    """The arrays of :data:`ARRAYS` of an untrained network (unit input scale, weights normal with
    standard deviation 1/√inputs, zero biases): the reference a trained policy must beat."""
    rng = np.random.default_rng(seed)
    out = {"obs_scale": np.ones(KM.N_IN)}
    for name, shape in ARRAYS.items():
        if name.startswith("w"):
            out[name] = rng.normal(0.0, 1.0 / np.sqrt(shape[1]), size=shape)
        elif name.startswith("b"):
            out[name] = np.zeros(shape)
    return out


class RLController(Controller):
    """The learned policy: the task's observation, the network, the torques.

    Parameters
    ----------
    weights : path or None
        A weights file (``mipctl train --out``); None: the shipped policy, the compiled law
        ``"rl"`` (another file runs on the NumPy path).
    goal : (float, float, float)
        Goal pose (x_d [m], y_d [m], θ_d [rad]).
    params : Params or None
        Accepted for the controllers' common interface; the policy has no model inside.
    torque_limit : float or None
        Torque of action ±1 [N m]; None: the training's (the file's ``meta``, else 1.5).
    arena : float or None
        Bound of the observed position [m]; None: the training's (the file's ``meta``, else 10).

    Examples
    --------
    >>> c = RLController(goal=(1.0, 0.0, 0.0))
    >>> c(0.0, [0.0] * 7).shape
    (2,)
    """

    name = "rl"
    law: str | None = "rl"

    def __init__(self, weights: str | os.PathLike | None = None, goal=(0.0, 0.0, 0.0), params: Params | None = None,
                 torque_limit: float | None = None, arena: float | None = None) -> None:
        self.frame = GoalFrame(goal)
        if weights is None:
            self.W, self.source = shipped_weights(), "shipped"
            self.meta = dict(_SHIPPED.get("meta", {}))
        else:
            self.W, self.meta = load_weights(weights)
            self.source = str(weights)
            self.law = "rl" if np.array_equal(self.W, shipped_weights()) else None
        torque_limit = self.meta.get("torque_limit", TORQUE_LIMIT) if torque_limit is None else torque_limit
        arena = self.meta.get("arena", ARENA) if arena is None else arena
        for field, value in (("torque_limit", torque_limit), ("arena", arena)):
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not (0 < value < np.inf):
                raise ControllerError(f"rl {field} = {value!r}: must be a finite number > 0")
        self.torque_limit, self.arena = float(torque_limit), float(arena)
        self.reset()

    def law_params(self) -> np.ndarray:
        C = np.zeros(KM.RL_N)
        place_goal(C, "rl", self.goal)
        C[KM.RL_TAU], C[KM.RL_ARENA] = self.torque_limit, self.arena
        return C

    def law_rows(self, goals=None) -> np.ndarray:
        if self.law is None:
            raise ControllerError("rl: a policy of its own weights file runs on the NumPy path (no law rows)")
        return super().law_rows(goals)

    def torque(self, t: float, state: np.ndarray) -> np.ndarray:
        """Torques (..., 2) [N m] for states (..., 7): the kernel :func:`mipctl._kernels.mlp.rl_policy`
        on NumPy arrays with this policy's weights."""
        s = np.asarray(state, dtype=float)
        if s.shape[-1:] != (7,):
            raise ControllerError(f"state: must have 7 components (x, y, theta, alpha, alpha_dot, v, "
                                  f"theta_dot) on its last axis, got shape {s.shape}")
        zero = np.zeros(s.shape[:-1])
        out = KM.rl_policy(zero + t, *(s[..., i] for i in range(7)), self.law_params(), [zero] * 12, self.W)
        return np.stack(np.broadcast_arrays(out[0], out[1]), axis=-1)

    def describe(self) -> dict[str, Any]:
        return {"name": self.name, "goal": self.goal.tolist(), "weights": self.source,
                "weights_sha": weights_digest(self.W), "torque_limit": self.torque_limit, "arena": self.arena,
                "network": f"{KM.N_IN}-{KM.N_H}-{KM.N_H}-{KM.N_OUT} tanh"}


def _factory(params: Params | None = None, goal=(0.0, 0.0, 0.0), weights=None, **kw) -> RLController:
    return RLController(weights=weights, goal=goal, params=params, **kw)


register_controller("rl", _factory)
