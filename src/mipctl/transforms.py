"""Coordinate and input transformations of the paper, eq. (4)-(8).

* :func:`to_z` / :func:`from_z`: the state transformation (4) and its inverse;
* :func:`inputs_from_torques`: the input transformation (5), (u1, u2) from (τ_r, τ_l);
* :func:`torques_from_inputs`: its exact inverse (the torque law behind (29));
* :func:`z_dynamics`: the partially feedback-linearised z-form (6)-(8).
"""

from __future__ import annotations

import numpy as np

from . import _kernels as K
from .params import Params
from .errors import ModelError

__all__ = ["to_z", "from_z", "inputs_from_torques", "torques_from_inputs", "z_dynamics",
           "f_z", "f_u"]


def _split(a: np.ndarray, n: int) -> list[np.ndarray]:
    a = np.asarray(a, dtype=float)
    if a.shape[-1] != n:
        raise ModelError(f"last dimension must be {n}, got shape {a.shape}")
    return [a[..., i] for i in range(n)]


def to_z(state: np.ndarray) -> np.ndarray:
    """State transformation (4): (x, y, θ, α, α̇, v, θ̇) → z = (z1, ..., z7).

    z1 = θ, z2 = x cosθ + y sinθ, z3 = x sinθ − y cosθ, z4 = θ̇, z5 = v, z6 = α, z7 = α̇.

    Parameters
    ----------
    state : array_like, (..., 7)
        States (x [m], y [m], θ [rad], α [rad], α̇ [rad/s], v [m/s], θ̇ [rad/s]).

    Returns
    -------
    ndarray, (..., 7)
        z (z1 [rad], z2 [m], z3 [m], z4 [rad/s], z5 [m/s], z6 [rad], z7 [rad/s]).

    Examples
    --------
    >>> to_z([1.0, 0.0, 0.0, 0.1, 0.2, 0.3, 0.4])
    array([0. , 1. , 0. , 0.4, 0.3, 0.1, 0.2])
    """
    return np.stack(K.to_z(*_split(state, 7)), axis=-1)


def from_z(z: np.ndarray) -> np.ndarray:
    """Inverse of (4): z → (x, y, θ, α, α̇, v, θ̇).

    Parameters
    ----------
    z : array_like, (..., 7)
        The coordinates of (4) (:func:`to_z`).

    Returns
    -------
    ndarray, (..., 7)
        States (x [m], y [m], θ [rad], α [rad], α̇ [rad/s], v [m/s], θ̇ [rad/s]).

    Examples
    --------
    >>> s = np.array([1.0, -5.0, 0.3, -0.25, 0.25, 0.25, 0.25])
    >>> np.allclose(from_z(to_z(s)), s)
    True
    """
    return np.stack(K.from_z(*_split(z, 7)), axis=-1)


def inputs_from_torques(state: np.ndarray, torque: np.ndarray, params: Params | None = None) -> np.ndarray:
    """Input transformation (5): (u1, u2) = (θ̈, α̈) of the paper's model under (τ_r, τ_l).

    Parameters
    ----------
    state : array_like, (..., 7)
        States (x, y, θ, α, α̇, v, θ̇).
    torque : array_like, (..., 2)
        Wheel torques (τ_r, τ_l) [N m].
    params : Params or None
        The parameters (None: Table 2).

    Returns
    -------
    ndarray, (..., 2)
        (u1, u2) = (θ̈ [rad/s²], α̈ [rad/s²]).
    """
    P = (params or Params.paper()).as_array()
    x, y, th, al, ald, v, thd = _split(state, 7)
    tr, tl = _split(torque, 2)
    return np.stack(K.paper_inputs(al, ald, v, thd, tr, tl, P), axis=-1)


def torques_from_inputs(state: np.ndarray, u: np.ndarray, params: Params | None = None,
                        model: str = "paper") -> np.ndarray:
    """Exact inverse of (5): (τ_r, τ_l) such that θ̈ = u1 and α̈ = u2.

    ``model="paper"`` inverts (5) as published (the torque law behind (29));
    ``model="full"`` linearises the complete model instead.

    Parameters
    ----------
    state : array_like, (..., 7)
        States (x, y, θ, α, α̇, v, θ̇).
    u : array_like, (..., 2)
        The inputs (u1, u2) = (θ̈, α̈) [rad/s²] to produce.
    params : Params or None
        The parameters (None: Table 2).
    model : {"paper", "full"}
        The model to invert.

    Returns
    -------
    ndarray, (..., 2)
        Wheel torques (τ_r, τ_l) [N m].

    Examples
    --------
    >>> s = np.array([1.0, -5.0, 0.3, -0.25, 0.25, 0.25, 0.25])
    >>> tau = torques_from_inputs(s, [0.1, -0.2])
    >>> np.allclose(inputs_from_torques(s, tau), [0.1, -0.2])
    True
    """
    extra = {"paper": 0.0, "full": 1.0}.get(model)
    if extra is None:
        raise ModelError(f"model {model!r}: must be 'paper' or 'full'")
    P = (params or Params.paper()).as_array()
    x, y, th, al, ald, v, thd = _split(state, 7)
    u1, u2 = _split(u, 2)
    return np.stack(K.pfl_torques(al, ald, v, thd, u1, u2, P, extra), axis=-1)


def f_z(z4, z6, z7, params: Params | None = None):
    """Drift f_z(z4, z6, z7) of ż5 in (8)."""
    p = params or Params.paper()
    b1, b2, b3, b5, g = p.b1, p.b2, p.b3, p.b5, p.g
    s2 = np.sin(2 * z6)
    c = np.cos(z6)
    T1 = b2 * b3 - b5**2 * c**2
    f6 = (s2 * (-b1 * b5 * z4**2 * c - b5**2 * g) + 2 * b2 * b5 * z7**2 * np.sin(z6)) / (2 * T1)
    f5 = (s2 * (b3 * b1 * z4**2 - b5**2 * z7**2) + 2 * b5 * b3 * g * np.sin(z6)) / (2 * T1)
    return f6 + f_u(z6, p) * f5


def f_u(z6, params: Params | None = None):
    """f_u(z6) = (b2 + R b5 cos z6)/(b3 R + b5 cos z6) of (8).

    The paper prints ``b2 R`` in the denominator; (6) and (13c) fix it as ``b3 R``
    (see ``docs/transcription.md``).
    """
    p = params or Params.paper()
    c = np.cos(z6)
    return (p.b2 + p.R * p.b5 * c) / (p.b3 * p.R + p.b5 * c)


def z_dynamics(z: np.ndarray, u: np.ndarray, params: Params | None = None) -> np.ndarray:
    """The z-form (6)/(7): ż = F(z) + G1 u1 + G2 u2 with F, G1, G2 of (8)."""
    z1, z2, z3, z4, z5, z6, z7 = _split(z, 7)
    u1, u2 = _split(u, 2)
    return np.stack([z4, z5 - z3 * z4, z4 * z2, u1,
                     f_z(z4, z6, z7, params) - f_u(z6, params) * u2, z7, u2], axis=-1)
