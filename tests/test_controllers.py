"""The paper's laws (16), (17), (24), (27), (28) and the goal frame."""

import math

import numpy as np
import pytest

from mipctl import PaperController, PaperGains, inputs_from_torques
from mipctl import _kernels as K

from conftest import random_states


def test_theta_ref_is_single_argument_arctangent(rng):
    x = rng.uniform(-5, 5, 1000)
    y = rng.uniform(-5, 5, 1000)
    np.testing.assert_allclose(K.theta_ref(x, y), np.arctan(y / x), rtol=0, atol=1e-15)
    assert K.theta_ref(0.0, 0.0) == 0.0  # (16) at the origin


def test_laws_by_stage(params, rng):
    k = dict(k1=1.3, k2=0.7, k3=2.0, k4=1.1, k5=0.3, k6=0.2)
    s = random_states(rng, 100)
    z2 = s[:, 0] * np.cos(s[:, 2]) + s[:, 1] * np.sin(s[:, 2])
    u1 = -1.3 * (s[:, 2] - np.arctan(s[:, 1] / s[:, 0])) - 0.7 * s[:, 6]
    u2_17 = -2.0 * s[:, 3] - 1.1 * s[:, 4]
    u2_24 = u2_17 - 0.3 * np.sign(z2)
    u2_28 = u2_24 - 0.2 * np.sign(s[:, 5])
    for stage, u2 in (("homing", u2_17), ("toward", u2_24), ("integrated", u2_28)):
        c = PaperController(params, gains=k, stage=stage)
        u = c.inputs(0.0, s)
        np.testing.assert_allclose(u[:, 0], u1, atol=1e-12)
        np.testing.assert_allclose(u[:, 1], u2, atol=1e-12)
        # the torques realise exactly these inputs on the paper's model (5)
        np.testing.assert_allclose(inputs_from_torques(s, c(0.0, s), params), u, atol=1e-10)


def test_goal_is_a_change_of_frame(params, rng):
    goal = np.array([1.5, -2.0, 0.7])
    c_goal = PaperController(params, goal=goal)
    c0 = PaperController(params)
    s = random_states(rng, 50)
    rel = s.copy()
    cg, sg = np.cos(goal[2]), np.sin(goal[2])
    dx, dy = s[:, 0] - goal[0], s[:, 1] - goal[1]
    rel[:, 0], rel[:, 1], rel[:, 2] = cg * dx + sg * dy, -sg * dx + cg * dy, s[:, 2] - goal[2]
    np.testing.assert_allclose(c_goal(0.0, s), c0(0.0, rel), atol=1e-12)


@pytest.mark.parametrize("name", ["paper", "posture", "lqr", "pathak"])
def test_goal_rows_are_the_controllers_of_those_goals(name, params, rng):
    """A batch's parameter rows (one goal each) are the parameter vectors of controllers built
    for those goals, the goal and its heading's cos and sin at ``GOAL_SLOTS``; a goal heading
    shifted by 2π gives the same torques (not for the paper's law: its z1 = θ is not wrapped, as
    published)."""
    from mipctl._kernels.laws import GOAL_SLOTS
    from mipctl.controllers import get_controller

    G = np.column_stack([rng.uniform(-3, 3, 6), rng.uniform(-3, 3, 6), rng.uniform(-4, 4, 6)])
    ctrl = get_controller(name, params=params)
    rows = ctrl.law_rows(G)
    s = random_states(rng, 1)[0]
    for g, row in zip(G, rows):
        own = get_controller(name, params=params, goal=g)
        np.testing.assert_array_equal(row, own.law_params())
        i, k = GOAL_SLOTS[name]
        np.testing.assert_array_equal(row[i:i + 3], g)
        np.testing.assert_array_equal(row[k:k + 2], [math.cos(g[2]), math.sin(g[2])])
        if name != "paper":
            turned = get_controller(name, params=params, goal=(g[0], g[1], g[2] + 2 * np.pi))
            np.testing.assert_allclose(turned(0.0, s), own(0.0, s), rtol=0, atol=1e-9)


def test_table3_defaults_and_validation():
    g = PaperGains()
    assert g.as_array().tolist() == [1, 1, 1, 1, 0.001, 0.001]
    with pytest.raises(ValueError, match="k3"):
        PaperGains(k3=0.0)
    with pytest.raises(ValueError, match="k5"):
        PaperGains(k5=-1.0)
    with pytest.raises(ValueError, match="stage 'stop'"):
        PaperController(stage="stop")
    with pytest.raises(ValueError, match="goal"):
        PaperController(goal=(1, 2))


def test_homing_aligns_with_line_to_target(params):
    """(17) drives z3 = x sinθ − y cosθ to zero: the robot faces along the line to the target."""
    from mipctl import simulate

    r = simulate([3.0, 2.0, -1.0, 0.05, 0.0, 0.0, 0.0], model="paper",
                 controller=PaperController(params, stage="homing"), duration=25.0, params=params)
    assert r.status == "ok"
    assert abs(r.z[0, 2]) > 1.0 and abs(r.z[-1, 2]) < 1e-3
