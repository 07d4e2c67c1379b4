"""The plant side of realism as plant objects and parameter draws: :class:`FrictionPlant`
(an ODE model with wheel friction), :func:`perturb_params`, :func:`wheel_speeds`."""

from __future__ import annotations

from dataclasses import fields
from typing import Any, Mapping, Sequence

import numpy as np

from .._kernels import realism as KR
from ..errors import ParamsError, RealismError
from ..models import Model, get_model
from ..params import Params
from .parts import PERTURBED, WheelFriction

__all__ = ["FrictionPlant", "perturb_params", "wheel_speeds"]


def wheel_speeds(state: np.ndarray, params: Params) -> tuple[np.ndarray, np.ndarray]:
    """Speeds of the right and left wheel relative to the body, ``(v ± bθ̇)/R − α̇`` [rad/s]
    (:func:`mipctl._kernels.motors.wheel_speeds`)."""
    from .._kernels.motors import wheel_speeds as ws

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

    Parameters
    ----------
    params : Params
        The nominal parameters.
    rel : float or mapping of str to float
        The relative half-range of every field of ``names``, or ``{field: rel}``.
    rng : numpy.random.Generator, int or None
        The generator, or a seed of one.
    names : sequence of str
        The fields perturbed (with a float ``rel``).
    max_tries : int
        Draws tried before giving up on the standing assumptions.

    Returns
    -------
    Params
        The perturbed parameters.

    Raises
    ------
    RealismError
        Bad ranges, or no draw within ``max_tries`` keeps the standing assumptions.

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
