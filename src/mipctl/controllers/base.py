"""The controller protocol.

A controller is any callable ``controller(t, state) -> torque`` with ``state`` of shape
``(..., 7)`` in the paper's order and ``torque`` of shape ``(..., 2)`` as ``(τ_r, τ_l)``.
It never knows which plant it drives.

The built-in controllers are :class:`Controller` subclasses whose law is a kernel of
:mod:`mipctl._kernels.laws` (``law`` names it): the closed loop can then run them in compiled
code, one parameter vector per row (:meth:`Controller.law_rows`), and carry their internal
state explicitly (the kernel's ``Z``).  Called from Python, the same kernel runs on NumPy
arrays and the object keeps ``Z`` itself (:meth:`Controller.reset` clears it).
"""

from __future__ import annotations

from typing import Any, ClassVar, Protocol, runtime_checkable

import numpy as np

from .._kernels import laws as KL
from .._kernels import to_goal_frame
from ..errors import ControllerError

__all__ = ["Controller", "ControllerLike", "GoalFrame", "ControllerError", "HeldTorque"]


def place_goal(C: np.ndarray, law: str, goal) -> None:
    """Write the goal (x_d, y_d, θ_d) and its heading's cos and sin into the parameter
    vector(s) ``C`` (..., len) of kernel law ``law`` (:data:`mipctl._kernels.laws.GOAL_SLOTS`)."""
    gi, ti = KL.GOAL_SLOTS[law]
    G = np.asarray(goal, dtype=float)
    C[..., gi:gi + 3] = G
    C[..., ti], C[..., ti + 1] = KL.goal_trig(G[..., 2])


@runtime_checkable
class ControllerLike(Protocol):
    def __call__(self, t: float, state: np.ndarray) -> np.ndarray: ...


class GoalFrame:
    """Goal pose (x_d, y_d, θ_d), applied by a change of frame (translation + rotation)."""

    def __init__(self, goal: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> None:
        try:
            g = np.asarray(goal, dtype=float)
        except (TypeError, ValueError):
            raise ControllerError(f"goal {goal!r}: must be three finite numbers x_d, y_d, theta_d") from None
        if g.shape != (3,) or not np.all(np.isfinite(g)):
            raise ControllerError(f"goal {goal!r}: must be three finite numbers x_d, y_d, theta_d")
        self.goal = g

    def relative(self, state: np.ndarray) -> np.ndarray:
        """The state seen from the goal frame: the goal becomes the origin with heading 0."""
        s = np.array(state, dtype=float, copy=True)
        s[..., 0], s[..., 1], s[..., 2] = to_goal_frame(s[..., 0], s[..., 1], s[..., 2], *self.goal)
        return s


class Controller:
    """Base class of the built-in controllers.

    Subclasses set :attr:`law` (a key of :data:`mipctl._kernels.laws.LAWS`) and implement
    :meth:`law_params`, or override :meth:`torque` for a law that exists only in Python
    (then the closed loop runs it on the NumPy path).
    """

    name: ClassVar[str] = "controller"
    #: kernel law (None: a Python-only controller)
    law: ClassVar[str | None] = None
    frame: GoalFrame

    def __call__(self, t: float, state: np.ndarray) -> np.ndarray:
        return self.torque(t, np.asarray(state, dtype=float))

    @property
    def goal(self) -> np.ndarray:
        return self.frame.goal

    # ------------------------------------------------------------------ kernel law
    def law_params(self) -> np.ndarray:
        """The law's parameter vector C (layout: the ``*_C`` constants of the kernel)."""
        raise NotImplementedError

    def law_rows(self, goals=None) -> np.ndarray:
        """(N, len(C)): C for each of N goals (x_d, y_d, θ_d) (None: one row, the own goal)."""
        C = self.law_params()
        if goals is None:
            return C[None, :].copy()
        G = np.asarray(goals, dtype=float).reshape(-1, 3)
        rows = np.repeat(C[None, :], G.shape[0], axis=0)
        if self.law in KL.GOAL_SLOTS:
            place_goal(rows, self.law, G)
        return rows

    def reset(self) -> None:
        """Clear the internal state before a new run."""
        self._Z = None
        self._t = None
        self._shape = None

    def torque(self, t: float, state: np.ndarray) -> np.ndarray:
        """Torques (..., 2) for states (..., 7): the kernel law on NumPy arrays.  The internal
        state starts at the first call after :meth:`reset` (or when the batch shape changes,
        or when called at an earlier time)."""
        if self.law is None:  # pragma: no cover - subclasses without a kernel override this
            raise NotImplementedError
        fn, init, _ = KL.LAWS[self.law]
        s = np.asarray(state, dtype=float)
        if s.shape[-1:] != (7,):
            raise ControllerError(f"state: must have 7 components (x, y, theta, alpha, alpha_dot, v, "
                                  f"theta_dot) on its last axis, got shape {s.shape}")
        cols = tuple(s[..., i] for i in range(7))
        tt = np.full(s.shape[:-1], float(t))
        C = self.law_params()
        # a call at an earlier time starts a new run (with a margin: stage times such as
        # k·dt + dt and (k+1)·dt differ by rounding)
        if getattr(self, "_Z", None) is None or self._shape != s.shape or t < self._t - 1e-9 * max(1.0, abs(t)):
            self._Z = getattr(KL, init)(tt, *cols, C)
            self._shape = s.shape
        out = getattr(KL, fn)(tt, *cols, C, self._Z)
        self._Z = out[2:]
        self._t = float(t)
        return np.stack(np.broadcast_arrays(out[0], out[1]), axis=-1)

    def describe(self) -> dict[str, Any]:
        """Metadata recorded with a simulation result."""
        return {"name": self.name}


class HeldTorque(Controller):
    """Open loop: the torques ``(τ_r, τ_l)`` whatever the state (an agent's action held over
    the steps, a constant input of a validation case).  A kernel law ("held"), so it runs in
    the compiled loop.

    Parameters
    ----------
    torque : (float, float)
        (τ_r, τ_l) [N m], finite.

    Examples
    --------
    >>> HeldTorque((0.1, -0.2))(0.0, [0.0] * 7).tolist()
    [0.1, -0.2]
    """

    name = "held"
    law = "held"

    def __init__(self, torque=(0.0, 0.0)) -> None:
        tau = np.asarray(torque, dtype=float)
        if tau.shape != (2,) or not np.all(np.isfinite(tau)):
            raise ControllerError(f"torque {torque!r}: must be two finite numbers (tau_r, tau_l)")
        self.torque_value = tau
        self.frame = GoalFrame((0.0, 0.0, 0.0))
        self.reset()

    def law_params(self) -> np.ndarray:
        return self.torque_value.copy()

    def law_rows(self, goals=None) -> np.ndarray:
        n = 1 if goals is None else np.asarray(goals, dtype=float).reshape(-1, 3).shape[0]
        return np.repeat(self.torque_value[None, :], n, axis=0)

    def describe(self) -> dict[str, Any]:
        return {"name": self.name, "torque": self.torque_value.tolist()}
