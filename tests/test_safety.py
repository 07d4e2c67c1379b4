"""The on-board safety state machine (mipctl._kernels.safety, mipctl.safety): each rule on
hand-made readings through Pipeline.step, the exported C equal to the Python pipeline through
every state, the closed loop's record of it (compiled = NumPy), and fuzzed readings."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import mipctl
from mipctl.export import Pipeline, export_c, load_c
from mipctl.export import cortexm
from mipctl.safety import REASON_NAMES, Safety, SafetyError

G = 9.81
T = 0.005                          # the pipeline's period
CPR = 360.0                        # the default encoders' counts per revolution
N_ARM = round(0.4 / T)             # samples held upright to arm (rc_balance START_DELAY 0.4 s)
N_SOFT = round(0.7 / T)            # soft-start samples (SOFT_START_SEC 0.7 s)
DISARMED, ARMING, ARMED = 0, 1, 2
WHY = {name: i for i, name in enumerate(REASON_NAMES)}


def still(al, ald=0.0, counts=(0, 0)):
    """Readings of a body at tilt ``al`` turning at ``ald`` about the axle, wheels at ``counts``."""
    return [0.0, ald, 0.0, -G * math.sin(al), 0.0, G * math.cos(al), float(counts[0]), float(counts[1])]


def ramp(a0, a1, rate=5.0):
    """Readings of a body turning from ``a0`` to ``a1`` [rad] at ``rate`` [rad/s] (gyro and
    accelerometer consistent)."""
    n = max(1, int(round(abs(a1 - a0) / (rate * T))))
    w = math.copysign(rate, a1 - a0)
    return [still(a0 + w * T * (i + 1), w) for i in range(n)]


def run(pipe, readings, overrun=None):
    """Outputs of a sequence: duty (n, 2), state (n,), reason (n,), estimate (n, 7)."""
    out = [pipe.step(r, overrun=0 if overrun is None else overrun[i]) for i, r in enumerate(readings)]
    return (np.array([o.duty for o in out]), np.array([float(o.state) for o in out]),
            np.array([float(o.reason) for o in out]), np.array([o.estimate for o in out]))


def armed_pipeline(al=0.02, estimator="cf", **safety):
    p = Pipeline("posture", estimator, safety=Safety(**safety))
    p.reset([0, 0, 0, al, 0, 0, 0])
    return p


def test_safety_thresholds_are_validated():
    assert Safety().vector().shape == (13,)
    for kw, msg in [({"arm": "now"}, "safety.arm = 'now': must be one of 'start', 'hold'"),
                    ({"tip_angle": -1.0}, "safety.tip_angle = -1.0: must be finite and > 0"),
                    ({"overruns": 2.5}, "safety.overruns = 2.5: must be an integer"),
                    ({"saturation_duty": 1.0}, "safety.saturation_duty = 1.0: must be in (0, 1)"),
                    ({"pickup_accel": 0.0}, "safety.pickup_accel = 0.0: must be finite and > 0"),
                    ({"pickup_filter": float("nan")}, "safety.pickup_filter = nan: must be finite and > 0")]:
        with pytest.raises(SafetyError, match=msg.replace("(", r"\(").replace(")", r"\)")):
            Safety(**kw)
    with pytest.raises(mipctl.RealismError, match="arm = 'x': must be one of"):
        mipctl.Realism.robot(arm="x")


def test_arms_after_0_4_s_held_upright_not_before():
    p = Pipeline("posture", "cf", safety=Safety(arm="hold"))
    p.reset([0, 0, 0, 0.05, 0, 0, 0])
    # held upright for 60 samples, tilted past 0.3 rad (the count restarts), then upright again
    seq = [still(0.05)] * 60 + ramp(0.05, 0.8) + [still(0.8)] * 5 + ramp(0.8, 0.05) + [still(0.05)] * (N_ARM + 10)
    duty, state, _, est = run(p, seq)
    upright = np.abs(est[:, 3]) < 0.3
    run_length = np.zeros(len(seq), dtype=int)
    for i, u in enumerate(upright):
        run_length[i] = (run_length[i - 1] + 1 if i else 1) if u else 0
    armed_at = np.flatnonzero(run_length == N_ARM)[0]        # the N_ARM-th upright sample in a row
    assert armed_at > 60 + N_ARM                              # the tilt restarted the count
    assert state[armed_at] == ARMED and np.all(state[:armed_at] != ARMED) and np.all(duty[:armed_at] == 0.0)
    assert np.all(state[:60] == ARMING) and np.all(state[~upright] == DISARMED)
    assert np.all(state[armed_at:] == ARMED)


def test_soft_start_ramps_the_duty_limit_from_0():
    p = Pipeline("posture", "cf", safety=Safety(arm="hold"))
    p.reset([0, 0, 0, 0.25, 0, 0, 0])
    duty, state, _, _ = run(p, [still(0.25)] * (N_ARM + 60))   # held at 0.25 rad: the law asks for much duty
    a = N_ARM - 1                                            # the sample that armed
    assert state[a] == ARMED and state[a - 1] == ARMING
    j = np.arange(1, 61)
    np.testing.assert_array_equal(np.abs(duty[a:a + 40, 0]), j[:40] / N_SOFT)     # the limit j/140, exactly
    assert np.all(np.abs(duty[a:a + 60]) <= j[:, None] / N_SOFT)


def test_tip_over_cuts_the_duty_at_the_next_sample():
    p = armed_pipeline(0.5)
    al = 0.5 + 2.0 * T * np.arange(100)                      # falling at 2 rad/s
    duty, state, why, est = run(p, [still(a, 2.0) for a in al])
    k = np.flatnonzero(np.abs(est[:, 3]) >= 0.85)[0]         # the first sample past rc_balance's TIP_ANGLE
    assert k > 5 and np.all(state[:k] == ARMED) and np.all(np.abs(duty[:k]) > 0.0)
    assert np.all(duty[k:] == 0.0) and np.all(state[k:] == DISARMED) and np.all(why[k:] == WHY["tip-over"])


def test_saturation_timeout_disarms():
    p = armed_pipeline(0.25, saturation_duty=0.4)            # (held still, the law asks for 0.45)
    duty, state, why, _ = run(p, [still(0.25)] * 150)
    sat = np.abs(duty[:, 0]) > 0.4
    first = np.flatnonzero(sat)[0]
    n = first + N_ARM               # rc_balance: disarm when the count exceeds 0.4 s of samples
    assert np.all(sat[first:n]) and np.all(state[:n] == ARMED)
    assert state[n] == DISARMED and why[n] == WHY["saturation"] and np.all(duty[n:] == 0.0)


def test_pick_up_disarms_when_the_wheels_spin_free():
    p = armed_pipeline(0.02)
    rate = 30.0 * T * CPR / (2 * np.pi)                      # counts per sample at 30 rad/s (> 20 rad/s)
    seq = [still(0.02)] * 20 + [still(0.02, 0.0, (round(i * rate), round(i * rate))) for i in range(1, 40)]
    duty, state, why, _ = run(p, seq)
    n = round(0.1 / T)                                       # spinning free for pickup_time = 0.1 s
    assert np.all(state[:20 + n - 1] == ARMED)
    assert state[20 + n - 1] == DISARMED and why[20 + n - 1] == WHY["pick-up"] and np.all(duty[20 + n - 1:] == 0)


def spin_up(acc, ald=0.0, w0=-15.0, w1=19.0, lead=20):
    """Readings of the body still at 0.02 rad (pitch rate ``ald``) while the wheels turn at ``w0``
    [rad/s] for ``lead`` samples, then at ``acc`` [rad/s²] to ``w1`` and stay there (counts
    rounded)."""
    seq, phi = [], 0.0
    for i in range(lead + 120):
        w = w0 if i < lead else min(w0 + acc * T * (i - lead + 1), w1)
        phi += w * T
        c = round(phi * CPR / (2 * np.pi))
        seq.append(still(0.02, ald, (c, c)))
    return seq


@pytest.mark.parametrize("acc, still_body, cue, disarm", [
    (150.0, True, True, True),      # lifted: the wheels reverse fast, the body still -> pick-up
    (150.0, True, False, False),    # the same without the acceleration cue: below 20 rad/s, never
    (150.0, False, True, False),    # the body responds (on the ground it turns with the wheels)
    (60.0, True, True, False),      # an acceleration a balancing robot has on the ground
])
def test_pick_up_by_the_wheels_acceleration_while_the_body_is_still(acc, still_body, cue, disarm):
    """Wheels that go from −15 to 19 rad/s (below pickup_speed, 20 rad/s: the speed rule alone
    never fires) at 150 rad/s² while the body does not move are a pick-up (within 0.2 s); not at
    60 rad/s², not with the body turning at 0.5 rad/s, not with the acceleration cue off."""
    p = armed_pipeline(0.02, **({} if cue else {"pickup_accel": 1e9}))
    _, state, why, _ = run(p, spin_up(acc, ald=0.0 if still_body else 0.5))
    off = np.flatnonzero(state == DISARMED)
    if disarm:
        assert off.size and why[off[0]] == WHY["pick-up"] and (off[0] - 20 + 1) * T <= 0.2
    else:
        assert off.size == 0


@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_non_finite_reading_gives_zero_duty_and_reason_non_finite(bad):
    p = armed_pipeline(0.05)
    seq = [still(0.05)] * 10 + [still(0.05)[:1] + [bad] + still(0.05)[2:]] + [still(0.05)] * 10
    duty, state, why, est = run(p, seq)
    assert np.all(state[:10] == ARMED) and np.all(duty[:10] != 0.0)
    assert np.all(duty[10:] == 0.0) and state[10] == DISARMED and why[10] == WHY["non-finite"]
    assert np.all(state[11:] == DISARMED)                    # held upright, not laid down: stays off
    assert np.all(np.isfinite(est[11:])) and np.all(np.isfinite(p.Z))   # the filter skipped the bad sample


def test_overruns_in_a_row_disarm():
    p = armed_pipeline(0.05)
    ovr = [0] * 5 + [1, 1, 0] + [1, 1, 1] + [0] * 3
    duty, state, why, _ = run(p, [still(0.05)] * len(ovr), ovr)
    assert np.all(state[:10] == ARMED) and state[10] == DISARMED and why[10] == WHY["overrun"]
    assert np.all(duty[10:] == 0.0)


def walk():
    """Readings and overrun flags that take the machine through every state and every reason
    but saturation: arming, soft start, non-finite, laid down and re-armed, pick-up, overrun,
    tip-over."""
    rate = 30.0 * T * CPR / (2 * np.pi)
    down_up = ramp(0.05, 1.0) + [still(1.0)] * (N_ARM + 5) + ramp(1.0, 0.05) + [still(0.05)] * (N_ARM + 5)
    seq = [still(0.05)] * (N_ARM + 10)                                   # arming, armed, soft start
    seq += [[0.0, math.nan] + still(0.05)[2:]] + [still(0.05)] * 5 + down_up   # non-finite
    spin = round(rate) * np.arange(1, 25)
    seq += [still(0.05, 0.0, (c, -c)) for c in spin]                     # pick-up
    seq += [still(0.05, 0.0, (spin[-1], -spin[-1]))] + down_up
    ovr = np.zeros(len(seq) + 3 + len(down_up) + 100)
    ovr[len(seq):len(seq) + 3] = 1                                       # overruns
    seq += [[0.0, 0.0, 0.0] + still(0.05, 0.0, (spin[-1], -spin[-1]))[3:]] * 3 + down_up
    seq += [[0.0, 2.0] + still(0.5 + 0.01 * i)[2:6] + [spin[-1], -spin[-1]] for i in range(100)]   # tip-over
    return np.array(seq, dtype=float), ovr


needs_qemu = pytest.mark.skipif(not (cortexm.have_cross_compiler() and cortexm.have_qemu()),
                                reason="arm-none-eabi-gcc or qemu-system-arm not installed")


@needs_qemu
def test_emulated_cortex_m4_walks_the_machine_as_the_host(tmp_path):
    pipe = Pipeline("posture", "cf", safety=Safety(arm="hold"))
    d = export_c(pipe, tmp_path, precision="double")
    R, ovr = walk()
    target = cortexm.run_qemu(d, [0, 0, 0, 0.05, 0, 0, 0], (0, 0), np.c_[R, ovr])
    c = load_c(d)
    c.reset([0, 0, 0, 0.05, 0, 0, 0], (0, 0))
    host = np.array([np.r_[o.duty, o.state, o.reason] for o in (c.step(r, overrun=v) for r, v in zip(R, ovr))])
    np.testing.assert_array_equal(target[:, [11, 12]], host[:, 2:])
    assert np.max(np.abs(target[:, :2] - host[:, :2])) <= 1e-10


def test_a_run_that_falls_records_duty_safety_and_the_disarm():
    r = mipctl.simulate([0, 0, 0, 0.8, 2.0, 0, 0], controller="posture", realism="robot", duration=0.5,
                        compiled=False)
    assert r.status == "fell" and r.meta["disarm"]["reason"] == "tip-over"
    td = r.meta["disarm"]["t"]
    k = np.flatnonzero(r.t >= td - 1e-12)[0]
    assert abs(r.estimates[k, 3]) >= 0.85 > abs(r.estimates[k - 1, 3])     # the sample past the threshold
    assert np.all(r.safety[:k] == ARMED) and np.all(r.safety[k:-1] == DISARMED)
    assert np.all(np.abs(r.duty[5:k]) > 0.0) and np.all(r.duty[k:-1] == 0.0)
    assert r.duty.shape == (len(r.t), 2) and np.nanmax(np.abs(r.duty)) <= 1.0
    # without the robot chain no duty is recorded
    ideal = mipctl.simulate(mipctl.PAPER_X0, duration=0.05, compiled=False)
    assert np.all(np.isnan(ideal.duty)) and ideal.safety is None and "disarm" not in ideal.meta


def test_arm_hold_starts_disarmed_and_arms_when_upright():
    R = mipctl.Realism.robot(arm="hold")
    # exactly upright and at rest: the unpowered robot stays there (its estimate within 0.3 rad)
    r = mipctl.simulate([0, 0, 0, 0, 0, 0, 0], controller="posture", realism=R, duration=0.6, compiled=False)
    assert r.safety[0] == DISARMED and r.meta["disarm"] is None
    k = np.flatnonzero(r.safety == ARMED)[0]
    assert np.all(r.duty[:k] == 0.0) and np.all(np.abs(r.duty[k]) <= 1.0 / N_SOFT)   # the soft start's first
    assert r.safety[5] == ARMING and abs(r.t[k] - N_ARM * T) < 1e-9
    d = mipctl.simulate([0, 0, 0, 0.05, 0, 0, 0], controller="posture", realism="robot", duration=0.05,
                        compiled=False)
    assert d.safety[0] == ARMED


def test_compiled_loop_equals_numpy_loop_for_a_run_that_disarms():
    x0 = [0, 0, 0, 0.8, 2.0, 0, 0]
    kw = dict(controller="posture", realism="robot", duration=0.4)
    a = mipctl.simulate(x0, compiled=False, **kw)
    b = mipctl.simulate(x0, fastmath="exact", **kw)
    assert b.meta["engine"] != "numpy" and a.meta["disarm"] == b.meta["disarm"] is not None
    for f in ("states", "estimates", "duty", "safety", "torques"):
        np.testing.assert_array_equal(getattr(b, f), getattr(a, f))
    X = np.array([x0, [0, 0, 0, 0.05, 0, 0, 0]])
    bb = mipctl.simulate_batch(X, mode="trajectories", fastmath="exact", **kw)
    assert list(bb.disarm["reason"]) == ["tip-over", "none"] and bb.disarm["t"][0] == a.meta["disarm"]["t"]
    assert np.isnan(bb.disarm["t"][1])
    cols = bb.columns()                                   # the disarm in the per-run table (sweeps, Parquet)
    assert list(cols["disarm_reason"]) == ["tip-over", "none"] and cols["disarm_t"][0] == bb.disarm["t"][0]
    np.testing.assert_array_equal(bb.duty[0, :len(a.t) - 1], a.duty[:-1])
    np.testing.assert_array_equal(bb.safety[0, :len(a.t) - 1], a.safety[:-1])


_reading = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.sampled_from([0.0, 1e300, -1e300, 9.81]))


@settings(max_examples=40, deadline=None)
@given(st.lists(st.lists(_reading, min_size=9, max_size=9), min_size=1, max_size=6),
       st.sampled_from(["ekf", "cf"]))
def test_duty_is_always_finite_and_within_one(samples, estimator):
    p = Pipeline("posture", estimator)
    p.reset([0, 0, 0, 0.05, 0, 0, 0])
    for s in samples:
        r = np.array(s[:8])
        o = p.step(r, vbat=s[8], overrun=0)
        assert np.all(np.isfinite(o.duty)) and np.all(np.abs(o.duty) <= 1.0)
        assert float(o.state) in (0.0, 1.0, 2.0)
        p.step(still(0.05))
