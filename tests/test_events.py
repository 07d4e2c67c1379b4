"""Events in the engine: a push (an impulsive jump of the velocities) and a goal change.

The jump against the symbolic derivation, the limit of short force pulses through the ODE and
the momentum balances; the loops (NumPy, compiled row and block, the robot chain) with events;
the events' checks; runs without events unchanged; ``mipctl simulate --events``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

import mipctl
from mipctl._kernels import dynamics as KD
from mipctl.engine.events import event_step

P0 = mipctl.Params.paper()
PV = P0.as_array()
REST = np.zeros(7)


def _mass_matrix(al):
    """M of the kinetic energy of the energy kernel (a quadratic form in the speeds, polarised)."""
    def kin(u):
        return KD.energy(al, u[0], u[1], u[2], PV) - KD.energy(al, 0.0, 0.0, 0.0, PV)
    E = np.eye(3)
    return np.array([[kin(E[i] + E[j]) - kin(E[i]) - kin(E[j]) for j in range(3)] for i in range(3)])


def _pulse(al0, ald0, imp, height, yaw, eps, n=200):
    """(α̇, v, θ̇) after a force pulse of impulse (imp, yaw) over ``eps`` seconds through the ODE
    of the complete model (zero torques) with the generalized force (F h cos α, F, Y)/eps added."""
    y = np.array([al0, ald0, 0.0, 0.0])   # α, α̇, v, θ̇

    def f(y):
        al, ald, v, thd = y
        thdd, vd, aldd = KD.accelerations(al, ald, v, thd, 0.0, 0.0, PV, 1.0)
        Q = np.array([imp * height * math.cos(al), imp, yaw]) / eps
        extra = np.linalg.solve(_mass_matrix(al), Q)
        return np.array([ald, aldd + extra[0], vd + extra[1], thdd + extra[2]])

    dt = eps / n
    for _ in range(n):
        k1 = f(y)
        k2 = f(y + 0.5 * dt * k1)
        k3 = f(y + 0.5 * dt * k2)
        k4 = f(y + dt * k3)
        y = y + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return y[1:] - np.array([ald0, 0.0, 0.0])


def test_jump_is_the_limit_of_short_force_pulses():
    al0, imp, height, yaw = 0.3, 1.5, 0.2, 0.4
    want = np.array(KD.push_jump(al0, imp, height, yaw, PV))
    errs = [np.abs(_pulse(al0, 0.0, imp, height, yaw, eps) - want).max() for eps in (1e-2, 1e-3, 1e-4)]
    assert errs[0] > errs[1] > errs[2]          # converging as the pulse shortens
    assert errs[2] < 1e-3 * np.abs(want).max()   # (first order in the pulse's length)


def test_momentum_balances_of_the_jump():
    """From the physical parameters, not the b-constants: the forward linear momentum plus the
    wheels' spin momentum / R changes by the impulse (the ground's friction impulse is what spins
    the wheels), the angular momentum about the contact line by impulse · (R + h cos α)."""
    M_b, M_w, R, c_z, I_y, I_wa = P0.M_b, P0.M_w, P0.R, P0.c_z, P0.I_y, P0.I_wa
    for al, imp, h in [(0.0, 1.0, c_z), (0.5, -0.8, 0.1), (-0.9, 2.0, 0.0)]:
        d_ald, d_v, d_thd = KD.push_jump(al, imp, h, 0.0, PV)
        c, s = math.cos(al), math.sin(al)
        p_lin = (M_b + 2 * M_w) * d_v + M_b * c_z * c * d_ald
        spin = 2 * I_wa * d_v / R
        assert p_lin + spin / R == pytest.approx(imp, rel=1e-12)
        L_body = M_b * ((R + c_z * c) * (d_v + c_z * c * d_ald) + (c_z * s) * (c_z * s * d_ald)) + I_y * d_ald
        L_wheels = 2 * M_w * R * d_v + spin
        assert L_body + L_wheels == pytest.approx(imp * (R + h * c), rel=1e-12)
        assert d_thd == 0.0


@pytest.mark.parametrize("compiled", [False, True])
def test_push_at_rest_with_zero_torque_gives_the_derived_jump(compiled):
    """Upright at rest under a held zero torque nothing moves until the push at t = 0.1 s; then
    the velocities are the hand-derived jump at α = 0 (b-constants of eq. (3), h = c_z)."""
    b1, b2, b3, b4, b5 = PV[:5]
    imp, yaw = 0.8, 0.3
    T1 = b2 * b3 - b5 * b5
    want = np.array([imp * (b3 * P0.c_z - b5) / T1, imp * (b2 - b5 * P0.c_z) / T1, yaw / b4])
    r = mipctl.simulate(REST, controller=mipctl.HeldTorque(), duration=0.2, compiled=compiled,
                        events=[mipctl.Push(0.1, imp, yaw=yaw)])
    k = event_step(0.1, 1e-3)
    assert k == 100
    np.testing.assert_array_equal(r.states[:k], 0.0)
    np.testing.assert_allclose(r.states[k, 4:], want, rtol=1e-13)
    np.testing.assert_array_equal(r.states[k, :4], 0.0)
    assert r.events == (mipctl.Push(0.1, imp, None, yaw),)


def test_event_step_rule():
    assert [event_step(t, 1e-3) for t in (0.0, 1e-3, 0.0015, 0.1, 0.1000000001)] == [0, 1, 2, 100, 101]
    assert all(event_step(t, 0.01) * 0.01 >= t and (event_step(t, 0.01) - 1) * 0.01 < t
               for t in np.linspace(0.001, 1, 97))


@pytest.mark.parametrize("bad, msg", [
    (lambda: mipctl.Push(-1.0, 1.0), "push.t = -1.0: must be finite and >= 0"),
    (lambda: mipctl.Push(0.1, math.nan), "push.impulse = nan: must be finite"),
    (lambda: mipctl.Push(0.1, 1.0, height=-0.1), "push.height = -0.1: must be finite and >= 0"),
    (lambda: mipctl.Push(0.1, 1.0, yaw=math.inf), "push.yaw = inf: must be finite"),
    (lambda: mipctl.Push(0.1, "a"), "push.impulse = 'a': must be a number"),
    (lambda: mipctl.GoalChange(0.1, (1.0, 2.0)), "goal_change.goal = (1.0, 2.0): must be 3 finite numbers"),
    (lambda: mipctl.GoalChange(math.nan, (1.0, 2.0, 0.0)), "goal_change.t = nan: must be finite and >= 0"),
    (lambda: mipctl.simulate(REST, duration=0.1, events=[mipctl.Push(0.2, 1.0)]),
     "events[0].t = 0.2: must be in [0, duration = 0.1]"),
    (lambda: mipctl.simulate(REST, duration=0.1, events=[mipctl.Push(0.0, 1.0), "push"]),
     "events: must be a list of Push / GoalChange, or a list of one such list per row"),
    (lambda: mipctl.simulate_batch([REST, REST], duration=0.1, events=[[mipctl.Push(0.0, 1.0)]]),
     "events: a list of lists must have one list per row (2), got 1"),
    (lambda: mipctl.simulate(REST, duration=0.1, controller=lambda t, s: (0.0, 0.0),
                             events=[mipctl.GoalChange(0.0, (1, 0, 0))]), "events: a GoalChange needs a built-in"),
    (lambda: mipctl.simulate(REST, duration=0.1, method="adaptive", events=[mipctl.Push(0.0, 1.0)]),
     "events: the adaptive integrator takes none"),
])
def test_bad_events_are_one_line(bad, msg):
    with pytest.raises(mipctl.SimulationError) as exc:
        bad()
    text = str(exc.value)
    assert text.startswith(msg) and "\n" not in text


def test_events_from_json_name_the_entry_and_field():
    from mipctl.engine.events import events_from_json

    ok = events_from_json([{"type": "push", "t": 0.1, "impulse": 1, "height": None, "yaw": 0.2},
                           {"type": "goal", "t": 0.5, "goal": [1, 2, 0.5]}])
    assert ok == [mipctl.Push(0.1, 1.0, None, 0.2), mipctl.GoalChange(0.5, (1.0, 2.0, 0.5))]
    for entry, msg in [({"type": "kick", "t": 0}, "events[0].type = 'kick': must be \"push\" or \"goal\""),
                       ({"type": "push", "t": 0, "impulse": 1, "force": 2}, "events[0].force: not a field"),
                       ({"type": "push", "impulse": 1}, "events[0].t: missing"),
                       ({"type": "push", "t": 0, "impulse": "1"}, "events[0].impulse = '1': must be a number"),
                       ({"type": "goal", "t": 0, "goal": [1, 2]}, "events[0]: goal_change.goal = [1, 2]: must be 3"),
                       ({"type": "push", "t": -1, "impulse": 1}, "events[0]: push.t = -1: must be finite"),
                       ([1, 2], "events[0]: must be an object")]:
        with pytest.raises(mipctl.SimulationError, match=None) as exc:
            events_from_json([entry])
        assert str(exc.value).startswith(msg), str(exc.value)


SAVED = Path(__file__).parent / "data" / "no_events_main.npz"
X0 = np.array([0.3, -0.2, 0.4, 0.05, 0.0, 0.1, 0.0])


def test_runs_without_events_are_unchanged():
    """Bit for bit the numbers of the same runs saved before events existed (tests/data)."""
    saved = np.load(SAVED)
    r = mipctl.simulate(X0, controller="posture", goal=(0.1, 0.2, 0.3), duration=1.0, events=[])
    np.testing.assert_array_equal(r.states, saved["single"])
    assert "events" not in r.meta and r.events == ()
    b = mipctl.simulate_batch(np.stack([X0, X0 * 0.5, -X0]), controller="posture", goal=(0.1, 0.2, 0.3),
                              duration=1.0, realism=mipctl.Realism(seed=3))
    np.testing.assert_array_equal(b.final_states, saved["batch_final"])
    np.testing.assert_array_equal(b.peak_alpha, saved["batch_peak"])
    n = mipctl.simulate(X0, controller="lqr", duration=0.5, compiled=False)
    np.testing.assert_array_equal(n.states, saved["numpy"])
    rb = mipctl.simulate(X0 * 0.2, controller="posture", realism="robot", duration=0.5)
    np.testing.assert_array_equal(rb.states, saved["robot"])
    rbb = mipctl.simulate_batch(np.stack([X0 * 0.2, X0 * 0.1]), controller="posture", realism="robot", duration=0.5)
    np.testing.assert_array_equal(rbb.final_states, saved["robot_batch_final"])


EVENTS = [[mipctl.Push(0.2, 0.5), mipctl.GoalChange(0.5, (0.3, 0.1, 0.2)), mipctl.Push(1.0, -0.3, height=0.1, yaw=0.2)],
          [],
          [mipctl.GoalChange(0.0, (-0.2, 0.0, 0.0)), mipctl.Push(0.3, 0.4), mipctl.Push(0.3, -0.1)]]
RUN = dict(controller="posture", duration=4.0, control_period=0.01)


def test_compiled_equals_numpy_with_events_and_the_new_goal_is_reached():
    """Several events per row, different per row: the compiled block (batch) and row (single
    run) loops = the NumPy loop; the controller reaches the goal of the GoalChange, which the
    metrics then measure against."""
    X = np.zeros((3, 7))
    ref = mipctl.simulate_batch(X, events=EVENTS, compiled=False, **RUN)
    blk = mipctl.simulate_batch(X, events=EVENTS, **RUN)
    np.testing.assert_allclose(blk.final_states, ref.final_states, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(blk.t_settle_pose, ref.t_settle_pose)
    one = mipctl.simulate(X[0], events=EVENTS[0], **RUN)
    np.testing.assert_allclose(one.final_state, ref.final_states[0], rtol=0, atol=1e-12)
    assert ref.meta["events"][0][1] == {"type": "goal", "t": 0.5, "goal": [0.3, 0.1, 0.2]}
    assert blk.events[2] == tuple(EVENTS[2]) and one.events == tuple(EVENTS[0])
    np.testing.assert_array_equal(ref.goals[0], (0.3, 0.1, 0.2))
    for i, goal in ((0, (0.3, 0.1, 0.2)), (1, (0.0, 0.0, 0.0)), (2, (-0.2, 0.0, 0.0))):
        assert np.abs(ref.final_states[i, :3] - goal).max() < 1e-2, i
    assert (ref.final_pos_err < 1e-2).all() and np.isfinite(ref.t_settle_pose).all()
    # the pushes happened: without them row 0 tilts otherwise on its way
    assert ref.peak_alpha[0] != mipctl.simulate(X[0], events=EVENTS[0][1:2], compiled=False, **RUN).metrics[
        "peak_alpha"]


def test_cli_simulate_events_good_and_bad_files(tmp_path, capsys):
    from mipctl.cli import main

    good = tmp_path / "ev.json"
    good.write_text(json.dumps([{"type": "push", "t": 0.1, "impulse": 0.5, "height": None, "yaw": 0.1},
                                {"type": "goal", "t": 0.2, "goal": [0.05, 0.0, 0.0]}]))
    out = tmp_path / "run.npz"
    assert main(["simulate", "--controller", "posture", "--duration", "0.5", "--x0", "0,0,0,0,0,0,0",
                 "--events", str(good), "--out", str(out)]) == 0
    run = mipctl.Result.load(out)
    assert run.events == (mipctl.Push(0.1, 0.5, None, 0.1), mipctl.GoalChange(0.2, (0.05, 0.0, 0.0)))
    dv = np.diff(run.states[98:101, 5])   # the jump at step 100
    assert abs(dv[1]) > 10 * abs(dv[0]) and abs(dv[1]) > 0.05
    capsys.readouterr()
    bad = {"[{\"type\": \"push\", \"t\": 0.1, \"impulse\": 1, \"force\": 2}]": "events[0].force: not a field",
           "[{\"type\": \"push\", \"t\": 0.1, \"impulse\": NaN}]": "events[0]: push.impulse = nan: must be finite",
           "[{\"type\": \"goal\", \"t\": 0.7, \"goal\": [0, 0, 0]}]": "events[0].t = 0.7: must be in [0, duration",
           "[{\"type\": \"kick\", \"t\": 0.1}]": "events[0].type = 'kick'",
           "{\"type\": \"push\"}": "events: must be a JSON list",
           "[{\"type\": \"push\", \"t\": 0.1,": "not JSON"}
    for i, (text, msg) in enumerate(bad.items()):
        f = tmp_path / f"bad{i}.json"
        f.write_text(text)
        assert main(["simulate", "--controller", "posture", "--duration", "0.5", "--events", str(f)]) == 2
        err = capsys.readouterr().err.strip()
        assert msg in err and str(f) in err and "\n" not in err, err
    assert main(["simulate", "--duration", "0.5", "--events", str(tmp_path / "missing.json")]) == 2
    assert "missing.json" in capsys.readouterr().err


def test_largest_survived_by_hand():
    """Survival up to 3.217 N s: the grid brackets [2, 4]; k-section with 7 points: [3, 3.25],
    then [3.1875, 3.21875], which is within 1 % of 3.1875 — three batches."""
    from mipctl.compare_scenarios import largest_survived

    calls = []

    def survives(x):
        calls.append(len(x))
        return np.asarray(x) <= 3.217

    assert largest_survived(survives, (0.25, 0.5, 1.0, 2.0, 4.0, 8.0), 0.01, 7) == (3.1875, 3.21875, 3)
    assert calls == [6, 7, 7]
    assert largest_survived(lambda x: np.asarray(x) <= 0.1, (0.25, 0.5), 0.01, 7) == (0.0, 0.25, 1)
    assert largest_survived(lambda x: np.asarray(x) <= 9.0, (0.25, 0.5), 0.01, 7) == (0.5, math.inf, 1)


def test_push_recovery_real_case():
    """posture, nominal, a short scenario: the impulse found survives, the failure found within
    5 % above it does not (each checked by a run of its own)."""
    from mipctl.compare_scenarios import push_recovery

    sc = {"t": 0.1, "horizon": 3.0, "pos_m": 0.05, "ang_deg": 5.0, "grid": (1.0, 2.0, 4.0, 8.0), "rel": 0.05,
          "points": 3}
    got = push_recovery("posture", "nominal", sc)
    j = got["impulse_Ns"]
    assert 1.0 <= j < got["fails_Ns"] <= 1.05 * j and not got["at_grid_max"] and got["batches"] >= 2

    def survived(imp):
        r = mipctl.simulate(REST, controller="posture", duration=3.0, events=[mipctl.Push(0.1, imp)])
        return r.status == "ok" and r.metrics["final_pos_err"] <= 0.05 and np.degrees(
            r.metrics["final_ang_err"]) <= 5.0

    assert survived(j) and not survived(got["fails_Ns"])


def test_robot_chain_with_events_compiled_follows_numpy():
    """realism="robot": a push acts on the true plant (the on-board estimate learns of it from
    the sensors), a goal change reaches the on-board law; the compiled loop follows the NumPy path
    (the fast build, as tests/test_robot_loop.py holds it: 1e-9 until a quantised reading flips,
    which this short run does not reach; a push or goal change misplaced by one step is 1e-3 off).
    The exact build's bit-equality without events: tests/test_robot_loop.py."""
    ev = [mipctl.Push(0.1, 0.4, height=0.05, yaw=0.05), mipctl.GoalChange(0.2, (0.05, 0.02, 0.1))]
    kw = dict(controller="posture", realism="robot", duration=0.4, events=ev)
    a = mipctl.simulate(REST, **kw)
    b = mipctl.simulate(REST, compiled=False, **kw)
    assert a.meta["engine"] == "compiled-fast" and b.meta["engine"] == "numpy"
    np.testing.assert_allclose(a.states, b.states, rtol=0, atol=1e-9)
    np.testing.assert_allclose(a.estimates, b.estimates, rtol=0, atol=1e-9)
    k = event_step(0.1, 1e-3)
    assert a.states[k, 5] - a.states[k - 1, 5] > 0.05          # the true plant jumped at once
    assert abs(a.estimates[k, 5] - a.estimates[k - 1, 5]) < 0.05   # the estimate did not (yet)
    assert a.metrics["final_pos_err"] == pytest.approx(math.hypot(*(a.final_state[:2] - (0.05, 0.02))))
