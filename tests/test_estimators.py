"""Estimators: Kalman machinery against the batch update and on a linear system (NEES/NIS),
the EKF's consistency on its own model, the complementary filter's steady state and
frequency response, both on a simulated run, validation.  (Both filters' kernels are compiled
with numba and compared inside the pipeline: tests/test_export.py.)"""

import math

import numpy as np
import pytest
from scipy.stats import chi2

from mipctl._kernels import estimators as KE
from mipctl.estimators import (CFTuning, ComplementaryFilter, EKFTuning, EstimatorError, ExtendedKalmanFilter,
                               ekf_consistency)
from mipctl.sensors import DEG, IMU, Sensors

from _robot_data import record


def _Z_with(P):
    """A filter state vector (95, ...) with covariance P (9, 9, ...)."""
    Z = np.zeros((KE.NZ_EKF,) + P.shape[2:])
    Z[KE.Z_P:KE.Z_P + 81] = P.reshape((81,) + P.shape[2:])
    return Z


def _check_chi2(stat, dof):
    """``stat`` (steps, runs): at each step the mean over the independent runs is chi²(dof·runs)
    / runs; it must lie within the two-sided 99 % bounds at ≥ 95 % of the steps, and the grand
    mean within 5 % of ``dof`` (the errors of one run are correlated in time, so the samples
    are not pooled as independent)."""
    runs = stat.shape[1]
    lo, hi = chi2.ppf([0.005, 0.995], dof * runs) / runs
    means = stat.mean(axis=1)
    assert np.mean((means >= lo) & (means <= hi)) >= 0.95, (means.min(), means.max(), lo, hi)
    assert abs(stat.mean() / dof - 1.0) < 0.05, stat.mean()


def _linear_system(rng):
    A = rng.normal(size=(9, 9))
    F = 0.95 * np.linalg.qr(A)[0] @ np.diag(rng.uniform(0.8, 1.0, 9))
    H = rng.normal(size=(8, 9))
    q = rng.uniform(0.01, 0.1, 9)
    r = rng.uniform(0.05, 0.5, 8)
    return F, H, q, r


def test_sequential_update_equals_the_batch_kalman_update():
    rng = np.random.default_rng(0)
    F, H, q, r = _linear_system(rng)
    L = rng.normal(size=(9, 9))
    P0 = L @ L.T + np.eye(9)
    x = rng.normal(size=9)
    y = rng.normal(size=8)
    Pp = np.array(KE.cov_predict(_Z_with(P0), F.ravel(), q)).reshape(9, 9)
    np.testing.assert_allclose(Pp, F @ P0 @ F.T + np.diag(q), rtol=1e-13)
    assert np.array_equal(Pp, Pp.T)
    Xn, Pn = KE.kalman_update(x, Pp.ravel(), H.ravel(), y, H @ x, r)
    S = H @ Pp @ H.T + np.diag(r)
    K = Pp @ H.T @ np.linalg.inv(S)
    np.testing.assert_allclose(Xn, x + K @ (y - H @ x), rtol=1e-11, atol=1e-12)
    np.testing.assert_allclose(np.array(Pn).reshape(9, 9), Pp - K @ S @ K.T, rtol=1e-10, atol=1e-12)


def test_kalman_kernels_are_consistent_on_a_linear_system():
    """NEES and NIS of 300 Monte-Carlo runs (rows) within their chi-square bounds."""
    rng = np.random.default_rng(1)
    F, H, q, r = _linear_system(rng)
    M, K = 300, 40
    P = np.repeat(np.eye(9)[:, :, None], M, axis=2)
    x_true = rng.normal(size=(9, M))
    x_hat = np.zeros((9, M))
    nees, nis = [], []
    for _ in range(K):
        x_true = F @ x_true + np.sqrt(q)[:, None] * rng.normal(size=(9, M))
        y = H @ x_true + np.sqrt(r)[:, None] * rng.normal(size=(8, M))
        Pp = np.array(KE.cov_predict(_Z_with(P), F.ravel(), q))          # (81, M)
        xp = F @ x_hat
        nu = y - H @ xp
        Ppm = Pp.reshape(9, 9, M)
        S = np.einsum("ij,jkm,lk->ilm", H, Ppm, H) + np.diag(r)[:, :, None]
        nis.append(np.einsum("im,ijm,jm->m", nu, np.linalg.inv(S.transpose(2, 0, 1)).transpose(1, 2, 0), nu))
        Xn, Pn = KE.kalman_update(list(xp), list(Pp), H.ravel(), list(y), list(H @ xp), r)
        x_hat = np.array(Xn)
        P = np.array(Pn).reshape(9, 9, M)
        e = x_true - x_hat
        Pinv = np.linalg.inv(P.transpose(2, 0, 1)).transpose(1, 2, 0)
        nees.append(np.einsum("im,ijm,jm->m", e, Pinv, e))
    _check_chi2(np.array(nees), 9)
    _check_chi2(np.array(nis), 8)


def test_ekf_is_consistent_on_its_own_model_near_upright():
    """Truth = the EKF's discrete model with the noise it assumes (no quantisation), driven by a
    stabilising LQR on the true state (:func:`mipctl.estimators.ekf_consistency`, 200 runs of
    300 samples): the NEES of the 9-state error within chi-square bounds.

    Near-linear: small amplitudes and hardly any turning.  (With the yaw rate random-walking
    to 0.5 rad/s and an initial yaw-rate error of 0.1 rad/s the NEES is 5 % high: the products
    θ̇ sin α in the gyro's x axis make α and b_x slightly overconfident — docs/robot.md.)"""
    run = ekf_consistency(q_theta=1e-4, s0_theta_dot=1e-3, steps=300, runs=200, seed=2)
    assert run.nees.shape == (300, 200)
    assert np.max(np.abs(run.truth[-1, 0])) < 0.1     # stayed near upright: a near-linear case
    _check_chi2(run.nees[50:], 9)                     # after the start-up transient


def test_complementary_filter_steady_state_with_and_without_gyro_offset():
    cf = ComplementaryFilter()
    al0 = 0.12
    acc = [-9.8 * math.sin(al0), 0.0, 9.8 * math.cos(al0)]
    cf.reset([0, 0, 0, 0.0, 0, 0, 0])
    for _ in range(6000):
        est = cf.step([0.0, 0.0, 0.0, *acc, 0, 0])
    assert est[3] == pytest.approx(al0, abs=1e-12)
    # an uncompensated gyro offset b shifts the tilt by τ b (exactly: k T b / (1 − k) = τ b)
    b = 0.01
    cf.reset([0, 0, 0, 0.0, 0, 0, 0])
    for _ in range(6000):
        est = cf.step([0.0, b, 0.0, *acc, 0, 0])
    assert est[3] == pytest.approx(al0 + cf.tuning.tau * b, abs=1e-12)
    # ... unless it is calibrated away
    cf = ComplementaryFilter(tuning=CFTuning(gyro_offset=(0.0, b, 0.0)))
    cf.reset([0, 0, 0, 0.0, 0, 0, 0])
    for _ in range(6000):
        est = cf.step([0.0, b, 0.0, *acc, 0, 0])
    assert est[3] == pytest.approx(al0, abs=1e-12)


def test_complementary_filter_frequency_response():
    """Accelerometer tilt → estimate is the low-pass (1 − k)/(1 − k z⁻¹); gyro → estimate the
    complementary high-pass, so consistent sensors are followed at every frequency.  One row
    per frequency."""
    tun = CFTuning()
    T, k = tun.period, tun.tau / (tun.tau + tun.period)
    freqs = np.array([0.1, 0.3, 2.0, 10.0])
    n = 12000                                        # 60 s: 6 periods of the slowest
    t = np.arange(1, n + 1)[:, None] * T
    ph = 2 * math.pi * freqs * t                     # (n, rows)
    a = 0.05 * np.sin(ph)
    r = np.zeros((n, len(freqs), 8))
    r[..., 3], r[..., 5] = -9.8 * np.sin(a), 9.8 * np.cos(a)
    cf = ComplementaryFilter(tuning=tun)
    keep = slice(n // 2, None)
    z = np.exp(1j * 2 * math.pi * freqs * T)
    H = (1 - k) / (1 - k / z)
    for gyro in (False, True):
        if gyro:   # consistent gyro (the tilt's derivative) as well
            r[..., 1] = 0.05 * 2 * math.pi * freqs * np.cos(ph)
        cf.reset(np.zeros((len(freqs), 7)))
        est = np.array([cf.step(row)[:, 3] for row in r])
        for j, f in enumerate(freqs):
            if gyro:
                assert np.max(np.abs(est[keep, j] - a[keep, j])) < 0.05 * (2 * math.pi * f * T + 1e-3)
            else:   # amplitude and phase of the steady response, fitted by least squares
                basis = np.column_stack([np.sin(ph[:, j]), np.cos(ph[:, j])])[keep]
                c = np.linalg.lstsq(basis, est[keep, j], rcond=None)[0]
                assert complex(c[0], c[1]) / 0.05 == pytest.approx(H[j], abs=1e-3)


@pytest.fixture(scope="module")
def run():
    sens = Sensors(imu=IMU(gyro_bias=(0.5 * DEG, 1.0 * DEG, -0.5 * DEG), gyro_bias_std=0.0))
    return sens, record(duration=5.0, sensors=sens, seed=3)


def _estimate(est, rec):
    guess = rec.states[0].copy()
    guess[4:] = 0.0                                   # pose and tilt known at the start, not the rates
    est.reset(guess, rec.readings[0, 6:])
    out = [est.step(rec.readings[j], 14.8, rec.duty[j]) for j in range(1, len(rec.t))]
    return np.array(out) - rec.states[1:]


def test_estimators_on_a_simulated_run(run):
    sens, rec = run
    err_ekf = _estimate(ExtendedKalmanFilter(sensors=sens), rec)
    cal = CFTuning(gyro_offset=tuple(rec.bias[0, :3]))    # the hobbyist calibrates at rest
    err_cf = _estimate(ComplementaryFilter(sensors=sens, tuning=cal), rec)
    rms = lambda e: np.sqrt(np.mean(e**2, axis=0))  # noqa: E731
    assert rms(err_ekf)[3] < 0.2 * DEG and rms(err_cf)[3] < 3.0 * DEG
    assert rms(err_ekf)[3] < 0.2 * rms(err_cf)[3]
    # odometry: the pose drifts by less than 1 cm / 0.5° over the run
    assert np.hypot(*err_ekf[-1, :2]) < 0.01 and abs(err_ekf[-1, 2]) < 0.5 * DEG
    assert np.hypot(*err_cf[-1, :2]) < 0.01 and abs(err_cf[-1, 2]) < 0.5 * DEG


def test_ekf_estimates_the_gyro_bias(run):
    sens, rec = run
    ekf = ExtendedKalmanFilter(sensors=sens)
    _estimate(ekf, rec)
    np.testing.assert_allclose(ekf.xi[6:9], rec.bias[-1, :3], atol=0.1 * DEG)
    assert np.all(np.abs(rec.bias[-1, :3]) >= 0.4 * DEG)   # a bias the filter had to find


@pytest.mark.parametrize("make, msg", [
    (lambda: EKFTuning(period=0.0), "ekf.period = 0.0: must be finite and > 0"),
    (lambda: EKFTuning(q_alpha=-1.0), "ekf.q_alpha = -1.0: must be finite and > 0"),
    (lambda: EKFTuning(q_phi=-1e-9), "ekf.q_phi = -1e-09: must be finite and >= 0"),
    (lambda: CFTuning(tau=float("nan")), "cf.tau = nan: must be finite and > 0"),
    (lambda: CFTuning(gyro_offset=(0, 0)), "cf.gyro_offset = (0, 0): must be 3 finite numbers"),
    (lambda: ExtendedKalmanFilter().check_period(0.003), "ekf.period = 0.005: must be a whole multiple of the "
                                                         "simulation step dt = 0.003 (1.66667 steps)"),
    (lambda: ExtendedKalmanFilter().step([0.0] * 7), "readings: last dimension must be 8, got shape (7,)"),
])
def test_bad_estimator_input_fails_with_one_line(make, msg):
    with pytest.raises(ValueError) as exc:
        make()
    assert str(exc.value) == msg
    assert isinstance(exc.value, (EstimatorError, ValueError))
