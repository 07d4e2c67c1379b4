"""Realism: the loop and plant imperfections a real MIP has and the ideal simulation lacks.

A :class:`Realism` is a signal chain between controller and plant, made of parts, each
``None`` (absent) or an object:

* loop side — :class:`Sampler` (sampled-and-held control), :class:`Delay` (computation
  delay), :class:`SensorNoise` (seeded Gaussian noise on the state the controller sees),
  :class:`Saturation` (torque limit per wheel);
* plant side — :class:`WheelFriction` (viscous and Coulomb friction in the wheels) and
  :class:`ParamMismatch` (the plant's parameters drawn within ±rel of the controller's, one
  range for all or one per field);
* the robot as built — :class:`~mipctl.sensors.Sensors` (IMU and wheel encoders),
  :class:`~mipctl.actuators.Motors` (DC gear motors: the plant input is the duty cycle) and
  :class:`~mipctl.estimators.Estimator` (the on-board filter), together: the controller then
  runs inside the on-board pipeline (estimator → law → torque to duty) and sees only the
  sensor readings (:meth:`Realism.robot`, the string ``"robot"`` wherever a Realism goes).

The same object serves :func:`mipctl.simulate`, :func:`mipctl.simulate_batch`, sweeps, the
comparison and the Gymnasium environment; the closed loop (:mod:`mipctl.engine`) implements
every part once, in the kernels (:mod:`mipctl._kernels.realism`), on both its paths.
``Realism()`` is the benchmark's profile (200 Hz, noise, 1.5 N m, friction, ±20 %);
``Realism.ideal()`` has no part; ``Realism.robot()`` is the robot as built.

Randomness is per run: run ``i`` of a seed draws its noise from the key
``SeedSequence([seed, i, 0])`` and its parameter mismatch from ``SeedSequence([seed, i, 1])``,
and its sensors' (biases, white noise, bias walk) from ``SeedSequence([seed, i, 2])``, so a
run's draws depend on (seed, run id) only — not on batching, chunking or threads.

Friction model
--------------
The relative speed of each wheel with respect to the body is (right, left)
``ω = (v ± b θ̇)/R − α̇``.  The friction torque on each wheel is
``τ_f = −c_v ω − τ_c tanh(ω / ω_ε)``: viscous ``c_v`` [N m s/rad] plus Coulomb ``τ_c`` [N m]
with ``sign`` smoothed by ``tanh`` over ``ω_ε`` [rad/s] (keeps the ODE Lipschitz, so fixed-step
RK4 stays accurate).  It acts between body and wheel exactly where the motor torque does, and
removes power ``τ_f,r ω_r + τ_f,l ω_l ≤ 0`` (tested).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field, fields
from typing import Any, Mapping, Sequence

import numpy as np

from ._kernels import realism as KR
from .actuators import DCMotor, Motors
from .estimators import Estimator
from .models import Model, get_model
from .params import Params, ParamsError
from .sensors import IMU, Encoders, Sensors
from .errors import RealismError
from .fields import number
from .limits import whole_steps

__all__ = ["Realism", "RealismError", "Sampler", "Delay", "SensorNoise", "Saturation", "WheelFriction",
           "ParamMismatch", "Sensors", "Motors", "Estimator", "FrictionPlant", "perturb_params", "run_keys",
           "wheel_speeds", "DEFAULT_NOISE_STD",
           "REALISTIC", "PERTURBED", "ROBOT_MISMATCH", "ROBOT_PARTS"]

#: default sensor noise std per state (x, y, θ, α, α̇, v, θ̇): 1 mm, 1 mm, 0.1°, 0.06°,
#: 0.01 rad/s, 5 mm/s, 0.01 rad/s — a motion-capture/odometry pose, an IMU pitch and rates,
#: wheel-encoder speed.
DEFAULT_NOISE_STD = (1e-3, 1e-3, 1.75e-3, 1e-3, 1e-2, 5e-3, 1e-2)
#: the fields perturbed by :func:`perturb_params` (gravity is not a robot parameter)
PERTURBED = ("M_b", "M_w", "R", "c_z", "b", "I_x", "I_y", "I_z", "I_wd", "I_wa")
#: SeedSequence streams of a run
_STREAM_NOISE, _STREAM_MISMATCH, _STREAM_SENSORS = 0, 1, 2


def _number(where: str, value, *, positive: bool = False, nonneg: bool = False) -> float:
    return number(where, value, RealismError, "> 0" if positive else (">= 0" if nonneg else "any"))


def _steps(where: str, seconds: float, dt: float, minimum: int) -> int:
    """``seconds`` as a whole number of steps of ``dt`` (:func:`mipctl.limits.whole_steps`)."""
    return whole_steps(where, seconds, dt, minimum, RealismError)


# ---------------------------------------------------------------------------- parts
@dataclass(frozen=True)
class Sampler:
    """Sampled-and-held control: the controller runs every ``period`` seconds (a whole
    multiple of the step) and its torque is held in between (zero-order hold)."""

    period: float = 0.005

    def __post_init__(self) -> None:
        object.__setattr__(self, "period", _number("sampling.period", self.period, positive=True))

    def steps(self, dt: float) -> int:
        return _steps("sampling.period", self.period, dt, 1)


@dataclass(frozen=True)
class Delay:
    """Computation delay: the torque computed from a sample is applied ``seconds`` later (a
    whole multiple of the step); zero torque until the first one arrives."""

    seconds: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "seconds", _number("delay.seconds", self.seconds, nonneg=True))

    def steps(self, dt: float) -> int:
        return _steps("delay.seconds", self.seconds, dt, 0)


@dataclass(frozen=True)
class SensorNoise:
    """Gaussian noise on the state the controller sees, one standard deviation per component
    (x, y, θ, α, α̇, v, θ̇), drawn at every control sample."""

    std: tuple = DEFAULT_NOISE_STD

    def __post_init__(self) -> None:
        try:
            a = np.asarray(self.std, dtype=float)
        except (TypeError, ValueError):
            raise RealismError(f"noise.std = {self.std!r}: must be a number or 7 numbers") from None
        if a.ndim == 0:
            a = np.full(7, float(a))
        if a.shape != (7,) or not np.all(np.isfinite(a)) or np.any(a < 0):
            raise RealismError(f"noise.std = {self.std!r}: must be a number or 7 numbers, finite and >= 0")
        object.__setattr__(self, "std", tuple(float(v) for v in a))


@dataclass(frozen=True)
class Saturation:
    """Torque limit per wheel: each commanded torque is clipped to ±``limit`` [N m]."""

    limit: float = 1.5

    def __post_init__(self) -> None:
        object.__setattr__(self, "limit", _number("saturation.limit", self.limit, positive=True))


@dataclass(frozen=True)
class WheelFriction:
    """Viscous ``viscous`` [N m s/rad] and Coulomb ``coulomb`` [N m] friction in each wheel,
    ``sign`` smoothed over ``smoothing`` [rad/s] (see the module docstring)."""

    viscous: float = 0.01
    coulomb: float = 0.03
    smoothing: float = 0.02

    def __post_init__(self) -> None:
        object.__setattr__(self, "viscous", _number("friction.viscous", self.viscous, nonneg=True))
        object.__setattr__(self, "coulomb", _number("friction.coulomb", self.coulomb, nonneg=True))
        object.__setattr__(self, "smoothing", _number("friction.smoothing", self.smoothing, positive=True))

    def as_tuple(self) -> tuple[float, float, float]:
        return (self.viscous, self.coulomb, self.smoothing)


@dataclass(frozen=True)
class ParamMismatch:
    """The plant's physical parameters drawn, per run, uniformly within ±``rel`` of the
    controller's: each field of :data:`PERTURBED` independently (gravity kept), or, with
    ``rel`` a mapping ``{field: rel}`` (per-field relative ranges), the fields named there.

    >>> ParamMismatch({"R": 0.005, "b": 0.005}).ranges()
    {'R': 0.005, 'b': 0.005}
    >>> ParamMismatch({"g": 0.1})
    Traceback (most recent call last):
    ...
    mipctl.errors.RealismError: mismatch.rel['g']: must be one of M_b, M_w, R, c_z, b, I_x, I_y, I_z, I_wd, I_wa
    """

    rel: Any = 0.2

    def __post_init__(self) -> None:
        if isinstance(self.rel, Mapping) or (isinstance(self.rel, tuple) and self.rel
                                             and all(isinstance(p, tuple) for p in self.rel)):
            items = list(self.rel.items()) if isinstance(self.rel, Mapping) else list(self.rel)
            if not items:
                raise RealismError("mismatch.rel = {}: name at least one field")
            out = []
            for name, r in items:
                if name not in PERTURBED:
                    raise RealismError(f"mismatch.rel[{name!r}]: must be one of {', '.join(PERTURBED)}")
                v = _number(f"mismatch.rel[{name!r}]", r)
                if not 0.0 < v < 1.0:
                    raise RealismError(f"mismatch.rel[{name!r}] = {r!r}: must be in (0, 1)")
                out.append((name, v))
            object.__setattr__(self, "rel", tuple(out))   # hashable, in the given order
            return
        v = _number("mismatch.rel", self.rel)
        if not 0.0 < v < 1.0:
            raise RealismError(f"mismatch.rel = {self.rel!r}: must be in (0, 1)")
        object.__setattr__(self, "rel", v)

    @property
    def per_field(self) -> bool:
        return isinstance(self.rel, tuple)

    def ranges(self) -> dict[str, float]:
        """field -> relative range of the draws."""
        return dict(self.rel) if self.per_field else {n: self.rel for n in PERTURBED}

    def describe(self):
        return self.ranges() if self.per_field else self.rel


_PARTS = {"sampling": Sampler, "delay": Delay, "noise": SensorNoise, "saturation": Saturation,
          "friction": WheelFriction, "mismatch": ParamMismatch, "sensors": Sensors, "motors": Motors,
          "estimator": Estimator}
#: the parts of the robot as built (they go together: :meth:`Realism.robot`)
ROBOT_PARTS = ("sensors", "motors", "estimator")
#: the robot preset's mismatch: ±20 % of masses and inertias, ±0.5 % of wheel radius and track
#: (what a builder weighs or estimates, and what they calibrate)
ROBOT_MISMATCH = {"M_b": 0.2, "M_w": 0.2, "R": 0.005, "b": 0.005, "I_x": 0.2, "I_y": 0.2, "I_z": 0.2,
                  "I_wd": 0.2, "I_wa": 0.2}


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

    def __post_init__(self) -> None:
        for name in _PARTS:
            # (the sensor, motor and estimator errors name their field)
            object.__setattr__(self, name, _coerce(name, getattr(self, name)))
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or self.seed < 0:
            raise RealismError(f"seed = {self.seed!r}: must be an integer >= 0")
        object.__setattr__(self, "seed", int(self.seed))
        given = [p for p in ROBOT_PARTS if getattr(self, p) is not None]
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
    def robot(cls, estimator: "str | Estimator" = "ekf", **changes: Any) -> "Realism":
        """The robot as built: IMU and encoders (:class:`~mipctl.sensors.Sensors` defaults), the
        on-board pipeline at 200 Hz (``estimator`` → controller → torque to duty), DC motors
        (:class:`~mipctl.actuators.DCMotor` defaults), wheel friction, and the mismatch
        :data:`ROBOT_MISMATCH`; ``changes`` replace parts (e.g. ``seed=3``).

        >>> r = Realism.robot()
        >>> r.estimator.kind, r.sampling.period, r.mismatch.ranges()["R"], r.noise is None
        ('ekf', 0.005, 0.005, True)
        >>> Realism.robot("cf").estimator.kind
        'cf'
        """
        base = cls(sampling=Sampler(0.005), delay=None, noise=None, saturation=None, friction=WheelFriction(),
                   mismatch=ParamMismatch(ROBOT_MISMATCH), sensors=Sensors(), motors=Motors(),
                   estimator=_coerce("estimator", estimator))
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
                    "estimator": self.estimator.to_dict()} if self.is_robot else {})}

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


# ---------------------------------------------------------------------------- plant side
def wheel_speeds(state: np.ndarray, params: Params) -> tuple[np.ndarray, np.ndarray]:
    """Speeds of the right and left wheel relative to the body, ``(v ± bθ̇)/R − α̇`` [rad/s]
    (:func:`mipctl._kernels.motors.wheel_speeds`)."""
    from ._kernels.motors import wheel_speeds as ws

    s = np.asarray(state, dtype=float)
    return ws(s[..., 4], s[..., 5], s[..., 6], params.as_array())


class FrictionPlant:
    """An ODE model with viscous and (smoothed) Coulomb friction in both wheels.

    Parameters
    ----------
    base : model name or :class:`~mipctl.models.Model`
    viscous, coulomb, smoothing : see :class:`WheelFriction`
    params : parameters if ``base`` is a name

    Examples
    --------
    >>> p = FrictionPlant("full", viscous=0.01, coulomb=0.0)
    >>> s = [0, 0, 0, 0, 0, 1.0, 0]               # rolling at 1 m/s, body upright
    >>> float(p.friction(s)[0])                    # -c_v * v / R
    -0.0975609756097561
    """

    def __init__(self, base="full", viscous: float = 0.01, coulomb: float = 0.03,
                 smoothing: float = 0.02, params: Params | None = None) -> None:
        self.part = WheelFriction(viscous, coulomb, smoothing)
        self.base = get_model(base, params) if isinstance(base, str) else base
        if not isinstance(self.base, Model):
            raise RealismError(f"FrictionPlant: base {base!r} must be an ODE model ('paper', 'full' or a Model)")
        self.params = self.base.params
        self.extra = self.base.extra
        self.name = f"{self.base.name}+friction"

    viscous = property(lambda self: self.part.viscous)
    coulomb = property(lambda self: self.part.coulomb)
    smoothing = property(lambda self: self.part.smoothing)

    def __repr__(self) -> str:
        return (f"FrictionPlant({self.base!r}, viscous={self.viscous}, coulomb={self.coulomb}, "
                f"smoothing={self.smoothing})")

    def friction(self, state: np.ndarray) -> np.ndarray:
        """Friction torques (τ_f,r, τ_f,l) on the wheels [N m], shape (..., 2)."""
        s = np.asarray(state, dtype=float)
        f = KR.friction_torques(s[..., 4], s[..., 5], s[..., 6], self.params.as_array(), *self.part.as_tuple())
        return np.stack(np.broadcast_arrays(*f), axis=-1)

    def derivative(self, state: np.ndarray, torque: np.ndarray) -> np.ndarray:
        s = np.asarray(state, dtype=float)
        return self.base.derivative(s, np.asarray(torque, dtype=float) + self.friction(s))

    def energy(self, state: np.ndarray) -> np.ndarray:
        return self.base.energy(state)

    def linearize(self, theta: float = 0.0):
        return self.base.linearize(theta)

    def describe(self) -> dict[str, Any]:
        return {"viscous": self.viscous, "coulomb": self.coulomb, "smoothing": self.smoothing}


def perturb_params(params: Params, rel: "float | Mapping[str, float]", rng: "np.random.Generator | int | None" = None,
                   names: Sequence[str] = PERTURBED, max_tries: int = 100) -> Params:
    """A parameter set with each physical field scaled by an independent factor drawn
    uniformly from [1 − rel, 1 + rel] (``g`` is kept); ``rel`` a mapping ``{field: rel}``
    gives each named field its own range (``names`` is then its keys).  Draws that break the
    paper's standing assumptions are redrawn.

    Examples
    --------
    >>> p = Params.paper()
    >>> q = perturb_params(p, 0.2, np.random.default_rng(0))
    >>> all(0.8 <= getattr(q, n) / getattr(p, n) <= 1.2 for n in PERTURBED), q.g == p.g
    (True, True)
    >>> perturb_params(p, 0.2, 1) == perturb_params(p, 0.2, 1)
    True
    >>> q = perturb_params(p, {"R": 0.005, "M_b": 0.2}, 0)
    >>> abs(q.R / p.R - 1) <= 0.005, q.b == p.b
    (True, True)
    """
    if isinstance(rel, Mapping):
        names = tuple(rel)
        r = np.array([float(rel[n]) for n in names])
    else:
        r = float(rel)
    if not (np.all(np.isfinite(r)) and np.all(r >= 0) and np.all(r < 1)):
        raise RealismError(f"mismatch rel = {rel!r}: must be in [0, 1)")
    rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
    unknown = [n for n in names if n not in {f.name for f in fields(Params)}]
    if unknown:
        raise RealismError(f"perturb_params: unknown parameter {unknown[0]!r}")
    for _ in range(max_tries):
        # (a scalar range draws exactly as it always did)
        factors = rng.uniform(1 - r, 1 + r, size=len(names)) if np.ndim(r) == 0 else rng.uniform(1 - r, 1 + r)
        try:
            return params.replace(**{n: getattr(params, n) * f for n, f in zip(names, factors)})
        except ParamsError:
            continue
    raise RealismError(f"perturb_params: no valid parameter set within ±{rel} in {max_tries} draws")
