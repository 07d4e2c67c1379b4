"""The experiments' integrations compiled: RK4 over the samples of a log for many candidate
parameter sets (the columns), calling the bench kernels (:mod:`mipctl._kernels.bench`) compiled
in the engine's ``"exact"`` build (:func:`mipctl.engine.compiled.variant`: the sibling kernels
``motor_torques`` and ``friction_torques`` are that build's).

Each loop performs the operations of :func:`mipctl.integrators.rk4_step` on the state
(angle, rate) in the same order (the NumPy reference, ``compiled=False`` in
:meth:`mipctl.identify.experiments.Experiment.predict`; ``tests/test_identify.py`` holds them
equal), with the inputs of a sample held over its ``substeps`` steps.
"""

from __future__ import annotations

import functools
import threading
import types
from pathlib import Path

import numpy as np

from .._kernels import bench as _bench_py

__all__ = ["run_pendulum", "run_wheels", "run_spin"]

_lock = threading.Lock()


def _pendulum_loop(t, P, j_extra, m_add, h_add, cv_r, tc_r, cv_l, tc_l, eps, al0, ald0, substeps, al, ald):
    n_t = t.shape[0]
    for j in range(al0.shape[0]):
        a = al0[j]
        w = ald0[j]
        al[0, j] = a
        ald[0, j] = w
        Pj = P[:, j]
        for k in range(n_t - 1):
            h = (t[k + 1] - t[k]) / substeps
            for _ in range(substeps):
                k1a = w
                k1w = pendulum_accel(a, w, Pj, j_extra[j], m_add, h_add, cv_r[j], tc_r[j], cv_l[j], tc_l[j], eps[j])  # noqa: F821,E501
                a2 = a + 0.5 * h * k1a
                w2 = w + 0.5 * h * k1w
                k2w = pendulum_accel(a2, w2, Pj, j_extra[j], m_add, h_add, cv_r[j], tc_r[j], cv_l[j], tc_l[j], eps[j])  # noqa: F821,E501
                a3 = a + 0.5 * h * w2
                w3 = w + 0.5 * h * k2w
                k3w = pendulum_accel(a3, w3, Pj, j_extra[j], m_add, h_add, cv_r[j], tc_r[j], cv_l[j], tc_l[j], eps[j])  # noqa: F821,E501
                a4 = a + h * w3
                w4 = w + h * k3w
                k4w = pendulum_accel(a4, w4, Pj, j_extra[j], m_add, h_add, cv_r[j], tc_r[j], cv_l[j], tc_l[j], eps[j])  # noqa: F821,E501
                a = a + h / 6.0 * (k1a + 2.0 * w2 + 2.0 * w3 + w4)
                w = w + h / 6.0 * (k1w + 2.0 * k2w + 2.0 * k3w + k4w)
            al[k + 1, j] = a
            ald[k + 1, j] = w


def _rate_loop(t, U, C, w0, substeps, ang, rate):
    """RK4 of (angle, rate) with rate' = accel(rate, U[k], C[:, j]) (the wheels-free and the spin
    experiments: their acceleration does not depend on the angle), per candidate column j."""
    n_t = t.shape[0]
    for j in range(w0.shape[0]):
        a = 0.0
        w = w0[j]
        ang[0, j] = a
        rate[0, j] = w
        Cj = C[:, j]
        for k in range(n_t - 1):
            h = (t[k + 1] - t[k]) / substeps
            Uk = U[k]
            for _ in range(substeps):
                k1w = accel(w, Uk, Cj)  # noqa: F821
                w2 = w + 0.5 * h * k1w
                k2w = accel(w2, Uk, Cj)  # noqa: F821
                w3 = w + 0.5 * h * k2w
                k3w = accel(w3, Uk, Cj)  # noqa: F821
                w4 = w + h * k3w
                k4w = accel(w4, Uk, Cj)  # noqa: F821
                a = a + h / 6.0 * (w + 2.0 * w2 + 2.0 * w3 + w4)
                w = w + h / 6.0 * (k1w + 2.0 * k2w + 2.0 * k3w + k4w)
            ang[k + 1, j] = a
            rate[k + 1, j] = w


def _wheels_accel(w, u, c):
    """free_wheel_accel on the packed inputs u = (duty, vbat, armed) and constants
    c = (M (7), P (10), inertia, viscous, Coulomb, smoothing, bridge gain, deadband)."""
    return free_wheel_accel(w, u[0], u[1], u[2], c[0:7], c[7:17], c[17], c[18], c[19], c[20], c[21], c[22])  # noqa: F821,E501


def _spin_accel(w, u, c):
    """spin_accel on the packed inputs u = (duty_r, duty_l, vbat, common speed) and constants
    c = (M_r (7), M_l (7), P (10), viscous_r, Coulomb_r, viscous_l, Coulomb_l, smoothing)."""
    return spin_accel(w, u[3], u[0], u[1], u[2], c[0:7], c[7:14], c[14:24], c[24], c[25], c[26], c[27], c[28])  # noqa: F821,E501


@functools.cache
def _loops():
    """The three loops compiled, bound to the bench kernels of the ``"exact"`` build (compiled
    on first use in a process: a few seconds)."""
    from ..engine.compiled import SOURCE_TAG, variant
    from ..engine.jit import jit

    build = variant("exact")
    path = Path(_bench_py.__file__)
    mod = types.ModuleType("mipctl._kernels.bench__identify")
    mod.__package__ = "mipctl._kernels"
    exec(compile(path.read_text(encoding="utf-8"), str(path), "exec"), mod.__dict__)
    mod.np = build.np
    mod.motor_torques = build.compiled["motor_torques"]
    for name in ("friction_torques", "friction_of_speeds", "wheel_speeds", "accelerations", "effective_duty"):
        setattr(mod, name, build.compiled[name])
    opts = dict(cache=False, error_model="numpy")
    names = {}
    for fname in ("pendulum_accel", "free_wheel_accel", "spin_accel"):
        fn = getattr(mod, fname)
        fn.__qualname__ = f"{fname}__bench__exact_{SOURCE_TAG}"
        names[fname] = jit(fn, **opts)
    out = {}
    for fname, fn in (("wheels", _wheels_accel), ("spin", _spin_accel)):
        copy = types.FunctionType(fn.__code__, dict(names), f"{fn.__name__}__identify_{SOURCE_TAG}")
        copy.__qualname__ = copy.__name__
        names[f"{fname}_packed"] = jit(copy, **opts)
    for fname, loop, accel in (("pendulum", _pendulum_loop, None), ("wheels", _rate_loop, "wheels_packed"),
                               ("spin", _rate_loop, "spin_packed")):
        glob = dict(names, accel=names[accel]) if accel else dict(names)
        copy = types.FunctionType(loop.__code__, glob, f"{loop.__name__}_{fname}__identify_{SOURCE_TAG}")
        copy.__qualname__ = copy.__name__
        out[fname] = jit(copy, **opts)
    return out


def _f(x, n):
    return np.ascontiguousarray(np.broadcast_to(np.asarray(x, dtype=float), (n,)))


def run_pendulum(t, P, arr, m_add, h_add, substeps):
    """(α, α̇) (len(t), n) of the pendulum from ``arr["alpha0"]``, ``arr["alpha_dot0"]`` for the n
    candidates ``P`` (10, n), ``arr`` (name -> (n,)) (:mod:`mipctl.identify.experiments`)."""
    with _lock:
        loop = _loops()["pendulum"]
    n = P.shape[1]
    al = np.empty((len(t), n))
    ald = np.empty((len(t), n))
    j_extra = 2.0 * (_f(arr["gear_ratio"], n) - 1.0) ** 2 * _f(arr["rotor_inertia"], n)
    loop(np.ascontiguousarray(t, dtype=float), np.ascontiguousarray(P), j_extra, float(m_add), float(h_add),
         _f(arr["viscous_r"], n), _f(arr["coulomb_r"], n), _f(arr["viscous_l"], n), _f(arr["coulomb_l"], n),
         _f(arr["smoothing"], n), _f(arr["alpha0"], n), _f(arr["alpha_dot0"], n), int(substeps), al, ald)
    return al, ald


def run_wheels(t, duty, vbat, armed, M, P, inertia, cv, tc, eps, gain, db, substeps):
    """The wheel's angle and rate (len(t), n) relative to the chassis from rest, for n candidates
    (``gain``, ``db``: the bridge's, :func:`mipctl._kernels.imperfect.effective_duty`)."""
    with _lock:
        loop = _loops()["wheels"]
    n = P.shape[1]
    phi = np.empty((len(t), n))
    rate = np.empty((len(t), n))
    U = np.ascontiguousarray(np.stack([duty, vbat, armed], axis=1), dtype=float)
    C = np.ascontiguousarray(np.vstack([M, P, _f(inertia, n), _f(cv, n), _f(tc, n), _f(eps, n), _f(gain, n),
                                        _f(db, n)]))
    loop(np.ascontiguousarray(t, dtype=float), U, C, np.zeros(n), int(substeps), phi, rate)
    return phi, rate


def run_spin(t, duty_r, duty_l, vbat, u, Mr, Ml, P, arr, substeps):
    """(θ − θ(0), θ̇) (len(t), n) of the robot turning in place from ``arr["theta_dot0"]``, for the n
    candidates: motors ``Mr``, ``Ml`` (7, n), ``P`` (10, n), ``u`` the wheels' common speed per sample."""
    with _lock:
        loop = _loops()["spin"]
    n = P.shape[1]
    th = np.empty((len(t), n))
    thd = np.empty((len(t), n))
    U = np.ascontiguousarray(np.stack([duty_r, duty_l, vbat, u], axis=1), dtype=float)
    C = np.ascontiguousarray(np.vstack([Mr, Ml, P, _f(arr["viscous_r"], n), _f(arr["coulomb_r"], n),
                                        _f(arr["viscous_l"], n), _f(arr["coulomb_l"], n), _f(arr["smoothing"], n)]))
    loop(np.ascontiguousarray(t, dtype=float), U, C, _f(arr["theta_dot0"], n), int(substeps), th, thd)
    return th, thd
