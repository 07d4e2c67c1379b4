"""Unit tests of mipctl.metrics on synthetic trajectories with known answers."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from mipctl import metrics as M


def straight_approach(v=0.5, x0=-5.003, T=20.0, dt=0.01, overshoot=False):
    """The robot drives along the x axis toward the origin at speed v (heading 0), stopping at
    the origin (or driving through it with ``overshoot``)."""
    t = np.arange(0.0, T + dt / 2, dt)
    x = x0 + v * t
    if not overshoot:
        x = np.minimum(x, 0.0)
    s = np.zeros((t.size, 7))
    s[:, 0] = x
    s[:, 5] = np.where(x < 0.0, v, 0.0) if not overshoot else v
    return t, s


def test_first_entry_and_settle_on_straight_line():
    t, s = straight_approach()
    d = M.distance(s)
    # |x| = 5 - 0.5 t < 0.05  <=>  t > 9.9 s; the first sample strictly after that is 9.91 s
    assert M.first_entry_time(t, d, 0.05) == pytest.approx(9.91, abs=1e-9)
    assert M.settle_time(t, d, 0.05) == pytest.approx(9.91, abs=1e-9)
    assert M.first_entry_time(t, d, 0.01) == pytest.approx(9.99, abs=1e-9)
    assert M.first_entry_time(t, d, 1e-9) == pytest.approx(10.01, abs=1e-9)
    assert M.first_entry_time(t, d, -1.0) is None


def test_settle_differs_from_first_entry_when_passing_through():
    t, s = straight_approach(overshoot=True)
    d = M.distance(s)
    assert M.first_entry_time(t, d, 0.05) == pytest.approx(9.91, abs=1e-9)
    assert M.settle_time(t, d, 0.05) is None            # it drives out again
    # below throughout -> the first time; below only at the very end -> rejected by min_hold
    assert M.settle_time(t, np.zeros_like(t), 1.0) == 0.0
    late = np.where(t > 19.95, 0.0, 1.0)
    assert M.settle_time(t, late, 0.5) == pytest.approx(19.96)
    assert M.settle_time(t, late, 0.5, min_hold=1.0) is None


def test_wrap_and_heading_error():
    """One wrap convention, [−π, π), for the metrics and the loop's kernels: equal at ±π."""
    from mipctl._kernels.laws import wrap_angle as kernel_wrap

    assert M.wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    assert M.wrap_angle(-math.pi) == -math.pi and M.wrap_angle(math.pi) == -math.pi   # [−π, π)
    edges = np.array([-math.pi, math.pi, 3 * math.pi, -3 * math.pi, np.nextafter(math.pi, 0), 0.0, -0.0])
    assert np.array_equal(M.wrap_angle(edges), kernel_wrap(edges))
    assert M.heading_error(2 * math.pi + 0.1, 0.0) == pytest.approx(0.1)
    assert M.heading_error(0.1, 2 * math.pi - 0.1) == pytest.approx(0.2)


def test_line_error_modulo_pi_and_align_time():
    # robot at (3, 3): the line through the target has direction π/4; facing away or toward is aligned
    s = np.zeros((3, 7))
    s[:, 0] = s[:, 1] = 3.0
    s[:, 2] = [math.pi / 4, math.pi / 4 + math.pi, 0.0]
    e = M.line_error(s)
    assert e[0] == pytest.approx(0.0, abs=1e-12)
    assert e[1] == pytest.approx(0.0, abs=1e-12)
    assert e[2] == pytest.approx(-math.pi / 4)
    # heading converging exponentially to the line: e(t) = 0.5 exp(-t) < 0.01 from t = ln 50
    t = np.arange(0.0, 20.0, 0.001)
    s = np.zeros((t.size, 7))
    s[:, 0] = s[:, 1] = 3.0
    s[:, 2] = math.pi / 4 + 0.5 * np.exp(-t)
    # z3 = x sinθ − y cosθ = 3√2 sin(e): |z3| < 0.01 needs e < asin(0.01/(3√2)); that is the binding one
    e_lim = math.asin(0.01 / (3 * math.sqrt(2)))
    expected = math.log(0.5 / e_lim)
    assert M.align_time(t, s) == pytest.approx(expected, abs=2e-3)


def test_residual_motion_of_a_known_oscillation():
    t = np.linspace(0.0, 100.0, 100001)
    A, w = 0.02, math.pi / 2  # period 4 s: the 20 s window holds five periods
    s = np.zeros((t.size, 7))
    s[:, 1] = A * np.sin(w * t)           # oscillation along y with heading π/2
    s[:, 2] = math.pi / 2
    s[:, 5] = A * w * np.cos(w * t)
    s[:, 3] = 1e-3 * np.sin(w * t)
    r = M.residual_motion(t, s, fraction=0.2)
    assert r["window_start"] == pytest.approx(80.0)
    assert r["amplitude"] == pytest.approx(A, rel=1e-6)
    assert r["z2_amplitude"] == pytest.approx(A, rel=1e-6)
    assert r["speed_max"] == pytest.approx(A * w, rel=1e-6)
    assert r["speed_rms"] == pytest.approx(A * w / math.sqrt(2), rel=2e-3)
    assert r["alpha_max"] == pytest.approx(1e-3, rel=1e-6)
    assert r["heading_span"] == 0.0


def test_peaks_variation_and_switches():
    x = np.array([0.0, 1.0, -2.0, np.nan, 1.0])
    assert M.peak_abs(x) == 2.0
    assert M.total_variation(x) == pytest.approx(1 + 3 + 3)
    assert M.peak_abs([np.nan]) is None
    assert M.count_sign_changes([1, 0, -1, -2, 3, 0, 3]) == 2
    # k5 sign(z2) + k6 sign(z5): from (+,+) to (+,−) to (−,−) to (−,+)
    assert M.relay_switches([1, 1, -1, -1], [1, -1, -1, 1], 0.001, 0.001) == 3
    assert M.relay_switches([1, 1, 1], [1, 1, 1], 0.001, 0.001) == 0


def test_summarize_on_a_synthetic_result():
    t, s = straight_approach(v=0.5, x0=-5.003, T=40.0)
    s[:, 2] = 0.3  # heading error against θ_d = 0 at the end
    tau = np.column_stack([np.sin(t), -0.5 * np.ones_like(t)])
    res = SimpleNamespace(t=t, states=s, torques=tau, status="ok", t_end=40.0,
                          meta={"controller": {"goal": [0.0, 0.0, 0.0],
                                               "gains": {"k1": 1, "k2": 1, "k3": 1, "k4": 1,
                                                         "k5": 0.001, "k6": 0.001}}})
    m = M.summarize(res)
    assert m["t_first_5cm"] == pytest.approx(9.91)
    assert m["t_stay_5cm"] == pytest.approx(9.91)
    assert m["final_position_error"] == 0.0
    assert m["final_heading_error"] == pytest.approx(0.3)
    assert m["initial_distance"] == pytest.approx(5.003)
    assert m["peak_tau_r"] == pytest.approx(1.0, abs=1e-4)
    assert m["peak_tau_l"] == 0.5
    assert m["residual"]["speed_max"] == 0.0
    assert m["residual"]["amplitude"] == 0.0
    with pytest.raises(ValueError, match="unknown threshold"):
        M.summarize(res, nearr=0.1)


def test_summarize_goal_frame():
    # the same approach, shifted to a goal at (1, 2): same crossing times
    t, s = straight_approach()
    s[:, 0] += 1.0
    s[:, 1] += 2.0
    res = SimpleNamespace(t=t, states=s, torques=np.zeros((t.size, 2)), status="ok", t_end=t[-1], meta={})
    m = M.summarize(res, goal=(1.0, 2.0, 0.0))
    assert m["t_first_5cm"] == pytest.approx(9.91)
    assert m["goal"] == [1.0, 2.0, 0.0]


def test_settled_oscillation_after_arrival():
    # straight approach at 0.5 m/s to t = 10 s, then an oscillation of amplitude 0.02 m about the goal
    t = np.arange(0.0, 200.0, 0.01)
    x = np.where(t < 10.0, -5.0 + 0.5 * t, 0.02 * np.sin(2 * np.pi * (t - 10.0) / 8.0))
    x = np.where((t >= 10.0) & (t < 12.0), 0.04 * np.sin(2 * np.pi * (t - 10.0) / 8.0), x)  # overshoot on arrival
    s = np.zeros((t.size, 7))
    s[:, 0] = x
    s[:, 5] = np.gradient(x, t)
    res = SimpleNamespace(t=t, states=s, torques=np.zeros((t.size, 2)), status="ok", t_end=t[-1], meta={})
    m = M.summarize(res)
    assert m["t_first_5cm"] == pytest.approx(9.91, abs=0.011)
    assert m["max_distance_after_5cm"] == pytest.approx(0.05, abs=1e-3)  # includes the arrival itself
    assert m["settled_window_start"] == pytest.approx(m["t_first_5cm"] + 0.5 * (t[-1] - m["t_first_5cm"]), abs=0.011)
    assert m["settled_amplitude"] == pytest.approx(0.02, rel=1e-3)
    assert m["settled_speed_max"] == pytest.approx(0.02 * 2 * np.pi / 8.0, rel=1e-3)
    assert m["t_stay_5cm"] == pytest.approx(m["t_first_5cm"])
    assert m["t_stay_1cm"] is None
