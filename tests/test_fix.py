"""The absolute position fix (mipctl.sensors.PositionFix): its checks, its samples in the plant,
its fusion on board (the pose filter of mipctl._kernels.fix), the closed loop with it, and the
compiled loop = the NumPy path with it."""

from __future__ import annotations

import functools

import numpy as np
import pytest

import mipctl
from mipctl import Realism, simulate
from mipctl._kernels import estimators as KE
from mipctl._kernels import fix as KF
from mipctl._kernels import onboard as KO
from mipctl.compare import random_set
from mipctl.errors import RealismError, SensorError
from mipctl.estimators import Estimator
from mipctl.sensors import PositionFix

#: a fix that exercises every effect at once: latency, dropout bursts, outliers, heading
BUSY = PositionFix(rate=40.0, noise=0.05, latency=0.02, dropout=0.3, outliers=0.2, outlier_size=0.5,
                   heading_noise=0.01, burst=2)


@pytest.mark.parametrize("kw, msg", [
    (dict(rate=0.0, noise=0.1), "fix.rate = 0.0: must be finite and > 0"),
    (dict(rate=-5.0, noise=0.1), "fix.rate = -5.0: must be finite and > 0"),
    (dict(rate=10.0, noise=-0.1), "fix.noise = -0.1: must be finite and >= 0"),
    (dict(rate=10.0, noise=0.1, latency=-0.01), "fix.latency = -0.01: must be finite and >= 0"),
    (dict(rate=10.0, noise=0.1, latency=0.1), "fix.latency = 0.1: must be shorter than the period 1/rate = 0.1 s"),
    (dict(rate=10.0, noise=0.1, dropout=1.0), r"fix.dropout = 1.0: must be within \[0, 1\)"),
    (dict(rate=10.0, noise=0.1, outliers=1.5), r"fix.outliers = 1.5: must be within \[0, 1\)"),
    (dict(rate=10.0, noise=0.1, outliers=-0.1), "fix.outliers = -0.1: must be finite and >= 0"),
    (dict(rate=10.0, noise=0.1, outlier_size=-1.0), "fix.outlier_size = -1.0: must be finite and >= 0"),
    (dict(rate=10.0, noise=0.1, heading_noise=float("nan")), "fix.heading_noise = nan: must be finite and >= 0"),
    (dict(rate=10.0, noise=0.1, burst=1.5), "fix.burst = 1.5: must be an integer"),
])
def test_fix_fields_are_checked(kw, msg):
    with pytest.raises(SensorError, match=msg):
        PositionFix(**kw)


def test_presets_realism_and_steps_are_checked():
    assert PositionFix.preset("mocap").noise < 0.001 and 120 <= PositionFix.preset("mocap").rate <= 300
    assert PositionFix.preset("uwb").heading_noise is None and PositionFix.preset("uwb").rate == 10.0
    assert PositionFix.preset("camera").burst > 1
    with pytest.raises(SensorError, match="fix = 'gps': must be one of 'mocap', 'uwb', 'camera'"):
        Realism.robot(fix="gps")
    with pytest.raises(RealismError, match="fix: only with the robot chain and its EKF"):
        Realism.robot("cf", fix="uwb")
    with pytest.raises(RealismError, match="fix: only with the robot chain"):
        Realism(fix="mocap")
    assert Realism.robot(fix="uwb").describe()["fix"]["rate"] == 10.0 and "fix" not in Realism.robot().describe()
    with pytest.raises(SensorError, match="fix.period = 0.0025: must be a whole multiple"):
        PositionFix(rate=400.0, noise=0.0).check_steps(0.001, 0.005)
    with pytest.raises(SensorError, match="fix.latency = 0.0015: must be a whole multiple"):
        PositionFix(rate=100.0, noise=0.0, latency=0.0015).check_steps(0.001, 0.005)
    with pytest.raises(SensorError, match=r"fix.latency = 0.08: must be at most 0.029 s \(the pose history of 32"):
        PositionFix(rate=10.0, noise=0.0, latency=0.08).check_steps(0.001, 0.001)
    assert PositionFix(rate=50.0, noise=0.0, latency=0.007).check_steps(0.001, 0.005) == (20, 7)


def _stream(fix, n_rows, steps, dt=0.001, pose=(1.0, 2.0, 4.0)):
    """The fix's plant-side kernels driven as the loop drives them (capture every period, then
    delivery) for ``n_rows`` runs standing at ``pose``: per step the delivered (x, y, θ, t_c, count)."""
    hold, _ = fix.check_steps(dt, 0.005)
    keys = Realism(seed=7).sensor_keys(np.arange(n_rows))
    FV = fix.vector(0.005, 0.162)
    z = np.zeros(n_rows)
    FS = np.array(KF.fix_start(z + pose[0], z + pose[1], z + pose[2]))
    out = []
    for step in range(steps):
        if step % hold == 0:
            m = step // hold
            cm = np.full(n_rows, KF.FIX_BASE + np.uint64(m), dtype=np.uint64)
            cb = np.full(n_rows, KF.FIX_BASE + np.uint64(m // fix.burst), dtype=np.uint64)
            FS = np.array(KF.fix_capture(FS, step * dt, z + pose[0], z + pose[1], z + pose[2], keys, cm, cb, FV))
        FS = np.array(KF.fix_deliver(FS, step * dt, dt))
        out.append(FS[KF.FS_X:].copy())
    return np.array(out)   # (steps, 5, n_rows)


def test_fix_stream_rate_latency_and_stamps_by_hand():
    """50 Hz with 7 ms latency at dt = 1 ms: sample m is captured at 20 m ms and delivered at step
    20 m + 7, stamped 0.02 m; nothing dropped, no noise: the pose itself."""
    out = _stream(PositionFix(rate=50.0, noise=0.0, latency=0.007, heading_noise=0.0), 2, 100)
    count = out[:, 4, 0]
    assert list(np.flatnonzero(np.diff(count)) + 1) == [7, 27, 47, 67, 87]
    assert count[6] == 0 and count[7] == 1 and count[-1] == 5
    np.testing.assert_array_equal(out[[7, 27, 47, 67, 87], 3, 0], [0.0, 0.02, 0.04, 0.06, 0.08])
    np.testing.assert_array_equal(out[90, :3, 1], [1.0, 2.0, 4.0 - 2.0 * np.pi])   # the heading wrapped


def test_fix_stream_noise_dropout_bursts_and_outliers():
    """20 000 runs, 6 samples each: the delivered fraction is 1 − dropout (one decision per burst of
    3 samples), the outliers' fraction and size, the noise's std — within 5 standard errors."""
    n = 20000
    fix = PositionFix(rate=100.0, noise=0.02, latency=0.0, dropout=0.25, outliers=0.1, outlier_size=0.7,
                      heading_noise=0.01, burst=3)
    out = _stream(fix, n, 60)
    got = np.diff(np.concatenate([np.zeros((1, n)), out[:, 4]]), axis=0)[::10]   # (6, n): delivered at sample m
    assert set(np.unique(got)) <= {0.0, 1.0}
    assert np.all(got[0] == got[1]) and np.all(got[1] == got[2]) and np.all(got[3] == got[5])   # bursts
    se = np.sqrt(0.25 * 0.75 / n)
    assert abs(1.0 - got[0].mean() - 0.25) < 5 * se and abs(1.0 - got[3].mean() - 0.25) < 5 * se
    assert abs(np.corrcoef(got[0], got[3])[0, 1]) < 0.05   # the bursts decide independently
    sel = got[0] > 0.5
    r = np.hypot(out[0, 0, sel] - 1.0, out[0, 1, sel] - 2.0)
    wild = r > 0.35
    assert abs(wild.mean() - 0.1) < 5 * np.sqrt(0.09 / sel.sum())
    assert abs(np.median(r[wild]) - 0.7) < 0.01
    dx = out[0, 0, sel][~wild] - 1.0
    assert abs(dx.std() - 0.02) < 5 * 0.02 / np.sqrt(2 * dx.size) and abs(dx.mean()) < 5 * 0.02 / np.sqrt(dx.size)
    dth = out[0, 2, sel] - (4.0 - 2.0 * np.pi)
    assert abs(dth.std() - 0.01) < 5 * 0.01 / np.sqrt(2 * dth.size)


def _pipeline(x, y, th, k):
    """An EKF pipeline state at the pose (x, y, θ) (heading offset θ, wheel angles 0) after k samples."""
    Z = np.zeros(KO.NP_EKF)
    Z[KE.Z_PX], Z[KE.Z_PY], Z[KE.Z_TH0], Z[KE.Z_TH], Z[KO.K_EKF] = x, y, th, th, k
    return Z, mipctl.Params.paper().as_array(wheels=True), Estimator("ekf").vector(mipctl.sensors.Sensors())


def test_pose_filter_uses_the_pose_at_the_capture_time_and_gates_an_outlier():
    """Odometry drives along x at 1 m/s but reads 2 % short (the true path is 1.02 × odometry's);
    a fix of the true x at the capture time, 100 ms (20 samples) before it arrives, pulls the
    estimate now to within a few mm of the truth now (against the pose of its capture time:
    against the current pose it would pull it 10 cm back); a fix 2 m off is rejected."""
    fix = PositionFix(rate=10.0, noise=0.001, latency=0.05)
    FV = fix.vector(0.005, 0.162)
    T = 0.005
    Z, P, E = _pipeline(0.0, 0.0, 0.0, 0)
    F = np.array(KF.fix_init(0.0, 0.0, 0.0, FV))
    for k in range(1, 201):   # 1 s of odometry: the pipeline's x grows by 5 mm a sample
        Z[KE.Z_PX] = k * T * 1.0
        Z[KO.K_EKF] = k
        out = KF.fix_update(Z, F, 0.0, 0.0, 0.0, 0.0, 0.0, P, E, FV)   # no fix delivered
        Z[KE.Z_PX], F = out[0], np.array(out[4])
    assert Z[KE.Z_PX] == pytest.approx(1.0, abs=1e-9) and F[KF.FZ_N] == 0   # no fix: odometry's pose
    tc = 0.9   # captured at sample 180, true x = 1.02 × 0.9
    Z[KE.Z_PX] += T
    Z[KO.K_EKF] = 201
    out = KF.fix_update(Z, F, 1.02 * tc, 0.0, 0.0, tc, 1.0, P, E, FV)
    err_before = Z[KE.Z_PX] - 1.02 * 201 * T
    err_after = out[0] - 1.02 * 201 * T
    assert abs(err_before) > 0.02 and abs(err_after) < 0.004, (err_before, err_after)
    F = np.array(out[4])
    assert F[KF.FZ_ACC] == 1 and F[KF.FZ_REJ] == 0
    Z[KE.Z_PX] = out[0] + T
    Z[KO.K_EKF] = 202
    out2 = KF.fix_update(Z, F, 1.02 * 1.0 + 2.0, 0.0, 0.0, 1.0, 2.0, P, E, FV)   # an outlier, 2 m off
    F2 = np.array(out2[4])
    assert F2[KF.FZ_REJ] == 1 and F2[KF.FZ_ACC] == 1 and F2[KF.FZ_N] == 2
    assert abs(out2[0] - Z[KE.Z_PX]) < 0.001   # not pulled (only the scale's few-µm step)


def _final_errors(b, G):
    e = b.final_states[:, :3] - G
    return np.hypot(e[:, 0], e[:, 1]), np.abs((e[:, 2] + np.pi) % (2 * np.pi) - np.pi)


def test_uncalibrated_robot_reaches_its_goals_with_the_fix_and_not_without():
    """The uncalibrated robot (R, E_d, b ±1 %), 6 runs of the random set, 20 s, compiled: without
    a fix it ends more than 5 cm from its goal in at least one run; with motion capture every
    run ends within 2 cm and 2°, and with UWB within 5 cm."""
    X, G = random_set(6, seed=0)
    kw = dict(controller="posture", goal=G, duration=20.0)
    d0, _ = _final_errors(mipctl.simulate_batch(X, realism=Realism.robot(calibrated=False), **kw), G)
    dm, am = _final_errors(mipctl.simulate_batch(X, realism=Realism.robot(calibrated=False, fix="mocap"), **kw), G)
    du, _ = _final_errors(mipctl.simulate_batch(X, realism=Realism.robot(calibrated=False, fix="uwb"), **kw), G)
    assert d0.max() > 0.05, d0
    assert dm.max() < 0.02 and np.degrees(am).max() < 2.0, (dm, am)
    assert du.max() < 0.05, du


def test_compiled_exact_build_equals_numpy_with_a_fix():
    """With a fix (latency, dropout bursts, outliers, heading) the exact build computes the
    NumPy path's numbers bit for bit: a single run, and a batch (SIMD block) of two rows."""
    R = Realism.robot(calibrated=False, fix=BUSY)
    X, G = random_set(2, seed=3)
    loop = mipctl.ClosedLoop("full", "posture", R)
    kw = dict(duration=0.6, goal=G, mode="trajectories", record_every=1)
    b = loop.response(X, fastmath="exact", **kw)
    bn = loop.response(X, compiled=False, **kw)
    np.testing.assert_array_equal(b.states, bn.states)
    np.testing.assert_array_equal(b.estimates, bn.estimates)
    c = simulate(X[0], controller="posture", goal=G[0], realism=R, duration=0.6, fastmath="exact")
    np.testing.assert_array_equal(c.estimates, bn.estimates[0])
    plain = mipctl.ClosedLoop("full", "posture", R.replace(fix=None)).response(X, fastmath="exact", **kw)
    assert np.abs(plain.estimates[:, :, :2] - bn.estimates[:, :, :2]).max() > 1e-4   # (the fix acted)


@functools.lru_cache(maxsize=1)
def _fix_run(n=200):
    """A recorded run (1 s, seed 7) and, per sample 1..n, the latest fix delivered: the true pose
    every 4th sample, 10 ms old, 1 cm of noise (heading 0.01 rad), every 7th fix 1 m off."""
    import sys
    from pathlib import Path
    sys.path.insert(0, str(Path(__file__).parent))
    from _robot_data import record

    rec = record(duration=1.0, seed=7)
    rng = np.random.default_rng(0)
    reading, n_fix, out = (0.0, 0.0, 0.0, 0.0, 0.0), 0, []
    for k in range(1, n + 1):
        if k % 4 == 0 and k >= 2:
            n_fix += 1
            s = rec.states[k - 2, :3] + np.r_[0.01 * rng.normal(size=2), 0.0]
            s[0] += 1.0 if n_fix % 7 == 0 else 0.0
            reading = (s[0], s[1], s[2] + 0.01 * rng.normal(), (k - 2) * 0.005, n_fix)
        out.append(reading)
    return rec, PositionFix(rate=50.0, noise=0.01, latency=0.01, heading_noise=0.01), np.array(out)


@pytest.mark.parametrize("ring", [None, 5])
def test_exported_c_fix_equals_the_python_filter_bit_for_bit(tmp_path, ring):
    """mip_fix (double) after each mip_step equals FixFilter after each Pipeline step, bit for bit,
    in the pipeline's state and in the filter's, over 200 samples of a recorded run with a fix of
    the true pose every 4th sample, 10 ms old, noisy, and an outlier now and then; with the
    Python filter's ring of 32 samples, and with the shortest ring the fix's latency allows (5:
    the same poses, the ring's newest 5 samples those of the 32)."""
    from mipctl.export import ExportError, Pipeline, export_c, load_c
    from mipctl.export.cfix import FixFilter, export_fix_c, load_fix_c

    rec, fix, fixes = _fix_run()
    pipe = Pipeline("posture", "ekf")
    flt = FixFilter(pipe, fix)
    d = export_c(pipe, tmp_path, precision="double")
    if ring is not None:
        with pytest.raises(ExportError, match=r"ring = 4: must be a whole number of samples within \[5, 32\]"):
            export_fix_c(flt, d, precision="double", ring=ring - 1)
    d = export_fix_c(flt, d, precision="double", ring=ring)
    c = load_c(d)
    cf = load_fix_c(c)
    nr = KF.NR if ring is None else ring
    assert cf.nfz == KF.FZ_R + 3 * nr
    x0, c0 = rec.states[0], rec.readings[0, 6:]
    pipe.reset(x0, c0)
    flt.reset()
    c.reset(x0, c0)
    cf.reset()
    np.testing.assert_array_equal(cf.F[:KF.FZ_R + 3 * nr], flt.F[:KF.FZ_R + 3 * nr])
    for k, (r, reading) in enumerate(zip(rec.readings[1:201], fixes), start=1):
        pipe.step(r)
        c.step(r)
        flt.update(reading)
        cf.update(reading)
        np.testing.assert_array_equal(c.Z, pipe.Z)
        np.testing.assert_array_equal(cf.F[:KF.FZ_R], flt.F[:KF.FZ_R])
        for j in range(max(0, k - nr + 1), k + 1):   # the ring's samples, slot j mod its length
            a, b = KF.FZ_R + 3 * (j % nr), KF.FZ_R + 3 * (j % KF.NR)
            np.testing.assert_array_equal(cf.F[a:a + 3], flt.F[b:b + 3])
    assert flt.F[KF.FZ_ACC] > 30 and flt.F[KF.FZ_REJ] >= 3   # fixes fused, outliers gated


def emulated_fix(directory, n=200):
    """The float pipeline + fix (ring 5) exported into ``directory`` and run on QEMU's Cortex-M4
    over the first ``n`` samples of :func:`_fix_run`, and the Python (double) filter over the
    same: (target (n, 17) of ``cortexm.run_qemu``, reference (n, 4): the filter's x, y, θ and
    fixes accepted, the run's stack [B], the fix).  Also ``benchmarks/bench_export.py``'s."""
    from mipctl.export import Pipeline, cortexm, export_c
    from mipctl.export.cfix import FixFilter, export_fix_c

    rec, fix, fixes = _fix_run()
    R, fixes = rec.readings[1:n + 1], fixes[:n]
    x0, c0 = rec.states[0], rec.readings[0, 6:]
    pipe = Pipeline("posture", "ekf")
    flt = FixFilter(pipe, fix)
    d = export_fix_c(flt, export_c(pipe, directory, precision="float"), precision="float", ring=5)
    target, stack = cortexm.run_qemu(d, x0, c0, R, fix=fixes, stack=True)
    pipe.reset(x0, c0)
    flt.reset()
    ref = []
    for r, f in zip(R, fixes):
        pipe.step(r)
        flt.update(f)
        ref.append(np.r_[flt.F[:3], flt.F[KF.FZ_ACC]])
    return target, np.array(ref), stack, fix


def test_float_fix_on_the_emulated_cortex_m4_follows_the_double_filter(tmp_path):
    """The float build (pipeline + mip_fix, ring 5) on QEMU's Cortex-M4 over 120 samples of the
    recorded run with its fixes: the fix's pose within float's rounding of the Python filter's
    (= the double C, the test above), the same fixes accepted at every sample; the stack's
    high-water mark of the run holds at least mip_step's own frame."""
    from mipctl.export import cortexm

    if not (cortexm.have_cross_compiler() and cortexm.have_qemu()):
        pytest.skip("arm-none-eabi-gcc or qemu-system-arm not installed")
    target, ref, stack, _ = emulated_fix(tmp_path, 120)
    assert target.shape == (120, 17)
    np.testing.assert_array_equal(target[:, 16], ref[:, 3])          # the same fixes accepted
    assert ref[-1, 3] > 20 and np.ptp(ref[:, 0]) > 0.02                # fixes fused, the robot moved
    assert np.abs(target[:, 13:15] - ref[:, :2]).max() < 5e-3          # [m]: float's rounding (1.1 mm seen)
    assert np.abs(target[:, 15] - ref[:, 2]).max() < 1e-3              # [rad]
    assert stack > cortexm.object_sizes(tmp_path)["stack_step"]


def test_final_mode_holds_the_heading_the_default_law_loses_to_a_fix_near_the_goal():
    """The uncalibrated robot with motion capture, at rest 8 mm beside its goal on the goal heading (4 s, compiled,
    the same robot in both rows): the posture law's default hand-over starts a parking manoeuvre and turns away
    from the goal heading; with the final mode (r_final = 1 cm, the benchmark's setting for motion capture) the
    heading and the position are held (docs/robot.md, "A robot with a fix should use the posture law's final mode")."""
    from mipctl.controllers.posture import PostureController
    R = Realism.robot(calibrated=False, fix="mocap")
    P = R.motors.motor.reflected_params(mipctl.Params.paper())
    X = np.array([[0.0, 0.008, 0.0, 0.0, 0.0, 0.0, 0.0]] * 2)
    b = mipctl.simulate_batch(X, controller=[PostureController(params=P), PostureController(params=P, r_final=0.01)],
                              realism=R, run_ids=[4, 4], duration=4.0, mode="trajectories", record_every=50)
    head = np.degrees(np.abs((b.states[:, :, 2] + np.pi) % (2 * np.pi) - np.pi))
    dist = np.hypot(b.states[:, :, 0], b.states[:, :, 1])
    assert head[0].max() > 5.0, head[0].max()
    assert head[1].max() < 1.0 and dist[1].max() < 0.015, (head[1].max(), dist[1].max())
