"""The run-away status: a run that drives off stops with status "runaway" on every path.

The paper's law from α = 1.2 rad does not fall: it drives off at about 7 m/s (to x = 135 m in
25 s).  The rule (``mipctl._kernels.metrics.ran_away``): farther from the goal than the start
by ``runaway[0]`` m, or faster than ``runaway[1]`` m/s.
"""

import math

import numpy as np
import pytest

import mipctl
from mipctl import RunOptions, SimulationError

X0 = [0.0, 0.0, 0.0, 1.2, 0.0, 0.0, 0.0]


def _first(mask):
    return int(np.flatnonzero(mask)[0])


def test_a_run_that_drives_off_stops_at_the_distance_bound_numpy_and_compiled():
    runs = [mipctl.simulate(X0, controller="paper", duration=5.0, runaway=(5.0, math.inf), compiled=c)
            for c in (False, True)]
    for r in runs:
        assert r.status == "runaway"
        d = np.hypot(r.states[:, 0], r.states[:, 1])
        k = _first(d > 5.0)                       # by hand: the first sample beyond 5 m from the goal
        assert r.t_end == pytest.approx(r.t[k], abs=1e-12)
        assert np.all(d[:k] <= 5.0)
    assert runs[0].t_end == runs[1].t_end
    assert np.allclose(runs[0].states, runs[1].states, rtol=0, atol=1e-9, equal_nan=True)


def test_the_speed_bound_and_no_bound():
    r = mipctl.simulate(X0, controller="paper", duration=5.0, runaway=(math.inf, 3.0))
    assert r.status == "runaway"
    k = _first(np.abs(r.states[:, 5]) > 3.0)
    assert r.t_end == pytest.approx(r.t[k], abs=1e-12)
    free = mipctl.simulate(X0, controller="paper", duration=5.0, runaway=None)
    assert free.status == "ok" and free.t_end == 5.0 and np.abs(free.states[:, 5]).max() > 3.0


def test_the_bound_counts_from_the_start_distance_and_a_batch_reports_it():
    # a goal 100 m away is not a run-away; the paper's x(0) settles (status ok, code 0)
    far = mipctl.simulate([0, 0, 0, 0, 0, 0, 0], controller="posture", goal=(100.0, 0.0, 0.0), duration=2.0)
    assert far.status == "ok"
    b = mipctl.simulate_batch(np.array([X0, mipctl.PAPER_X0]), controller="paper", duration=5.0,
                              runaway=(5.0, math.inf))
    assert b.status.tolist()[0] == "runaway" and b.status_code.tolist()[0] == 3


def test_the_adaptive_reference_stops_at_the_same_place():
    ref = mipctl.simulate(X0, controller="paper", duration=5.0, runaway=(5.0, math.inf), method="adaptive")
    rk4 = mipctl.simulate(X0, controller="paper", duration=5.0, runaway=(5.0, math.inf))
    assert ref.status == "runaway"
    assert math.hypot(*ref.states[-1, :2]) == pytest.approx(5.0, abs=1e-6)   # the event located
    assert ref.t_end == pytest.approx(rk4.t_end, abs=2e-3)


@pytest.mark.parametrize("bad", [(0.0, 1.0), (1.0, -2.0), (math.nan, 1.0), ("a", 1.0), (1.0,), 5.0])
def test_bad_bounds_are_refused_naming_the_field(bad):
    with pytest.raises(SimulationError, match=r"^runaway = "):
        RunOptions(runaway=bad)


def test_the_command_line_says_runaway_and_exits_1(capsys):
    from mipctl.cli import main

    assert main(["simulate", "--x0", "0,0,0,1.2,0,0,0", "--duration", "12", "--controller", "paper"]) == 1
    assert "status=runaway" in capsys.readouterr().out
