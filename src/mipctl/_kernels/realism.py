"""Kernels of the realism chain: a counter-based random source, wheel friction, the plant's
state derivative with friction, torque saturation.

Random numbers: SplitMix64 (Steele, Lea & Flood 2014) evaluated at ``key + k·γ`` is the k-th
output of the SplitMix64 generator seeded ``key``; two outputs make one Box–Muller pair.  A
draw is therefore a pure function of (key, counter): the noise of a run depends only on its
key (derived from the seed and the run's id, see :mod:`mipctl.realism`) and the sample index,
not on chunking, threads or the order in which rows are simulated.  Keys and counters are
``uint64``; in the NumPy path they must be arrays (NumPy scalars warn on the intended
wrap-around).
"""

from __future__ import annotations

import numpy as np

from .dynamics import accelerations
from .motors import wheel_speeds

GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_S30 = np.uint64(30)
_S27 = np.uint64(27)
_S31 = np.uint64(31)
_S11 = np.uint64(11)
_ONE = np.uint64(1)
_TWO = np.uint64(2)
_EIGHT = np.uint64(8)
_INV53 = 1.0 / 9007199254740992.0  # 2**-53


def splitmix64(z):
    """SplitMix64's output function of the state ``z`` (advanced by γ first)."""
    z = z + GOLDEN
    z = (z ^ (z >> _S30)) * _M1
    z = (z ^ (z >> _S27)) * _M2
    return z ^ (z >> _S31)


def uniform(key, counter):
    """Uniform draw in (0, 1) number ``counter`` of the stream ``key``."""
    u = splitmix64(key + counter * GOLDEN)
    return (np.float64(u >> _S11) + 0.5) * _INV53


def normal_pair(key, counter):
    """Two independent standard normal draws (Box–Muller on draws 2k and 2k + 1)."""
    c = counter * _TWO
    u1 = uniform(key, c)
    u2 = uniform(key, c + _ONE)
    r = np.sqrt(-2.0 * np.log(u1))
    a = 2.0 * np.pi * u2
    return r * np.cos(a), r * np.sin(a)


def state_noise(key, sample):
    """Seven standard normal draws for sample number ``sample`` (one per state component)."""
    c = sample * _EIGHT
    n0, n1 = normal_pair(key, c)
    n2, n3 = normal_pair(key, c + _ONE)
    n4, n5 = normal_pair(key, c + _TWO)
    n6, n7 = normal_pair(key, c + _TWO + _ONE)
    return n0, n1, n2, n3, n4, n5, n6


def friction_torques(ald, v, thd, P, viscous, coulomb, smoothing):
    """Wheel friction torques ``−c_v ω − τ_c tanh(ω/ω_ε)`` (right, left) for the wheel speeds
    ω relative to the body (:func:`~mipctl._kernels.motors.wheel_speeds`), acting between the
    wheel and the body like the motor torque (``docs/validation.md``)."""
    wr, wl = wheel_speeds(ald, v, thd, P)
    return friction_of_speeds(wr, wl, viscous, coulomb, smoothing)


def friction_of_speeds(wr, wl, viscous, coulomb, smoothing):
    """:func:`friction_torques` at given relative wheel speeds ``wr``, ``wl`` [rad/s] (the robot
    chain's, :func:`~mipctl._kernels.sensors.wheel_rates`): (τ_f,r, τ_f,l) [N m]."""
    return (0.0 - viscous * wr - coulomb * np.tanh(wr / smoothing),
            0.0 - viscous * wl - coulomb * np.tanh(wl / smoothing))


def derivative(x, y, th, al, ald, v, thd, tau_r, tau_l, P, extra):
    """ẋ = f(x) + g1 τ_r + g2 τ_l of (1) in the state order (x, y, θ, α, α̇, v, θ̇)."""
    thdd, vd, aldd = accelerations(al, ald, v, thd, tau_r, tau_l, P, extra)
    return v * np.cos(th), v * np.sin(th), thd, ald, aldd, vd, thdd


def derivative_friction(x, y, th, al, ald, v, thd, tau_r, tau_l, P, extra, viscous, coulomb, smoothing):
    """:func:`derivative` with the wheel friction added to the motor torques."""
    fr, fl = friction_torques(ald, v, thd, P, viscous, coulomb, smoothing)
    return derivative(x, y, th, al, ald, v, thd, tau_r + fr, tau_l + fl, P, extra)


def saturate(tau, limit):
    """Torque limited to ±limit (``limit = inf``: unlimited)."""
    return np.minimum(np.maximum(tau, 0.0 - limit), limit)


def ring_slot(sample, cap):
    """Slot of a delay ring of ``cap`` slots that holds the command of control sample number
    ``sample``: ``sample mod cap`` (:func:`delayed_slot`)."""
    return sample - cap * np.floor(sample / cap)


def delayed_slot(step, n_delay, hold, cap):
    """The command applied over step ``step`` under a delay of ``n_delay`` steps: (its slot of
    the delay ring, whether it has arrived).

    The delay ring, defined once (the engine's loop and the Gymnasium environment, whose step
    is its control sample: ``hold = 1``): the controller is sampled every ``hold`` steps, sample
    ``j`` at step ``j·hold``, and its command stored in slot :func:`ring_slot` ``(j, cap)``; over
    step ``k`` the command of the latest sample taken at or before step ``k − n_delay`` is
    applied, sample ``⌊(k − n_delay) / hold⌋``, and zero torque while ``k < n_delay`` (not
    arrived).  A ring of ``cap ≥ n_delay / hold + 2`` slots still holds that sample after the
    sample of step ``k`` itself has been stored.  Steps, samples and sizes are whole numbers
    (integers or floats; exact below 2**53)."""
    return ring_slot(np.floor((step - n_delay) / hold), cap), step >= n_delay
