"""NMPC baseline (controller "nmpc"): the CasADi model against NumPy, the 180° turn that the
1 − cos θ cost never started, soft state bounds, one solve per Ts, the missing-CasADi error."""

import sys

import numpy as np
import pytest

import mipctl


def test_nmpc_needs_casadi(monkeypatch):
    from mipctl.controllers import nmpc

    monkeypatch.setitem(sys.modules, "casadi", None)
    with pytest.raises(ImportError, match="pip install casadi"):
        nmpc.NMPCController()


def test_symbolic_rk4_is_the_numpy_rk4(params):
    pytest.importorskip("casadi")
    from mipctl.symbolic import symbolic_model, symbolic_rk4
    from mipctl.integrators import rk4_step

    F = symbolic_rk4(symbolic_model(params), 3, inner=True)
    s, u, h = np.array([0.2, -0.1, 0.5, 0.2, -0.4, 0.8, 1.1]), np.array([0.3, -0.7]), 0.09
    end, mids = F(s, u, h)
    ref = s
    f = mipctl.FullModel(params).derivative
    for j in range(3):
        ref = rk4_step(f, ref, u, h / 3)
        got = np.asarray(end).ravel() if j == 2 else np.asarray(mids)[:, j]
        np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-14)


def test_turn_180_from_rest_without_a_planner():
    pytest.importorskip("casadi")
    from mipctl.controllers.nmpc import NMPCController

    c = NMPCController(goal=(0.0, 0.0, 0.0), warm_start="none", N=12, n_short=6)
    res = mipctl.simulate([0, 0, np.pi, 0, 0, 0, 0], controller=c, duration=2.5, control_period=0.005)
    assert res.status == "ok"
    th = np.remainder(res.final_state[2] + np.pi, 2 * np.pi) - np.pi
    assert abs(th) < np.radians(1.0) and np.hypot(*res.final_state[:2]) < 1e-3
    assert np.max(np.abs(res.torques)) <= 1.5 + 1e-9
    assert np.max(np.abs(res.states[:, 6])) < 3.0 * 1.05               # the yaw-rate bound
    assert len(c.solve_times) in (25, 26) and c.real_time_factor() > 0  # one solve per Ts


def test_state_beyond_a_bound_stays_feasible():
    pytest.importorskip("casadi")
    from mipctl.controllers.nmpc import NMPCController

    # cold (no warm start) from beyond two bounds: IPOPT needs 60-100 iterations here depending on
    # the machine's floating-point paths (the slacks make it feasible, not fast)
    c = NMPCController(warm_start="none", N=8, n_short=4, max_iter=200)
    c.solve(np.array([0.5, 0.0, 0.0, 0.3, 0.0, 1.55, 0.0]), None)   # |α| > 0.28, v > 1.5
    assert c.last_ok and sum(c.statuses.values()) == 1
    with pytest.raises(ValueError, match="warm_start"):
        NMPCController(warm_start="posture")
    with pytest.raises(ValueError, match="n_short"):
        NMPCController(N=4, n_short=6)
