"""RunOptions: one validated set of run options taken by every entry point (keywords or an
object, not both); every field checked when it is made; a keyword that does not apply is an
error, never ignored."""

import dataclasses
import math

import numpy as np
import pytest

import mipctl
from mipctl import PAPER_X0, RunOptions, SimulationError, simulate, simulate_batch
from mipctl.engine.options import resolve_options

FIELDS = [f.name for f in dataclasses.fields(RunOptions)]


def test_frozen_and_replace_validates_again():
    o = RunOptions(duration=1.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        o.duration = 2.0
    assert o.replace(duration=0.5).n_steps == 500 and o.n_steps == 1000
    with pytest.raises(SimulationError, match="dt = -1"):
        o.replace(dt=-1)
    with pytest.raises(SimulationError, match="bogus: unknown keyword of RunOptions.replace"):
        o.replace(bogus=1)


@pytest.mark.parametrize("field, value, needle", [
    ("duration", 0.0, "duration = 0.0: must be a finite number > 0"),
    ("duration", math.inf, "duration = inf"),
    ("dt", 1e-320, "dt = 1e-320"),
    ("duration", 1e308, "over 1e308 steps"),
    ("control_period", 0.0015, "control_period = 0.0015: must be a whole multiple of dt = 0.001"),
    ("control_period", 1e308, "control_period = 1e+308: over 1e308 steps"),
    ("method", "euler", "method = 'euler'"),
    ("record_every", 0, "record_every = 0: must be an integer >= 1"),
    ("record_every", 2.5, "record_every = 2.5"),
    ("mode", "all", "mode = 'all'"),
    ("tolerances", [math.inf], "tolerances = [inf]"),
    ("tolerances", [], "tolerances = []"),
    ("pose_tolerance", (0.01,), "pose_tolerance = (0.01,)"),
    ("stop_at_convergence", 1, "stop_at_convergence = 1: must be True or False"),
    ("convergence_tol", -1.0, "convergence_tol = -1.0"),
    ("compiled", "yes", "compiled = 'yes': must be True or False"),
    ("fastmath", "fastest", "fastmath = 'fastest'"),
    ("threads", 0, "threads = 0: must be an integer >= 1"),
    ("rtol", 1e-6, "rtol, atol: only with method = 'adaptive'"),
    ("progress", "yes", "progress = 'yes': must be True, False or None"),
])
def test_every_field_is_checked_when_made(field, value, needle):
    with pytest.raises(SimulationError, match=None) as exc:
        RunOptions(**{field: value})
    assert needle in str(exc.value) and "\n" not in str(exc.value)


def test_the_defaults_are_valid_and_every_field_is_covered():
    o = RunOptions()
    assert o.n_steps == 20000 and o.hold_steps == 0 and o.build == "fast"
    assert set(FIELDS) == {"duration", "dt", "control_period", "method", "record_every", "mode", "tolerances",
                           "pose_tolerance", "stop_at_convergence", "convergence_tol", "runaway", "compiled",
                           "fastmath", "threads", "rtol", "atol", "progress"}


def test_options_or_keywords_not_both_and_no_unknown_keyword():
    with pytest.raises(SimulationError, match="duration: give the run options either as options= or as keywords"):
        simulate(PAPER_X0, options=RunOptions(duration=0.1), duration=0.2)
    with pytest.raises(SimulationError, match="stage: not a keyword of simulate any more"):
        simulate(PAPER_X0, stage="homing")
    with pytest.raises(SimulationError, match="frobnicate: unknown keyword of simulate_batch"):
        simulate_batch([PAPER_X0], frobnicate=1)
    with pytest.raises(SimulationError, match="options = 3: must be a mipctl.RunOptions"):
        resolve_options(3, {}, "simulate")


@pytest.mark.parametrize("entry", ["simulate", "simulate_batch", "ClosedLoop.response"])
def test_every_field_reaches_every_entry_point_as_a_keyword(entry):
    """python-control's kwargs test: each entry point takes each RunOptions field as a keyword,
    with the same outcome as the options object (the numbers of the run equal)."""
    single = entry != "simulate_batch"
    values = {"duration": 0.2, "dt": 1e-3, "control_period": 2e-3, "record_every": 2, "tolerances": (0.1,),
              "pose_tolerance": (0.02, 0.1), "stop_at_convergence": False, "convergence_tol": 1e-3,
              "compiled": False, "fastmath": True}
    if not single:
        values.update(mode="trajectories", threads=1, progress=False)
    X0 = PAPER_X0 if single else np.tile(PAPER_X0, (2, 1))

    def call(**kw):
        if entry == "simulate":
            return simulate(X0, **kw)
        if entry == "simulate_batch":
            return simulate_batch(X0, **kw)
        return mipctl.ClosedLoop().response(X0, **kw)

    a = call(**values)
    b = call(options=RunOptions(**values))
    sa = a.states
    sb = b.states
    assert np.array_equal(sa, sb) and sa.shape[-2] == 101     # 200 steps recorded every 2nd
    assert a.meta["control_period"] == pytest.approx(2e-3)


def test_options_that_do_not_apply_are_errors():
    with pytest.raises(SimulationError, match="mode: only for batches"):
        simulate(PAPER_X0, duration=0.1, mode="metrics")
    with pytest.raises(SimulationError, match="threads: only for batches"):
        simulate(PAPER_X0, duration=0.1, threads=2)
    with pytest.raises(SimulationError, match="method = 'adaptive': one run at a time"):
        simulate_batch([PAPER_X0], duration=0.1, method="adaptive")
    with pytest.raises(SimulationError, match="record_every = 5: only with mode='trajectories'"):
        simulate_batch([PAPER_X0], duration=0.1, record_every=5)
    with pytest.raises(SimulationError, match="compiled = True: not with method = 'adaptive'"):
        simulate(PAPER_X0, duration=0.1, method="adaptive", compiled=True)
