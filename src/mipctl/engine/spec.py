"""From a closed loop's parts and its run options to the arrays of one problem: :func:`build`.

Every input is validated once, before any work, by the resolvers of the parts —
:func:`~mipctl.engine.plants.resolve_plant` (the plant, its parameters per row, wheel
friction), :func:`~mipctl.engine.control.resolve_controller` (a kernel law with one
parameter vector per row, or a Python callable), :func:`~mipctl.engine.chain.resolve_chain`
(sampling, delay, saturation, noise, the robot as built) — and the run's
:class:`~mipctl.engine.options.RunOptions`.  The result, a :class:`LoopSpec`, is frozen: the
loops read it and never change it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import SimulationError
from ..limits import STATE_BOUND, check_memory
from ..models import STATE_NAMES
from ..params import Params
from ..realism import Realism
from . import layout as B
from . import robot as RB
from .chain import resolve_chain
from .control import check_controller, resolve_controller
from .events import check_applicable, check_events, describe_events, event_table
from .options import RunOptions
from .plants import check_plant_name, resolve_plant

__all__ = ["SimulationError", "LoopSpec", "build", "check_parts", "check_state", "check_states"]


def check_state(x0, name: str = "x0") -> np.ndarray:
    """Validate an initial state: 7 finite numbers with |α| < π/2."""
    try:
        s = np.asarray(x0, dtype=float)
    except (TypeError, ValueError):
        raise SimulationError(f"{name}: must be 7 numbers (x, y, theta, alpha, alpha_dot, v, theta_dot)") from None
    if s.shape != (7,):
        raise SimulationError(f"{name}: must have 7 entries (x, y, theta, alpha, alpha_dot, v, theta_dot), "
                              f"got shape {s.shape}")
    if not np.all(np.isfinite(s)):
        bad = STATE_NAMES[int(np.flatnonzero(~np.isfinite(s))[0])]
        raise SimulationError(f"{name}: {bad} must be finite")
    if np.any(np.abs(s) > STATE_BOUND):
        i = int(np.flatnonzero(np.abs(s) > STATE_BOUND)[0])
        raise SimulationError(f"{name}: {STATE_NAMES[i]} = {float(s[i])!r} must be at most {STATE_BOUND:g} in "
                              "magnitude")
    if abs(s[3]) >= math.pi / 2:
        raise SimulationError(f"{name}: |alpha| = {abs(s[3]):g} must be < pi/2 (the model is singular there)")
    return s


def check_states(X0, name: str = "X0") -> np.ndarray:
    """Validate N initial states: an (N, 7) array of finite numbers with |α| < π/2."""
    try:
        X = np.array(X0, dtype=float, ndmin=2)
    except (TypeError, ValueError):
        raise SimulationError(f"{name}: must be an (N, 7) array of numbers") from None
    if X.ndim != 2 or X.shape[1] != 7 or X.shape[0] < 1:
        raise SimulationError(f"{name}: must have shape (N, 7) (x, y, theta, alpha, alpha_dot, v, theta_dot), "
                              f"got {X.shape}")
    bad = ~np.isfinite(X)
    if bad.any():
        r, c = np.argwhere(bad)[0]
        raise SimulationError(f"{name}[{r}]: {STATE_NAMES[c]} must be finite")
    big = np.abs(X) > STATE_BOUND
    if big.any():
        r, c = np.argwhere(big)[0]
        raise SimulationError(f"{name}[{r}]: {STATE_NAMES[c]} = {float(X[r, c])!r} must be at most {STATE_BOUND:g} in "
                              "magnitude")
    big = np.abs(X[:, 3]) >= math.pi / 2
    if big.any():
        r = int(np.flatnonzero(big)[0])
        raise SimulationError(f"{name}[{r}]: |alpha| = {abs(X[r, 3]):g} must be < pi/2")
    return X


def _rows(value, n: int, width: int, name: str) -> np.ndarray:
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise SimulationError(f"{name}: must be numbers of shape ({width},) or ({n}, {width})") from None
    if a.shape == (width,):
        a = np.broadcast_to(a, (n, width))
    if a.shape != (n, width):
        raise SimulationError(f"{name}: must have shape ({width},) or ({n}, {width}), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise SimulationError(f"{name}: must be finite")
    if np.any(np.abs(a) > STATE_BOUND):
        raise SimulationError(f"{name}: entries must be at most {STATE_BOUND:g} in magnitude")
    return np.ascontiguousarray(a, dtype=float)


@dataclass(frozen=True)
class LoopSpec:
    """Everything the loops need, for N rows (see :mod:`mipctl.engine.numpy_loop`); frozen."""

    X: np.ndarray                 # (N, 7) initial states
    dt: float                     # RK4 step [s]
    n_steps: int
    law: str | None               # kernel law, or None for a Python controller
    C: np.ndarray | None          # (N, B.NC) law parameters
    controller: Any               # the Python controller (law None)
    QP: np.ndarray | None         # (N, 10) plant parameter vectors (kernel plant)
    extra: float                  # the kernel's switch of the complete model's terms
    friction: tuple | None        # (viscous, coulomb, smoothing)
    plant_fn: Any                 # vectorised derivative(states, torques) (non-kernel ODE plant)
    stepped: Any                  # a stepped engine, or None
    hold: int                     # control sample every `hold` steps, 0 = continuous
    n_delay: int                  # delay [steps]
    cap: int                      # delay ring size
    limit: float                  # torque limit (inf: none)
    noise: np.ndarray | None      # (7,) std
    keys: np.ndarray              # (N,) uint64 keys of the runs' draws
    G: np.ndarray                 # (N, 3) goals of the metrics
    tolerances: tuple             # position tolerances [m] of t_reach / t_settle
    pose_tol: tuple               # (distance [m], heading [rad]) of the pose metrics
    conv_tol: float               # < 0: no stop at convergence
    away: tuple                   # (squared distance [m²], speed [m/s]) of the run-away rule
    record: bool
    record_every: int
    meta: dict                    # what the result's metadata says of the set-up
    single: bool = False          # one run (a Python controller then gets states of shape (7,))
    robot: RB.RobotChain | None = None   # the robot as built (realism sensors, motors, estimator)
    events: np.ndarray | None = None     # (N, K, NEV) the events' table (engine/events.py), None: none

    @property
    def n(self) -> int:
        return int(self.X.shape[0])

    @property
    def tol2(self) -> np.ndarray:
        """The squared position tolerances."""
        return np.array([t * t for t in self.tolerances])

    @property
    def conv_pos(self) -> float:
        """The position tolerance of convergence: the smallest of ``tolerances``."""
        return min(self.tolerances)

    @property
    def compilable(self) -> str | None:
        """None if the compiled loop can run this, else why not."""
        if self.robot is not None and self.robot.pipeline is not None:
            return "the on-board pipeline is an external one (e.g. exported C), called from Python"
        if self.law is None:
            return "the controller is a Python callable (only the built-in paper, posture, lqr, pathak compile)"
        if self.stepped is not None:
            return "the plant is a stepped engine (MuJoCo)"
        if self.plant_fn is not None:
            return "the plant is not one of the ODE models"
        if self.C.shape[1] > B.NC:
            return f"the law's parameter vector has more than {B.NC} entries"
        return None


def check_parts(plant, controller, realism, params=None, controller_params=None) -> Realism:
    """The checks of a closed loop's parts that need no run (what :class:`ClosedLoop` checks
    when it is made): a plant or controller name that exists, a realism (a preset name
    resolved; None is the ideal loop), parameters of the right type.  Returns the realism."""
    if isinstance(realism, str):
        realism = Realism.preset(realism)
    if realism is None:
        realism = Realism.ideal()
    if not isinstance(realism, Realism):
        raise SimulationError(f"realism {realism!r}: must be a mipctl.Realism, 'default', 'robot', 'ideal' or None")
    if isinstance(plant, str):
        check_plant_name(plant)
    check_controller(controller)
    if params is not None and not isinstance(params, Params):
        raise SimulationError(f"params {params!r}: must be a mipctl.Params")
    if controller_params is not None and not isinstance(controller_params, Params):
        raise SimulationError(f"controller_params {controller_params!r}: must be a mipctl.Params")
    if RB.is_external_pipeline(controller) and not realism.is_robot:
        raise SimulationError("controller: an on-board pipeline reads the robot's sensors; use it with "
                              "realism='robot' (or a Realism with sensors, motors and estimator)")
    return realism


def _run_ids(run_ids, n: int) -> np.ndarray:
    ids = np.arange(n, dtype=np.int64) if run_ids is None else np.asarray(run_ids, dtype=np.int64).reshape(-1)
    if ids.shape != (n,):
        raise SimulationError(f"run_ids: must be {n} integers, got {ids.shape}")
    if run_ids is not None and (ids < 0).any():
        raise SimulationError(f"run_ids: must be integers >= 0, got {int(ids[ids < 0][0])}")
    return ids


def build(plant, controller, realism, X: np.ndarray, options: RunOptions, *, goal=None, run_ids=None,
          single: bool = False, params: Params | None = None, controller_params: Params | None = None,
          events=None) -> LoopSpec:
    """A validated :class:`LoopSpec` of the closed loop (``plant``, ``controller``,
    ``realism``) from the initial states ``X`` (N, 7) under ``options``; ``goal`` (3,) or
    (N, 3), ``run_ids`` (N,) the runs' ids (they seed the draws), ``single`` one run (its
    samples recorded), ``events`` the run's events (:func:`~mipctl.engine.events.check_events`).
    Raises a :class:`~mipctl.MipctlError` naming the field."""
    rl = check_parts(plant, controller, realism, params, controller_params)
    n = X.shape[0]
    dt, n_steps = options.dt, options.n_steps
    ids = _run_ids(run_ids, n)
    ev_rows = check_events(events, n, options.duration)
    goals_given = goal is not None
    G = _rows((0.0, 0.0, 0.0) if goal is None else goal, n, 3, "goal")
    ps = resolve_plant(plant, params, rl, ids, dt)
    cs = resolve_controller(controller, G, goals_given, controller_params or ps.params)
    chain = resolve_chain(rl, ids, dt, options.hold_steps, stepped=ps.stepped is not None, controller=controller,
                          law=cs.law, believed=controller_params or ps.params)
    check_applicable(ev_rows, law=cs.law, has_params=ps.QP is not None, stepped=ps.stepped is not None,
                     external=chain.robot is not None and chain.robot.pipeline is not None,
                     adaptive=options.method == "adaptive")
    record = single or options.mode == "trajectories"
    record_every = options.record_every or (1 if n == 1 else max(1, -(-n_steps // 1000)))
    if record:
        R = n_steps // record_every + 1
        need = (72 + (56 if chain.robot is not None else 0)) * n * R
        check_memory(need, f"record_every = {record_every}: recording the trajectories",
                     "record fewer samples (a larger record_every)")
    away = (np.inf, np.inf)
    if options.runaway is not None:   # one bound for the batch: its farthest start, plus the margin
        d0 = float(np.max(np.hypot(X[:, 0] - cs.G[:, 0], X[:, 1] - cs.G[:, 1]))) + options.runaway[0]
        away = (d0 * d0, options.runaway[1])
    meta = {"model": ps.name, "params": ps.params.to_dict() if ps.params is not None else None,
            "controller": cs.describe, "dt": dt, "duration": options.duration, "n_steps": n_steps,
            "control_period": chain.hold * dt if chain.hold else None,
            "realism": None if realism is None else rl.describe(), "record_every": record_every if record else None,
            "runaway": options.runaway}
    if ev_rows is not None:
        meta["events"] = describe_events(ev_rows)
    return LoopSpec(X=X, dt=dt, n_steps=n_steps, law=cs.law, C=cs.C, controller=cs.python, QP=ps.QP, extra=ps.extra,
                    friction=ps.friction, plant_fn=ps.derivative, stepped=ps.stepped, hold=chain.hold,
                    n_delay=chain.n_delay, cap=chain.cap, limit=chain.limit, noise=chain.noise, keys=chain.keys,
                    G=cs.G, tolerances=options.tolerances, pose_tol=options.pose_tolerance,
                    conv_tol=options.convergence_tol if options.stop_at_convergence else -1.0, away=away, record=record,
                    record_every=record_every, meta=meta, single=single, robot=chain.robot,
                    events=None if ev_rows is None else event_table(ev_rows, dt, ps.QP, cs.law))
