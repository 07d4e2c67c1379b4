"""The closed-loop experiments simulated: ``spin`` (the robot balancing in place, turned by
heading steps of its goal) and the ``balance`` log (its goal moved by steps).

The log comes from the closed loop of the robot as built (:func:`mipctl.simulate` with the robot
chain, NumPy path): the on-board pipeline (posture law, EKF) balances the robot and holds its
position while a driver (:class:`GoalDriver`) moves its goal, and
:class:`~mipctl.identify.record.LogRecorder` logs what the sensors read.  The model the fit
compares it with is the yaw row (:func:`mipctl._kernels.bench.spin_accel`,
:meth:`mipctl.identify.experiments.Experiment.predict`).
"""

from __future__ import annotations

import math

import numpy as np

from ..actuators import DCMotor, Motors
from ..controllers import get_controller
from ..controllers.base import place_goal
from ..errors import IdentifyError
from ..params import Params
from ..realism import Realism, WheelFriction
from ..sensors import Sensors
from .record import LogRecorder, pipeline_of

__all__ = ["GoalDriver", "spin_heading", "spin_log", "balance_goal", "balance_log", "HEADINGS", "HOLD", "STEPS"]

#: the goal headings of the spin experiment [rad], each held :data:`HOLD` seconds, in a cycle
HEADINGS = (0.8, -0.8, 1.6, 0.0)
HOLD = 1.5
#: the goal's steps of the balance log (forward [m], heading [rad]), each held :data:`HOLD` seconds, in a cycle
STEPS = ((0.15, 0.5), (-0.1, -0.4), (0.25, 0.9), (0.0, 0.0))


def spin_heading(t) -> np.ndarray:
    """The goal heading [rad] of the spin experiment at times ``t`` [s]: :data:`HEADINGS`, each
    for :data:`HOLD` s (0 before the first step at t = 0.5 s)."""
    tt = np.asarray(t, dtype=float) - 0.5
    k = np.floor(tt / HOLD).astype(int) % len(HEADINGS)
    return np.where(tt < 0.0, 0.0, np.asarray(HEADINGS)[k])


def balance_goal(t) -> tuple[float, float, float]:
    """The goal (x [m], y [m], θ [rad]) of the balance log at time ``t`` [s]: the steps of
    :data:`STEPS` (forward and heading together), each for :data:`HOLD` s (the origin before the
    first at t = 0.5 s)."""
    tt = float(t) - 0.5
    x, th = (0.0, 0.0) if tt < 0.0 else STEPS[int(tt // HOLD) % len(STEPS)]
    return (x, 0.0, th)


def _spin_goal(t) -> tuple[float, float, float]:
    return (0.0, 0.0, float(spin_heading(t)))


class GoalDriver:
    """An on-board pipeline (a Python :class:`~mipctl.export.Pipeline` with a goal) whose goal
    follows ``goal(t)`` = (x [m], y [m], θ [rad]) at each sample: the excitation of the
    closed-loop experiments (``spin``: :func:`spin_heading`; balance: :func:`balance_goal`)."""

    def __init__(self, pipeline, goal=_spin_goal) -> None:
        self.pipeline, self.goal = pipeline, goal
        self.period = float(pipeline.onboard_info()["period"])
        self.k = 0

    @property
    def Z(self):
        return self.pipeline.Z

    def onboard_info(self):
        return self.pipeline.onboard_info()

    def reset(self, x0=(0.0,) * 7, counts=(0.0, 0.0), gyro0=(0.0, 0.0, 0.0), accel0=(0.0, 0.0)) -> None:
        self.k = 0
        self.pipeline.reset(x0, counts, gyro0, accel0)

    def step(self, readings, vbat=None, overrun=0.0):
        self.k += 1
        place_goal(self.pipeline.vectors["C"], self.pipeline.law, np.asarray(self.goal(self.k * self.period), float))
        return self.pipeline.step(readings, vbat, overrun)


def _one(value, cls, name):
    items = tuple(value) if isinstance(value, (tuple, list)) else (value, value)
    if len(items) != 2 or not all(isinstance(v, cls) for v in items):
        raise IdentifyError(f"{name} = {value!r}: must be a {cls.__name__} or a pair (right, left) of them")
    if items[0] != items[1]:
        raise IdentifyError(f"{name} = {value!r}: a closed-loop log (spin, balance) comes from a plant that drives "
                            f"both wheels with one {cls.__name__}; give one")
    return items[0]


def spin_log(params: Params | None = None, motor=None, seed: int = 0, duration: float = 12.0, *, friction=None,
             sensors: Sensors | None = None, noise: bool = True, realism: Realism | None = None):
    """A simulated log of the ``spin`` experiment (``docs/identification.md``).

    Parameters
    ----------
    params : Params, optional
        The robot (default Table 2); its I_z, I_wd, M_w, b, R and I_wa (the rotor's N² J is added
        by the robot chain) set the yaw inertia.
    motor, friction : DCMotor, WheelFriction (or equal pairs), optional
        Both wheels' (the closed loop has one motor model and one friction for both).
    seed : int
        The sensors' draws (biases, noise) of the run.
    duration : float
        Length of the log [s].
    sensors : Sensors, optional
        Default the robot preset's.
    noise : bool
        Must be True (the closed loop's sensors are the robot's; give noise-free ``sensors``).
    realism : Realism, optional
        The robot chain (its sensors, estimator, imperfections and compensations; not with
        ``sensors``); default ``Realism.robot(sensors=sensors)``.

    Returns
    -------
    pandas.DataFrame
        The log, one row per control sample (200 Hz) from t = 5 ms, ``attrs["experiment"] = "spin"``.
        The pipeline believes Table 2 (the robot as first built); the plant has no parameter
        mismatch drawn (its parameters are ``params``, what the fit is judged against).
    """
    if not noise:
        raise IdentifyError("noise = False: the spin log is read by the robot's sensors; give sensors without noise")
    return _closed_loop_log("spin", _spin_goal, params, motor, seed, duration, friction, sensors, realism)


def balance_log(params: Params | None = None, motor=None, seed: int = 0, duration: float = 12.0, *, friction=None,
                sensors: Sensors | None = None, realism: Realism | None = None):
    """A simulated log of the robot balancing under its on-board pipeline while its goal steps
    forward and back and turns (:func:`balance_goal`): ``attrs["experiment"] = "balance"``; the arguments
    as :func:`spin_log`'s; refined by :func:`mipctl.identify.balance.refine`."""
    return _closed_loop_log("balance", balance_goal, params, motor, seed, duration, friction, sensors, realism)


def _closed_loop_log(kind, goal, params, motor, seed, duration, friction, sensors, realism=None):
    from ..simulate import simulate

    p = Params.paper() if params is None else params
    m = _one(DCMotor() if motor is None else motor, DCMotor, "motor")
    f = _one(WheelFriction() if friction is None else friction, WheelFriction, "friction")
    if realism is not None and sensors is not None:
        raise IdentifyError("realism and sensors: give one, not both (the realism's sensors read the log)")
    base = Realism.robot(sensors=Sensors() if sensors is None else sensors) if realism is None else realism
    rl = base.replace(motors=Motors(m), friction=f, mismatch=None, seed=int(seed))
    period = rl.sampling.period
    if not (math.isfinite(duration) and duration >= 10 * period):
        raise IdentifyError(f"duration = {duration!r}: must be at least 10 samples ({10 * period:g} s)")
    ctrl = get_controller("posture", params=DCMotor().reflected_params(Params.paper()), goal=(0.0, 0.0, 0.0))
    rec = LogRecorder(GoalDriver(pipeline_of(ctrl, rl), goal), kind)
    res = simulate((0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0), controller=rec, realism=rl, params=p,
                   duration=period * round(duration / period), dt=period, record_every=1000)
    if res.status != "ok":
        raise IdentifyError(f"{kind}: the simulated robot {res.status} at t = {res.t_end:.3g} s (params {p!r:.80})")
    return rec.log()
