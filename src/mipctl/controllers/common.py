"""Helpers the controllers share: gains from a dataclass and overrides, the LQR gain, the
polar goal coordinates and the angle wrapping of the kernels."""

from __future__ import annotations

from dataclasses import fields
from typing import Any

import numpy as np

from .._kernels.laws import polar_goal_coordinates, wrap_angle
from .base import ControllerError

__all__ = ["make_gains", "gains_dict", "lqr_gain", "polar_goal_coordinates", "wrap_angle"]


def gains_dict(gains) -> dict[str, float]:
    """The fields of a flat gains dataclass as a dict (``dataclasses.asdict`` without its deep copy)."""
    return {f.name: getattr(gains, f.name) for f in fields(gains)}


def make_gains(cls, what: str, gains=None, kind: str = "gain", **overrides: Any):
    """An instance of the gains (or options) dataclass ``cls`` from None / an instance / a
    dict, with keyword overrides; an unknown name is an error naming it (``what kind name``)
    and the valid ones."""
    if isinstance(gains, cls):
        base = gains_dict(gains)
    elif gains is None:
        if not overrides:
            return cls()
        base = gains_dict(cls())
    elif isinstance(gains, dict):
        base = {**gains_dict(cls()), **gains}
    else:
        raise ControllerError(f"{kind}s {gains!r}: must be {cls.__name__} or a dict")
    names = [f.name for f in fields(cls)]
    unknown = sorted((set(base) | set(overrides)) - set(names))
    if unknown:
        raise ControllerError(f"{what} {kind} {unknown[0]!r}: expected one of {', '.join(names)}")
    return cls(**{**base, **overrides})   # (the dataclass checks its fields: check_fields)


#: gains solved so far (the Riccati solve costs milliseconds; controllers are built per run)
_LQR_CACHE: dict[tuple, np.ndarray] = {}
_LQR_CACHE_MAX = 256


def lqr_gain(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Continuous-time LQR gain ``K`` (u = −K x): ``control.lqr`` (python-control) when
    installed, else SciPy's algebraic Riccati solver.  Solved once per distinct (A, B, Q, R)
    in a process (a fresh copy is returned each time).

    >>> K = lqr_gain(np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]]), np.eye(2), np.eye(1))
    >>> np.round(K, 6).tolist()          # the double integrator: K = (1, √3)
    [[1.0, 1.732051]]
    """
    A, B, Q, R = (np.atleast_2d(np.asarray(m, dtype=float)) for m in (A, B, Q, R))
    key = tuple((m.shape, m.tobytes()) for m in (A, B, Q, R))
    K = _LQR_CACHE.get(key)
    if K is None:
        K = _solve_lqr(A, B, Q, R)
        if len(_LQR_CACHE) >= _LQR_CACHE_MAX:
            _LQR_CACHE.clear()
        _LQR_CACHE[key] = K
    return K.copy()


def _solve_lqr(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray) -> np.ndarray:
    try:
        import control
    except ImportError:  # pragma: no cover - python-control is installed with the tests
        from scipy.linalg import solve_continuous_are

        X = solve_continuous_are(A, B, Q, R)
        return np.linalg.solve(R, B.T @ X)
    K, _, _ = control.lqr(A, B, Q, R)
    return np.asarray(K, dtype=float)
