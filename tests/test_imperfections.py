"""The imperfections builders fight (issue 22, items 3-5): each effect's kernel on hand-solved
cases, the firmware's procedures (start-up gyro calibration, motor calibration), the parts'
validation, and that with every effect off the chain is what it was."""

import math

import numpy as np
import pytest

import mipctl
from mipctl._kernels import imperfect as KI
from mipctl.actuators import DCMotor, motor_calibration
from mipctl.errors import ActuatorError, RealismError, SensorError
from mipctl.realism import BUILDER, Imperfections
from mipctl._kernels import motors as KM
from mipctl._kernels import robot as KR
from mipctl._kernels import sensors as KS
from mipctl.sensors import DEG, IMU, Sensors, startup_calibration

from _kernel_check import compiled_kernels


def test_deadband_and_gain_and_their_compensation_by_hand():
    # the bridge: 1.1 · (0.5 − 0.05) = 0.495; −0.03 is inside the deadband
    assert KI.effective_duty(0.5, 1.1, 0.05) == pytest.approx(0.495, abs=1e-15)
    assert KI.effective_duty(-0.5, 0.9, 0.05) == pytest.approx(-0.405, abs=1e-15)
    assert KI.effective_duty(-0.03, 1.1, 0.05) == 0.0
    # the firmware: 0.495 / 1.1 + 0.05 = 0.5, and the bridge then applies 0.495
    assert KI.compensated_duty(0.495, 1.1, 0.05) == pytest.approx(0.5, abs=1e-15)
    assert KI.compensated_duty(0.99, 1.0, 0.05) == 1.0   # within [-1, 1]
    for d in (-0.7, -0.2, 0.1, 0.6):
        assert KI.effective_duty(KI.compensated_duty(d, 0.95, 0.04), 0.95, 0.04) == pytest.approx(d, abs=1e-14)
    # off: the identity, bit for bit
    d = np.array([-1.0, -0.3, 0.0, 1e-9, 0.77])
    np.testing.assert_array_equal(KI.effective_duty(d, 1.0, 0.0), d)
    np.testing.assert_array_equal(KI.compensated_duty(d, 1.0, 0.0), d)


def test_battery_sags_with_the_current_and_the_adc_reads_it_at_its_rate():
    M = DCMotor().as_array()
    ra = 12.0 / 5.5
    # both wheels at rest, duty 0.5 of 16 V: i = 8 V / R_a each (below the 6.01 A limit);
    # the battery gives 0.5 i + 0.5 i, V = 16 − 0.15 · 8 / R_a
    v = KI.bus_voltage(16.0, 0.5, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.15, M)
    assert v == pytest.approx(16.0 - 0.15 * 8.0 / ra, rel=1e-12)
    assert KI.bus_voltage(16.0, 0.5, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, M) == 16.0
    # with inductance the currents are the states: 16 − 0.15 (0.5 · 2 + (−0.2) · 1)
    assert KI.bus_voltage(16.0, 0.5, -0.2, 0.0, 0.0, 2.0, 1.0, 1.0, 0.15, M) == pytest.approx(15.88, abs=1e-12)
    assert KI.adc_read(15.4512, 0.005) == pytest.approx(15.45, abs=1e-12)
    IP = Imperfections(adc_rate=50.0, adc_lsb=0.01).plant_vector(0.005)   # every 4th IMU sample
    vr, left, seen = 16.0, IP[KI.IP_ADC_N] - 1.0, []
    for k in range(9):
        vr, left = KI.adc_step(vr, left, 15.0 + 0.1 * k, IP)
        seen.append(round(float(vr), 6))
    assert seen == [16.0, 16.0, 16.0, 15.3, 15.3, 15.3, 15.3, 15.7, 15.7]


def test_mount_and_balance_point_turn_the_imu_and_the_trim_integrates_the_tilt_at_rest():
    IP = Imperfections(mount=0.02, com=-0.01).plant_vector(0.005)
    assert KI.imu_pitch(0.1, IP) == pytest.approx(0.13, abs=1e-15)
    assert KI.chassis_pitch(0.1, IP) == pytest.approx(0.11, abs=1e-15)
    # the turn undoes a pitch: gravity read at α + ε, turned by ε, is gravity read at α
    g, a, e = 9.81, 0.05, 0.03
    x, z = KI.turn_pitch(-g * math.sin(a + e), g * math.cos(a + e), e)
    assert (x, z) == pytest.approx((-g * math.sin(a), g * math.cos(a)), abs=1e-12)
    W = Imperfections(trim=0.5, trim_speed=0.1, trim_time=1.0).firmware_vector(14.8)
    # standing still for 1 s (200 samples of 5 ms) before the trim integrates the accelerometer's
    # tilt: ε̂ + T k atan2(−a_x, a_z), here 0.02 rad
    ax, az = -9.8 * math.sin(0.02), 9.8 * math.cos(0.02)
    assert KI.trim_step(0.0, 198.0, ax, az, 0.0, 0.0, 0.0, 0.005, W) == (0.0, 199.0)
    t, n = KI.trim_step(0.0, 199.0, ax, az, 0.0, 0.0, 0.0, 0.005, W)
    assert (t, n) == (pytest.approx(0.005 * 0.5 * 0.02, abs=1e-17), 200.0)
    assert KI.trim_step(0.0, 500.0, ax, az, 0.0, 0.3, 0.0, 0.005, W) == (0.0, 0.0)      # moving: no update
    assert KI.trim_step(0.0, 500.0, ax, az, 0.0, 0.0, 0.5, 0.005, W) == (0.0, 0.0)      # turning on the spot
    assert KI.trim_step(0.0999, 500.0, -9.8, 0.0, 0.0, 0.0, 0.0, 0.5, W)[0] == 0.1      # the limit
    off = Imperfections().firmware_vector(14.8)
    assert KI.trim_step(0.01, 500.0, ax, az, 0.0, 0.0, 0.0, 0.005, off) == (0.01, 500.0)


def test_the_start_up_trim_is_the_held_windows_accelerometer_tilt_less_the_pitch_held_at():
    # the robot held still at α0 = 0.1 rad with the IMU 0.02 rad off and the centre of mass 0.01 rad
    # ahead: the IMU sits at 0.1 + 0.01 + 0.02 = 0.13 rad; with neither accelerometer bias nor noise the
    # window's means are gravity there, and the firmware's trim is 0.13 − 0.1 = 0.03 rad
    imp = Imperfections(startup_calibration=0.4, mount=0.02, com=-0.01, startup_trim=True)
    S = Sensors(imu=IMU(accel_bias_std=0.0, accel_noise_density=0.0, gyro_bias_std=0.0)).as_array()
    one = np.ones(1)
    SS = KR.sensors_start(0.1 * one, 0.1 * one, 0.1 * one, np.array([12345], dtype=np.uint64), np.zeros(1, np.uint64),
                          S, imp.plant_vector(0.005), 16.0, 9.81)
    a0x, a0z = float(SS[KR.SS_CAL_A][0]), float(SS[KR.SS_CAL_A + 1][0])
    assert math.atan2(-a0x, a0z) == pytest.approx(0.13, abs=1e-12) and math.hypot(a0x, a0z) == pytest.approx(9.81)
    W = imp.firmware_vector(14.8)
    assert KI.startup_trim(a0x, a0z, 0.1, W) == pytest.approx(0.03, abs=1e-12)
    assert KI.startup_trim(-9.81 * math.sin(0.4), 9.81 * math.cos(0.4), 0.0, W) == imp.trim_max     # the limit
    assert KI.startup_trim(a0x, a0z, 0.1, imp.replace(startup_trim=False).firmware_vector(14.8)) == 0.0
    assert KI.startup_trim(0.0, 0.0, 0.1, W) == 0.0        # no window: no trim from it
    # without the start-up calibration there is no window to learn from
    with pytest.raises(RealismError, match="imperfections.startup_trim = True: needs the start-up window"):
        Imperfections(startup_trim=True)


def test_the_cli_switch_gives_the_imperfect_robot_and_refuses_it_without_the_robot(capsys):
    from mipctl.cli import build_parser, main
    from mipctl.commands.realism_options import realism_from_args
    args = build_parser().parse_args(["simulate", "--realism", "robot", "--imperfect"])
    assert realism_from_args(args).imperfections == BUILDER
    assert realism_from_args(build_parser().parse_args(["simulate", "--realism", "robot"])).imperfections is None
    for extra in ([], ["--realism"]):
        assert main(["simulate", "--duration", "0.1", "--imperfect", *extra]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "--imperfect: only with --realism robot" in err[0]


def test_backlash_drives_the_wheel_only_once_the_play_is_closed():
    M = DCMotor().as_array()
    IP = Imperfections(backlash=0.04).plant_vector(0.005)       # a play of ±0.02 rad at the wheel
    f = KM.no_load_speed(0.5, 14.8, M)                            # half the free speed: 44.23 / 2 rad/s
    assert f == pytest.approx(0.5 * DCMotor().free_speed(), rel=1e-15) and f == pytest.approx(22.11, abs=0.01)
    # at the upper stop with the motor pushing up (its no-load speed above the wheel's 5 rad/s): in contact
    assert KI.play_open(0.02, 0.5, 5.0, 14.8, M, IP) == 0.0 and KI.play_open(0.021, 0.5, 5.0, 14.8, M, IP) == 0.0
    assert KI.motor_side_speed(0.0, 0.5, 5.0, 14.8, M) == 5.0 and KI.play_rate(0.0, 0.5, 5.0, 14.8, M) == 0.0
    # in the middle of the play, or leaving the lower stop: open, the motor at its no-load speed; the
    # play closes at f − w, so from stop to stop with the wheel at rest it takes 0.04 / f = 1.8 ms
    for gap in (0.0, -0.02):
        assert KI.play_open(gap, 0.5, 5.0, 14.8, M, IP) == 1.0
    assert KI.play_rate(1.0, 0.5, 5.0, 14.8, M) == pytest.approx(f - 5.0, rel=1e-15)
    assert 0.04 / KI.play_rate(1.0, 0.5, 0.0, 14.8, M) == pytest.approx(0.04 / 22.11, rel=1e-3)
    assert KI.play_open(-0.02, -0.5, 0.0, 14.8, M, IP) == 0.0        # the lower stop, pushed down: contact
    # the plant: open, no torque reaches the wheel and the battery gives that motor no current; in
    # contact it is the plant without backlash (whose states 2, 3 are then unused currents: 0)
    P, none = mipctl.Params.paper().as_array(wheels=True), Imperfections().plant_vector(0.005)
    st = (0.0, 0.0, 0.0, 0.05, 0.1, 0.3, 0.2)
    for gap, duty in ((0.0, 0.4), (0.02, 0.4)):
        g = KR.geared_derivative(*st, 0.0, 0.0, gap, gap, duty, duty, 16.0, P, M, IP, 1.0, 0.0, 0.0, 1.0, 0.0)
        r = KR.robot_derivative(*st, 0.0, 0.0, 0.0, 0.0, duty, duty, 16.0, P, M, none, 1.0, 0.0, 0.0, 1.0, 0.0)
        if gap == 0.0:
            assert abs(g[11]) < 1e-12 and abs(g[12]) < 1e-12 and abs(r[11]) > 0.1 and g[13] == 16.0
            assert g[9] == pytest.approx(KM.no_load_speed(0.4, 16.0, M) - KS.wheel_rates(0.1, 0.3, 0.2, P)[0])
        else:
            assert g[:9] == r[:9] and g[11:] == r[11:] and g[9] == g[10] == 0.0


def test_the_start_up_calibration_rejects_a_window_with_motion():
    rng = np.random.default_rng(0)
    bias = np.array([0.03, -0.05, 0.02])
    g = bias + 0.05 * DEG * rng.standard_normal((400, 3))
    g[30:50, 1] += 0.3   # the robot moved in the first window: rejected
    off, start = startup_calibration(g)
    assert start == 80
    np.testing.assert_allclose(off, g[80:160].mean(axis=0), rtol=0, atol=1e-15)
    assert np.abs(off - bias).max() < 3 * 0.05 * DEG / math.sqrt(80) * 2
    with pytest.raises(SensorError, match="no window of 0.4 s held still"):
        startup_calibration(g[:80])
    # the plant's still window: the bias plus the mean of 80 white-noise samples
    IP = BUILDER.plant_vector(0.005)
    assert IP[KI.IP_CAL_N] == 80
    assert KI.still_mean(0.03, 1.0, 0.008, IP) == pytest.approx(0.03 + 0.008 / math.sqrt(80), abs=1e-15)
    assert KI.still_mean(0.03, 1.0, 0.008, Imperfections().plant_vector(0.005)) == 0.0


def test_motor_calibration_recovers_the_bridges_gains_and_deadband_from_the_plant():
    """The stand test on the plant's own kernels: free-running wheel speeds (zero current) at two
    duties give back the gains and deadband of the bridges."""
    m = DCMotor()
    k = m.emf_constant * m.gear_ratio
    speeds = [[KI.effective_duty(d, gi, 0.05) * m.battery_voltage / k for gi in (1.05, 0.95)] for d in (0.3, 0.7)]
    gains, db = motor_calibration((0.3, 0.7), speeds, m)
    np.testing.assert_allclose(gains, [1.05, 0.95], rtol=1e-12)
    np.testing.assert_allclose(db, [0.05, 0.05], rtol=1e-12)
    with pytest.raises(ActuatorError, match="duty"):
        motor_calibration((0.3, 0.3), speeds, m)


@pytest.mark.parametrize("bad, match", [({"deadband": 0.7}, r"imperfections.deadband = 0.7: must be"),
                                         ({"gains": (1.0, 2.0)}, r"imperfections.gains = \(1.0, 2.0\)"),
                                         ({"resistance": -0.1}, r"imperfections.resistance = -0.1"),
                                         ({"battery_comp": 1}, r"imperfections.battery_comp = 1"),
                                         ({"startup_trim": 1}, r"imperfections.startup_trim = 1"),
                                         ({"backlash": 0.5}, r"imperfections.backlash = 0.5: must be"),
                                         ({"mount": math.nan}, r"imperfections.mount = nan")])
def test_every_field_is_validated(bad, match):
    with pytest.raises(RealismError, match=match):
        Imperfections(**bad)


def test_periods_and_placement_are_checked():
    with pytest.raises(RealismError, match=r"imperfections.startup_calibration = 0.0033: .* whole number"):
        Imperfections(startup_calibration=0.0033).plant_vector(0.005)
    with pytest.raises(RealismError, match="imperfections: only with the robot chain"):
        mipctl.Realism(imperfections=BUILDER)
    with pytest.raises(RealismError, match="imperfect = 1: must be True or False"):
        mipctl.Realism.robot(imperfect=1)


def test_compiled_kernels_equal_the_plain_ones():
    K = compiled_kernels(("imperfect",))["imperfect"]
    M = DCMotor().as_array()
    for d, g, db in ((0.5, 1.1, 0.05), (-0.3, 0.9, 0.04), (0.01, 1.0, 0.05), (0.2, 1.0, 0.0)):
        assert K.effective_duty(d, g, db) == KI.effective_duty(d, g, db)
        assert K.compensated_duty(d, g, db) == KI.compensated_duty(d, g, db)
    assert K.bus_voltage(16.0, 0.5, -0.4, 3.0, 1.0, 0.0, 0.0, 0.0, 0.15, M) == \
        KI.bus_voltage(16.0, 0.5, -0.4, 3.0, 1.0, 0.0, 0.0, 0.0, 0.15, M)
    IP = Imperfections(backlash=0.04).plant_vector(0.005)
    for gap, d, w in ((0.02, 0.5, 5.0), (0.0, 0.5, 5.0), (-0.02, -0.5, 0.0), (-0.021, 0.3, -2.0)):
        o = KI.play_open(gap, d, w, 14.8, M, IP)
        assert K.play_open(gap, d, w, 14.8, M, IP) == o
        assert K.motor_side_speed(o, d, w, 14.8, M) == KI.motor_side_speed(o, d, w, 14.8, M)
        assert K.play_rate(o, d, w, 14.8, M) == KI.play_rate(o, d, w, 14.8, M)
