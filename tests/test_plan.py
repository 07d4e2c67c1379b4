"""Minimum-time planner (mipctl.plan): known answers, dynamic consistency, bounds, files, errors.

Coarse grids keep the solves short (about a second each after the NLP is built).
"""

import math

import numpy as np
import pytest

pytest.importorskip("casadi")

import mipctl
from mipctl.cli import main
from mipctl.integrators import rk4_step
from mipctl.plan import Bounds, Plan, PlanError, PlanFailed, min_time, t_star
from mipctl.plan.tstar import _t_star

REST = [0.0] * 7


def yaw_acceleration_limit(p: mipctl.Params, tau_max: float) -> float:
    """θ̈_max of the turn in place, by hand from eq. (1)-(3): at α = α̇ = v = 0 and with
    τ_r = −τ_l (no net forward torque, so α and v stay 0) the yaw equation reads
    b4 θ̈ = b (τ_r − τ_l)/R, hence θ̈_max = 2 b τ_max / (R b4) with
    b4 = (R²(I_z + 2 I_wd + 2 b² M_w) + 2 b² I_wa)/R²."""
    b4 = (p.R**2 * (p.I_z + 2 * p.I_wd + 2 * p.b**2 * p.M_w) + 2 * p.b**2 * p.I_wa) / p.R**2
    return 2.0 * p.b * tau_max / (p.R * b4)


def test_yaw_acceleration_limit_matches_the_linearisation(params):
    # the same number read off Model.linearize (B row of θ̈: ±b/(R b4) per wheel)
    _, B = mipctl.FullModel(params).linearize()
    assert yaw_acceleration_limit(params, 1.5) == pytest.approx(B[6, 0] * 1.5 - B[6, 1] * 1.5, rel=1e-12)
    assert B[4, 0] == B[4, 1] and B[5, 0] == B[5, 1]   # τ_r = −τ_l leaves α̈ and v̇ at zero


def discrete_double_integrator_time(dth, A, om, N):
    """Exact minimum time of θ̈ = a_k (held over N equal intervals), |a| ≤ A, |θ̇_k| ≤ ω at the
    nodes, from rest to rest over dth: bisection on h of an LP (SciPy), independent of CasADi."""
    from scipy.optimize import linprog

    k = np.arange(N)

    def reach(h):   # the largest θ_N reachable with step h (rest to rest)
        c = -(h * h) * (N - k - 0.5)
        L = np.tril(np.ones((N - 1, N))) * h          # θ̇ at nodes 1..N−1
        res = linprog(c, A_ub=np.vstack([L, -L]), b_ub=np.full(2 * (N - 1), om),
                      A_eq=np.ones((1, N)), b_eq=[0.0], bounds=[(-A, A)] * N, method="highs")
        return -res.fun

    lo, hi = 1e-4, 1.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if reach(mid) >= dth else (mid, hi)
    return N * hi


def test_turn_in_place_bang_bang_known_answer(params):
    # the rate bound is not reached: T* = 2 sqrt(Δθ/θ̈_max), switching at T/2 (a node for even N)
    tau, dth = 0.03, 2.0
    A = yaw_acceleration_limit(params, tau)
    T_hand = 2.0 * math.sqrt(dth / A)
    assert A * T_hand / 2 < 3.0                       # peak rate below ω_max: the case applies
    plan = min_time(REST, (0.0, 0.0, dth), torque_limit=tau, N=20, substeps=2)
    assert plan.success
    assert plan.T == pytest.approx(T_hand, rel=1e-6)
    np.testing.assert_allclose(plan.states[:, 3:6], 0.0, atol=1e-9)     # upright, in place
    np.testing.assert_allclose(plan.torques[:, 0], -plan.torques[:, 1], atol=1e-9)


def test_turn_in_place_rate_limited_known_answer(params):
    # the rate bound is reached: T* = Δθ/ω_max + ω_max/θ̈_max in continuous time; on a grid of
    # N held torques the exact discrete optimum (an LP) is slightly longer
    tau, dth, om, N = 0.1, 2.0, 3.0, 30
    A = yaw_acceleration_limit(params, tau)
    assert dth > om**2 / A                            # the rate bound is reached
    T_hand = dth / om + om / A
    plan = min_time(REST, (0.0, 0.0, dth), torque_limit=tau, omega_max=om, N=N, substeps=2)
    assert plan.success
    T_lp = discrete_double_integrator_time(dth, A, om, N)
    assert T_hand <= T_lp <= T_hand * (1 + 2e-3)
    assert plan.T == pytest.approx(T_lp, rel=1e-5)
    assert np.max(np.abs(plan.states[:, 6])) <= om + 1e-12


def test_named_scenario_consistent_within_bounds_and_ends_at_goal(params):
    x0, goal = (0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0)    # sideways 1 m
    plan = min_time(x0, goal, N=20, substeps=3)
    assert plan.success and 1.0 < plan.T < 4.8        # well under the posture controller's time
    # re-integration with the NumPy RK4 of FullModel.derivative, written out here
    f = mipctl.FullModel(params).derivative
    worst = 0.0
    for k in range(plan.N):
        s = plan.states[k]
        for _ in range(3):
            s = rk4_step(f, s, plan.torques[k], plan.h / 3)
        worst = max(worst, float(np.max(np.abs(s - plan.states[k + 1]))))
    assert worst < 1e-4 and plan.consistency_error() == pytest.approx(worst, abs=1e-12)
    b = plan.bounds
    assert np.all(np.abs(plan.torques) <= b.torque_limit)
    assert np.all(np.abs(plan.states[:, 3]) <= b.alpha_limit)
    assert np.all(np.abs(plan.states[:, 5]) <= b.v_max)
    assert np.all(np.abs(plan.states[:, 6]) <= b.omega_max)
    np.testing.assert_array_equal(plan.states[0], x0)
    np.testing.assert_allclose(plan.states[-1], [0, 0, 0, 0, 0, 0, 0], atol=1e-12)
    np.testing.assert_allclose(plan.t, np.arange(21) * plan.T / 20)


def test_save_load_roundtrip_and_plot(tmp_path):
    plan = min_time(REST, (0.0, 0.0, 1.0), N=8, substeps=2)
    for name in ("p.npz", "p.csv"):
        back = Plan.load(plan.save(tmp_path / name))
        np.testing.assert_allclose(back.states, plan.states, rtol=1e-15)
        np.testing.assert_allclose(back.torques, plan.torques, rtol=1e-15)
        assert back.T == plan.T and back.bounds == plan.bounds and back.consistency_error() < 1e-4
    assert (tmp_path / "p.csv").read_text().splitlines()[0] == \
        "t,x,y,theta,alpha,alpha_dot,v,theta_dot,tau_r,tau_l"
    plan.plot(tmp_path / "p.png")
    assert (tmp_path / "p.png").stat().st_size > 10_000


def test_goal_heading_wrapping():
    # nearest representative of θ_d modulo 2π: from θ0 = 3 to θ_d = −3 is a turn of 2π − 6 > 0
    plan = min_time([0, 0, 3.0, 0, 0, 0, 0], (0.0, 0.0, -3.0), N=8, substeps=2)
    assert plan.states[-1, 2] == pytest.approx(-3.0 + 2 * math.pi)
    assert plan.T < 0.3


def test_t_star_is_cached_and_none_on_failure():
    before = _t_star.cache_info().hits
    a = t_star(REST, (0.0, 0.0, 1.0), N=8, substeps=2, starts=1)
    b = t_star(np.zeros(7), [0.0, 0.0, 1.0], N=8, substeps=2, starts=1)
    assert a == b and _t_star.cache_info().hits == before + 1
    # too little torque to stop a fall from 0.3 rad tilting at 3 rad/s within the tilt bound
    assert t_star((0, 0, 0, 0.3, 3.0, 0, 0), torque_limit=0.05, N=8, substeps=2, starts=1) is None


def test_solver_failure_is_reported():
    with pytest.raises(PlanFailed, match="min_time: no plan") as exc:
        min_time((0, 0, 0, 0.3, 3.0, 0, 0), torque_limit=0.05, N=8, substeps=2)
    assert exc.value.plan is not None and not exc.value.plan.success
    plan = min_time((0, 0, 0, 0.3, 3.0, 0, 0), torque_limit=0.05, N=8, substeps=2, raise_on_failure=False)
    assert not plan.success and plan.status


@pytest.mark.parametrize("kw, needle", [
    ({"x0": [0, 0, 0]}, "x0: must have 7"),
    ({"x0": [0, 0, 0, 0.4, 0, 0, 0]}, "exceeds alpha_limit"),
    ({"x0": [0, 0, 0, 0, 0, 2.0, 0]}, "exceeds v_max"),
    ({"x0": [0, 0, 0, 0, 0, 0, np.nan]}, "theta_dot must be finite"),
    ({"goal": (1, 2)}, "goal"),
    ({"torque_limit": -1.0}, "torque_limit"),
    ({"alpha_limit": 1.6}, "alpha_limit"),
    ({"omega_max": 0.0}, "omega_max"),
    ({"N": 2}, "N = 2"),
    ({"substeps": 0}, "substeps"),
    ({"warm_start": "zeros"}, "warm_start"),
    ({"starts": 9}, "starts"),
    ({"reg": -1.0}, "reg"),
])
def test_bad_input_is_one_clear_error(kw, needle):
    args = {"x0": REST, "goal": (0.0, 0.0, 1.0), **kw}
    with pytest.raises(PlanError, match=needle) as exc:
        min_time(args.pop("x0"), args.pop("goal"), **args)
    assert "\n" not in str(exc.value)
    with pytest.raises(PlanError):
        Bounds(v_max="fast")


def test_cli_plan_writes_files_and_rejects_bad_input(tmp_path, capsys):
    out, png = tmp_path / "plan.csv", tmp_path / "plan.png"
    assert main(["plan", "--x0", "0,0,0,0,0,0,0", "--goal", "0,0,1", "--intervals", "8", "--substeps", "2",
                 "--out", str(out), "--plot", str(png)]) == 0
    assert "status=Solve_Succeeded" in capsys.readouterr().out
    back = Plan.load(out)
    assert back.N == 8 and back.consistency_error() < 1e-4 and png.stat().st_size > 10_000
    assert main(["plan", "--x0", "0,1,0,0,0,0,0", "--intervals", "24", "--substeps", "3", "--motor",
                 "--battery-voltage", "6", "--out", str(out)]) == 0
    back = Plan.load(out)                              # the motor line travels with the plan
    assert back.bounds.motor_slope > 0 and back.bound_violation() <= 1e-9
    for argv, needle in ((["--x0", "0,0,0,0.5,0,0,0"], "alpha_limit"), (["--out", "p.txt"], "--out"),
                         (["--intervals", "2"], "--intervals"), (["--goal", "1"], "--goal"),
                         (["--battery-voltage", "6"], "--battery-voltage"),
                         (["--motor", "--battery-voltage", "-1"], "--battery-voltage")):
        assert main(["plan", *argv]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and needle in err[0]


def test_motor_voltage_limit_binds_and_is_met_by_a_duty_within_one(params):
    # the plan with the DC motors' voltage line: every planned torque, at every RK4 point of its
    # interval, is one a duty cycle |d| <= 1 makes — the motor kernel's inverse (duty_for_torques,
    # clipped to [-1, 1]) and then its forward model (motor_torques) give the torque back
    from mipctl._kernels.motors import duty_for_torques, motor_torques, wheel_speeds
    from mipctl.actuators import DCMotor

    x0, goal = (0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
    free = min_time(x0, goal, N=24, substeps=3)
    weak = DCMotor(battery_voltage=6.0)
    plan = min_time(x0, goal, N=24, substeps=3, motor=weak)
    assert plan.success and plan.bound_violation() <= 1e-9
    assert plan.T > 1.05 * free.T                      # a 6 V battery makes the manoeuvre slower
    P, M = params.as_array(), weak.as_array()
    f = mipctl.FullModel(params).derivative
    duty, made = [], []
    for k in range(plan.N):
        s = plan.states[k]
        for _ in range(3):
            w_r, w_l = wheel_speeds(s[4], s[5], s[6], P)
            d = duty_for_torques(plan.torques[k, 0], plan.torques[k, 1], w_r, w_l, 6.0, M)
            duty += list(d)
            made.append(np.array(motor_torques(d[0], d[1], w_r, w_l, 6.0, M)) - plan.torques[k])
            s = rk4_step(f, s, plan.torques[k], plan.h / 3)
    assert np.max(np.abs(made)) < 1e-6                 # every planned torque is made
    assert np.max(np.abs(duty)) > 0.99                 # and the voltage limit is reached
    # a battery of 10 kV and no current limit: the torque bounds alone, the same T
    strong = min_time(x0, goal, N=24, substeps=3, motor=DCMotor(battery_voltage=1e4, current_limit=1e6))
    assert strong.T == pytest.approx(free.T, rel=1e-6)
    with pytest.raises(PlanError, match="motor"):
        min_time(x0, goal, N=8, motor="yes")
