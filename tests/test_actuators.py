"""DC motor model: the datasheet's operating points, the steady-state torque-speed line
(hand-computed), the inverse used on board, the inductance model, validation, numba."""

import math

import numpy as np
import pytest

from mipctl import Params
from mipctl._kernels import motors as KM
from mipctl.actuators import RPM, ActuatorError, DCMotor

from _kernel_check import as_float_tuple, compiled_kernels


def test_defaults_reproduce_the_datasheet_points():
    # Pololu 37D 30:1 12 V: stall 14 kg·cm at 5.5 A, free-running 330 rpm at 0.2 A
    m = DCMotor(current_limit=100.0, battery_voltage=12.0)
    assert m.stall_torque() == pytest.approx(14 * 0.0980665, rel=1e-12)
    assert 12.0 / m.resistance == pytest.approx(5.5)
    # the free-running point (330 rpm, 0.2 A) is on the model's line: V = R i + k_e N ω
    assert m.resistance * 0.2 + m.emf_constant * m.gear_ratio * 330 * RPM == pytest.approx(12.0, rel=1e-12)
    # the default battery and current limit give the paper's 1.5 N m at stall
    assert DCMotor().stall_torque() == pytest.approx(1.5, rel=1e-12)
    assert DCMotor().stall_torque(13.0) < 1.5 == pytest.approx(DCMotor().stall_torque(13.2))  # from 13.1 V


def test_steady_state_torque_speed_line():
    m = DCMotor(current_limit=100.0)
    # hand-computed: τ(ω) = η N k_t (V − k_e N ω)/R_a at full duty, from the constants
    V, R, kt, ke, N, eta = 14.8, 12 / 5.5, 0.0111540, 0.0111540, 30.0, 0.745992
    for w in (0.0, 5.0, 20.0, 40.0, 44.2, -10.0):
        tau = m.torques([1.0, 1.0], [w, w])
        assert tau[0] == pytest.approx(eta * N * kt * (V - ke * N * w) / R, rel=2e-5, abs=1e-5)
    # half duty: half the stall torque, half the free speed; reverse duty: mirrored
    assert m.torques([0.5, -0.5], [0.0, 0.0]).tolist() == pytest.approx([0.5 * m.stall_torque(),
                                                                       -0.5 * m.stall_torque()])
    assert m.torques([0.5, 0.5], [0.5 * m.free_speed()] * 2) == pytest.approx([0.0, 0.0], abs=1e-12)
    # the current limit flattens the line at 6.01 A
    lim = DCMotor()
    assert lim.torques([1.0, 1.0], [-20.0, 0.0]).tolist() == pytest.approx([1.5, 1.5])
    # duty beyond ±1 is the same as ±1
    assert m.torques([3.0, -3.0], [1.0, 1.0]).tolist() == pytest.approx(m.torques([1.0, -1.0], [1.0, 1.0]).tolist())


def test_duty_for_torque_inverts_the_motor_model():
    m = DCMotor()
    rng = np.random.default_rng(0)
    w = rng.uniform(-30, 30, (500, 2))
    tau = rng.uniform(-2, 2, (500, 2))
    duty = m.duty_for(tau, w)
    assert np.all(np.abs(duty) <= 1.0)
    back = m.torques(duty, w)
    feasible = (np.abs(tau) < 1.5) & (np.abs(duty) < 1.0 - 1e-12)
    np.testing.assert_allclose(back[feasible], tau[feasible], rtol=1e-12, atol=1e-12)
    # infeasible: the closest torque the motor can make (current or voltage limit)
    assert np.all(np.abs(back[~feasible]) <= np.abs(tau[~feasible]) + 1e-12)
    # back-EMF compensation: zero torque needs the duty that cancels the back-EMF
    d0 = m.duty_for([[0.0, 0.0]], [[20.0, -20.0]])[0]
    assert d0 == pytest.approx([20.0 / m.free_speed(), -20.0 / m.free_speed()])


def test_inductance_settles_to_the_resistive_current_and_holds_at_the_limit():
    m = DCMotor(inductance=1e-3)
    M = m.as_array()
    i = np.array([0.0, 0.0])
    h = 1e-5
    for _ in range(5000):  # 50 ms = 100 electrical time constants
        di = KM.motor_current_rates(0.3, -1.0, 10.0, 0.0, i[0], i[1], 14.8, M)
        i = i + h * np.array(di)
    steady = KM.motor_current(0.3, 10.0, 14.8, M)
    assert i[0] == pytest.approx(steady, rel=1e-9)
    # the chopper holds the current where it crossed the limit (one Euler step past it), far
    # from the resistive −6.78 A, and the torque is the limit's
    assert -m.current_limit - 0.02 < i[1] <= -m.current_limit
    tau = KM.torques_from_currents(i[0], i[1], M)
    assert tau == pytest.approx(tuple(m.torques([0.3, -1.0], [10.0, 0.0])), rel=1e-9)
    assert tau[1] == pytest.approx(-1.5)
    with pytest.raises(ActuatorError, match="L/R_a = 0.000458 s is shorter than the step dt = 0.001"):
        m.check_step(1e-3)


def test_reflected_rotor_inertia():
    p = Params.paper()
    m = DCMotor(rotor_inertia=2e-6)
    q = m.reflected_params(p)
    assert q.I_wa == pytest.approx(p.I_wa + 900 * 2e-6)
    assert q.b3 > p.b3 and q.M_b == p.M_b


@pytest.mark.parametrize("kw, msg", [
    ({"resistance": -1.0}, "motor.resistance = -1.0: must be finite and > 0"),
    ({"gear_ratio": 0}, "motor.gear_ratio = 0: must be finite and > 0"),
    ({"efficiency": 1.2}, "motor.efficiency = 1.2: must be at most 1"),
    ({"inductance": -1e-3}, "motor.inductance = -0.001: must be finite and >= 0"),
    ({"battery_voltage": float("inf")}, "motor.battery_voltage = inf: must be finite and > 0"),
    ({"current_limit": "x"}, "motor.current_limit = 'x': must be a number"),
])
def test_bad_motor_parameters_fail_with_one_line(kw, msg):
    with pytest.raises(ActuatorError) as exc:
        DCMotor(**kw)
    assert str(exc.value) == msg and isinstance(exc.value, ValueError)


def test_motor_kernels_agree_under_numba():
    K = compiled_kernels(("motors",))["motors"]
    M = DCMotor(inductance=1e-3).as_array()
    P = Params.paper().as_array()
    for args in [(0.3, -0.7, 12.0, -4.0, 14.8, M), (1.5, -2.0, -50.0, 50.0, 11.0, M)]:
        for name in ("motor_torques", "duty_for_torques"):
            assert as_float_tuple(getattr(K, name)(*args)) == pytest.approx(
                as_float_tuple(getattr(KM, name)(*args)), rel=1e-15, abs=1e-15)
    args = (0.3, -1.0, 10.0, 0.0, 2.0, -6.5, 14.8, M)
    assert as_float_tuple(K.motor_current_rates(*args)) == as_float_tuple(KM.motor_current_rates(*args))
    assert as_float_tuple(K.wheel_speeds(0.1, 0.5, 0.3, P)) == pytest.approx(
        as_float_tuple(KM.wheel_speeds(0.1, 0.5, 0.3, P)), rel=1e-15)
    assert math.isfinite(as_float_tuple(K.duty_for_torques(1.0, 1.0, 0.0, 0.0, 0.0, M))[0])  # no battery
