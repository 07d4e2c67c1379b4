"""Baseline controllers: lqr (balances and moves), pathak (reaches the position, then turns in
place).  NMPC: tests/test_nmpc.py."""

import numpy as np

import mipctl
from mipctl.controllers import get_controller
from mipctl.controllers.lqr import LQRController, upright_lqr
from mipctl.controllers.pathak import PathakController


def test_lqr_gain_stabilises_the_linearisation():
    p = mipctl.Params.paper()
    K = upright_lqr(p, np.eye(4), np.eye(2))
    A, B = mipctl.FullModel(p).linearize()
    idx = [3, 4, 5, 6]
    ev = np.linalg.eigvals(A[np.ix_(idx, idx)] - B[idx] @ K)
    assert np.all(ev.real < 0)
    # python-control and SciPy's Riccati solver agree
    from scipy.linalg import solve_continuous_are

    X = solve_continuous_are(A[np.ix_(idx, idx)], B[idx], np.eye(4), np.eye(2))
    np.testing.assert_allclose(K, B[idx].T @ X, rtol=1e-6)


def test_lqr_gain_is_solved_once_and_handed_out_as_copies():
    from mipctl.controllers.common import lqr_gain

    A = np.array([[0.0, 1.0], [0.0, 0.0]])
    B = np.array([[0.0], [1.0]])
    K1 = lqr_gain(A, B, np.eye(2), np.eye(1))
    K1[0, 0] = 99.0                                   # a caller's edit must not reach the cache
    K2 = lqr_gain(A.copy(), B.copy(), np.eye(2), np.eye(1))
    np.testing.assert_allclose(K2, [[1.0, np.sqrt(3.0)]], rtol=1e-9)    # double integrator, by hand
    # another weight is another gain (the key is the matrices' values, not their identity)
    K3 = lqr_gain(A, B, np.diag([4.0, 1.0]), np.eye(1))
    np.testing.assert_allclose(K3, [[2.0, np.sqrt(5.0)]], rtol=1e-9)    # q = 4: k1 = 2, k2 = √(1 + 2 k1)


def test_lqr_balances_and_moves():
    # balance: goal = the start pose, tilted start
    res = mipctl.simulate([0, 0, 0, 0.2, 0.3, 0, 0], controller="lqr", duration=4.0)
    assert res.status == "ok"
    assert abs(res.final_state[3]) < 0.02 and abs(res.final_state[5]) < 0.05
    assert np.max(np.abs(res.states[:, 3])) < 0.35
    # move: a goal 1 m ahead
    res = mipctl.simulate([0, 0, 0, 0, 0, 0, 0], controller="lqr", goal=(1.0, 0.0, 0.0), duration=8.0)
    assert res.status == "ok" and res.final_state[0] > 0.95
    assert np.max(np.abs(res.torques)) <= 1.5


def test_pathak_reaches_position_then_rotates_in_place():
    c = PathakController(goal=(0.0, 0.0, 0.0))
    res = mipctl.simulate([0.6, 0.4, 0.5, 0, 0, 0, 0], controller=c, duration=12.0)
    assert res.status == "ok"
    s = res.final_state
    assert np.hypot(s[0], s[1]) < 0.01 and abs(s[2]) < np.radians(1.0)
    assert c.describe()["switching"] is True
    # the final rotation is in place: while rotating, the axle stays within r_out of the goal
    e = np.hypot(res.states[:, 0], res.states[:, 1])
    turning = np.abs(res.states[:, 6]) > 0.05
    assert turning.any() and e[np.flatnonzero(turning)[-1]] < c.gains.r_out


def test_baselines_vectorised_and_registered():
    rng = np.random.default_rng(0)
    S = rng.uniform(-1, 1, (4, 7))
    S[:, 3] *= 0.2
    for name, cls in (("lqr", LQRController), ("pathak", PathakController)):
        c = get_controller(name, params=mipctl.Params.paper(), goal=(0.2, 0.1, 0.3))
        assert isinstance(c, cls)
        batch = c(0.0, S)
        for i, s in enumerate(S):
            c.reset()
            np.testing.assert_allclose(c(0.0, s), batch[i], atol=1e-12)
