"""The parts of a :class:`~mipctl.Realism`, one frozen dataclass each: loop side
(:class:`Sampler`, :class:`Delay`, :class:`SensorNoise`, :class:`Saturation`) and plant side
(:class:`WheelFriction`, :class:`ParamMismatch`); each checks its fields when it is made."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from ..errors import RealismError
from ..fields import number
from ..limits import whole_steps

__all__ = ["Sampler", "Delay", "SensorNoise", "Saturation", "WheelFriction", "ParamMismatch", "DEFAULT_NOISE_STD",
           "PERTURBED"]

#: default sensor noise std per state (x, y, θ, α, α̇, v, θ̇): 1 mm, 1 mm, 0.1°, 0.06°,
#: 0.01 rad/s, 5 mm/s, 0.01 rad/s — a motion-capture/odometry pose, an IMU pitch and rates,
#: wheel-encoder speed.
DEFAULT_NOISE_STD = (1e-3, 1e-3, 1.75e-3, 1e-3, 1e-2, 5e-3, 1e-2)
#: the fields perturbed by :func:`perturb_params` (gravity is not a robot parameter)
PERTURBED = ("M_b", "M_w", "R", "c_z", "b", "I_x", "I_y", "I_z", "I_wd", "I_wa")


def _number(where: str, value, *, positive: bool = False, nonneg: bool = False) -> float:
    return number(where, value, RealismError, "> 0" if positive else (">= 0" if nonneg else "any"))


def _steps(where: str, seconds: float, dt: float, minimum: int) -> int:
    """``seconds`` as a whole number of steps of ``dt`` (:func:`mipctl.limits.whole_steps`)."""
    return whole_steps(where, seconds, dt, minimum, RealismError)


# ---------------------------------------------------------------------------- parts
@dataclass(frozen=True)
class Sampler:
    """Sampled-and-held control: the controller runs every ``period`` seconds (a whole
    multiple of the step) and its torque is held in between (zero-order hold).

    Parameters
    ----------
    period : float
        The control period [s], > 0.
    """

    period: float = 0.005

    def __post_init__(self) -> None:
        object.__setattr__(self, "period", _number("sampling.period", self.period, positive=True))

    def steps(self, dt: float) -> int:
        return _steps("sampling.period", self.period, dt, 1)


@dataclass(frozen=True)
class Delay:
    """Computation delay: the torque computed from a sample is applied ``seconds`` later (a
    whole multiple of the step); zero torque until the first one arrives.

    Parameters
    ----------
    seconds : float
        The delay [s], ≥ 0.
    """

    seconds: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "seconds", _number("delay.seconds", self.seconds, nonneg=True))

    def steps(self, dt: float) -> int:
        return _steps("delay.seconds", self.seconds, dt, 0)


@dataclass(frozen=True)
class SensorNoise:
    """Gaussian noise on the state the controller sees, one standard deviation per component
    (x, y, θ, α, α̇, v, θ̇), drawn at every control sample.

    Parameters
    ----------
    std : float or sequence of 7 floats
        The standard deviations [m, m, rad, rad, rad/s, m/s, rad/s] (one number: all seven), ≥ 0.
    """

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
    """Torque limit per wheel: each commanded torque is clipped to ±``limit``.

    Parameters
    ----------
    limit : float
        The limit [N m], > 0.
    """

    limit: float = 1.5

    def __post_init__(self) -> None:
        object.__setattr__(self, "limit", _number("saturation.limit", self.limit, positive=True))


@dataclass(frozen=True)
class WheelFriction:
    """Viscous ``viscous`` [N m s/rad] and Coulomb ``coulomb`` [N m] friction in each wheel,
    ``sign`` smoothed over ``smoothing`` [rad/s] (see the module docstring).

    Parameters
    ----------
    viscous : float
        Viscous coefficient [N m s/rad], ≥ 0.
    coulomb : float
        Coulomb torque [N m], ≥ 0.
    smoothing : float
        The wheel speed over which ``sign`` is smoothed (tanh) [rad/s], > 0.
    """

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

    Parameters
    ----------
    rel : float or mapping of str to float
        The relative half-range, in [0, 1), of every field or of each field named.

    Examples
    --------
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
