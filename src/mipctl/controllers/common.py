"""Helpers the controllers share: gains from a dataclass and overrides, the LQR gain, the
polar goal coordinates and the angle wrapping of the kernels."""

from __future__ import annotations

from dataclasses import fields, replace
from typing import Any, Callable

import numpy as np

from .._kernels.laws import polar_goal_coordinates, wrap_angle
from .base import ControllerError

__all__ = ["make_gains", "gains_dict", "lqr_gain", "lqr_design", "polar_goal_coordinates", "wrap_angle"]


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


def lqr_design(what: str, design: Callable[[Any, Any], np.ndarray], params, gains) -> np.ndarray:
    """``design(params, gains)``, a controller's LQR design (its gain ``K``), with a failure of
    the Riccati solver (or a gain that is not finite) as a :class:`ControllerError` that names
    the parameters and gains that make the design impossible: each one that, set back to its
    default (Table 2, the default gains), lets the design succeed; if none does alone, every
    one that differs from its default.

    Parameters
    ----------
    what : the controller, as the message names it (e.g. "posture controller")
    design : ``(params, gains) -> K``, the design (a few milliseconds: it is repeated once per
        changed field to find the culprits, on failure only)
    params : the physical parameters (:class:`~mipctl.Params`, SI units)
    gains : the controller's gains dataclass

    Returns
    -------
    K : the LQR gain, finite
    """
    try:
        return _finite(design(params, gains))
    except (ValueError, ArithmeticError) as exc:   # numpy.linalg.LinAlgError is a ValueError
        reason = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
    p0, g0 = type(params).paper(), type(gains)()
    changed = [("p", f.name) for f in fields(params) if getattr(params, f.name) != getattr(p0, f.name)]
    changed += [("g", f.name) for f in fields(gains) if getattr(gains, f.name) != getattr(g0, f.name)]

    def works(kind: str, name: str) -> bool:
        try:
            if kind == "p":
                _finite(design(params.replace(**{name: getattr(p0, name)}), gains))
            else:
                _finite(design(params, replace(gains, **{name: getattr(g0, name)})))
        except (ValueError, ArithmeticError):
            return False
        return True

    culprits = [c for c in changed if works(*c)] or changed
    named = ", ".join(f"{n} = {getattr(params if k == 'p' else gains, n)!r}" for k, n in culprits) or "the defaults"
    raise ControllerError(f"{what}: no LQR design with {named}: the Riccati solver failed ({reason})")


def _finite(K: np.ndarray) -> np.ndarray:
    if not np.all(np.isfinite(K)):
        raise ValueError("the gain is not finite")
    return K


def _solve_lqr(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray) -> np.ndarray:
    try:
        import control
    except ImportError:  # pragma: no cover - python-control is installed with the tests
        from scipy.linalg import solve_continuous_are

        X = solve_continuous_are(A, B, Q, R)
        return np.linalg.solve(R, B.T @ X)
    K, _, _ = control.lqr(A, B, Q, R)
    return np.asarray(K, dtype=float)
