"""The controller of a closed loop, resolved for N rows: :func:`resolve_controller`.

A controller is a kernel law with one parameter vector per row (the built-in controllers:
compiled), or any Python callable ``(t, states) -> torques`` (the NumPy path), or an
external on-board pipeline (the exported C, on the robot as built).  A controller never
knows its plant: it gets the parameters it is built on, never the plant's.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .._kernels import to_goal_frame
from ..controllers import Controller, check_controller_name, get_controller
from ..errors import SimulationError
from ..params import Params
from . import layout as B
from . import robot as RB

__all__ = ["ControllerSpec", "resolve_controller", "check_controller"]


@dataclass(frozen=True)
class ControllerSpec:
    """A controller resolved for N rows."""

    law: str | None            # the kernel law (None: a Python callable or an external pipeline)
    C: np.ndarray | None       # (N, B.NC) the law's parameter vectors (zero-padded)
    python: Any                # the Python controller (law None)
    G: np.ndarray              # (N, 3) the goals (of the controller and of the metrics)
    describe: dict | str       # what the metadata says of it


class _InGoalFrame:
    """A controller built for the origin, applied to each row seen from its own goal (every
    controller acts in its goal frame, so this is the controller with that goal)."""

    def __init__(self, ctrl, G):
        self.ctrl = ctrl
        self.G = G

    def reset(self):
        if hasattr(self.ctrl, "reset"):
            self.ctrl.reset()

    def __call__(self, t, S):
        R = np.array(S, dtype=float, copy=True)
        G = self.G if R.ndim == 2 else self.G[0]
        R[..., 0], R[..., 1], R[..., 2] = to_goal_frame(R[..., 0], R[..., 1], R[..., 2], G[..., 0], G[..., 1],
                                                         G[..., 2])
        return self.ctrl(t, R)


def check_controller(controller) -> None:
    """A controller that can be one (checked without a run): a registered name, a Controller,
    a list of Controllers, a callable or an on-board pipeline."""
    if isinstance(controller, str):
        check_controller_name(controller)
        return
    if not (callable(controller) or RB.is_external_pipeline(controller)
            or (isinstance(controller, (list, tuple)) and controller
                and all(isinstance(c, Controller) for c in controller))):
        raise SimulationError(f"controller {controller!r}: must be a name, a Controller, a list of Controllers, a "
                              "callable (t, state) -> torques or an on-board pipeline")


def _padded(C: np.ndarray) -> np.ndarray:
    n = C.shape[0]
    return np.hstack([C, np.zeros((n, B.NC - C.shape[1]))]) if C.shape[1] < B.NC else C


def _by_name(name: str, goals: np.ndarray, params: Params | None) -> ControllerSpec:
    uniform = bool(np.all(goals == goals[0]))
    ctrl = get_controller(name, params=params, goal=tuple(goals[0]) if uniform else (0.0, 0.0, 0.0))
    if ctrl.law is not None:
        return ControllerSpec(ctrl.law, _padded(ctrl.law_rows(goals)), None, goals, ctrl.describe())
    return ControllerSpec(None, None, ctrl if uniform else _InGoalFrame(ctrl, goals), goals, ctrl.describe())


def _external(pipeline, n: int, goals: np.ndarray, goals_given: bool) -> ControllerSpec:
    info = pipeline.onboard_info()
    if n != 1:
        raise SimulationError(f"controller: an external on-board pipeline runs one row at a time, got {n} rows")
    if goals_given and not np.allclose(goals[0], info["goal"]):
        raise SimulationError(f"goal: the pipeline's goal is {tuple(info['goal'])} (built in); give that or none")
    G = np.asarray(info["goal"], dtype=float).reshape(1, 3)
    return ControllerSpec(None, None, None, G, {"name": "onboard pipeline", **info})


def _callable(controller, n: int, goals: np.ndarray, goals_given: bool) -> ControllerSpec:
    own = getattr(controller, "goal", None)
    desc = controller.describe() if hasattr(controller, "describe") else repr(controller)
    if goals_given and own is not None and not np.allclose(goals, np.asarray(own, float)):
        if np.allclose(np.asarray(own, float), 0.0):
            return ControllerSpec(None, None, _InGoalFrame(controller, goals), goals, desc)
        raise SimulationError("goal: this controller has its own goal; build it with the goal, or pass a "
                              "controller name")
    G = goals if goals_given or own is None else np.broadcast_to(np.asarray(own, float), (n, 3)).copy()
    return ControllerSpec(None, None, controller, G, desc)


def resolve_controller(controller, goals: np.ndarray, goals_given: bool, params: Params | None) -> ControllerSpec:
    """The controller for the rows of ``goals`` (N, 3): a name (built on ``params``), a
    built-in :class:`~mipctl.controllers.Controller`, a list of them (one per row, one law), a
    Python callable, or an external on-board pipeline.  ``goals_given``: the goals were given
    by the caller (else a controller's own goal is the reference of the metrics)."""
    check_controller(controller)
    n = goals.shape[0]
    if RB.is_external_pipeline(controller):
        return _external(controller, n, goals, goals_given)
    if isinstance(controller, str):
        return _by_name(controller, goals, params)
    if isinstance(controller, (list, tuple)):
        if len(controller) != n:
            raise SimulationError(f"controller: a list must hold one controller per row ({n}), got {len(controller)}")
        laws = {c.law for c in controller}
        if len(laws) != 1 or None in laws:
            raise SimulationError("controller: a list of controllers must share one built-in law")
        C = np.vstack([c.law_rows(goals[i] if goals_given else None) for i, c in enumerate(controller)])
        G = goals if goals_given else np.array([c.goal for c in controller])
        return ControllerSpec(laws.pop(), _padded(C), None, G, controller[0].describe())
    if isinstance(controller, Controller) and controller.law is not None:
        if goals_given:
            return ControllerSpec(controller.law, _padded(controller.law_rows(goals)), None, goals,
                                  controller.describe())
        G = np.broadcast_to(controller.goal, (n, 3)).copy()
        return ControllerSpec(controller.law, _padded(controller.law_rows(G)), None, G, controller.describe())
    return _callable(controller, n, goals, goals_given)
