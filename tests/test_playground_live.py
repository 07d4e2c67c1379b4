"""The live loop of the playground (mipctl.engine.live): advanced in chunks, with events as they
come, it shows the samples of one simulate run with those events (nominal, Realism(), the robot)."""

import numpy as np
import pytest

import mipctl
from mipctl.engine.live import LiveLoop

X0 = [0.3, -0.1, 0.2, 0.05, 0.0, 0.0, 0.0]


@pytest.mark.parametrize("realism", [None, "default", "robot"])
def test_chunked_live_run_equals_one_simulate_run(realism):
    live = LiveLoop(X0, "posture", realism=realism, goal=(0.2, 0.1, 0.0), max_segment=2.0)
    seen = []
    for i, dt in enumerate([0.02, 0.013, 0.007, 0.05, 0.3] * 5):   # uneven chunks, remainders carried
        live.advance(dt)
        if i == 3:
            live.push(1.5, yaw=0.2)       # shown at t = 0.09: happens at the step t = 0.091
        if i == 11:
            live.set_goal((0.4, 0.2, 0.5))
        seen.append((live.k, live.frame()))
    assert live.k == 1950   # 5 rounds of 0.39 s: 195 whole samples of 10 ms
    t_goal = seen[11][0] * 1e-3 + 1e-3
    events = [mipctl.Push(0.091, 1.5, yaw=0.2), mipctl.GoalChange(t_goal, (0.4, 0.2, 0.5))]
    ref = mipctl.simulate(X0, controller="posture", realism=realism, goal=(0.2, 0.1, 0.0), duration=2.0,
                          record_every=10, events=events)
    assert ref.status == "ok"
    for k, f in seen:
        i = k // 10
        np.testing.assert_allclose(f["state"], ref.states[i], rtol=0, atol=1e-12)
        np.testing.assert_allclose(f["torques"], ref.torques[i], rtol=0, atol=1e-12)
        if realism == "robot":
            np.testing.assert_allclose(f["estimate"], ref.estimates[i], rtol=0, atol=1e-12)
        else:
            assert f["estimate"] is None
    assert live.goal_now == (0.4, 0.2, 0.5)
    # past max_segment (2 s) a new segment starts from the true state reached, at the time reached
    live.advance(0.5)
    assert live.t0 == pytest.approx(2.0) and live.time == pytest.approx(2.45)
    assert live.events == [] and live.goal == (0.4, 0.2, 0.5)
    np.testing.assert_allclose(live.x0, ref.states[200], rtol=0, atol=1e-12)


def test_a_fall_is_a_status_and_the_download_is_the_run():
    live = LiveLoop([0, 0, 0, 0, 0, 0, 0], "posture", realism="default")   # (its torque limit)
    live.advance(0.2)
    live.push(-30.0)
    live.advance(1.0)
    f = live.frame()
    assert f["status"] == "fell" and abs(f["state"][3]) >= np.pi / 2
    t_fall = f["t"]
    live.advance(1.0)                                  # time stands still after the fall
    assert live.frame()["t"] == t_fall
    with pytest.raises(mipctl.SimulationError, match="reset"):
        live.push(1.0)
    res = live.result()
    assert res.status == "fell" and res.t_end == pytest.approx(t_fall, abs=1e-3)
    assert [e.to_dict() for e in res.events] == [mipctl.Push(0.201, -30.0).to_dict()]


def test_deferred_runs_on_another_thread_show_the_same_run():
    """defer=True (the server's sessions): an event leaves a job, the present is held at the step
    before the event until the job's run (made on a worker thread) is installed; then the samples
    are the simulate run's with the events, as computed inline. A job of an older set-up is dropped."""
    from concurrent.futures import ThreadPoolExecutor

    live = LiveLoop(X0, "posture", goal=(0.2, 0.1, 0.0), max_segment=2.0, defer=True)
    assert live.pending is None            # the first horizon is computed at once
    pool = ThreadPoolExecutor(1)
    live.advance(0.05)
    live.push(1.5, yaw=0.2)                # at t = 0.051
    job = live.pending
    assert job is not None and job.events == tuple(live.events)
    live.advance(0.3)                      # held: the run with the push is not there yet
    assert live.k == 50
    stale = job
    live.set_goal((0.4, 0.2, 0.5))         # at t = 0.051 too: a newer set-up, a newer job
    assert live.pending is not stale and not live.install(stale, pool.submit(stale.run).result())
    assert live.k == 50
    job = live.pending
    assert live.install(job, pool.submit(job.run).result()) and live.pending is None
    seen = []
    for _ in range(30):
        live.advance(0.05)
        if live.pending is not None:       # the horizon moved on: the next job
            j = live.pending
            live.install(j, pool.submit(j.run).result())
        seen.append((live.k, live.frame()))
    pool.shutdown()
    assert live.k == 50 + 300 + 1500       # the 0.3 s held was carried (up to HOLD_MAX)
    events = [mipctl.Push(0.051, 1.5, yaw=0.2), mipctl.GoalChange(0.051, (0.4, 0.2, 0.5))]
    ref = mipctl.simulate(X0, controller="posture", goal=(0.2, 0.1, 0.0), duration=2.0, record_every=10,
                          events=events)
    for k, f in seen:
        np.testing.assert_allclose(f["state"], ref.states[k // 10], rtol=0, atol=1e-12)


def test_check_refuses_what_response_refuses_without_running():
    loop = mipctl.ClosedLoop("full", "posture")
    bad = [mipctl.Push(3.0, 1.0)]
    with pytest.raises(mipctl.SimulationError) as ran:
        loop.response(X0, duration=1.0, events=bad)
    with pytest.raises(mipctl.SimulationError) as checked:
        loop.check(X0, duration=1.0, events=bad)
    assert str(checked.value) == str(ran.value) and "duration" in str(ran.value)
    assert loop.check(X0, duration=1.0, events=[mipctl.Push(0.5, 1.0)]) is None


def test_compiled_runs_release_the_gil():
    """The server's worker threads run segments beside its event loop only if the compiled
    kernels let go of the GIL while they run."""
    from mipctl.engine import compiled

    mipctl.simulate(X0, controller="posture", duration=0.01)
    loop = compiled.law_loop("posture")
    for kernel in (loop.rows, loop.serial, loop.parallel):
        assert kernel.targetoptions.get("nogil") is True
