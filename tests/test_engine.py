"""The one closed-loop engine: compiled = NumPy for every built-in controller (nominal and under
realism), a single run = a row of a batch, the realism parts against hand-checked behaviour,
per-run randomness, statuses, and input validation."""

import dataclasses
import math
import os
import re
import subprocess
import sys

import numpy as np
import pytest

import mipctl
from mipctl import (PAPER_X0, ClosedLoop, FullModel, HeldTorque, PaperController, Params, Realism,
                    SimulationError, simulate, simulate_batch)
from mipctl.compare import random_set
from mipctl.engine import compiled as CP

LAWS = ["paper", "posture", "lqr", "pathak"]
#: deterministic realism: sampling, delay, torque limit, friction (no noise, no mismatch)
DETERMINISTIC = Realism(noise=None, mismatch=None, delay=0.002)
#: every part, the delay included
FULL = Realism(delay=0.002)


def _set(n, seed=3):
    X, G = random_set(n, seed=seed)
    return X, G


@pytest.mark.parametrize("law", LAWS)
@pytest.mark.parametrize("realism", [None, FULL], ids=["nominal", "realism"])
def test_compiled_equals_numpy(law, realism):
    X, G = _set(9)
    kw = dict(controller=law, duration=1.5, realism=realism)
    c = simulate(X[0], goal=G[0], compiled=True, **kw)
    n = simulate(X[0], goal=G[0], compiled=False, **kw)
    assert c.meta["engine"].startswith("compiled") and n.meta["engine"] == "numpy"
    assert c.status == n.status
    np.testing.assert_allclose(c.states, n.states, rtol=0, atol=1e-9)
    np.testing.assert_allclose(c.torques, n.torques, rtol=0, atol=1e-9)
    bc = simulate_batch(X, goal=G, compiled=True, mode="trajectories", record_every=5, **kw)
    bn = simulate_batch(X, goal=G, compiled=False, mode="trajectories", record_every=5, **kw)
    np.testing.assert_array_equal(bc.status_code, bn.status_code)
    np.testing.assert_allclose(bc.states, bn.states, rtol=0, atol=1e-9, equal_nan=True)
    for k in ("peak_alpha", "peak_torque", "int_tau2", "tv_tau", "t_settle_pose", "t_reach_pose"):
        np.testing.assert_allclose(getattr(bc, k), getattr(bn, k), rtol=0, atol=1e-9, equal_nan=True, err_msg=k)


@pytest.mark.parametrize("law", LAWS)
def test_single_run_equals_batch_row(law):
    """simulate (the fused single-row loop) against a row of simulate_batch (SIMD blocks)."""
    X, G = _set(9, seed=5)
    b = simulate_batch(X, controller=law, goal=G, duration=2.0, realism=DETERMINISTIC, mode="trajectories",
                       record_every=1)
    for i in (0, 4, 8):
        r = simulate(X[i], controller=law, goal=G[i], duration=2.0, realism=DETERMINISTIC)
        assert str(b.status[i]) == r.status
        m = len(r.t)
        np.testing.assert_allclose(b.states[i, :m], r.states, rtol=0, atol=1e-9)
        np.testing.assert_allclose(b.torques[i, :m], r.torques, rtol=0, atol=1e-9)
        for k in ("peak_alpha", "peak_torque", "int_tau2", "tv_tau"):
            assert getattr(b, k)[i] == pytest.approx(r.metrics[k], abs=1e-9), k


@pytest.mark.parametrize("law", ["paper", "posture"])
def test_a_row_does_not_depend_on_its_batch(law):
    """A row's numbers are the same bit for bit in a batch of 70 (two blocks) and in batches of
    1, 3, 10 and 17 rows (blocks computing 16 or 32 lanes), under deterministic realism and
    with the delay's ring buffer: a short block computes fewer lanes, on the same vector code."""
    X, G = _set(70, seed=11)
    kw = dict(controller=law, duration=1.0, realism=DETERMINISTIC, mode="trajectories", record_every=20)
    full = simulate_batch(X, goal=G, run_ids=np.arange(70), **kw)
    for idx in ([0], [5, 6, 7], list(range(60, 70)), list(range(30, 47))):
        sub = simulate_batch(X[idx], goal=G[idx], run_ids=np.array(idx), **kw)
        for k in ("final_states", "states", "torques", "peak_torque", "int_tau2", "tv_tau", "t_end"):
            np.testing.assert_array_equal(getattr(sub, k), getattr(full, k)[idx], err_msg=f"{k} {idx[:2]}")


def test_parallel_equals_serial():
    X, G = _set(130, seed=8)
    a = simulate_batch(X, controller="paper", goal=G, duration=0.3, threads=1)
    b = simulate_batch(X, controller="paper", goal=G, duration=0.3, threads=2)
    np.testing.assert_array_equal(a.final_states, b.final_states)
    assert {"serial", "parallel"} <= CP.law_loop("paper").ready


def test_a_batch_loads_the_other_kernel_only_from_the_cache(monkeypatch):
    """A small batch compiles its serial kernel; the threaded one comes with it only when the
    compile cache holds it (then a later large batch pays nothing), never compiled unasked."""
    X, G = _set(130, seed=8)
    simulate_batch(X, controller="paper", goal=G, duration=0.05, threads=2)   # both kernels in the cache
    loop = CP.law_loop("paper")
    assert CP._cached(loop, "parallel") and CP._cached(loop, "serial")
    fresh = dataclasses.replace(loop, ready=set())
    monkeypatch.setattr(CP, "law_loop", lambda law, name="fast": fresh)
    CP.prepare("paper", "fast", ("serial",), cached_too=("parallel",), quiet=True)
    assert fresh.ready == {"block", "serial", "parallel"}
    fresh.ready.clear()
    monkeypatch.setattr(loop.parallel._cache, "files", lambda: [])    # as if never compiled
    assert not CP._cached(fresh, "parallel")
    CP.prepare("paper", "fast", ("serial",), cached_too=("parallel",), quiet=True)
    assert fresh.ready == {"block", "serial"}


def test_the_robot_builds_share_no_loop_function_with_the_nominal_ones():
    """The nominal loops compile with an 8-lane vectoriser (``mipctl.engine.jit.NOMINAL_VECTORISER``),
    the robot builds with LLVM's own choice: the robot builds hold copies of their own of the
    loop's functions, and share with the nominal ones only the kernels (no loops over lanes,
    compiled with LLVM's own choice in every build)."""
    from numba.core.registry import CPUDispatcher

    nominal = CP.law_loop("posture").block.py_func.__globals__
    robot = CP.law_loop("robot-ekf").block.py_func.__globals__
    both = [k for k, f in nominal.items() if isinstance(f, CPUDispatcher) and robot.get(k) is f]
    assert both, "the kernels are shared"
    for k in both:
        assert nominal[k].py_func.__module__.startswith("mipctl._kernels."), k
    for k in ("deriv_pass", "axpy_pass", "goal_trig_pass", "ld7", "stSS"):
        assert isinstance(robot[k], CPUDispatcher) and robot[k] is not nominal[k], k


_FRESH_OR_CACHED = r"""
import numpy as np, mipctl
from mipctl.compare import random_set
X, G = random_set(130, seed=3)
a = mipctl.simulate_batch(X[:20], controller="lqr", goal=G[:20], duration=0.5, threads=1).final_states
b = mipctl.simulate_batch(X, controller="lqr", goal=G, duration=0.5, threads=2).final_states
c = mipctl.simulate(X[7], controller="lqr", goal=G[7], duration=0.5).states
loop = mipctl.engine.compiled.law_loop("lqr")
misses = sum(sum(getattr(loop, k)._cache_misses.values()) for k in ("row", "rows", "block", "serial", "parallel"))
print(a.tobytes().hex(), b.tobytes().hex(), c.tobytes().hex(), misses)
"""


def test_a_process_that_compiles_runs_the_code_a_process_that_loads_runs(tmp_path):
    """The serial, threaded and fused kernels give the same numbers bit for bit in a process
    that compiles them (an empty numba cache) and in one that loads them from that cache.
    (Their drivers call the block and the row out of line through weak symbols; a process runs
    the first copy it loaded, so both must load the callee first: without that, the two differ
    in the last digits — for this law in the fused run; which law and kernel show it depends on
    the code LLVM makes of each copy.)"""
    env = {**os.environ, "MIPCTL_CACHE_DIR": str(tmp_path / "cache")}
    env.pop("NUMBA_CACHE_DIR", None)
    runs = [subprocess.run([sys.executable, "-c", _FRESH_OR_CACHED], env=env, capture_output=True, text=True,
                           check=True) for _ in range(2)]
    fresh, cached = (r.stdout.split() for r in runs)
    assert int(fresh[3]) > 0 and int(cached[3]) == 0   # compiled, then loaded (every kernel)
    # LLVM prints no remark (a loop left scalar at a forced width)
    assert "remark" not in runs[0].stderr, runs[0].stderr
    for what, x, y in zip(("serial", "threaded", "fused"), fresh, cached):
        assert x == y, what


def test_noise_depends_on_seed_and_run_id_only():
    R = Realism(noise=0.01, mismatch=0.2, sampling=0.005, friction=None, saturation=None, seed=11)
    X, G = _set(12, seed=2)
    whole = simulate_batch(X, controller="posture", goal=G, duration=0.5, realism=R)
    part = simulate_batch(X[5:9], controller="posture", goal=G[5:9], duration=0.5, realism=R, run_ids=range(5, 9))
    # (fused rows and SIMD blocks round differently: equal to 1e-12)
    np.testing.assert_allclose(part.final_states, whole.final_states[5:9], rtol=0, atol=1e-12)
    other_ids = simulate_batch(X[5:9], controller="posture", goal=G[5:9], duration=0.5, realism=R)
    assert np.abs(other_ids.final_states - whole.final_states[5:9]).max() > 1e-6
    # a single run is run id 0
    one = simulate(X[0], controller="posture", goal=G[0], duration=0.5, realism=R)
    np.testing.assert_allclose(one.final_state, whole.final_states[0], rtol=0, atol=1e-9)


def test_mismatch_draw_is_the_plant_of_the_run():
    """A run under realism.mismatch = the same run on a FullModel built with the drawn parameters."""
    R = Realism.ideal().replace(mismatch=0.2, seed=4)
    x0, goal = (0.5, -0.5, 0.2, 0.05, 0.0, 0.1, 0.0), (0.0, 0.0, 0.0)
    b = simulate_batch([x0] * 3, controller="posture", goal=goal, duration=1.0, realism=R)
    for i in range(3):
        p = R.plant_params(Params.paper(), [i])[0]
        assert p != Params.paper()
        ref = simulate(x0, model=FullModel(p), controller=mipctl.PostureController(), duration=1.0)
        np.testing.assert_allclose(b.final_states[i], ref.final_state, rtol=0, atol=1e-9)


@pytest.mark.parametrize("compiled", [True, False])
def test_delay_and_saturation_by_hand(compiled):
    """A held torque of 2 N m, limited to 1.5, sampled every 5 ms and delayed 7 ms: zero until
    t = 7 ms, then 1.5 (the first sample, taken at 0, arrives at 7 ms)."""
    R = Realism.ideal().replace(sampling=0.005, delay=0.007, saturation=1.5)
    r = simulate([0.0] * 7, controller=HeldTorque((2.0, -3.0)), duration=0.02, realism=R, compiled=compiled)
    k = np.rint(r.t / 1e-3).astype(int)
    assert np.all(r.torques[k < 7] == 0.0)
    np.testing.assert_array_equal(r.torques[k >= 7], np.tile([1.5, -1.5], (int((k >= 7).sum()), 1)))
    assert r.metrics["peak_torque"] == 1.5


@pytest.mark.parametrize("compiled", [True, False])
def test_statuses(compiled):
    fell = simulate([0, 0, 0, 0.2, 0, 0, 0], controller=HeldTorque(), duration=10.0, compiled=compiled)
    assert fell.status == "fell" and fell.t_end < 10.0
    assert abs(fell.final_state[3]) >= math.pi / 2 and np.all(np.abs(fell.states[:-1, 3]) < math.pi / 2)
    conv = simulate_batch(np.zeros((2, 7)) + [[0, 0, 0, 0, 0, 0, 0], [1, 0, 0, 0, 0, 0, 0]], duration=0.5,
                          stop_at_convergence=True, compiled=compiled)
    assert conv.converged.tolist() == [True, False] and conv.t_end.tolist() == [0.0, 0.5]


def test_diverged_on_nan_torque():
    r = simulate(PAPER_X0, controller=lambda t, s: np.array([np.nan, 0.0]) if t > 0.1 else np.zeros(2),
                 duration=1.0)
    assert r.status == "diverged" and 0.1 < r.t_end < 0.2


def test_user_python_controller_runs_on_the_numpy_path():
    """A hand-written balancing PD law (a plain function) keeps the robot up; the loop is NumPy."""
    def pd(t, s):
        tau = 8.0 * s[..., 3] + 1.0 * s[..., 4]      # lean forward -> push forward
        return np.stack([tau, tau], axis=-1)

    r = simulate([0, 0, 0, 0.05, 0, 0, 0], controller=pd, duration=2.0)
    assert r.meta["engine"] == "numpy" and r.status == "ok"
    assert np.abs(r.states[-500:, 3]).max() < 0.02
    # and the same wrapped around a built-in controller equals the compiled run
    c = mipctl.PostureController(goal=(1.0, 1.0, 0.0))
    n = simulate(PAPER_X0, controller=lambda t, s: c(t, s), duration=1.0)
    k = simulate(PAPER_X0, controller=mipctl.PostureController(goal=(1.0, 1.0, 0.0)), duration=1.0)
    assert n.meta["engine"] == "numpy" and k.meta["engine"].startswith("compiled")
    np.testing.assert_allclose(n.states, k.states, rtol=0, atol=1e-9)


def test_closed_loop_object_and_labelled_signals():
    loop = ClosedLoop("full", PaperController(stage="homing"), None)
    r = loop.response(PAPER_X0, duration=0.5)
    np.testing.assert_array_equal(r["alpha"], r.states[:, 3])
    np.testing.assert_array_equal(r["tau_l"], r.torques[:, 1])
    np.testing.assert_array_equal(r["z2"], r.z[:, 1])
    with pytest.raises(KeyError, match="signal 'beta'"):
        r["beta"]
    b = loop.response(np.tile(PAPER_X0, (2, 1)), duration=0.5)
    np.testing.assert_allclose(b.final_states[0], r.final_state, atol=1e-12)


@pytest.mark.parametrize("kw, msg", [
    (dict(duration=1.0, dt=0.3), "whole multiple of dt"),
    (dict(duration=0.5, dt=1.0), "shorter than one step"),
    (dict(duration=1e300), "more than"),
    (dict(duration=np.float32(0.25), dt=np.float32(0.05)), None),
    (dict(stage="homing"), "stage: not a keyword of simulate"),
    (dict(torque_limit=1.0), "saturation"),
    (dict(bogus=1), "bogus: unknown keyword"),
    (dict(control_period=0.005, realism=Realism()), "control_period: also set by realism"),
    (dict(realism={"noise": 0.1}), "must be a mipctl.Realism"),
    (dict(record_every=0), "record_every"),
    (dict(controller=3.0), "controller 3.0"),
    (dict(goal=(1, 2)), "goal"),
])
def test_bad_input(kw, msg):
    if msg is None:
        assert simulate(PAPER_X0, **kw).status == "ok"
        return
    with pytest.raises(SimulationError, match=msg):
        simulate(PAPER_X0, **{"duration": 0.1, **kw})


@pytest.mark.parametrize("parts, msg", [
    (("x", "paper", None), "model 'x': must be one of"),
    (("full", "pid", None), "controller 'pid': must be one of"),
    (("full", 3.0, None), "controller 3.0: must be a name"),
    (("full", "paper", 3), "realism 3: must be a mipctl.Realism"),
    (("full", "paper", "robust"), "realism 'robust'"),
])
def test_a_closed_loop_refuses_a_wrong_part_when_it_is_made(parts, msg):
    with pytest.raises(mipctl.MipctlError, match=re.escape(msg)):   # each part's own error, one family
        ClosedLoop(*parts)
    with pytest.raises(mipctl.MipctlError, match=re.escape(msg)):   # and simulate the same way
        simulate(PAPER_X0, model=parts[0], controller=parts[1], realism=parts[2], duration=0.1)


@pytest.mark.parametrize("kw, msg", [
    (dict(mode="metrics", record_every=5), "record_every = 5: only with mode='trajectories'"),
    (dict(record_every=5), "record_every = 5: only with mode='trajectories'"),   # metrics is the default
    (dict(run_ids=[0, -1, 2]), "run_ids: must be integers >= 0, got -1"),
    (dict(run_ids=[0, 1]), "run_ids: must be 3 integers"),
])
def test_bad_batch_input(kw, msg):
    with pytest.raises(SimulationError, match=re.escape(msg)):
        simulate_batch(np.zeros((3, 7)), duration=0.1, **kw)
    simulate_batch(np.zeros((3, 7)), duration=0.1, mode="trajectories", record_every=5)   # the valid use


@pytest.mark.parametrize("kw, msg", [
    (dict(delay=-1), "delay.seconds = -1"), (dict(noise=[1, 2]), "noise.std"), (dict(sampling=0), "sampling.period"),
    (dict(mismatch=1.5), "mismatch.rel"), (dict(friction=(1,)), "friction"), (dict(seed=-2), "seed"),
    (dict(saturation="a"), "saturation"),
])
def test_bad_realism(kw, msg):
    with pytest.raises(mipctl.realism.RealismError, match=msg):
        Realism(**kw)


def test_realism_period_must_divide_dt():
    with pytest.raises(mipctl.RealismError, match="sampling.period = 0.0015"):
        simulate(PAPER_X0, duration=0.1, realism=Realism(sampling=0.0015))


@pytest.mark.parametrize("bad, msg", [
    (lambda t, s: None, "returned None"),
    (lambda t, s: np.zeros(3), r"shape \(2,\), got \(3,\)"),
    (lambda t, s: 1.0, r"got \(\)"),
    (lambda t, s: 1 / 0, r"controller raised at t = 0 \(state \[1, -5,.*ZeroDivisionError"),
])
def test_a_bad_python_controller_is_one_clear_error(bad, msg):
    with pytest.raises(mipctl.engine.numpy_loop.ControllerOutputError, match=msg):
        simulate(PAPER_X0, controller=bad, duration=0.01)


def test_adaptive_stops_on_a_nan_controller():
    """The adaptive reference stops with "diverged" instead of shrinking its step forever."""
    r = simulate(PAPER_X0, controller=lambda t, s: np.array([np.nan, 0.0]), duration=1.0, method="adaptive")
    assert r.status == "diverged"
    ok = simulate(PAPER_X0, controller=PaperController(stage="homing"), duration=0.5, method="adaptive")
    assert ok.status == "ok" and ok.meta["engine"] == "scipy-DOP853"
