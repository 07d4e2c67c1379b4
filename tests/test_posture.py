"""The posture controller (controllers/posture.py): reaches goal poses on the complete model
within the limits, its kinematic law is Aicardi's (checked against the Lyapunov identity),
its design model is consistent with the kernels, and it is vectorised."""

import math

import numpy as np
import pytest

import mipctl
from mipctl.compare import TOL_ANG, TOL_POS, random_set
from mipctl.controllers import get_controller
from mipctl.controllers.common import polar_goal_coordinates, wrap_angle
from mipctl.controllers.posture import PostureController, pitch_velocity_model, speed_profile


def test_paper_x0_reaches_origin_within_limits():
    res = mipctl.simulate(mipctl.PAPER_X0, model="full", controller="posture", duration=12.0)
    assert res.status == "ok"
    s = res.states
    e = np.hypot(s[:, 0], s[:, 1])
    ang = np.abs(wrap_angle(s[:, 2]))
    last = res.t >= 10.0                       # settled by 10 s and staying there
    assert np.all(e[last] < TOL_POS) and np.all(ang[last] < TOL_ANG)
    assert np.max(np.abs(res.torques)) <= 1.5
    assert np.max(np.abs(s[:, 3])) <= 0.35
    # smooth: torque total variation of a few N m, not chattering
    assert np.max(np.sum(np.abs(np.diff(res.torques, axis=0)), axis=0)) < 5.0


def test_random_poses_batch_matches_single_runs():
    x0, goals = random_set(6, seed=1)
    r = mipctl.simulate_batch(x0, controller="posture", goal=goals, duration=12.5, mode="trajectories",
                              record_every=1)
    assert r.success(11.0).all()                 # within 1 cm and 1° from t <= 11 s to 12.5 s
    assert np.all(r.peak_torque <= 1.5) and np.all(r.peak_alpha <= 0.35)
    # against the recorded trajectories (an independent computation of the success rule)
    e = np.hypot(r.states[:, :, 0] - goals[:, 0:1], r.states[:, :, 1] - goals[:, 1:2])
    ang = np.abs(wrap_angle(r.states[:, :, 2] - goals[:, 2:3]))
    late = r.t >= 11.0
    assert np.all(e[:, late] < TOL_POS) and np.all(ang[:, late] < TOL_ANG)
    # row 0 = mipctl.simulate
    res = mipctl.simulate(x0[0], controller="posture", goal=tuple(goals[0]), duration=2.0)
    np.testing.assert_allclose(r.states[0, : len(res.t)], res.states, atol=1e-9)


def test_vectorised_equals_row_by_row():
    rng = np.random.default_rng(0)
    S = rng.uniform(-1, 1, (5, 7))
    S[:, 3] *= 0.3
    c = PostureController(goal=(0.5, -1.0, 2.0))
    batch = c(0.0, S)
    rows = []
    for s in S:
        c.reset()
        rows.append(c(0.0, s))
    np.testing.assert_allclose(batch, np.array(rows), rtol=1e-12, atol=1e-12)
    c.reset()
    assert c(0.0, S.reshape(5, 1, 7)).shape == (5, 1, 2)


def test_kinematic_law_is_aicardi_lyapunov_identity():
    """Pure Aicardi (eps = 0, forward only): along the unicycle kinematics driven by (v_d, ω_d),
    d/dt ½(γ² + hδ²) = −σ k_γ γ² exactly (σ = the joint speed scaling)."""
    g = dict(eps=0.0, kappa=0.0, l_pose=0.0, l_dob=0.0)
    c = PostureController(**g)
    rng = np.random.default_rng(1)
    S = np.zeros((200, 7))
    S[:, 0:2] = rng.uniform(-4, 4, (200, 2))
    S[:, 2] = rng.uniform(-np.pi, np.pi, 200)
    v, w, d = c.references(S)
    e, gam, dlt = polar_goal_coordinates(S[:, 0], S[:, 1], S[:, 2])
    gdot = -w + v * np.sin(gam) / e
    ddot = v * np.sin(gam) / e
    vdot_ang = gam * gdot + c.gains.h * dlt * ddot
    sigma = v / speed_profile(d, c.k_rho, c.gains.a_max, c.gains.v_max)   # the common scaling
    assert np.all((sigma > 0) & (sigma <= 1))
    np.testing.assert_allclose(vdot_ang, -sigma * c.gains.k_gamma * gam**2, atol=1e-9)
    # and the distance part: ė = −v cosγ has the sign of −e·cos²γ
    assert np.all(-v * np.cos(gam) <= 1e-12)
    np.testing.assert_allclose(d, e * np.cos(gam), atol=1e-12)


def test_backward_blend_and_handover():
    c = PostureController()
    # goal straight behind: the robot backs up (v_d < 0) without turning (ω_d ≈ 0)
    v, w, _ = c.references(np.array([1.0, 0, 0, 0, 0, 0, 0]))
    assert v < -0.5 and abs(w) < 1e-6
    # at the goal position with a heading error: pure heading regulation, no translation
    v, w, _ = c.references(np.array([0, 0, 0.3, 0, 0, 0, 0]))
    assert v == 0.0 and w == pytest.approx(-c.gains.k_theta * 0.3, rel=1e-3)


def test_design_model_matches_kernels():
    p = mipctl.Params.paper()
    A_l, B_l = pitch_velocity_model(p)
    # rebuild from the full model: apply the PFL torque for a small (α, u2) and differentiate
    m = mipctl.FullModel(p)
    h = 1e-6
    for al, u2, col in ((h, 0.0, "al"), (0.0, h, "u")):
        s = np.array([0, 0, 0, al, 0, 0, 0.0])
        tau = mipctl.torques_from_inputs(s, [0.0, u2], p, model="full")
        f = m.derivative(s, tau)
        if col == "al":
            assert f[4] == pytest.approx(0.0, abs=1e-9)           # α̈ = u2 = 0
            assert f[5] / h == pytest.approx(A_l[0, 1], rel=1e-5)
        else:
            assert f[4] / h == pytest.approx(1.0, rel=1e-6)
            assert f[5] / h == pytest.approx(B_l[0, 0], rel=1e-5)
    c = PostureController()
    A4, B4 = c.design_model
    assert np.all(np.linalg.eigvals(A4 - B4 @ c.K_lqr[None, :]).real < -1.0)
    assert c.k_rho == pytest.approx(c.K_lqr[0] / c.K_lqr[1])


def test_speed_profile():
    d = np.linspace(-10, 10, 2001)
    v = speed_profile(d, 1.3, 0.6, 1.5)
    assert np.all(np.diff(v) > 0) and np.all(np.abs(v) < 1.5)
    dv = np.gradient(v, d)
    assert np.max(np.abs(v * dv)) <= 0.6 + 1e-3           # braking demand ≤ a_max


def test_registry_gains_and_errors():
    c = get_controller("posture", params=mipctl.Params.paper(), goal=(1, 2, 3), gains={"k_gamma": 5.0})
    assert isinstance(c, PostureController) and c.gains.k_gamma == 5.0
    assert c.describe()["switching"] is False
    with pytest.raises(mipctl.controllers.ControllerError, match="posture gain 'bogus'"):
        PostureController(bogus=1.0)
    with pytest.raises(ValueError, match="v_max"):
        PostureController(v_max=0.0)
    res = mipctl.simulate(mipctl.PAPER_X0, controller=PostureController(v_max=1.0), duration=0.05)
    assert res.meta["controller"]["gains"]["v_max"] == 1.0
    assert math.isfinite(res.final_state[0])


def test_final_mode_latch_has_hysteresis_and_its_weight_ramps():
    """The kernel's final mode by hand: r_final = 1 cm (left beyond 2 cm), t_final = 0.5 s (weight rate 2 /s)."""
    from mipctl._kernels.laws import posture_controller
    c = PostureController(r_final=0.01, l_pose=0.0)
    C = c.law_params()

    def step(x, m, latch, h=0.1):
        Z = [1.0 - h, x, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, m, latch]
        out = posture_controller(1.0, x, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, C, Z)
        return float(out[12]), float(out[13])

    assert step(0.015, 0.0, 0.0) == (0.0, 0.0)      # between the radii, off: stays off
    assert step(0.005, 0.0, 0.0) == (0.0, 1.0)      # within r_final: on (the weight follows from the next call)
    assert step(0.015, 0.2, 1.0) == (pytest.approx(0.4), 1.0)   # on, between the radii: stays on, m += 0.1 s × 2 /s
    assert step(0.025, 0.9, 1.0) == (1.0, 0.0)      # beyond 2 r_final: off; the weight clamped at 1
    assert step(0.025, 0.3, 0.0) == (pytest.approx(0.1), 0.0)   # off: the weight ramps down
    assert step(0.005, 0.0, 1.0, h=0.0) == (0.0, 1.0)           # called again at the same time: m does not move
    off = PostureController(l_pose=0.0).law_params()            # the default (r_final = 0): never on
    Z = [0.9, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    assert posture_controller(1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, off, Z)[12:] == (0.0, 0.0)


def test_final_mode_holds_the_heading_where_the_blended_law_starts_a_parking_manoeuvre():
    """At rest 8 mm beside the goal, on the goal heading (as after a fix moved the estimate sideways): the blended
    law (default) turns toward the goal, tens of degrees off; the final mode (r_final = 1 cm) holds the heading and
    the position.  Nominal plant, compiled batch (one row each); the final-mode row = the NumPy path."""
    x0 = np.array([[0.0, 0.008, 0.0, 0, 0, 0, 0]] * 2)
    ctrl = [PostureController(), PostureController(r_final=0.01)]
    b = mipctl.simulate_batch(x0, controller=ctrl, duration=3.0, mode="trajectories", record_every=10)
    head = np.degrees(np.abs(wrap_angle(b.states[:, :, 2])))
    dist = np.hypot(b.states[:, :, 0], b.states[:, :, 1])
    assert head[0].max() > 10.0                          # the blended law: a parking manoeuvre
    assert head[1].max() < 0.5 and dist[1].max() < 0.0085  # the final mode: heading and position held
    n = mipctl.simulate(x0[1], controller=ctrl[1], duration=1.0, compiled=False)
    np.testing.assert_allclose(n.states[::10], b.states[1, : len(n.t[::10])], atol=1e-9)


def test_final_mode_gains_are_checked_and_described():
    assert PostureController().describe()["switching"] is False
    d = PostureController(r_final=0.02).describe()
    assert d["switching"] is True and d["gains"]["r_final"] == 0.02
    assert "final mode (weight, latch)" in d["internal_state"]
    with pytest.raises(mipctl.ControllerError, match=r"^final_hysteresis = 1.0: must be > 1"):
        PostureController(r_final=0.01, final_hysteresis=1.0)
    with pytest.raises(mipctl.ControllerError, match=r"^r_final = -0.01: must be finite and >= 0"):
        PostureController(r_final=-0.01)
    with pytest.raises(mipctl.ControllerError, match=r"^t_final = 0.0: must be finite and > 0"):
        PostureController(t_final=0.0)
