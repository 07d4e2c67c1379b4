"""The signal chain as one object: :class:`Realism` (its parts, the presets ``Realism()``,
``Realism.ideal()``, ``Realism.robot()``), and the per-run random keys."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field, fields
from typing import Any, Mapping

import numpy as np

from ..actuators import DCMotor, Motors
from ..errors import RealismError
from ..estimators import Estimator
from ..params import Params
from ..safety import ARM_MODES
from ..sensors import IMU, Encoders, PositionFix, Sensors
from .imperfections import BUILDER, IMPERFECT_Q_BIAS, POWER_UP_GYRO_BIAS_STD, Imperfections
from .parts import Delay, ParamMismatch, Sampler, Saturation, SensorNoise, WheelFriction
from .plant import perturb_params

__all__ = ["Realism", "REALISTIC", "ROBOT_PARTS", "ROBOT_MISMATCH", "ROBOT_MISMATCH_UNCALIBRATED", "run_keys"]

#: SeedSequence streams of a run
_STREAM_NOISE, _STREAM_MISMATCH, _STREAM_SENSORS = 0, 1, 2


_PARTS = {"sampling": Sampler, "delay": Delay, "noise": SensorNoise, "saturation": Saturation,
          "friction": WheelFriction, "mismatch": ParamMismatch, "sensors": Sensors, "motors": Motors,
          "estimator": Estimator, "imperfections": Imperfections, "fix": PositionFix}
#: the parts of the robot as built (they go together: :meth:`Realism.robot`)
ROBOT_PARTS = ("sensors", "motors", "estimator")
#: masses and inertias of the robot preset: ±20 % (what a builder weighs or estimates)
_INERTIAL = {"M_b": 0.2, "M_w": 0.2, "I_x": 0.2, "I_y": 0.2, "I_z": 0.2, "I_wd": 0.2, "I_wa": 0.2}
#: the uncalibrated robot's geometry: the mean wheel radius R, the wheel-diameter ratio E_d and
#: the track each within ±1 % of what the software believes (``Realism.robot(calibrated=False)``)
ROBOT_MISMATCH_UNCALIBRATED = {"M_b": 0.2, "M_w": 0.2, "R": 0.01, "b": 0.01, "I_x": 0.2, "I_y": 0.2, "I_z": 0.2,
                               "I_wd": 0.2, "I_wa": 0.2, "E_d": 0.01}
#: what odometry calibration (UMBmark, :func:`mipctl.calibrate.umbmark`) leaves of that over 100
#: uncalibrated robots — ranges of R, E_d and b that cover the residuals' 90th percentile
#: (``python benchmarks/bench_umbmark.py``, ``docs/robot.md``): the preset, a calibrated robot
ROBOT_MISMATCH = {"M_b": 0.2, "M_w": 0.2, "R": 0.0005, "b": 0.0005, "I_x": 0.2, "I_y": 0.2, "I_z": 0.2,
                  "I_wd": 0.2, "I_wa": 0.2, "E_d": 0.00005}


def _coerce(name: str, value):
    """A part from itself, None, or the argument(s) of its constructor (a number, a tuple)."""
    cls = _PARTS[name]
    if value is None or isinstance(value, cls):
        return value
    if name == "motors" and isinstance(value, DCMotor):
        return Motors(value)
    if name == "motors" and isinstance(value, dict) and "motor" not in value:
        try:
            return Motors(DCMotor(**value))
        except TypeError as exc:
            raise RealismError(f"motors: {exc}") from None
    if name == "fix" and isinstance(value, str):
        return PositionFix.preset(value)
    if name == "fix" and not isinstance(value, dict):
        raise RealismError(f"fix = {value!r}: must be None, a PositionFix, its fields or 'mocap', 'uwb', 'camera'")
    if name == "estimator" and isinstance(value, str):
        return Estimator(value)
    if name == "sensors" and isinstance(value, dict):
        try:
            return Sensors(imu=IMU(**value.get("imu", {})), encoders=Encoders(**value.get("encoders", {})))
        except TypeError as exc:
            raise RealismError(f"sensors: {exc}") from None
    if name == "mismatch" and isinstance(value, Mapping):
        return cls(value)
    if isinstance(value, (dict,)):
        try:
            return cls(**value)
        except TypeError as exc:
            raise RealismError(f"{name}: {exc}") from None
    if name == "noise":
        return cls(value)
    if name == "friction" and isinstance(value, (tuple, list)):
        if not 2 <= len(value) <= 3:
            raise RealismError(f"friction = {value!r}: must be (viscous, coulomb[, smoothing])")
        return cls(*value)
    if isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool):
        return cls(value)
    raise RealismError(f"{name} = {value!r}: must be None, a {cls.__name__} or its parameters")


@dataclass(frozen=True)
class Realism:
    """A signal chain of realism parts; ``Realism()`` is the benchmark's profile.

    Parameters
    ----------
    sampling : Sampler or period [s] or None (continuous-time control)
    delay : Delay or seconds or None
    noise : SensorNoise or std (one or 7 numbers) or None
    saturation : Saturation or limit [N m] or None
    friction : WheelFriction or (viscous, coulomb[, smoothing]) or None
    mismatch : ParamMismatch or rel (a number, or a mapping of per-field ranges) or None
    seed : seed of the noise, sensor and mismatch draws (an integer >= 0)
    sensors, motors, estimator : the robot as built (together, see :meth:`robot`):
        :class:`~mipctl.sensors.Sensors` (IMU and encoders), :class:`~mipctl.actuators.Motors`
        (or a :class:`~mipctl.actuators.DCMotor`), :class:`~mipctl.estimators.Estimator` (or
        "ekf" / "cf"); the controller then runs inside the on-board pipeline and sees only
        the readings, and the plant input is the duty cycle
    imperfections : :class:`~mipctl.realism.Imperfections` of the robot as built (gyro drift and
        start-up calibration, mount and balance point, deadband, motor gains, battery sag) and
        their compensations on board; None: none (robot chain only)
    arm : how the on-board safety machine starts (:class:`mipctl.safety.Safety`): "start" —
        armed at the start, the run started upright counts as held upright; "hold" —
        DISARMED until held upright (|α̂| < 0.3 rad) for 0.4 s, then a soft start
    fix : an absolute position fix (:class:`~mipctl.sensors.PositionFix`, or a preset's name
        "mocap", "uwb", "camera") fused by the EKF pipeline (robot chain with the EKF only); None: none

    Noise and delay need a sampled loop: without ``sampling`` the controller is then sampled
    at every step.

    Examples
    --------
    >>> Realism().describe()["control_period"], Realism.ideal().is_ideal
    (0.005, True)
    >>> Realism(noise=None, mismatch=None).replace(saturation=1.0).saturation
    Saturation(limit=1.0)
    >>> Realism(delay=-1)
    Traceback (most recent call last):
    ...
    mipctl.errors.RealismError: delay.seconds = -1: must be finite and >= 0
    """

    sampling: Sampler | None = field(default_factory=Sampler)
    delay: Delay | None = None
    noise: SensorNoise | None = field(default_factory=SensorNoise)
    saturation: Saturation | None = field(default_factory=Saturation)
    friction: WheelFriction | None = field(default_factory=WheelFriction)
    mismatch: ParamMismatch | None = field(default_factory=ParamMismatch)
    seed: int = 0
    sensors: Sensors | None = None
    motors: Motors | None = None
    estimator: Estimator | None = None
    arm: str = "start"
    imperfections: Imperfections | None = None
    fix: PositionFix | None = None

    def __post_init__(self) -> None:
        for name in _PARTS:
            # (the sensor, motor and estimator errors name their field)
            object.__setattr__(self, name, _coerce(name, getattr(self, name)))
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or self.seed < 0:
            raise RealismError(f"seed = {self.seed!r}: must be an integer >= 0")
        object.__setattr__(self, "seed", int(self.seed))
        if self.arm not in ARM_MODES:
            raise RealismError(f"arm = {self.arm!r}: must be one of {', '.join(map(repr, ARM_MODES))}")
        given = [p for p in ROBOT_PARTS if getattr(self, p) is not None]
        if self.imperfections is not None and not given:
            raise RealismError("imperfections: only with the robot chain (sensors, motors, estimator); start from "
                               "Realism.robot()")
        if self.fix is not None and (not given or self.estimator.kind != "ekf"):
            raise RealismError("fix: only with the robot chain and its EKF (Realism.robot(estimator='ekf'))")
        if given and len(given) < len(ROBOT_PARTS):
            missing = [p for p in ROBOT_PARTS if p not in given]
            raise RealismError(f"{missing[0]}: the robot chain needs sensors, motors and estimator together "
                               f"(given: {', '.join(given)}); start from Realism.robot()")
        if given:
            if self.noise is not None:
                raise RealismError("noise: not with the robot's sensors (they model the noise); set noise=None")
            if self.saturation is not None:
                raise RealismError("saturation: not with the robot's motors (the current limit and the battery "
                                   "bound the torque); set saturation=None")
            if self.sampling is None:
                raise RealismError("sampling: the robot's on-board pipeline runs sampled; give its period")
            if abs(self.estimator.period - self.sampling.period) > 1e-12 * self.sampling.period:
                raise RealismError(f"estimator.period = {self.estimator.period!r}: must equal sampling.period = "
                                   f"{self.sampling.period!r} (the filter runs once per pipeline sample)")

    @classmethod
    def robot(cls, estimator: "str | Estimator" = "ekf", calibrated: bool = True, imperfect: bool = False,
              fix: "str | PositionFix | None" = None, **changes: Any) -> "Realism":
        """The robot as built: IMU and encoders (:class:`~mipctl.sensors.Sensors` defaults), the
        on-board pipeline at 200 Hz (``estimator`` → controller → torque to duty), DC motors
        (:class:`~mipctl.actuators.DCMotor` defaults), wheel friction, and the mismatch
        :data:`ROBOT_MISMATCH` — a robot after its odometry calibration (what UMBmark leaves of
        the wheel radii and track) — or, ``calibrated=False``, :data:`ROBOT_MISMATCH_UNCALIBRATED`
        (±1 %); ``imperfect=True``: the imperfections builders fight, every one on with its
        compensation (:data:`~mipctl.realism.imperfections.BUILDER`; the IMU's gyro bias then that
        of an MPU-6050 at power-up, :data:`~mipctl.realism.imperfections.POWER_UP_GYRO_BIAS_STD`,
        and the EKF's bias process noise :data:`~mipctl.realism.imperfections.IMPERFECT_Q_BIAS`);
        ``fix``: an absolute position fix fused on board (:class:`~mipctl.sensors.PositionFix`
        or "mocap", "uwb", "camera"; None: none); ``changes`` replace parts (e.g.
        ``seed=3``, ``imperfections=BUILDER.replace(trim=0.0)``).

        >>> r = Realism.robot()
        >>> r.estimator.kind, r.sampling.period, r.mismatch.ranges()["E_d"], r.noise is None
        ('ekf', 0.005, 5e-05, True)
        >>> Realism.robot(calibrated=False).mismatch.ranges()["E_d"]
        0.01
        >>> Realism.robot("cf").estimator.kind
        'cf'
        """
        for name, flag in (("calibrated", calibrated), ("imperfect", imperfect)):
            if not isinstance(flag, bool):
                raise RealismError(f"{name} = {flag!r}: must be True or False")
        est = _coerce("estimator", estimator)
        sensors = Sensors()
        if imperfect:
            sensors = Sensors(imu=IMU(gyro_bias_std=POWER_UP_GYRO_BIAS_STD), encoders=sensors.encoders)
            if est.kind == "ekf" and est.tuning.q_bias is None:
                est = Estimator("ekf", dataclasses.replace(est.tuning, q_bias=IMPERFECT_Q_BIAS))
        base = cls(sampling=Sampler(0.005), delay=None, noise=None, saturation=None, friction=WheelFriction(),
                   mismatch=ParamMismatch(ROBOT_MISMATCH if calibrated else ROBOT_MISMATCH_UNCALIBRATED),
                   sensors=sensors, motors=Motors(), estimator=est, imperfections=BUILDER if imperfect else None,
                   fix=fix)
        return base.replace(**changes) if changes else base

    @classmethod
    def preset(cls, name: str) -> "Realism":
        """A realism by name: "default" (``Realism()``), "robot" (:meth:`robot`) or "ideal"."""
        if name == "default":
            return cls()
        if name == "robot":
            return cls.robot()
        if name == "ideal":
            return cls.ideal()
        raise RealismError(f"realism {name!r}: must be one of 'default', 'robot', 'ideal'")

    @property
    def is_robot(self) -> bool:
        """True if the robot chain (sensors, motors, estimator) is on."""
        return self.sensors is not None

    @classmethod
    def ideal(cls) -> "Realism":
        """No part: the ideal loop."""
        if cls is Realism and _IDEAL is not None:
            return _IDEAL
        return cls(sampling=None, delay=None, noise=None, saturation=None, friction=None, mismatch=None)

    def replace(self, **changes: Any) -> "Realism":
        unknown = sorted(set(changes) - {f.name for f in fields(self)})
        if unknown:
            raise RealismError(f"realism part {unknown[0]!r}: "
                               f"expected one of {', '.join(f.name for f in fields(self))}")
        return dataclasses.replace(self, **changes)

    @property
    def is_ideal(self) -> bool:
        return all(getattr(self, name) is None for name in _PARTS)

    def describe(self) -> dict[str, Any]:
        """The parts as plain data (recorded with results)."""
        return {"control_period": self.sampling.period if self.sampling else None,
                "delay": self.delay.seconds if self.delay else 0.0,
                "noise_std": list(self.noise.std) if self.noise else None,
                "torque_limit": self.saturation.limit if self.saturation else None,
                "friction": list(self.friction.as_tuple()) if self.friction else None,
                "mismatch": self.mismatch.describe() if self.mismatch else None, "seed": self.seed,
                **({"sensors": self.sensors.to_dict(), "motors": self.motors.to_dict(),
                    "estimator": self.estimator.to_dict()} if self.is_robot else {}),
                **({"imperfections": self.imperfections.to_dict()} if self.imperfections is not None else {}),
                **({"arm": self.arm} if self.arm != "start" else {}),
                **({"fix": self.fix.to_dict()} if self.fix is not None else {})}

    # ------------------------------------------------------------------ per-run draws
    def noise_keys(self, run_ids) -> np.ndarray:
        """uint64 key of each run's noise stream."""
        return run_keys(self.seed, run_ids, _STREAM_NOISE)

    def sensor_keys(self, run_ids) -> np.ndarray:
        """uint64 key of each run's sensor stream (biases, white noise, bias walk)."""
        return run_keys(self.seed, run_ids, _STREAM_SENSORS)

    def plant_params(self, params: Params, run_ids, episode: int | None = None) -> list[Params]:
        """The plant parameters of each run: ``params`` itself, or drawn within ±rel (from
        ``SeedSequence([seed, run id, 1])``, with the episode number appended for the episodes
        of an environment)."""
        ids = np.asarray(run_ids, dtype=np.int64).reshape(-1)
        if self.mismatch is None:
            return [params] * ids.size
        tail = [] if episode is None else [int(episode)]
        rel = self.mismatch.ranges() if self.mismatch.per_field else self.mismatch.rel
        return [perturb_params(params, rel, np.random.default_rng(
            np.random.SeedSequence([self.seed, int(i), _STREAM_MISMATCH, *tail]))) for i in ids]


#: the realism profile of the benchmark and the comparison
REALISTIC = Realism()
_IDEAL = None
_IDEAL = Realism.ideal()


def run_keys(seed: int, run_ids, stream: int = _STREAM_NOISE) -> np.ndarray:
    """uint64 keys of the counter-based random streams of runs ``run_ids`` (one per run)."""
    ids = np.asarray(run_ids, dtype=np.int64).reshape(-1)
    if np.any(ids < 0):
        raise RealismError("run ids must be >= 0")
    return np.array([np.random.SeedSequence([int(seed), int(i), int(stream)]).generate_state(1, np.uint64)[0]
                     for i in ids], dtype=np.uint64)
