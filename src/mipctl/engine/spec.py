"""From plant, controller and realism objects to the arrays of one closed-loop problem.

:func:`build` validates every input once, before any work, and resolves the parts:

* the plant: an ODE model (its parameter vector per row and its ``extra`` switch; wheel
  friction and parameter mismatch from the realism), any object with a vectorised
  ``derivative(states, torques)``, or a stepped engine (``reset``/``step``/``state``);
* the controller: a kernel law with one parameter vector per row (goal per row), or any
  Python callable ``(t, states) -> torques``;
* the loop: step, number of steps, sampling, delay, saturation, noise keys, recording,
  tolerances of the metrics.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._kernels import metrics as KM
from ..controllers import Controller, ControllerError, check_controller_name, get_controller
from ..models import STATE_NAMES, Model, get_model, model_names
from ..params import Params
from ..realism import FrictionPlant, Realism, RealismError
from . import layout as B
from . import robot as RB
from ..errors import SimulationError
from ..limits import MAX_STEPS, check_memory, finite_positive, run_length

__all__ = ["SimulationError", "LoopSpec", "build", "check_state", "check_states", "run_length",
           "MAX_STEPS"]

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
    return np.ascontiguousarray(a, dtype=float)


@dataclass
class LoopSpec:
    """Everything the loops need (see :mod:`mipctl.engine.numpy_loop`)."""

    X: np.ndarray                 # (N, 7)
    dt: float
    n_steps: int
    law: str | None               # kernel law, or None for a Python controller
    C: np.ndarray | None          # (N, nC) law parameters
    controller: Any               # the Python controller (law None)
    QP: np.ndarray | None         # (N, 10) plant parameter vectors (kernel plant)
    extra: float
    friction: tuple | None        # (viscous, coulomb, smoothing)
    plant_fn: Any                 # vectorised derivative(states, torques) (non-kernel ODE plant)
    stepped: Any                  # a stepped engine, or None
    hold: int                     # control sample every `hold` steps, 0 = continuous
    n_delay: int
    cap: int                      # delay ring size
    limit: float                  # torque limit (inf: none)
    noise: np.ndarray | None      # (7,) std
    keys: np.ndarray              # (N,) uint64 noise keys
    G: np.ndarray                 # (N, 3) goals of the metrics
    tolerances: tuple
    tol2: np.ndarray
    pose_tol: tuple
    conv_pos: float
    conv_tol: float               # < 0: no stop at convergence
    record: bool
    record_every: int
    meta: dict
    single: bool = False          # one run (a Python controller then gets states of shape (7,))
    robot: RB.RobotChain | None = None   # the robot as built (realism sensors, motors, estimator)

    @property
    def n(self) -> int:
        return int(self.X.shape[0])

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


#: plants of optional packages, imported when first named: name -> (package, extra to install)
PLANT_PACKAGES = {"mujoco": ("mipctl.mujoco", "mujoco")}


def _load_plant_package(name: str) -> None:
    """Import the optional package that registers the plant ``name`` (a clear error if its
    dependency is missing)."""
    if name not in PLANT_PACKAGES or name in model_names():
        return
    import importlib

    package, extra = PLANT_PACKAGES[name]
    try:
        importlib.import_module(package)
    except ImportError as exc:
        raise SimulationError(f"model {name!r}: needs the optional dependency {exc.name!r} "
                              f"(pip install 'mipctl[{extra}]')") from None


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
        from .._kernels import to_goal_frame

        R = np.array(S, dtype=float, copy=True)
        G = self.G if R.ndim == 2 else self.G[0]
        R[..., 0], R[..., 1], R[..., 2] = to_goal_frame(R[..., 0], R[..., 1], R[..., 2], G[..., 0], G[..., 1],
                                                         G[..., 2])
        return self.ctrl(t, R)


def _resolve_controller(controller, n, goals, goals_given, controller_params, plant_params):
    """(law, C rows, python controller, goals of the metrics, description) of a controller that
    passed :func:`check_parts` (and is not an external on-board pipeline)."""
    if isinstance(controller, str):
        opts = {"params": controller_params or plant_params}
        uniform = bool(np.all(goals == goals[0]))
        opts["goal"] = tuple(goals[0]) if uniform else (0.0, 0.0, 0.0)
        try:
            ctrl = get_controller(controller, **opts)
        except (ControllerError, TypeError) as exc:
            raise SimulationError(str(exc)) from None
        if ctrl.law is not None:
            return ctrl.law, ctrl.law_rows(goals), None, goals, ctrl.describe()
        return None, None, (ctrl if uniform else _InGoalFrame(ctrl, goals)), goals, ctrl.describe()
    if isinstance(controller, (list, tuple)) and controller and all(isinstance(c, Controller) for c in controller):
        if len(controller) != n:
            raise SimulationError(f"controller: a list must hold one controller per row ({n}), got {len(controller)}")
        laws = {c.law for c in controller}
        if len(laws) != 1 or None in laws:
            raise SimulationError("controller: a list of controllers must share one built-in law")
        C = np.vstack([c.law_rows(goals[i] if goals_given else None) for i, c in enumerate(controller)])
        G = goals if goals_given else np.array([c.goal for c in controller])
        return laws.pop(), C, None, G, controller[0].describe()
    if isinstance(controller, Controller) and controller.law is not None:
        if goals_given:
            return controller.law, controller.law_rows(goals), None, goals, controller.describe()
        G = np.broadcast_to(controller.goal, (n, 3)).copy()
        return controller.law, controller.law_rows(G), None, G, controller.describe()
    # a callable (check_parts lets nothing else through)
    own = getattr(controller, "goal", None)
    desc = controller.describe() if hasattr(controller, "describe") else repr(controller)
    if goals_given and own is not None and not np.allclose(goals, np.asarray(own, float)):
        if np.allclose(np.asarray(own, float), 0.0):
            return None, None, _InGoalFrame(controller, goals), goals, desc
        raise SimulationError("goal: this controller has its own goal; build it with the goal, or pass a "
                              "controller name")
    G = goals if goals_given or own is None else np.broadcast_to(np.asarray(own, float), (n, 3)).copy()
    return None, None, controller, G, desc


def _kernel_model(plant):
    """The Model whose kernel can run ``plant``, or None."""
    if isinstance(plant, Model) and type(plant).derivative is Model.derivative:
        return plant
    return None


def check_parts(plant, controller, realism, params=None, controller_params=None) -> Realism | None:
    """The checks of a closed loop's parts that need no run (what :class:`ClosedLoop` checks
    when it is made, and :func:`build` again): a plant or controller name that exists, a
    realism (a preset name resolved), parameters of the right type.  Returns the realism."""
    if isinstance(realism, str):
        try:
            realism = Realism.preset(realism)
        except RealismError as exc:
            raise SimulationError(str(exc)) from None
    if realism is not None and not isinstance(realism, Realism):
        raise SimulationError(f"realism {realism!r}: must be a mipctl.Realism, 'default', 'robot', 'ideal' or None")
    if isinstance(plant, str):
        _load_plant_package(plant)
        if plant not in model_names():
            names = ", ".join(sorted(set(model_names()) | set(PLANT_PACKAGES)))
            raise SimulationError(f"model {plant!r}: must be one of {names}, or a plant object")
    if isinstance(controller, str):
        try:
            check_controller_name(controller)
        except ControllerError as exc:
            raise SimulationError(str(exc)) from None
    if not (isinstance(controller, str) or callable(controller) or RB.is_external_pipeline(controller)
            or (isinstance(controller, (list, tuple)) and controller
                and all(isinstance(c, Controller) for c in controller))):
        raise SimulationError(f"controller {controller!r}: must be a name, a Controller, a list of Controllers, a "
                              "callable (t, state) -> torques or an on-board pipeline")
    if params is not None and not isinstance(params, Params):
        raise SimulationError(f"params {params!r}: must be a mipctl.Params")
    if controller_params is not None and not isinstance(controller_params, Params):
        raise SimulationError(f"controller_params {controller_params!r}: must be a mipctl.Params")
    return realism


def build(plant, controller, realism: Realism | None, X: np.ndarray, *, duration, dt, goal=None,
          control_period=None, params: Params | None = None, controller_params: Params | None = None,
          record: bool, record_every: int | None, tolerances=(0.05, 0.01),
          pose_tolerance=(KM.TOL_POS, KM.TOL_ANG), stop_at_convergence: bool = False,
          convergence_tol: float = 1e-3, run_ids=None) -> LoopSpec:
    """A validated :class:`LoopSpec` (raises :class:`SimulationError` naming the field)."""
    n = X.shape[0]
    duration, dt, n_steps = run_length(duration, dt)
    realism = check_parts(plant, controller, realism, params, controller_params)
    rl = realism if realism is not None else Realism.ideal()
    robot = rl.is_robot
    external = RB.is_external_pipeline(controller)
    if external and not robot:
        raise SimulationError("controller: an on-board pipeline reads the robot's sensors; use it with "
                              "realism='robot' (or a Realism with sensors, motors and estimator)")
    # ---- run ids, goals
    ids = np.arange(n, dtype=np.int64) if run_ids is None else np.asarray(run_ids, dtype=np.int64).reshape(-1)
    if ids.shape != (n,):
        raise SimulationError(f"run_ids: must be {n} integers, got {ids.shape}")
    if run_ids is not None and (ids < 0).any():
        raise SimulationError(f"run_ids: must be integers >= 0, got {int(ids[ids < 0][0])}")
    goals_given = goal is not None
    G = _rows((0.0, 0.0, 0.0) if goal is None else goal, n, 3, "goal")
    # ---- plant
    base_params = params
    friction = rl.friction.as_tuple() if rl.friction else None
    QP = plant_fn = stepped = None
    extra = 0.0
    if isinstance(plant, str):
        try:
            plant_obj = get_model(plant, params)
        except ValueError as exc:
            raise SimulationError(str(exc)) from None
    else:
        if params is not None:
            raise SimulationError("params: give them to the model object, not both")
        plant_obj = plant
    if isinstance(plant_obj, (list, tuple)):
        models = list(plant_obj)
        if len(models) != n or not all(_kernel_model(m) is not None for m in models):
            raise SimulationError(f"model: a list must hold one ODE model per row ({n})")
        if robot:
            raise SimulationError("model: the robot chain draws its plant per row (realism.mismatch); give one "
                                  "model")
        if len({m.extra for m in models}) != 1:
            raise SimulationError("model: the models of a list must be of one kind (paper or full)")
        if rl.mismatch is not None:
            raise SimulationError("realism.mismatch: not with one model per row (the rows already differ)")
        extra = float(models[0].extra)
        QP = np.stack([m.params.as_array() for m in models])
        base_params = models[0].params
        model_name = models[0].name
    else:
        if robot and not isinstance(plant_obj, (str, FrictionPlant)) and _kernel_model(plant_obj) is None:
            raise SimulationError(f"model {getattr(plant_obj, 'name', plant_obj)!r}: the robot chain runs on the ODE "
                                  "models ('paper', 'full') only")
        if isinstance(plant_obj, FrictionPlant):
            if friction is not None:
                raise SimulationError("friction: both a FrictionPlant and realism.friction; give one")
            friction = plant_obj.part.as_tuple()
            plant_obj = plant_obj.base
        model_name = getattr(plant_obj, "name", type(plant_obj).__name__)
        km = _kernel_model(plant_obj)
        if km is not None:
            extra = float(km.extra)
            base_params = km.params
            if robot:   # the plant the motors drive: the rotor inertia on the wheel axle
                base_params = rl.motors.motor.reflected_params(base_params)
            QP = np.stack([p.as_array() for p in rl.plant_params(base_params, ids)])
        elif hasattr(plant_obj, "step") and hasattr(plant_obj, "reset") and hasattr(plant_obj, "state"):
            if n != 1:
                raise SimulationError(f"model {model_name!r}: a stepped engine runs one row at a time")
            if friction is not None:
                raise SimulationError("friction: only with the ODE models ('paper', 'full')")
            if rl.mismatch is not None:
                if not isinstance(plant, str):
                    raise SimulationError("realism.mismatch: with a plant object, build it with the drawn "
                                          "parameters yourself (realism.plant_params)")
                plant_obj = get_model(plant, rl.plant_params(params or Params.paper(), ids)[0])
            if hasattr(plant_obj, "n_substeps"):
                try:
                    plant_obj.n_substeps(dt)
                except ValueError as exc:
                    raise SimulationError(str(exc)) from None
            stepped = plant_obj
            base_params = getattr(plant_obj, "params", None) or Params.paper()
        elif hasattr(plant_obj, "derivative"):
            if friction is not None:
                raise SimulationError("friction: only with the ODE models ('paper', 'full')")
            if rl.mismatch is not None:
                raise SimulationError("realism.mismatch: only with the ODE models ('paper', 'full')")
            plant_fn = plant_obj.derivative
            base_params = getattr(plant_obj, "params", None) or Params.paper()
        else:
            raise SimulationError(f"model {plant!r}: must be a name or a plant with derivative(state, torque) "
                                  "or reset/step/state")
    # ---- controller
    if external:
        law = C = py_ctrl = None
        info = controller.onboard_info()
        if n != 1:
            raise SimulationError(f"controller: an external on-board pipeline runs one row at a time, got {n} rows")
        if goals_given and not np.allclose(G[0], info["goal"]):
            raise SimulationError(f"goal: the pipeline's goal is {tuple(info['goal'])} (built in); give that or "
                                  "none")
        G = np.asarray(info["goal"], dtype=float).reshape(1, 3)
        cdesc = {"name": "onboard pipeline", **info}
    else:
        law, C, py_ctrl, G, cdesc = _resolve_controller(controller, n, G, goals_given, controller_params,
                                                        base_params)
    if C is not None and C.shape[1] < B.NC:
        C = np.hstack([C, np.zeros((n, B.NC - C.shape[1]))])
    # ---- loop: sampling, delay, saturation, noise
    if control_period is not None and rl.sampling is not None:
        raise SimulationError("control_period: also set by realism.sampling; give one")
    try:
        if control_period is not None:
            from ..realism import Sampler

            hold = Sampler(control_period).steps(dt)
        elif rl.sampling is not None:
            hold = rl.sampling.steps(dt)
        else:
            hold = 0
        n_delay = rl.delay.steps(dt) if rl.delay else 0
    except ValueError as exc:
        raise SimulationError(str(exc)) from None
    noise = np.asarray(rl.noise.std) if rl.noise else None
    chain = None
    if robot:
        chain = _robot_chain(rl, controller, law, dt, controller_params or base_params,
                             controller if external else None)
    if (noise is not None or n_delay) and hold == 0:
        hold = 1   # noise and delay need a sampled loop: sample every step
    if stepped is not None and hold == 0:
        hold = 1   # a stepped engine holds the torque over each dt
    cap = n_delay // hold + 2 if n_delay else 0
    limit = rl.saturation.limit if rl.saturation else math.inf
    keys = rl.noise_keys(ids) if noise is not None else np.zeros(n, dtype=np.uint64)
    if robot:
        keys = rl.sensor_keys(ids)
    # ---- recording and metrics
    if record_every is None:
        record_every = 1 if n == 1 else max(1, -(-n_steps // 1000))
    if isinstance(record_every, bool) or not isinstance(record_every, (int, np.integer)) or record_every < 1:
        raise SimulationError(f"record_every = {record_every!r}: must be an integer >= 1")
    record_every = int(record_every)
    try:
        tols = tuple(float(t) for t in np.atleast_1d(np.asarray(tolerances, dtype=float)))
    except (TypeError, ValueError):
        raise SimulationError(f"tolerances = {tolerances!r}: must be numbers > 0") from None
    if not tols or not all(math.isfinite(t) and t > 0 for t in tols):
        raise SimulationError(f"tolerances = {tolerances!r}: must be numbers > 0")
    try:
        ptol = tuple(float(v) for v in pose_tolerance)
    except (TypeError, ValueError):
        raise SimulationError(f"pose_tolerance = {pose_tolerance!r}: must be (distance, angle) > 0") from None
    if len(ptol) != 2 or not all(v > 0 for v in ptol):
        raise SimulationError(f"pose_tolerance = {pose_tolerance!r}: must be (distance, angle) > 0")
    if not isinstance(stop_at_convergence, (bool, np.bool_)):
        raise SimulationError(f"stop_at_convergence = {stop_at_convergence!r}: must be True or False")
    ct = finite_positive("convergence_tol", convergence_tol) if convergence_tol != 0 else 0.0
    if record:
        R = n_steps // record_every + 1
        need = (72 + (56 if robot else 0)) * n * R
        check_memory(need, f"record_every = {record_every}: recording the trajectories",
                     "record fewer samples (a larger record_every)")
    meta = {"model": model_name, "params": base_params.to_dict() if base_params is not None else None,
            "controller": cdesc, "dt": dt, "duration": duration, "n_steps": n_steps,
            "control_period": hold * dt if hold else None, "realism": None if realism is None else realism.describe(),
            "record_every": record_every if record else None}
    return LoopSpec(X=X, dt=dt, n_steps=n_steps, law=law, C=C, controller=py_ctrl, QP=QP, extra=extra,
                    friction=friction, plant_fn=plant_fn, stepped=stepped, hold=hold, n_delay=n_delay, cap=cap,
                    limit=limit, noise=noise, keys=keys, G=G, tolerances=tols,
                    tol2=np.array([t * t for t in tols]), pose_tol=ptol, conv_pos=min(tols),
                    conv_tol=ct if stop_at_convergence else -1.0, record=record, record_every=record_every,
                    meta=meta, robot=chain)


def _robot_chain(rl: Realism, controller, law, dt: float, believed: Params, external) -> RB.RobotChain:
    """The robot chain of ``rl`` (validated against the step ``dt``)."""
    from ..actuators import ActuatorError
    from ..sensors import SensorError

    motor = rl.motors.motor
    try:
        motor.check_step(dt)
        holds = rl.sensors.check_periods(dt)
    except (ActuatorError, SensorError) as exc:
        raise SimulationError(str(exc)) from None
    kind = rl.estimator.kind
    if external is not None:
        info = external.onboard_info()
        if info["estimator"] != kind:
            raise SimulationError(f"realism.estimator = {kind!r}: the on-board pipeline runs {info['estimator']!r}; "
                                  f"use Realism.robot(estimator={info['estimator']!r})")
        if abs(float(info["period"]) - rl.sampling.period) > 1e-12:
            raise SimulationError(f"realism.sampling.period = {rl.sampling.period!r}: the on-board pipeline runs "
                                  f"every {info['period']!r} s")
        law_id = -1.0
    else:
        if law not in RB.LAW_IDS:
            raise SimulationError(f"controller: the robot's on-board pipeline runs the laws "
                                  f"{', '.join(RB.LAW_IDS)} (or an exported pipeline, mipctl.export.load_c); "
                                  f"got {law or getattr(controller, 'name', controller)!r}")
        law_id = float(RB.LAW_IDS[law])
        params = getattr(controller, "params", None)
        if isinstance(params, Params):
            believed = params
    S = rl.sensors.as_array()
    M = motor.as_array()
    return RB.RobotChain(estimator=kind, law=law_id, PB=believed.as_array(), MB=M, SB=S,
                         EB=rl.estimator.vector(rl.sensors), MT=M.copy(), ST=S.copy(), vbat=motor.battery_voltage,
                         inductive=motor.inductance > 0.0, imu_hold=holds["imu"], enc_hold=holds["encoders"],
                         pipeline=external)
