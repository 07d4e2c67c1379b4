"""Plan and track (controller "plan"): the TV-LQR recursion, nominal tracking against the plan,
the goal reached under parameter mismatch and the default realism, fallback and errors."""

import numpy as np
import pytest

pytest.importorskip("casadi")

import mipctl
from mipctl.controllers import get_controller
from mipctl.controllers.track import PlanTracker, tvlqr_gains
from mipctl.plan import PlanError, min_time
from mipctl.realism import REALISTIC


def _dur(T):
    """A duration of about ``T`` s, a whole number of 1 ms steps."""
    return round(T, 3)

X0 = (0.0, 0.25, 0.0, 0.0, 0.0, 0.0, 0.0)          # park 25 cm to the side
FAST = {"N": 24, "substeps": 2}


@pytest.fixture(scope="module")
def plan():
    t = PlanTracker(**FAST)
    return min_time(X0, (0.0, 0.0, 0.0), **t._plan_bounds(np.array(X0)), N=24, substeps=2,
                    alpha_ramp=2, reg=1e-2, reg_omega=0.05)


def test_tvlqr_recursion_converges_to_the_discrete_riccati_gain():
    from scipy.linalg import solve_discrete_are

    rng = np.random.default_rng(1)
    A = np.eye(7) + 0.01 * rng.normal(size=(7, 7))
    B = 0.01 * rng.normal(size=(7, 2))
    Q, R = np.eye(7), np.eye(2)
    K = tvlqr_gains(np.repeat(A[None], 3000, 0), np.repeat(B[None], 3000, 0), Q, R, np.zeros((7, 7)))
    P = solve_discrete_are(A, B, Q, R)
    np.testing.assert_allclose(K[0], np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A), rtol=1e-6, atol=1e-9)


def test_nominal_tracking_follows_the_plan_and_holds_the_goal(plan):
    c = PlanTracker(plan=plan, **FAST)
    res = mipctl.simulate(X0, controller=c, duration=_dur(plan.T + 1.0), dt=1e-3)
    assert res.status == "ok"
    # the closed loop (simulate's RK4, 1 ms) against the plan's own re-integration (RK4, h/2)
    t, S, _ = plan.dense(1e-3)
    n = len(t)
    np.testing.assert_allclose(res.states[:n, :3], S[:, :3], atol=1e-3)     # 1 mm, 1 mrad
    assert np.hypot(*res.final_state[:2]) < 1e-4 and abs(res.final_state[2]) < 1e-4
    assert np.max(np.abs(res.torques)) <= plan.bounds.torque_limit + 1e-6


def test_reaches_the_goal_under_mismatch_and_realism(plan):
    c = PlanTracker(plan=plan, **FAST)
    res = mipctl.simulate(X0, controller=c, duration=_dur(plan.T + 2.0), dt=1e-3, realism=REALISTIC.replace(seed=3))
    assert res.status == "ok" and res.meta["realism"]["mismatch"] == 0.2
    s = res.final_state
    assert np.hypot(s[0], s[1]) < 0.01 and abs(s[2]) < np.radians(1.0)
    assert np.max(np.abs(res.states[:, 3])) < 0.35 and np.max(np.abs(res.torques)) <= 1.5
    # a mismatched plant (±20 %) without noise or friction, controller sampled at 200 Hz
    only_mismatch = mipctl.Realism(noise=None, friction=None, saturation=None, mismatch=0.2, seed=5)
    res = mipctl.simulate(X0, controller=c, duration=_dur(plan.T + 2.0), dt=1e-3, realism=only_mismatch)
    s = res.final_state
    assert np.hypot(s[0], s[1]) < 0.01 and abs(s[2]) < np.radians(1.0)


def test_plans_on_the_first_call_and_falls_back_to_the_posture_law():
    c = get_controller("plan", params=mipctl.Params.paper(), goal=(0.0, 0.0, 0.6), **FAST)
    assert isinstance(c, PlanTracker)
    res = mipctl.simulate([0, 0, 0, 0, 0, 0, 0], controller=c, duration=1.0)
    assert c.plan is not None and c.plan.success and abs(res.final_state[2] - 0.6) < 1e-3

    def failing(*args, **kw):
        raise PlanError("no plan today")

    c = PlanTracker(goal=(0.0, 0.0, 0.6), planner=failing)
    res = mipctl.simulate([0, 0, 0, 0, 0, 0, 0], controller=c, duration=3.0)
    assert c.plan is None and c.plan_error == "no plan today" and c.describe()["posture_rows"] == [0]
    assert abs(res.final_state[2] - 0.6) < np.radians(1.0)      # the posture law turned it


def test_bad_options_are_one_line_errors():
    with pytest.raises(ValueError, match="margin_alpha"):
        PlanTracker(margin_alpha=1.5)
    with pytest.raises(ValueError, match="'q_nope'"):
        PlanTracker(q_nope=1.0)
    with pytest.raises(ValueError, match="N = 2.5"):
        PlanTracker(N=2.5)
