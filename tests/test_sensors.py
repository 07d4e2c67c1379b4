"""Sensor models: IMU kinematics against sympy.physics.mechanics, finite differences of a
simulated run and MuJoCo's sensors; error model, encoders, validation, numba agreement."""

import math

import numpy as np
import pytest
import sympy as sp
from sympy.physics import mechanics as me

import mipctl
from mipctl import Params
from mipctl._kernels import accelerations
from mipctl._kernels import sensors as KS
from mipctl.sensors import DEG, IMU, Encoders, SensorError, Sensors, check_period, wheel_angle_rates

from _kernel_check import as_float_tuple, compiled_kernels

R_IMU = (0.03, 0.02, 0.15)


def _kane_imu():
    """Body rates and specific force at a chassis point, by sympy.physics.mechanics."""
    th, al, v = me.dynamicsymbols("theta alpha v")
    rx, ry, rz, g = sp.symbols("r_x r_y r_z g", real=True)
    N = me.ReferenceFrame("N")
    A = N.orientnew("A", "Axis", (th, N.z))
    B = A.orientnew("B", "Axis", (al, A.y))
    O = me.Point("O")
    O.set_vel(N, v * A.x)                      # rolling, no side-slip: the axle moves along A.x
    P = O.locatenew("P", rx * B.x + ry * B.y + rz * B.z)
    P.v2pt_theory(O, N, B)
    acc = P.a2pt_theory(O, N, B)
    f = acc + g * N.z                          # specific force = a - gravity vector
    w = B.ang_vel_in(N)
    t = me.dynamicsymbols._t
    sub = {al.diff(t, 2): sp.Symbol("aldd"), th.diff(t, 2): sp.Symbol("thdd"), v.diff(t): sp.Symbol("vd"),
           al.diff(t): sp.Symbol("ald"), th.diff(t): sp.Symbol("thd")}
    sub2 = {al: sp.Symbol("al"), v: sp.Symbol("v")}
    exprs = [w.dot(B.x), w.dot(B.y), w.dot(B.z), f.dot(B.x), f.dot(B.y), f.dot(B.z)]
    exprs = [e.subs(sub).subs(sub2) for e in exprs]
    args = sp.symbols("al ald v thd aldd vd thdd") + (rx, ry, rz, g)
    assert not any(e.has(th) for e in exprs)   # independent of the heading
    return sp.lambdify(args, exprs, "numpy")


def test_imu_kinematics_match_sympy_mechanics():
    f = _kane_imu()
    rng = np.random.default_rng(0)
    for _ in range(20):
        al, ald, v, thd, aldd, vd, thdd = rng.uniform(-2, 2, 7)
        rx, ry, rz = rng.uniform(-0.3, 0.3, 3)
        want = np.array(f(al, ald, v, thd, aldd, vd, thdd, rx, ry, rz, 9.8), dtype=float)
        got = np.array(KS.body_rates(al, ald, thd) + KS.specific_force(al, ald, v, thd, aldd, vd, thdd,
                                                                        rx, ry, rz, 9.8))
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)


def _rot(th, al):
    """World-from-chassis rotation Rz(θ) Ry(α), built independently of the kernels."""
    ct, st, ca, sa = np.cos(th), np.sin(th), np.cos(al), np.sin(al)
    Rz = np.array([[ct, -st, 0.0], [st, ct, 0.0], [0.0, 0.0, 1.0]])
    Ry = np.array([[ca, 0.0, sa], [0.0, 1.0, 0.0], [-sa, 0.0, ca]])
    return Rz @ Ry


def test_accelerometer_and_gyro_match_finite_differences_of_a_simulated_run():
    p = Params.paper()
    dt = 1e-3
    res = mipctl.simulate(mipctl.PAPER_X0, model="full", controller="paper", duration=2.0, dt=dt)
    S = res.states
    sens = Sensors(imu=IMU(position=R_IMU))
    acc = np.stack(accelerations(S[:, 3], S[:, 4], S[:, 5], S[:, 6], res.torques[:, 0], res.torques[:, 1],
                                 p.as_array(), 1.0), axis=-1)
    model = sens.imu_true(S, acc, g=p.g)
    # position of the IMU in the world and its orientation, differenced
    Rm = np.array([_rot(s[2], s[3]) for s in S])
    pos = np.column_stack([S[:, 0], S[:, 1], np.full(len(S), p.R)]) + Rm @ np.array(R_IMU)
    a_world = (pos[2:] - 2 * pos[1:-1] + pos[:-2]) / dt**2
    f_world = a_world + np.array([0.0, 0.0, p.g])
    f_body = np.einsum("nji,nj->ni", Rm[1:-1], f_world)
    np.testing.assert_allclose(model[1:-1, 3:], f_body, rtol=0, atol=2e-4)
    Rdot = (Rm[2:] - Rm[:-2]) / (2 * dt)
    Om = np.einsum("nji,njk->nik", Rm[1:-1], Rdot)       # Rᵀ Ṙ = [ω]ₓ in the chassis axes
    w_body = np.column_stack([Om[:, 2, 1], Om[:, 0, 2], Om[:, 1, 0]])
    np.testing.assert_allclose(model[1:-1, :3], w_body, rtol=0, atol=1e-5)
    # the run exercises every term: tilt, turning and accelerating
    assert np.ptp(model[:, 4]) > 0.1 and np.ptp(model[:, 3]) > 0.5


def test_accelerometer_and_gyro_match_mujoco_sensors():
    mujoco = pytest.importorskip("mujoco")
    from mipctl.mujoco import MujocoPlant

    p = Params.paper()
    plant = MujocoPlant(p, imu=R_IMU)
    sens = Sensors(imu=IMU(position=R_IMU))
    ctrl = mipctl.PaperController(p)
    plant.reset(mipctl.PAPER_X0)
    h = plant.timestep
    got, want = [], []
    for k in range(3000):  # 1.5 s
        s = plant.state()
        tau = ctrl(k * h, s)
        plant.data.ctrl[:] = tau
        mujoco.mj_forward(plant.model, plant.data)  # sensors of this state under this torque
        acc = accelerations(s[3], s[4], s[5], s[6], tau[0], tau[1], p.as_array(), 1.0)
        got.append(sens.imu_true(s, acc, g=p.g))
        want.append(plant.imu())
        mujoco.mj_step(plant.model, plant.data)
    got, want = np.array(got)[200:], np.array(want)[200:]  # after the first 0.1 s (contact settles)
    np.testing.assert_allclose(got[:, 3:], want[:, 3:], rtol=0, atol=5e-3)
    np.testing.assert_allclose(got[:, :3], want[:, :3], rtol=0, atol=1e-4)
    assert np.ptp(want[:, 4]) > 0.05  # lateral (centripetal) acceleration present


def test_quantisation_clipping_and_noise():
    imu = IMU()
    S = Sensors(imu=imu).as_array()
    z = (0.0,) * 6
    # no noise, no bias: rounding to the LSB; saturation at the register limits
    out = KS.imu_sample(0.1, 100.0, -100.0, 3.0, 1e3, -1e3, *z, *z, S)
    lsb_g, lsb_a = imu.gyro_lsb, imu.accel_lsb
    assert out[0] == pytest.approx(round(0.1 / lsb_g) * lsb_g, abs=1e-15)
    assert out[1] == pytest.approx(32767 * lsb_g) and out[2] == pytest.approx(-32768 * lsb_g)
    assert out[3] == pytest.approx(round(3.0 / lsb_a) * lsb_a, abs=1e-15)
    assert out[4] == pytest.approx(32767 * lsb_a) and out[5] == pytest.approx(-32768 * lsb_a)
    assert imu.gyro_range == pytest.approx(500.26 * DEG, rel=1e-4)    # ±500 °/s at 65.5 LSB/(°/s)
    # white noise: per-sample std = density * sqrt(fs / 2) (0.05 °/s at 200 Hz: the datasheet's
    # total RMS noise at 100 Hz bandwidth)
    n = np.random.default_rng(1).standard_normal((6, 200_000))
    out = np.array(KS.imu_sample(0.0, 0.0, 0.0, 0.0, 0.0, 9.8, *z, *n, S))
    assert np.std(out[0]) == pytest.approx(0.05 * DEG, rel=0.03)
    assert np.std(out[5]) == pytest.approx(400e-6 * 9.80665 * 10.0, rel=0.03)


def test_bias_random_walk_and_constant_bias():
    imu = IMU(gyro_bias=(0.01, 0.0, -0.02), gyro_bias_std=0.0, accel_bias_std=0.05)
    S = Sensors(imu=imu).as_array()
    n = np.random.default_rng(2).standard_normal((6, 50_000))
    b0 = np.array(KS.imu_bias_init(*n, S))
    np.testing.assert_allclose(b0[:3].mean(axis=1), [0.01, 0.0, -0.02], atol=1e-15)
    assert np.std(b0[3]) == pytest.approx(0.05, rel=0.03)
    # 400 samples of walk: std = density * sqrt(400 T)
    b = np.zeros((6, 20_000))
    rng = np.random.default_rng(3)
    for _ in range(400):
        b = np.array(KS.imu_bias_step(*b, *rng.standard_normal((6, 20_000)), S))
    assert np.std(b[1]) == pytest.approx(imu.gyro_bias_walk * math.sqrt(400 * imu.period), rel=0.03)
    assert np.std(b[4]) == pytest.approx(imu.accel_bias_walk * math.sqrt(400 * imu.period), rel=0.03)


def test_encoder_counts_and_wheel_angles():
    S = Sensors(encoders=Encoders(cpr=360, polarity=(1.0, -1.0))).as_array()
    one = 2 * math.pi / 360
    # relative angle φ − α quantised to the nearest count; the left motor counts backwards
    assert KS.encoder_counts(10.4 * one + 0.2, -3.6 * one + 0.2, 0.2, S) == (10.0, 4.0)
    er, el = KS.encoder_angles(10.0, 4.0, S)
    assert (er, el) == pytest.approx((10 * one, -4 * one))
    # wheel angles integrated along a run: R (φ_r − φ_l)/2b follows θ, R (φ_r + φ_l)/2 the path
    p = Params.paper()
    res = mipctl.simulate(mipctl.PAPER_X0, model="full", controller="paper", duration=3.0, dt=1e-3)
    rates = wheel_angle_rates(res.states, p)
    phi = np.vstack([[0.0, 0.0], np.cumsum(0.5 * (rates[1:] + rates[:-1]) * 1e-3, axis=0)])
    th = res.states[:, 2]
    np.testing.assert_allclose(p.R * (phi[:, 0] - phi[:, 1]) / (2 * p.b), th - th[0], atol=1e-6)
    path = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(res.states[:, :2], axis=0).T)
                                            * np.sign(res.states[1:, 5]))])
    np.testing.assert_allclose(p.R * (phi[:, 0] + phi[:, 1]) / 2, path, atol=1e-4)


def test_read_composes_the_kernels():
    sens = Sensors()
    state = np.array([0.0, 0.0, 0.0, 0.1, 0.2, 0.3, 0.4])
    acc = np.array([0.5, -0.2, 1.0])
    r = sens.read(state, acc, [0.5, 0.4], np.zeros(6), np.zeros(6))
    true = sens.imu_true(state, acc)
    np.testing.assert_allclose(r[:6], true, atol=max(IMU().gyro_lsb, IMU().accel_lsb))
    assert r[6] == round((0.5 - 0.1) * 360 / (2 * math.pi)) and r[7] == round((0.4 - 0.1) * 360 / (2 * math.pi))


@pytest.mark.parametrize("make, msg", [
    (lambda: Encoders(cpr=0), "encoders.cpr = 0: must be finite and > 0"),
    (lambda: Encoders(polarity=(1, 0)), "encoders.polarity = (1.0, 0.0): the left entry must be +1 or -1"),
    (lambda: IMU(gyro_noise_density=-1.0), "imu.gyro_noise_density = -1.0: must be finite and >= 0"),
    (lambda: IMU(position=(0, 0)), "imu.position = (0, 0): must be 3 finite numbers"),
    (lambda: IMU(period=float("nan")), "imu.period = nan: must be finite and > 0"),
    (lambda: IMU(adc_bits=12.5), "imu.adc_bits = 12.5: must be an integer"),
    (lambda: Sensors(imu=IMU(period=0.0025)).check_periods(0.001),
     "imu.period = 0.0025: must be a whole multiple of the simulation step dt = 0.001 (2.5 steps)"),
    (lambda: check_period("encoders.period", 0.005, 0.0), "dt = 0.0: must be a finite number > 0"),
])
def test_bad_sensor_parameters_fail_with_one_line(make, msg):
    with pytest.raises(SensorError) as exc:
        make()
    assert str(exc.value) == msg and isinstance(exc.value, ValueError)


def test_sensor_kernels_agree_under_numba():
    mods = compiled_kernels(("dynamics", "sensors"))
    K = mods["sensors"]
    S = Sensors(imu=IMU(position=R_IMU)).as_array()
    rng = np.random.default_rng(4)
    x = rng.uniform(-1, 1, 21)
    for name, args in [
        ("sensor_readings", (*x[:9], *x[9:15], *x[15:21], S, 9.8)),
        ("imu_bias_init", (*x[:6], S)),
        ("imu_bias_step", (*x[:12], S)),
        ("wheel_angle_rates", (x[0], x[1], Params.paper().as_array(wheels=True))),
        ("wheel_angle_rates", (x[0], x[1], Params.paper().replace(E_d=1.01).as_array(wheels=True))),
        ("encoder_angles", (3.0, -7.0, S)),
    ]:
        want = as_float_tuple(getattr(KS, name)(*args))
        got = as_float_tuple(getattr(K, name)(*args))
        np.testing.assert_allclose(got, want, rtol=1e-14, atol=1e-14, err_msg=name)
