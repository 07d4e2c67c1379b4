"""Realism (realism.py, the parts of the signal chain): seeded noise, friction, delay,
saturation, parameter mismatch, metadata — and that with the parts off nothing changes."""

import numpy as np
import pytest

import mipctl
from mipctl import Realism
from mipctl.realism import PERTURBED, REALISTIC, FrictionPlant, RealismError, perturb_params, wheel_speeds

IDEAL = Realism.ideal()

X0 = [0.5, -0.3, 0.2, 0.05, 0.0, 0.1, 0.0]


def test_noise_is_seeded_and_reaches_the_controller():
    seen = []

    def ctrl(t, s):
        seen.append(np.array(s))
        return np.zeros(2)

    R = IDEAL.replace(sampling=0.005, noise=1e-3)
    kw = dict(controller=ctrl, duration=0.02)
    a = mipctl.simulate(X0, realism=R.replace(seed=1), **kw)
    first = np.array(seen)
    seen.clear()
    b = mipctl.simulate(X0, realism=R.replace(seed=1), **kw)
    np.testing.assert_array_equal(first, np.array(seen))
    np.testing.assert_array_equal(a.states, b.states)
    seen.clear()
    mipctl.simulate(X0, realism=R.replace(seed=2), **kw)
    assert not np.allclose(first, np.array(seen))
    # the controller sees state + noise, the plant is not touched by it
    assert 0 < np.std(first[0] - np.array(X0)) < 5e-3
    np.testing.assert_array_equal(a.states[0], X0)
    with pytest.raises(RealismError, match="noise.std"):
        IDEAL.replace(noise=[1, 2])


def test_friction_power_and_energy_decrease():
    plant = FrictionPlant("full", viscous=0.02, coulomb=0.05, smoothing=0.05)
    base = mipctl.FullModel()
    rng = np.random.default_rng(0)
    S = rng.uniform(-1, 1, (50, 7))
    S[:, 3] *= 0.5
    # dE/dt along the plant = friction power τ_f · ω_rel (independent path: energy gradient)
    h = 1e-6
    f = plant.derivative(S, np.zeros((50, 2)))
    dE = (base.energy(S + h * f) - base.energy(S - h * f)) / (2 * h)
    w_r, w_l = wheel_speeds(S, base.params)
    tf = plant.friction(S)
    np.testing.assert_allclose(dE, tf[:, 0] * w_r + tf[:, 1] * w_l, rtol=1e-5, atol=1e-8)
    assert np.all(dE < 0)
    # along a run at zero torque: strictly decreasing energy with friction, conserved without
    x0 = [0, 0, 0, 0.0, 0.5, 0.8, 1.0]
    zero = lambda t, s: np.zeros(2)  # noqa: E731
    r = mipctl.simulate(x0, controller=zero, duration=0.3, realism=IDEAL.replace(friction=(0.02, 0.05, 0.05)))
    E = base.energy(r.states)
    assert np.all(np.diff(E) < 0)
    r0 = mipctl.simulate(x0, controller=zero, duration=0.3)
    E0 = base.energy(r0.states)
    assert np.ptp(E0) < 1e-9 and E[-1] < E0[-1] - 1e-3
    assert r.meta["realism"]["friction"] == [0.02, 0.05, 0.05]
    # the FrictionPlant wrapper and realism.friction are the same plant (and the compiled
    # kernel equals the wrapper's NumPy derivative)
    rp = mipctl.simulate(x0, model=plant, controller=zero, duration=0.3)
    rr = mipctl.simulate(x0, controller=zero, duration=0.3, realism=IDEAL.replace(friction=(0.02, 0.05, 0.05)))
    np.testing.assert_allclose(rp.states, rr.states, rtol=0, atol=1e-12)
    ref = mipctl.simulate(x0, model=_Wrapped(plant), controller=zero, duration=0.3)
    assert ref.meta["engine"] == "numpy"
    np.testing.assert_allclose(ref.states, rr.states, rtol=0, atol=1e-12)


class _Wrapped:
    """A plant the engine does not know (the NumPy path with the object's derivative)."""

    def __init__(self, plant):
        self.plant = plant

    def derivative(self, s, u):
        return self.plant.derivative(s, u)


def test_delay_shifts_the_applied_torque():
    f = lambda t, s: np.array([0.01 * np.sin(30 * t) + 0.02, 0.05 * t])  # noqa: E731  (open loop)
    kw = dict(model="full", controller=f, duration=0.3)
    a = mipctl.simulate(X0, realism=IDEAL.replace(sampling=0.01), **kw)
    b = mipctl.simulate(X0, realism=IDEAL.replace(sampling=0.01, delay=0.02), **kw)
    n = 20                                     # 0.02 s / dt
    np.testing.assert_array_equal(b.torques[:n], 0.0)
    np.testing.assert_allclose(b.torques[n:], a.torques[:-n])
    # a closed loop: the delayed run responds later
    c = mipctl.simulate(X0, controller="posture", duration=0.3, control_period=0.005)
    d = mipctl.simulate(X0, controller="posture", duration=0.3, realism=IDEAL.replace(sampling=0.005, delay=0.01))
    np.testing.assert_allclose(d.torques[10:15], c.torques[0:5])
    with pytest.raises(mipctl.RealismError, match="delay"):
        mipctl.simulate(X0, realism=IDEAL.replace(delay=0.0015), duration=0.01)


def test_saturation_respected_under_realism():
    r = mipctl.simulate(mipctl.PAPER_X0, controller="posture", duration=1.0, realism=REALISTIC.replace(saturation=0.3))
    assert np.max(np.abs(r.torques)) <= 0.3 + 1e-12
    assert np.isclose(np.max(np.abs(r.torques)), 0.3)


def test_perturb_params():
    p = mipctl.Params.paper()
    q = perturb_params(p, 0.2, np.random.default_rng(5))
    ratios = np.array([getattr(q, n) / getattr(p, n) for n in PERTURBED])
    assert np.all((ratios >= 0.8) & (ratios <= 1.2)) and np.ptp(ratios) > 0.05 and q.g == p.g
    assert perturb_params(p, 0.2, 7) == perturb_params(p, 0.2, 7)
    assert perturb_params(p, 0.0, 7) == p
    with pytest.raises(ValueError):
        perturb_params(p, 1.5, 0)
    # one draw per run id, from (seed, run id) only
    R = Realism(mismatch=0.2, seed=4)
    lst = R.plant_params(p, [0, 1, 2])
    assert R.plant_params(p, [2])[0] == lst[2] and len({q.M_b for q in lst}) == 3
    assert Realism(mismatch=0.2, seed=5).plant_params(p, [2])[0] != lst[2]


def test_mismatch_plant_vs_controller_and_meta():
    r = mipctl.simulate(X0, controller="posture", duration=0.05, realism=Realism(mismatch=0.2, seed=3))
    assert r.meta["realism"]["mismatch"] == 0.2 and r.meta["realism"]["seed"] == 3
    assert r.meta["controller"]["name"] == "posture"
    assert set(r.meta["realism"]) == {"control_period", "delay", "noise_std", "torque_limit", "friction",
                                      "mismatch", "seed"}


def test_ideal_realism_changes_nothing():
    a = mipctl.simulate(mipctl.PAPER_X0, duration=0.5)
    b = mipctl.simulate(mipctl.PAPER_X0, duration=0.5, realism=IDEAL)
    assert a.meta["engine"] == b.meta["engine"] == "compiled-fast" and a.meta["realism"] is None
    np.testing.assert_array_equal(a.states, b.states)


def test_cli_helpers():
    import argparse

    from mipctl.commands.realism_options import add_realism_options, realism_from_args
    from mipctl.realism import DEFAULT_NOISE_STD

    p = argparse.ArgumentParser()
    p.add_argument("--control-period", type=float, default=None)
    p.add_argument("--torque-limit", type=float, default=None)
    add_realism_options(p)
    R = realism_from_args(p.parse_args(["--realism", "--torque-limit", "1.0", "--seed", "4"]))
    assert R == REALISTIC.replace(saturation=1.0, seed=4)
    R = realism_from_args(p.parse_args(["--noise", "default", "--friction", "0.01,0.02", "--delay", "0.002"]))
    assert R == IDEAL.replace(noise=DEFAULT_NOISE_STD, friction=(0.01, 0.02), delay=0.002)
    assert realism_from_args(p.parse_args([])) is None
    with pytest.raises(ValueError, match="--friction"):
        realism_from_args(p.parse_args(["--friction", "1"]))
    r = mipctl.simulate(X0, controller="posture", duration=0.02, realism=R)
    assert r.meta["realism"]["delay"] == 0.002
