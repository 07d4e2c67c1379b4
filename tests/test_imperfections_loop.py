"""The imperfections in the closed loop (the robot's compiled build) and in the exported C: each
compensation does its work (the loop with it switched off is measurably worse), every effect on
meets the goal, the exported double C with the compensations equals the Python pipeline bit for
bit, and with every effect off the chain is the one before them."""

import math

import numpy as np
import pytest

import mipctl
from mipctl.compare import random_set
from mipctl.export import Pipeline, export_c, load_c
from mipctl.realism import BUILDER, Imperfections
from mipctl.sensors import DEG, IMU, Sensors

from _robot_data import record

BASE = mipctl.Realism.robot()
X8, G8 = random_set(8, seed=0)
TOL = (0.02, math.radians(2.0))


def _batch(R, duration, X=X8, G=G8):
    return mipctl.simulate_batch(X, controller="posture", goal=G, realism=R, duration=duration, mode="trajectories",
                                 record_every=5, pose_tolerance=TOL, tolerances=(TOL[0],))


def _rms_estimate_error(b, i):
    """RMS over runs and samples of the estimate's error in state component ``i``."""
    return float(np.sqrt(np.nanmean((b.estimates[:, :, i] - b.states[:, :, i]) ** 2)))


# each compensation against its effect (the rest off): (effect with the compensation, the
# compensation switched off, the state component of the estimate whose RMS error shows it, the
# bound on it, the factor by which switching the compensation off makes it worse at least)
_GYRO = Sensors(imu=IMU(gyro_bias=(0.0, 10.0 * DEG, 0.0), gyro_bias_std=0.0))   # a 10 °/s power-up pitch bias
CASES = {
    "start-up calibration": (dict(sensors=_GYRO, imperfections=Imperfections(startup_calibration=0.4)),
                             dict(sensors=_GYRO, imperfections=Imperfections()), 3, 0.4 * DEG, 3.0),
    "deadband compensation": (dict(imperfections=Imperfections(deadband=0.05, deadband_comp=0.05)),
                              dict(imperfections=Imperfections(deadband=0.05)), 5, 0.02, 2.0),
    "battery compensation": (dict(imperfections=Imperfections(battery=13.2, resistance=0.3, adc_rate=5.0,
                                                              adc_lsb=0.005)),
                             dict(imperfections=Imperfections(battery=13.2, resistance=0.3, adc_rate=5.0, adc_lsb=0.005,
                                                              battery_comp=False)), 5, 0.02, 1.8),
}


@pytest.mark.parametrize("name", list(CASES))
def test_each_compensation_meets_the_goal_and_is_worse_switched_off(name):
    on, off, i, bound, factor = CASES[name]
    b_on, b_off = _batch(BASE.replace(**on), 20.0), _batch(BASE.replace(**off), 20.0)
    e_on, e_off = _rms_estimate_error(b_on, i), _rms_estimate_error(b_off, i)
    assert np.all(b_on.status_code == 0) and np.all(b_on.t_settle_pose <= 20.0)    # within 2 cm / 2° by 20 s
    assert e_on < bound < factor * e_on < e_off, (e_on, e_off)


def test_the_balance_trim_holds_position_where_without_it_the_robot_creeps_away():
    """Held at its goal (started there, at rest) with the IMU 2° off and the centre of mass 1.5°
    behind the axis: without the trim the robot drives off and stands about 20 cm away; with it,
    it learns the offset and stays within 2 cm."""
    imp = Imperfections(mount=2.0 * DEG, com=-1.5 * DEG, trim=0.5)
    X, G = np.zeros((8, 7)), np.zeros((8, 3))
    on = _batch(BASE.replace(imperfections=imp), 15.0, X, G)
    off = _batch(BASE.replace(imperfections=imp.replace(trim=0.0)), 15.0, X, G)
    assert np.all(on.status_code == 0) and np.all(on.final_pos_err < 0.02)
    assert np.median(off.final_pos_err) > 0.08


def test_the_start_up_trim_starts_the_estimate_at_the_true_tilt_where_without_it_the_robot_drives_off():
    """Every effect on, held at its goal (started there, at rest) for 4 s: with the trim learned over
    the start-up window the tilt estimate is right from the start and the robot stays put; without it
    (the slow on-line trim alone) the estimate is the IMU's 2.5° off and the robot drives off."""
    X, G = np.zeros((8, 7)), np.zeros((8, 3))
    full = mipctl.Realism.robot(imperfect=True)
    on = _batch(full, 4.0, X, G)
    off = _batch(full.replace(imperfections=BUILDER.replace(startup_trim=False)), 4.0, X, G)
    e_on, e_off = _rms_estimate_error(on, 3), _rms_estimate_error(off, 3)
    assert e_on < 0.3 * DEG and e_off > 1.5 * DEG, (e_on / DEG, e_off / DEG)
    assert np.all(on.final_pos_err < 0.02) and np.median(off.final_pos_err) > 0.05, (on.final_pos_err,
                                                                                     off.final_pos_err)


def test_backlash_compiled_equals_numpy_and_changes_the_run():
    """The plant through the gearbox's play (the robot's build "+backlash"): the compiled single run =
    the NumPy path over 0.5 s (the fast build to 1e-9 while the quantised readings agree), and the
    play changes the run (against the same robot without it); with inductance it is refused."""
    R = BASE.replace(imperfections=Imperfections(backlash=2.0 * DEG))
    kw = dict(controller="posture", goal=G8[0], duration=0.5)
    n = mipctl.simulate(X8[0], realism=R, compiled=False, **kw)
    c = mipctl.simulate(X8[0], realism=R, **kw)
    assert c.meta["engine"].startswith("compiled")
    np.testing.assert_allclose(c.states, n.states, rtol=0, atol=1e-9)
    np.testing.assert_allclose(c.torques, n.torques, rtol=0, atol=1e-9)
    plain = mipctl.simulate(X8[0], realism=BASE, **kw)
    assert np.abs(plain.torques - c.torques).max() > 0.05
    inductive = R.replace(motors=mipctl.actuators.Motors(mipctl.actuators.DCMotor(inductance=0.05)))
    with pytest.raises(mipctl.RealismError, match=r"imperfections.backlash = 0.0349.*: only with motors without"):
        mipctl.simulate(X8[0], realism=inductive, **kw)


def test_every_effect_on_meets_the_goal():
    b = _batch(mipctl.Realism.robot(imperfect=True), 20.0)
    assert np.all(b.status_code == 0) and np.all(b.t_settle_pose <= 20.0) and b.peak_alpha.max() <= 0.35
    assert b.meta["realism"]["imperfections"]["deadband"] == BUILDER.deadband


def test_without_imperfections_the_chain_is_unchanged():
    """The part at its none value is the chain without the part, bit for bit (every function of
    mipctl._kernels.imperfect the identity then)."""
    a = _batch(BASE, 2.0)
    b = _batch(BASE.replace(imperfections=Imperfections()), 2.0)
    np.testing.assert_array_equal(a.states, b.states)
    np.testing.assert_array_equal(a.estimates, b.estimates)


def test_double_c_with_the_compensations_equals_the_python_pipeline(tmp_path):
    rec = record(duration=1.0, seed=7)
    pipe = Pipeline("posture", "ekf", imperfections=BUILDER, goal=(0.2, -0.1, 0.3))
    c = load_c(export_c(pipe, tmp_path, precision="double"))
    g0 = (0.01, -0.02, 0.005)
    out = []
    for p in (pipe, c):
        p.reset(rec.states[0], rec.readings[0, 6:], gyro0=g0, accel0=(-0.4, 9.79))   # the start-up trim too
        out.append(np.array([np.r_[o.duty, o.estimate] for o in (p.step(r, vbat=15.3) for r in rec.readings[1:])]))
    np.testing.assert_array_equal(out[1], out[0])
    # the compensations reached the C: without them the duty differs
    plain = Pipeline("posture", "ekf", goal=(0.2, -0.1, 0.3))
    plain.reset(rec.states[0], rec.readings[0, 6:])
    d = np.array([plain.step(r, vbat=15.3).duty for r in rec.readings[1:]])
    assert np.abs(d - out[0][:, :2]).max() > 0.01
