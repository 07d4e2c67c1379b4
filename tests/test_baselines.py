"""Baseline controllers: lqr (LQI, scheduled, blended final heading), pathak (PFL with disturbance
observers), and their basic variants lqr-basic, pathak-basic (today's first designs, bit for bit).
NMPC: tests/test_nmpc.py."""

from pathlib import Path

import numpy as np
import pytest

import mipctl
from mipctl._kernels import laws as KL
from mipctl.compare import random_set
from mipctl.controllers import get_controller
from mipctl.controllers.lqr import LQRController, upright_lqr
from mipctl.controllers.lqr_basic import LQRBasicController
from mipctl.controllers.pathak import PathakController
from mipctl.controllers.pathak_basic import PathakBasicController

#: runs of the first lqr and pathak laws made with main's code before they became the basic variants
#: (PYTHONPATH=<main>/src: simulate_batch(random_set(2, 0), duration=2.0, compiled=False,
#: mode="trajectories", record_every=10) nominal and under Realism(), and simulate(x0 of run 0,
#: duration=0.5, realism=Realism.robot(), compiled=False))
REFERENCE = Path(__file__).parent / "data" / "basic_baselines.npz"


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


def test_pathak_basic_reaches_position_then_rotates_in_place():
    c = PathakBasicController(goal=(0.0, 0.0, 0.0))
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
    for name, cls in (("lqr", LQRController), ("pathak", PathakController), ("lqr-basic", LQRBasicController),
                      ("pathak-basic", PathakBasicController)):
        c = get_controller(name, params=mipctl.Params.paper(), goal=(0.2, 0.1, 0.3))
        assert isinstance(c, cls)
        batch = c(0.0, S)
        for i, s in enumerate(S):
            c.reset()
            np.testing.assert_allclose(c(0.0, s), batch[i], atol=1e-12)


@pytest.mark.parametrize("name", ["lqr", "pathak"])
def test_basic_variants_are_the_first_laws_bit_for_bit(name):
    ref = np.load(REFERENCE)
    X, G = random_set(2, seed=0)
    for case, realism in (("nominal", None), ("realism", mipctl.Realism())):
        b = mipctl.simulate_batch(X, controller=f"{name}-basic", goal=G, duration=2.0, compiled=False,
                                  mode="trajectories", record_every=10, realism=realism, progress=False)
        np.testing.assert_array_equal(b.states, ref[f"{name}_numpy_{case}_states"], err_msg=case)
        np.testing.assert_array_equal(b.torques, ref[f"{name}_numpy_{case}_torques"], err_msg=case)
    # (the robot entries were made again once the robot preset became the calibrated robot)
    r = mipctl.simulate(X[0], controller=f"{name}-basic", goal=G[0], duration=0.5, realism="robot", compiled=False)
    np.testing.assert_array_equal(r.states, ref[f"{name}_robot_states"])
    np.testing.assert_array_equal(r.torques, ref[f"{name}_robot_torques"])


def test_lqi_gain_is_the_riccati_solution_of_the_augmented_system():
    """K0 of the lqr controller against SciPy's Riccati solution of the model linearised about
    upright (FullModel.linearize) augmented by hand with p, ψ (ṗ = v, ψ̇ = θ̇) and their integrals."""
    from scipy.linalg import solve_continuous_are

    p = mipctl.Params.paper()
    c = LQRController(p)
    g = c.gains
    A, B = mipctl.FullModel(p).linearize()
    idx = [3, 4, 5, 6]                                       # (α, α̇, v, θ̇)
    Aa = np.zeros((8, 8))
    Aa[:4, :4] = A[np.ix_(idx, idx)]
    Aa[4, 2] = Aa[5, 3] = 1.0                                 # ṗ = v, ψ̇ = θ̇
    Aa[6, 4] = Aa[7, 5] = 1.0                                 # ξ̇_p = p, ξ̇_ψ = ψ
    Ba = np.vstack([B[idx], np.zeros((4, 2))])
    Q = np.diag([g.q_alpha, g.q_alpha_dot, g.q_v, g.q_omega, g.q_p, g.q_psi, g.q_xi_p, g.q_xi_psi])
    R = g.r * np.eye(2)
    X = solve_continuous_are(Aa, Ba, Q, R)
    K = np.linalg.solve(R, Ba.T @ X)
    np.testing.assert_allclose(c.K0, K, rtol=1e-5, atol=1e-8)
    assert np.all(np.linalg.eigvals(Aa - Ba @ K).real < 0)
    # the kernel's per-wheel gains (k_ξp, k_v, k_α, k_α̇, k_ξψ, k_ω) are the right wheel's row
    C = c.law_params()
    np.testing.assert_allclose(C[KL.LI_K0:KL.LI_K0 + 6], K[0, [6, 2, 0, 1, 7, 3]], rtol=1e-5, atol=1e-8)
    # the scheduled gain differs (the tilted model), the left wheel mirrors the right
    assert not np.allclose(c.K1, c.K0, rtol=1e-3)
    np.testing.assert_allclose(K[1, [0, 1, 2, 4, 6]], K[0, [0, 1, 2, 4, 6]], rtol=1e-6)
    np.testing.assert_allclose(K[1, [3, 5, 7]], -K[0, [3, 5, 7]], rtol=1e-6)


@pytest.mark.parametrize("name", ["lqr", "pathak"])
def test_anti_windup_holds_the_integrators_inside_their_bounds(name):
    """A robot held 3 mm behind and 0.01 rad off the goal (the integrators integrate, the torques
    stay within τ_max) for 20 s of calls, from integrators just inside either bound: they never leave
    their bounds; while a wheel's command exceeds τ_max they do not move."""
    c = get_controller(name, goal=(0.0, 0.0, 0.0))
    C = c.law_params()
    fn = getattr(KL, KL.LAWS[name][0])
    s = (-0.003, 0.0, 0.01, 0.0, 0.0, 0.0, 0.0)
    b = {"lqr": (C[KL.LI_XIP], C[KL.LI_XIS]), "pathak": (C[KL.PN_XIT], C[KL.PN_XIV])}[name]
    for sign in (1.0, -1.0):
        Z = (0.0, sign * 0.999 * b[0], sign * 0.999 * b[1]) + (0.0,) * 9
        for k in range(1, 4001):
            Z = fn(0.005 * k, *s, C, Z)[2:]
            assert abs(Z[1]) <= b[0] and abs(Z[2]) <= b[1]
    # saturated: a tilt and tilt rate that ask for more than τ_max; the integrators hold
    Z = (0.0, 0.5 * b[0], 0.5 * b[1]) + (0.0,) * 9
    out = fn(0.005, -0.05, 0.0, 0.1, 0.5, 10.0, 0.0, 0.0, C, Z)
    assert max(abs(out[0]), abs(out[1])) == C[KL.LI_TMAX if name == "lqr" else KL.PN_TMAX]
    assert out[3] == Z[1] and out[4] == Z[2]


def test_the_heading_blend_between_its_limits():
    """approach_errors: at the goal the heading error θ̃; far away Astolfi's go-to-pose error
    −cos γ_f (γ_f + h δ_f), the bearing folded so that a goal behind is backed onto."""
    h, eps = 0.3, 0.01
    # at the goal: the heading error, wrapped
    d, e, eth = KL.approach_errors(0.0, 0.0, 0.3, h, eps)
    assert e == 0.0 and eth == pytest.approx(0.3)
    assert KL.approach_errors(0.0, 0.0, 3.5, h, eps)[2] == pytest.approx(3.5 - 2 * np.pi)
    # 100 m straight behind the goal, facing it, heading 0.2 rad off: γ = −0.2, δ = 0
    far = 100.0
    w = far ** 2 / (far ** 2 + eps ** 2)
    _, _, eth = KL.approach_errors(-far, 0.0, 0.2, h, eps)
    assert eth == pytest.approx(-w * np.cos(0.2) * (-0.2 + h * 0.0) + (1 - w) * 0.2, rel=1e-9)
    # 100 m ahead of the goal facing away from it: the goal is straight behind (γ = π folds to 0),
    # so the robot backs onto it without turning
    _, _, eth = KL.approach_errors(far, 0.0, 0.0, h, eps)
    assert abs(eth) < 1e-6
    # abeam (γ = ±π/2): the bearing term fades (cos γ_f = 0)
    _, _, eth = KL.approach_errors(0.0, -far, 0.0, h, eps)
    assert abs(eth) < 1e-6
    # at e = ε the two limits weigh half each
    _, _, eth = KL.approach_errors(-eps, 0.0, 0.2, h, eps)
    assert eth == pytest.approx(0.5 * np.cos(0.2) * 0.2 + 0.5 * 0.2, rel=1e-9)


def test_disturbance_observer_estimates_a_constant_disturbance():
    """disturbance_observer on ẏ = u + w with u = 1, w = −3 (y integrated exactly by hand): after
    2 s at l = 40 ŵ is w and the rate estimate is y; with a clamp of 2 ŵ stays at −2."""
    for wmax, want in ((20.0, -3.0), (2.0, -2.0)):
        y, zr, zw = 0.5, 0.5, 0.0
        for _ in range(2000):
            zr, zw = KL.disturbance_observer(y, zr, zw, 1.0, 1e-3, 40.0, wmax)
            y += 1e-3 * (1.0 - 3.0)
        assert zw == pytest.approx(want, abs=1e-6)
        if wmax > 3.0:
            assert zr == pytest.approx(y, abs=1e-6)


@pytest.mark.parametrize("name", ["lqr", "pathak"])
def test_baselines_succeed_under_realism(name):
    """16 runs of the comparison's random set under Realism(), 25 s, its success rule: lqr and
    pathak reach at least 15 of 16 (lqr with the previous blend radius ε = 5 mm: 12; pathak with
    k1 = 9: 15; lqr-basic and pathak-basic none; docs/baselines.md)."""
    X, G = random_set(16, seed=0)
    r = mipctl.simulate_batch(X, controller=name, goal=G, duration=25.0, realism=mipctl.Realism(), progress=False)
    assert r.success(20.0).sum() >= 15, r.success(20.0)
