"""simulate_batch: rows equal the single-run path; compiled and NumPy engines agree."""


import signal

import numpy as np
import pytest

from mipctl import PAPER_X0, Params, PaperController, Realism, simulate
from mipctl.batch import check_states, simulate_batch
from mipctl.engine import STATUS_NAMES
from mipctl.simulate import SimulationError

DUR = 1.0


def _states(rng, n):
    X = np.tile(np.asarray(PAPER_X0, float), (n, 1))
    X[:, 0] += rng.uniform(-2, 2, n)
    X[:, 1] += rng.uniform(-2, 2, n)
    X[:, 2] = rng.uniform(-3, 3, n)
    X[:, 3] = rng.uniform(-1.3, 1.3, n)
    X[:, 4] = rng.uniform(-3, 3, n)
    X[:, 5] = rng.uniform(-1, 1, n)
    return X


@pytest.fixture(scope="module")
def X():
    return _states(np.random.default_rng(7), 150)  # > 2 blocks, the last one short


def _check_row(res, i, ref, atol=1e-12):
    assert res.status[i] == ref.status
    assert res.t_end[i] == pytest.approx(ref.t_end, abs=1e-12)
    np.testing.assert_allclose(res.final_states[i], ref.final_state, rtol=0, atol=atol)
    m = len(ref.t) if ref.status == "ok" else len(ref.t) - 1
    if res.states is not None:
        np.testing.assert_allclose(res.states[i, :m], ref.states[:m], rtol=0, atol=atol)
        np.testing.assert_allclose(res.torques[i, :m], ref.torques[:m], rtol=0, atol=atol)
        assert np.all(np.isnan(res.states[i, m + (ref.status != "ok"):]))
    pa = np.max(np.abs(ref.states[:, 3]))
    # the peak torque is over the torques applied (not the command at the final sample)
    taken = ref.torques[:-1] if ref.status == "ok" else ref.torques[:-1][np.isfinite(ref.torques[:-1, 0])]
    pt = np.max(np.abs(taken)) if len(taken) else 0.0
    if ref.meta["record_every"] == 1:  # the peaks are over every step
        assert res.peak_alpha[i] == pytest.approx(pa, abs=atol)
        assert res.peak_torque[i] == pytest.approx(pt, abs=atol)
    else:
        assert res.peak_alpha[i] >= pa - atol and res.peak_torque[i] >= pt - atol
    assert res.peak_torque[i] == pytest.approx(ref.metrics["peak_torque"], abs=atol)


@pytest.mark.parametrize("model", ["full", "paper"])
@pytest.mark.parametrize("control_period", [None, 0.005])
def test_rows_equal_single_runs(X, model, control_period):
    res = simulate_batch(X, model=model, duration=DUR, control_period=control_period, mode="trajectories",
                         record_every=1)
    assert res.meta["engine"].startswith("compiled")
    assert set(res.status) == {"ok", "fell"}  # both kinds of rows are checked
    rows = [0, 1, int(np.flatnonzero(res.status == "fell")[0]), 149]
    for i in rows:
        _check_row(res, i, simulate(X[i], model=model, duration=DUR, control_period=control_period))


def test_engines_agree_and_fastmath_within_1e9(X):
    """The fast-math compiled batch against the NumPy engine (plain IEEE arithmetic, the
    kernels called on arrays) on every row."""
    a = simulate_batch(X, duration=DUR)
    b = simulate_batch(X, duration=DUR, compiled=False)
    assert a.meta["engine"] == "compiled-fast" and b.meta["engine"] == "numpy"
    assert list(a.status) == list(b.status)
    np.testing.assert_allclose(a.final_states, b.final_states, rtol=0, atol=1e-9)
    np.testing.assert_allclose(a.t_end, b.t_end, rtol=0, atol=0)
    np.testing.assert_allclose(a.peak_torque, b.peak_torque, rtol=0, atol=1e-9)
    np.testing.assert_allclose(a.t_reach, b.t_reach, rtol=0, atol=0, equal_nan=True)


def test_serial_and_parallel_identical(X):
    a = simulate_batch(X, duration=0.3, threads=1)
    b = simulate_batch(X, duration=0.3, threads=2)
    np.testing.assert_array_equal(a.final_states, b.final_states)
    np.testing.assert_array_equal(a.status_code, b.status_code)


def test_per_row_params_gains_goals(rng):
    n = 5
    X = _states(rng, n)
    X[:, 3] = rng.uniform(-0.3, 0.3, n)
    plist = [Params.paper().replace(M_b=m, c_z=c) for m, c in zip(rng.uniform(3, 5, n), rng.uniform(0.08, 0.12, n))]
    gains = np.tile([1.0, 1.0, 1.0, 1.0, 0.001, 0.001], (n, 1))
    gains[:, 4] = rng.uniform(0, 0.05, n)
    gains[:, 0] = rng.uniform(0.5, 2, n)
    goal = rng.uniform(-1, 1, (n, 3))
    ctrls = [PaperController(gains=dict(zip(["k1", "k2", "k3", "k4", "k5", "k6"], g))) for g in gains]
    for compiled in (True, False):
        res = simulate_batch(X, duration=DUR, params=plist, controller=ctrls, goal=goal, compiled=compiled,
                             mode="trajectories", record_every=5)
        for i in range(n):
            ref = simulate(X[i], duration=DUR, params=plist[i], controller=ctrls[i], goal=goal[i], record_every=5)
            _check_row(res, i, ref)


def test_numpy_engine_vectorised_callable_equals_simulate(X):
    ctrl = PaperController(stage="homing", goal=(0.5, 0.0, 0.0))
    calls = []

    def my_controller(t, S):  # a vectorised Python controller
        calls.append(S.shape)
        return ctrl.torque(t, S)

    Xs = X[:20]
    res = simulate_batch(Xs, controller=my_controller, model="full", duration=0.5,
                         goal=np.tile([0.5, 0.0, 0.0], (20, 1)), mode="trajectories", record_every=2)
    assert res.meta["engine"] == "numpy"
    assert all(c == (20, 7) for c in calls)  # always all rows, in order
    for i in (0, 7, 19):
        _check_row(res, i, simulate(Xs[i], controller=ctrl, model="full", duration=0.5, record_every=2))


def test_numpy_engine_any_plant():
    class Plant:  # a plant that is not one of the ODE models: the complete model, rescaled time
        def __init__(self):
            from mipctl import FullModel
            self.m = FullModel()

        def derivative(self, s, u):
            return self.m.derivative(s, u)

    X = np.tile(PAPER_X0, (3, 1))
    a = simulate_batch(X, model=Plant(), duration=0.3)
    b = simulate_batch(X, model="full", duration=0.3)
    assert a.meta["engine"] == "numpy" and b.meta["engine"].startswith("compiled")
    np.testing.assert_allclose(a.final_states, b.final_states, rtol=0, atol=1e-12)


def test_metrics_match_trajectory(rng):
    X = np.array([[0.3, -0.2, 0.5, 0.05, 0.0, 0.0, 0.0], [0.04, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]])
    tols = (0.2, 0.05)
    ctrl = PaperController(gains={"k5": 0.2, "k6": 0.2})
    res = simulate_batch(X, duration=DUR, tolerances=tols, controller=ctrl)
    for i in range(2):
        ref = simulate(X[i], duration=DUR, controller=ctrl)
        d = np.hypot(ref.states[:, 0], ref.states[:, 1])
        for k, tol in enumerate(tols):
            inside = d < tol
            want_reach = ref.t[np.argmax(inside)] if inside.any() else np.nan
            out = np.flatnonzero(~inside)
            want_settle = (0.0 if not len(out) else (ref.t[out[-1]] + 1e-3)) if inside[-1] else np.nan
            assert res.t_reach[i, k] == pytest.approx(want_reach, nan_ok=True)
            assert res.t_settle[i, k] == pytest.approx(want_settle, nan_ok=True)
    assert res.t_settle[1, 1] == 0.0  # starts inside and stays


def test_stop_at_convergence():
    X = np.array([[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]])
    for compiled in (True, False):
        res = simulate_batch(X, duration=0.5, stop_at_convergence=True, compiled=compiled)
        assert list(res.converged) == [True, False]
        assert res.t_end[0] == 0.0 and res.t_end[1] == pytest.approx(0.5)
        assert list(res.status) == ["ok", "ok"]


def test_realism_rows_are_runs_of_their_own():
    """Under realism every row draws its own noise and mismatch (run ids 0..N-1)."""
    X = np.tile([0.5, -0.5, 0.2, 0.05, 0.0, 0.1, 0.0], (8, 1))
    r = simulate_batch(X, controller="posture", duration=0.3, realism=Realism())
    assert len({tuple(np.round(f, 12)) for f in r.final_states}) == 8


def test_metrics_mode_memory_is_o_n():
    import tracemalloc

    X = np.tile(PAPER_X0, (64, 1))
    simulate_batch(X, duration=0.01)  # warm up
    peaks = []
    for dur in (0.05, 0.5):
        tracemalloc.start()
        r = simulate_batch(X, duration=dur)
        peaks.append(tracemalloc.get_traced_memory()[1])
        tracemalloc.stop()
        assert r.states is None and r.t is None
    assert peaks[1] < 1.5 * peaks[0] + 10_000  # independent of the duration


def test_status_names_and_columns(X):
    res = simulate_batch(X[:10], duration=0.2)
    assert STATUS_NAMES == ("ok", "fell", "diverged", "runaway")
    assert res.final_states.shape == (10, 7) and res.status.shape == (10,)
    cols = res.columns()
    assert {"final_x", "status", "t_reach_0.05", "t_settle_0.01", "peak_torque"} <= set(cols)
    assert all(len(v) == 10 for v in cols.values())


@pytest.mark.parametrize("bad, msg", [
    (np.zeros((3, 6)), "shape"),
    ([[0, 0, 0, 2.0, 0, 0, 0]], "alpha"),
    ([[0, 0, np.nan, 0, 0, 0, 0]], "theta must be finite"),
])
def test_bad_states(bad, msg):
    with pytest.raises(SimulationError, match=msg):
        check_states(bad)


def test_bad_options():
    X = np.zeros((2, 7))
    with pytest.raises(SimulationError, match="mode"):
        simulate_batch(X, duration=0.1, mode="all")
    with pytest.raises(SimulationError, match="gains: not a keyword"):
        simulate_batch(X, duration=0.1, gains=np.ones((3, 6)))
    with pytest.raises(SimulationError, match="controller: a list"):
        simulate_batch(X, duration=0.1, controller=[PaperController()])
    with pytest.raises(SimulationError, match="compiled"):
        simulate_batch(X, duration=0.1, controller=lambda t, s: np.zeros((2, 2)), compiled=True)
    with pytest.raises(SimulationError, match="params"):
        simulate_batch(X, duration=0.1, params=[Params.paper()])
    with pytest.raises(ValueError, match=r"\(2, 2\)"):
        simulate_batch(X, duration=0.1, controller=lambda t, s: np.zeros(2))


def test_paper_controller_instance_compiles(X):
    ctrl = PaperController(stage="toward", goal=(1.0, -1.0, 0.5), gains={"k5": 0.02}, pfl_model="full")
    res = simulate_batch(X[:8], controller=ctrl, duration=0.5, mode="trajectories", record_every=1)
    assert res.meta["engine"].startswith("compiled")
    for i in (0, 7):
        _check_row(res, i, simulate(X[i], controller=ctrl, duration=0.5))
    np.testing.assert_array_equal(res.goals, np.tile([1.0, -1.0, 0.5], (8, 1)))
    # goal= replaces the instance's goal (one per row)
    other = simulate_batch(X[:8], controller=ctrl, duration=0.5, goal=(0.0, 0.0, 0.0))
    ref = simulate_batch(X[:8], controller=PaperController(stage="toward", gains={"k5": 0.02}, pfl_model="full"),
                         duration=0.5)
    np.testing.assert_allclose(other.final_states, ref.final_states, rtol=0, atol=1e-12)


def _same_batch(a, b):
    for k in ("final_states", "status_code", "t_end", "t_reach", "t_settle", "t_reach_pose", "peak_alpha",
              "peak_torque", "int_tau2", "tv_tau", "states", "torques"):
        np.testing.assert_array_equal(getattr(a, k), getattr(b, k), err_msg=k)


def test_progress_runs_a_long_batch_in_chunks_with_the_same_numbers(monkeypatch, capsys):
    """With ``progress`` a compiled batch runs in chunks of rows and prints a line after each
    (the last at 100 %); its numbers are those of the batch run in one call, bit for bit
    (noise, mismatch and recorded samples included: each chunk gets its rows' inputs)."""
    from mipctl.engine import loop as L

    rng = np.random.default_rng(3)
    X = _states(rng, 300)
    X[:, 3] = rng.uniform(-0.3, 0.3, 300)
    G = np.column_stack([rng.uniform(-1, 1, 300), rng.uniform(-1, 1, 300), rng.uniform(-3, 3, 300)])
    kw = dict(controller="posture", goal=G, duration=0.2, realism=Realism(), mode="trajectories", record_every=7)
    simulate_batch(X, progress=False, **kw)          # the kernels of both calls compiled or loaded
    simulate_batch(X, progress=False, threads=2, **kw)
    capsys.readouterr()                             # (and what that said)
    whole = simulate_batch(X, progress=False, **kw)
    assert capsys.readouterr().err == ""
    monkeypatch.setattr(L, "CHUNK_WORK", 1000)            # 2 threads x 2 blocks = 256 rows a chunk
    assert L.chunk_rows(200, 2) == 256
    parts = simulate_batch(X, progress=True, threads=2, **kw)
    lines = capsys.readouterr().err.splitlines()
    assert [ln.split(" (")[0] for ln in lines] == ["mipctl batch: 256/300 runs", "mipctl batch: 300/300 runs"]
    assert lines[-1].startswith("mipctl batch: 300/300 runs (100 %)")
    _same_batch(parts, whole)
    assert parts.status.tolist() == whole.status.tolist()
    # by default (None) a batch that is not going to take long says nothing
    quiet = simulate_batch(X, threads=2, **kw)
    assert capsys.readouterr().err == ""
    _same_batch(quiet, whole)


def test_ctrl_c_between_chunks_keeps_the_finished_runs(monkeypatch, capsys):
    """Ctrl-C during a chunked batch raises BatchInterrupted, a KeyboardInterrupt whose
    ``partial`` holds the runs of the chunks finished before it: the batch's first rows, equal to
    those of the whole batch run to the end (samples, metrics, status)."""
    import mipctl
    from mipctl.engine import loop as L

    rng = np.random.default_rng(5)
    X = _states(rng, 300)
    X[:, 3] = rng.uniform(-0.3, 0.3, 300)
    kw = dict(controller="posture", goal=(1.0, 0.5, 0.3), duration=0.2, mode="trajectories", record_every=5)
    whole = simulate_batch(X, progress=False, **kw)
    monkeypatch.setattr(L, "CHUNK_WORK", 1000)   # chunks of 256 rows on 2 threads
    real_to = L.BatchProgress.to
    handler = signal.getsignal(signal.SIGINT)
    assert simulate_batch(X, progress=True, threads=2, **kw).n == 300
    assert signal.getsignal(signal.SIGINT) is handler     # the batch's own Ctrl-C handler is gone

    def ctrl_c_after_first_chunk(self, done):
        real_to(self, done)
        raise KeyboardInterrupt

    class Pressed:            # Ctrl-C noted by the batch's own handler during the first chunk
        pressed = True

        def restore(self):
            pass

    for how in ("raised", "noted"):
        with monkeypatch.context() as m:
            if how == "raised":   # a KeyboardInterrupt raised between two chunks
                m.setattr(L.BatchProgress, "to", ctrl_c_after_first_chunk)
            else:
                m.setattr(L, "_CtrlC", Pressed)
            with pytest.raises(mipctl.BatchInterrupted, match="interrupted after 256 of 300 runs") as info:
                simulate_batch(X, progress=True, threads=2, **kw)
        assert isinstance(info.value, KeyboardInterrupt)
        part = info.value.partial
        assert part.n == 256 and info.value.total == 300 and part.meta["interrupted"]
        for k in ("final_states", "status_code", "t_end", "t_settle", "peak_torque", "tv_tau", "states", "torques",
                  "goals"):
            np.testing.assert_array_equal(getattr(part, k), getattr(whole, k)[:256], err_msg=k)
    capsys.readouterr()


def test_progress_of_the_numpy_path_and_its_errors(capsys):
    """The NumPy path (a Python controller) reports its steps; ``progress`` applies to batches
    only and is True, False or None."""
    ctrl = PaperController()
    X = np.tile(np.asarray(PAPER_X0, float), (3, 1))
    r = simulate_batch(X, controller=lambda t, s: ctrl(t, s), duration=0.05, progress=True)
    lines = capsys.readouterr().err.splitlines()
    assert lines and lines[-1].startswith("mipctl batch: 51/51 steps of 3 runs (100 %)")
    assert r.meta["engine"] == "numpy" and r.status.tolist() == ["ok"] * 3
    with pytest.raises(SimulationError, match="progress = 'yes': must be True, False or None"):
        simulate_batch(X, duration=0.05, progress="yes")
    from mipctl.engine import ClosedLoop

    with pytest.raises(SimulationError, match="progress: only for batches"):
        ClosedLoop().response(PAPER_X0, duration=0.05, progress=True)
