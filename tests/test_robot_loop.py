"""The robot as built in the one closed loop (realism="robot"): compiled = NumPy bit for bit with
the exact build (and close with the fast one before the quantised readings part the runs), a
single run = a batch row, the readings the pipeline receives against the sensor models of the
true state, the plant input is the duty cycle (motor model at the true wheel speeds), what the
controller saw is Result.estimates, the parts' validation, and the paper's x(0) task."""

import math

import numpy as np
import pytest

import mipctl
from mipctl import PAPER_X0, Params, Realism, simulate, simulate_batch
from mipctl._kernels import accelerations
from mipctl._kernels import sensors as KS
from mipctl.actuators import DCMotor
from mipctl.compare import random_set
from mipctl.engine import spec as SP
from mipctl.realism import ROBOT_MISMATCH
from mipctl.estimators import Estimator, EstimatorError
from mipctl.export import Pipeline
from mipctl.realism import WheelFriction
from mipctl.sensors import IMU, Encoders, Sensors

ROBOT = Realism.robot()
#: masses and inertias mismatched (±20 %), wheel radius and track exact
MASSES = {"M_b": 0.2, "M_w": 0.2, "I_x": 0.2, "I_y": 0.2, "I_z": 0.2, "I_wd": 0.2, "I_wa": 0.2}


class Recording:
    """An on-board pipeline that records what it is given and returns (the Python pipeline)."""

    def __init__(self, pipe):
        self.pipe = pipe
        self.readings, self.duty, self.estimate = [], [], []

    def onboard_info(self):
        return self.pipe.onboard_info()

    def reset(self, x0, counts):
        self.start = (np.array(x0), tuple(counts))
        self.pipe.reset(x0, counts)

    def step(self, readings, vbat):
        out = self.pipe.step(readings, vbat)
        self.readings.append(np.array(readings, dtype=float))
        self.duty.append(np.array(out.duty, dtype=float))
        self.estimate.append(np.array(out.estimate, dtype=float))
        return out


def test_compiled_exact_build_equals_numpy_bit_for_bit():
    """The exact build (the C library's functions, no fast-math) and the NumPy path compute the
    same numbers: single runs over 3 s, and a batch (SIMD blocks) whose rows are the single run."""
    loop = mipctl.ClosedLoop("full", "posture", ROBOT)
    n = simulate(PAPER_X0, controller="posture", realism=ROBOT, duration=3.0, compiled=False)
    c = loop.response(PAPER_X0, duration=3.0, fastmath="exact")
    assert n.meta["engine"] == "numpy" and c.meta["engine"] == "compiled-exact" and c.status == "ok"
    np.testing.assert_array_equal(c.states, n.states)
    np.testing.assert_array_equal(c.torques, n.torques)
    np.testing.assert_array_equal(c.estimates, n.estimates)
    X, G = random_set(3, seed=4)
    X[0], G[0] = PAPER_X0, 0.0
    kw = dict(duration=3.0, goal=G, mode="trajectories", record_every=1, run_ids=[0, 0, 0])
    b = loop.response(X, fastmath="exact", **kw)
    bn = loop.response(X, compiled=False, **kw)
    np.testing.assert_array_equal(b.states, bn.states)
    np.testing.assert_array_equal(b.estimates, bn.estimates)
    np.testing.assert_array_equal(b.states[0], c.states)       # a batch row = the single run
    assert np.abs(b.states[1, -1] - b.states[0, -1]).max() > 0.1   # (the rows differ)


@pytest.mark.parametrize("estimator", ["ekf", "cf"])
def test_fast_build_follows_numpy_until_the_readings_part(estimator):
    """The default (fast-math) build rounds differently (1e-14): with quantised readings the
    difference grows at the pendulum's open-loop rate until a reading flips (docs/robot.md);
    over the first half second it stays below 1e-9, and the runs stay within one count after."""
    R = Realism.robot(estimator)
    c = simulate(PAPER_X0, controller="posture", realism=R, duration=0.5)
    n = simulate(PAPER_X0, controller="posture", realism=R, duration=0.5, compiled=False)
    assert c.meta["engine"] == "compiled-fast"
    np.testing.assert_allclose(c.states, n.states, rtol=0, atol=1e-9)
    np.testing.assert_allclose(c.estimates, n.estimates, rtol=0, atol=1e-9)
    b = simulate_batch(np.array([PAPER_X0] * 2), controller="posture", realism=R, duration=0.5,
                       mode="trajectories", record_every=1, run_ids=[0, 0])
    np.testing.assert_allclose(b.states[1], c.states, rtol=0, atol=1e-9)


def test_the_pipeline_reads_the_sensor_models_of_the_true_state():
    """Noise-free sensors: each reading the pipeline receives is the quantised body rate,
    specific force (accelerations under the duty applied into the sample) and encoder count
    of the true state, computed here from the recorded run with the sensor and motor models."""
    sens = Sensors(imu=IMU(gyro_noise_density=0.0, gyro_bias_walk=0.0, gyro_bias_std=0.0, accel_noise_density=0.0,
                           accel_bias_walk=0.0, accel_bias_std=0.0, position=(0.03, 0.01, 0.15)))
    R = Realism.robot(sensors=sens, mismatch=None)
    rec = Recording(Pipeline("posture", "ekf"))
    r = simulate(PAPER_X0, controller=rec, realism=R, duration=1.0)
    p = DCMotor().reflected_params(Params.paper())
    S = r.states
    k = np.arange(5, 1001, 5)                       # the pipeline's samples (the first at 5 ms)
    Y = np.array(rec.readings)
    assert Y.shape == (200, 8)
    # gyro: the body rates of the true state, to the LSB
    w = np.stack(KS.body_rates(S[k, 3], S[k, 4], S[k, 6]), -1)
    assert np.abs(Y[:, :3] - w).max() <= 0.5 * sens.imu.gyro_lsb + 1e-12
    # accelerometer: the specific force under the torque applied over the step into the sample
    duty = np.vstack([[0.0, 0.0], np.array(rec.duty)[:-1]])       # duty held into each sample
    ws = np.stack(mipctl.realism.wheel_speeds(S[k], p), -1)
    tau = DCMotor().torques(duty, ws)
    fr = mipctl.realism.FrictionPlant("full", *WheelFriction().as_tuple(), params=p).friction(S[k])
    acc = np.stack(accelerations(S[k, 3], S[k, 4], S[k, 5], S[k, 6], tau[:, 0] + fr[:, 0], tau[:, 1] + fr[:, 1],
                                 p.as_array(), 1.0), -1)
    f = sens.imu_true(S[k], acc, g=p.g)[:, 3:]
    assert np.abs(Y[:, 3:6] - f).max() <= 0.5 * sens.imu.accel_lsb + 1e-9
    assert np.ptp(Y[:, 3]) > 0.5                      # the robot accelerated
    # encoders: the wheel angles integrated independently from the recorded run (trapezoid)
    rates = mipctl.sensors.wheel_angle_rates(S, p)
    phi = S[0, 3] + np.vstack([[0, 0], np.cumsum(0.5 * (rates[1:] + rates[:-1]) * 1e-3, axis=0)])
    counts = (phi[k] - S[k, 3:4]) * 360 / (2 * math.pi)
    assert np.abs(Y[:, 6:8] - counts).max() <= 0.5 + 1e-3
    assert np.all(Y[:, 6:8] == np.round(Y[:, 6:8])) and np.ptp(Y[:, 6]) > 100


def test_the_plant_input_is_the_duty_and_estimates_are_what_the_controller_saw():
    rec = Recording(Pipeline("posture", "ekf"))
    R = Realism.robot(mismatch=None, friction=None)
    r = simulate(PAPER_X0, controller=rec, realism=R, duration=0.5)
    p = DCMotor().reflected_params(Params.paper())
    # the torque at each step: the motor model for the held duty at the true wheel speeds
    duty = np.repeat(np.vstack([[0.0, 0.0], np.array(rec.duty)]), 5, axis=0)[:501]
    ws = np.stack(mipctl.realism.wheel_speeds(r.states, p), -1)
    np.testing.assert_allclose(r.torques, DCMotor().torques(duty, ws), rtol=0, atol=1e-12)
    assert np.abs(r.torques[:5]).max() > 0.05       # zero duty brakes through the back-EMF
    # Result.estimates: the initial state, then each sample's estimate held until the next
    est = np.repeat(np.vstack([PAPER_X0, np.array(rec.estimate)]), 5, axis=0)[:501]
    np.testing.assert_array_equal(r.estimates, est)
    assert r["alpha_hat"].shape == (501,) and np.abs(r["alpha_hat"] - r["alpha"]).max() < 0.02
    # the Python pipeline as an external one is the built-in kernel: the same run
    n = simulate(PAPER_X0, controller="posture", realism=R, duration=0.5, compiled=False)
    np.testing.assert_array_equal(n.states, r.states)


def test_motor_inductance_adds_current_states():
    """With L/R_a = 2.3 ms the currents lag the duty; the run is close to the one without
    inductance, and both paths agree exactly (exact build)."""
    m = DCMotor(inductance=5e-3)
    R = Realism.robot(motors=m, mismatch=None)
    n = simulate(PAPER_X0, controller="posture", realism=R, duration=1.0, compiled=False)
    c = mipctl.ClosedLoop("full", "posture", R).response(PAPER_X0, duration=1.0, fastmath="exact")
    np.testing.assert_array_equal(c.states, n.states)
    r0 = simulate(PAPER_X0, controller="posture", realism=Realism.robot(mismatch=None), duration=1.0,
                  compiled=False)
    assert np.abs(n.torques - r0.torques).max() > 0.1      # the current lags a change of duty ...
    assert np.abs(n.states - r0.states).max() < 0.2       # ... by L/R_a: the runs stay close
    # after the first duty step (at 5 ms) the left torque approaches the settled one as
    # 1 − exp(−t R_a/L): 4 ms later, within exp(−4 ms / 2.29 ms) = 17 % of the step
    lag = (n.torques[9, 1] - r0.torques[9, 1]) / (r0.torques[9, 1] - n.torques[5, 1])
    assert abs(lag + math.exp(-4e-3 / (5e-3 / m.resistance))) < 0.05
    assert n.torques[0].tolist() == [0.0, 0.0]        # the currents start at zero
    with pytest.raises(mipctl.ActuatorError, match="motor.inductance"):
        simulate(PAPER_X0, realism=Realism.robot(motors=DCMotor(inductance=1e-3)), duration=0.1)


def test_realism_robot_by_name_and_in_batches():
    a = simulate(PAPER_X0, controller="posture", realism="robot", duration=0.3)
    b = simulate(PAPER_X0, controller="posture", realism=Realism.robot(), duration=0.3)
    assert a.meta["controller"]["name"] == "posture"
    np.testing.assert_array_equal(a.states, b.states)
    assert a.meta["realism"]["estimator"]["kind"] == "ekf" and a.meta["realism"]["mismatch"]["R"] == ROBOT_MISMATCH["R"]
    X, G = random_set(4, seed=1)
    m = simulate_batch(X, controller="posture", goal=G, realism="robot", duration=0.3)
    t = simulate_batch(X, controller="posture", goal=G, realism="robot", duration=0.3, mode="trajectories")
    np.testing.assert_array_equal(m.final_states, t.final_states)
    assert m.estimates is None and t.estimates.shape == t.states.shape
    assert np.isfinite(t.estimates).all() and a.estimates.shape == a.states.shape
    # the sensor draws depend on the seed
    c = simulate(PAPER_X0, controller="posture", realism=Realism.robot(seed=1), duration=0.3)
    assert np.abs(c.estimates[-1] - a.estimates[-1]).max() > 1e-6


def test_the_paper_start_is_reached_with_exact_wheel_radius_and_track():
    """Within 2 cm and 2° of the goal by 12 s (true state), masses and inertias ±20 %."""
    b = simulate_batch(np.array([PAPER_X0]), controller="posture", realism=Realism.robot(mismatch=MASSES),
                       duration=15.0, pose_tolerance=(0.02, math.radians(2.0)))
    assert b.status.tolist() == ["ok"] and b.t_settle_pose[0] <= 12.0 and b.peak_alpha[0] <= 0.35


@pytest.mark.parametrize("kw, msg", [
    (dict(noise=0.01), "noise: not with the robot's sensors"),
    (dict(saturation=1.5), "saturation: not with the robot's motors"),
    (dict(sensors=None), "sensors: the robot chain needs sensors, motors and estimator together"),
    (dict(sampling=None), "sampling: the robot's on-board pipeline runs sampled"),
    (dict(sampling=0.01), "estimator.period = 0.005: must equal sampling.period = 0.01"),
    (dict(motors={"resistance": -1.0}), "motor.resistance = -1.0: must be finite and > 0"),
    (dict(estimator="kalman"), "estimator.kind = 'kalman'"),
    (dict(mismatch={"g": 0.1}), r"mismatch.rel\['g'\]"),
    (dict(mismatch={"R": 1.5}), r"mismatch.rel\['R'\] = 1.5: must be in \(0, 1\)"),
])
def test_robot_parts_are_validated(kw, msg):
    with pytest.raises(ValueError, match=msg):
        Realism.robot().replace(**kw)


@pytest.mark.parametrize("kw, msg", [
    (dict(realism=Realism.robot(sensors=Sensors(imu=IMU(period=0.0025)))), "imu.period = 0.0025: must be a whole"),
    (dict(realism=Realism.robot(sensors=Sensors(encoders=Encoders(period=0.0015)))), "encoders.period = 0.0015"),
    (dict(controller="nmpc"), "on-board pipeline runs the laws paper, posture, lqr, pathak"),
    (dict(controller=lambda t, s: np.zeros(2)), "on-board pipeline runs the laws"),
    (dict(model="mujoco"), "the robot chain runs on the ODE models"),
    (dict(control_period=0.005), "control_period: also set by realism.sampling"),
    (dict(realism="robots"), "realism 'robots': must be one of 'default', 'robot', 'ideal'"),
])
def test_robot_loop_input_is_validated(kw, msg):
    kw = {"realism": "robot", **kw}
    with pytest.raises(mipctl.MipctlError, match=msg):
        simulate(PAPER_X0, duration=0.1, **kw)


def test_per_field_mismatch_draws_only_the_named_fields():
    R = Realism.robot(seed=3)
    base = DCMotor().reflected_params(Params.paper())
    draws = R.plant_params(base, range(50))
    for name in ("R", "b", "E_d"):     # the calibrated robot's geometry (benchmarks/bench_umbmark.py)
        r = ROBOT_MISMATCH[name]
        rel = np.array([getattr(p, name) / getattr(base, name) - 1 for p in draws])
        assert np.abs(rel).max() <= r and np.abs(rel).max() > 0.8 * r
    rel = np.array([p.M_b / base.M_b - 1 for p in draws])
    assert np.abs(rel).max() <= 0.2 and np.abs(rel).max() > 0.15
    assert all(p.c_z == base.c_z and p.g == base.g for p in draws)
    # the plant of run i is that draw (the spec's rows)
    spec = SP.build("full", "posture", R, np.zeros((3, 7)), mipctl.RunOptions(duration=0.1, dt=1e-3))
    np.testing.assert_array_equal(spec.QP, np.stack([p.as_array(wheels=True) for p in draws[:3]]))
    assert spec.robot.PB.tolist() == base.as_array(wheels=True).tolist()   # the pipeline believes the nominal


def test_cli_realism_robot(tmp_path, capsys):
    from mipctl.cli import main

    out = tmp_path / "run.npz"
    assert main(["simulate", "--realism", "robot", "--estimator", "cf", "--duration", "0.5",
                 "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "on-board estimate" in text
    r = mipctl.Result.load(out)
    assert r.estimates.shape == r.states.shape and r.meta["controller"]["name"] == "posture"
    assert r.meta["realism"]["estimator"]["kind"] == "cf"
    for argv, msg in ([["--estimator", "cf"], "--estimator cf: only with --realism robot"],
                      [["--realism", "robot", "--torque-limit", "1"], "--torque-limit: not with --realism robot"],
                      [["--realism", "robot", "--noise", "default"], "--noise: not with --realism robot"],
                      [["--realism", "robot", "--model", "mujoco"], "--model mujoco: the robot chain"]):
        assert main(["simulate", "--duration", "0.1", *argv]) == 2
        err = capsys.readouterr().err
        assert msg in err and len(err.strip().splitlines()) == 1
    # --realism alone is still the benchmark's profile
    assert main(["simulate", "--realism", "--duration", "0.1", "--out", str(tmp_path / "d.npz")]) == 0
    d = mipctl.Result.load(tmp_path / "d.npz")
    assert d.meta["realism"]["noise_std"] is not None and d.estimates is None


def test_gym_environment_refuses_the_robot():
    from mipctl.envs.point_stabilize import PointStabilizeEnv

    with pytest.raises(ValueError, match="realism 'robot': not in the environment"):
        PointStabilizeEnv(realism=ROBOT)


def test_estimator_part_and_tuning():
    e = Estimator("ekf", {"heading": "gyro", "q_v": 0.2})
    assert e.tuning.heading == "gyro" and e.vector(Sensors())[18] == 1.0
    with pytest.raises(ValueError, match="ekf.heading = 'compass'"):
        Estimator("ekf", {"heading": "compass"})
    with pytest.raises(EstimatorError, match="estimator.kind = 3"):   # the part's own error, one family
        Realism.robot().replace(estimator=3)


def test_sweep_runs_the_robot():
    from mipctl.sweep import SweepError, parse_config, run_chunk

    raw = {"run": {"controller": "posture", "duration": 0.3, "realism": "robot", "estimator": "cf",
                   "noise_seed": 2},
           "sample": {"kind": "random", "n": 3}, "initial": {"x": {"min": -1.0, "max": 1.0}}}
    cfg = parse_config(raw)
    out = run_chunk(cfg.data, 0, 3)
    X0 = np.zeros((3, 7))
    X0[:, 0] = out["x0"]
    ref = simulate_batch(X0, controller="posture", realism=Realism.robot("cf", seed=2), duration=0.3,
                         run_ids=out["run"])
    np.testing.assert_array_equal(out["final_x"], ref.final_states[:, 0])
    for run, msg in ((dict(realism="robots"), "realism = 'robots': must be 'robot'"),
                     (dict(realism="robot", noise_std=0.01, control_period=0.005), "noise_std: not with realism"),
                     (dict(estimator="cf"), "estimator: only with realism = 'robot'")):
        with pytest.raises(SweepError, match=msg):
            parse_config({**raw, "run": {"controller": "posture", **run}})
