"""The on-board safety machine (mipctl.safety) against the targets of docs/robot.md, "Safety".

    python benchmarks/bench_safety.py            # writes benchmarks/results/bench_safety.json
    python benchmarks/bench_safety.py --n 100    # fewer runs (not for the docs)

1. **Pushed past recovery**: n runs of the robot preset (posture, EKF; compiled loop), 1 s,
   started tilted |α0| ∈ [0.6, 0.84] rad falling at |α̇0| ∈ [2, 4] rad/s the same way
   (random pose, speed, yaw rate; seeded), recorded at every control sample: in each run that
   tips over, the first sample whose estimate is past the tip-over angle applies duty 0 (and
   every later one); the lag from the first sample at which the *true* tilt is past it.
2. **Pick-up**: n robots lifted off the ground — the ground force removed: the body held
   still at its tilt (|α| ≤ 0.25 rad, drawn), the wheels spinning freely under the motor
   torque and the wheel friction (inertia I_wa + N²J); the IMU reads the held body (biases and
   noise of the sensor model), the encoders the free wheels — through the Python pipeline
   (EKF + posture, armed, driving to a goal 1-2 m away); the time to the disarm and its reason.
3. **No false disarm**: the random set of bench_robot (``random_set(n)``, 25 s, the preset):
   the disarms, and the largest wheel speed relative to the chassis on the ground (the margin
   of the pick-up threshold).
4. **Fuzzed readings**: NaN, ±inf, ±1e300 and large values in the readings (and the battery
   voltage) through the Python pipeline (vectorised) and the exported C (double and float):
   any non-finite duty, any |duty| > 1.
5. **Cortex-M4F** (when ``arm-none-eabi-gcc`` and ``qemu-system-arm`` are installed): the
   sizes of the exported pipelines with the machine (``mipctl.export.cortexm``, as
   ``bench_export.py``), and the emulated target walking the machine through every state
   (the readings of ``tests/test_safety.py``'s ``walk``) against the host build.
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import write  # noqa: E402

import mipctl  # noqa: E402
from mipctl._kernels.motors import motor_torques, wheel_speeds  # noqa: E402
from mipctl._kernels.realism import friction_torques  # noqa: E402
from mipctl._kernels.sensors import encoder_counts, imu_bias_init, imu_sample, imu_true  # noqa: E402
from mipctl.actuators import DCMotor  # noqa: E402
from mipctl.compare import random_set  # noqa: E402
from mipctl.export import Pipeline, export_c, load_c  # noqa: E402
from mipctl.realism import WheelFriction  # noqa: E402
from mipctl.safety import Safety  # noqa: E402
from mipctl.sensors import Sensors  # noqa: E402

T = 0.005
TIP = Safety().tip_angle


def past_recovery(n: int) -> dict:
    rng = np.random.default_rng(1)
    sgn = rng.choice([-1.0, 1.0], n)
    x0 = np.zeros((n, 7))
    x0[:, 0:2] = rng.uniform(-1, 1, (n, 2))
    x0[:, 2] = rng.uniform(-np.pi, np.pi, n)
    x0[:, 3] = sgn * rng.uniform(0.6, 0.84, n)
    x0[:, 4] = sgn * rng.uniform(2.0, 4.0, n)
    x0[:, 5] = rng.uniform(-0.5, 0.5, n)
    x0[:, 6] = rng.uniform(-0.5, 0.5, n)
    t0 = time.perf_counter()
    b = mipctl.simulate_batch(x0, controller="posture", realism="robot", duration=1.0, record_every=5,
                              mode="trajectories")
    wall = time.perf_counter() - t0
    tipped, bad, lags, why = 0, [], [], []
    for i in range(n):
        est, true = np.abs(b.estimates[i, :, 3]), np.abs(b.states[i, :, 3])
        past = np.flatnonzero(est >= TIP)
        if past.size == 0:
            continue
        tipped += 1
        k = past[0]                       # the first sample whose estimate is past the tip-over angle
        rest = np.isfinite(b.duty[i, k:, 0])
        if not (b.safety[i, k] == 0 and np.all(b.duty[i, k:][rest] == 0.0)):
            bad.append(i)
        why.append(str(b.disarm["reason"][i]))
        kt = np.flatnonzero(true >= TIP)
        if kt.size:               # samples from the true tilt's crossing to the disarm (< 0: before it)
            lags.append(int(round(b.disarm["t"][i] / T)) - int(kt[0]))
    lags = np.array(lags)
    off = (b.status == "ok") & (b.disarm["reason"] != "none")
    return {"runs": n, "fell": int(np.sum(b.status != "ok")), "tipped_past_threshold": tipped,
            "duty_zero_from_the_sample_past_the_threshold": tipped - len(bad), "failures": bad[:20],
            "disarm_reason_of_the_tipped": {r: why.count(r) for r in sorted(set(why))},
            "samples_from_true_crossing_to_disarm": {"min": int(lags.min()), "median": float(np.median(lags)),
                                                     "max": int(lags.max()),
                                                     "within_one": int(np.sum(lags <= 1))},
            "recovered": int(np.sum(b.status == "ok")), "recovered_but_disarmed": int(off.sum()),
            "wall_s": round(wall, 1)}


def pick_up(n: int, seconds: float = 1.0, safety: Safety | None = None) -> dict:
    """Lifted robots: the body held still, the wheels free (see the module docstring)."""
    rng = np.random.default_rng(2)
    sens = Sensors()
    S = sens.as_array()
    motor = DCMotor()
    M = motor.as_array()
    params = motor.reflected_params(mipctl.Params.paper())
    P = params.as_array()
    inertia = params.I_wa                                   # the wheel with the rotor reflected: I_wa + N² J
    fr = WheelFriction()
    al = rng.uniform(-0.25, 0.25, n)
    goal = (1.5, 0.5, 0.0)
    p = Pipeline("posture", "ekf", goal=goal, safety=safety)
    x0 = np.zeros((n, 7))
    x0[:, 3] = al
    p.reset(x0, np.zeros((n, 2)))
    bias = imu_bias_init(*rng.standard_normal((6, n)), S)
    held = imu_true(al, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, S, params.g)   # body rates and specific force, held
    w_imu, f_imu = np.array(np.broadcast_arrays(*held)).reshape(2, 3, n)
    phi = np.zeros((2, n))     # wheel angles relative to the chassis
    om = np.zeros((2, n))      # their rates
    duty = np.zeros((2, n))
    t_dis = np.full(n, np.nan)
    why = np.zeros(n)
    w_max = np.zeros(n)
    steps = int(round(seconds / T))
    for k in range(1, steps + 1):
        for _ in range(5):     # the free wheels over one period, 1 ms steps
            v, thd = params.R * 0.5 * (om[0] + om[1]), params.R * (om[0] - om[1]) / (2.0 * params.b)
            wr, wl = wheel_speeds(0.0, v, thd, P)
            tm = motor_torques(duty[0], duty[1], wr, wl, motor.battery_voltage, M)
            tf = friction_torques(0.0, v, thd, P, fr.viscous, fr.coulomb, fr.smoothing)
            acc = (np.array(tm) + np.array(tf)) / inertia
            phi += 1e-3 * om
            om += 1e-3 * acc
        g = imu_sample(*w_imu, *f_imu, *bias, *rng.standard_normal((6, n)), S)
        cnt = encoder_counts(phi[0] + al, phi[1] + al, al, S)
        out = p.step(np.stack([*g, *cnt], axis=-1), motor.battery_voltage)
        duty = out.duty.T.copy()
        w_max = np.where(np.isnan(t_dis), np.maximum(w_max, np.abs(om).max(axis=0)), w_max)
        new = np.isnan(t_dis) & (out.state == 0)
        t_dis[new] = k * T
        why[new] = out.reason[new]
    names = mipctl.safety.REASON_NAMES
    done = np.isfinite(t_dis)
    return {"runs": n, "disarmed": int(done.sum()), "within_0_5_s": int(np.sum(t_dis <= 0.5 + 1e-9)),
            "within_1_s": int(np.sum(t_dis <= 1.0 + 1e-9)), "seconds_simulated": seconds,
            "time_to_disarm_s": {"median": float(np.nanmedian(t_dis)), "max": float(np.nanmax(t_dis))},
            "reasons": {names[int(c)]: int(np.sum(why[done] == c)) for c in set(why[done])},
            "wheel_speed_before_disarm_max_rad_s": float(w_max.max()),
            "held_tilt_rad": [-0.25, 0.25], "goal": list(goal)}


def ground(n: int) -> dict:
    x0, goals = random_set(n, seed=0)
    t0 = time.perf_counter()
    b = mipctl.simulate_batch(x0, controller="posture", goal=goals, realism="robot", duration=25.0,
                              record_every=10, mode="trajectories")
    wall = time.perf_counter() - t0
    s = b.states
    P = mipctl.Params.paper().as_array()
    wr, wl = wheel_speeds(0.0, s[..., 5], s[..., 6], P[:, None, None])   # rotation rates: (v ± bθ̇)/R
    w = np.nanmax(np.maximum(np.abs(wr), np.abs(wl)), axis=1)
    rel = np.nanmax(np.abs(np.stack(wheel_speeds(s[..., 4], s[..., 5], s[..., 6], P[:, None, None]))), axis=(0, 2))
    return {"runs": n, "disarmed": int(np.sum(b.disarm["reason"] != "none")),
            "reasons": {r: int(np.sum(b.disarm["reason"] == r)) for r in set(b.disarm["reason"])},
            "falls": int(np.sum(b.status != "ok")),
            "wheel_rate_max_rad_s": float(w.max()), "wheel_speed_relative_to_chassis_max_rad_s": float(rel.max()),
            "pickup_speed_rad_s": Safety().pickup_speed, "wall_s": round(wall, 1)}


_BAD = np.array([np.nan, np.inf, -np.inf, 1e300, -1e300, 1e6, -1e6])


def _fuzzed(rng, n):
    base = np.array([0.0, 0.0, 0.0, -9.81 * math.sin(0.05), 0.0, 9.81 * math.cos(0.05), 0.0, 0.0, 14.8])
    R = np.tile(base, (n, 1)) + rng.normal(0.0, 0.5, (n, 9)) * np.array([1, 1, 1, 1, 1, 1, 0, 0, 0])
    hit = rng.random((n, 9)) < 0.15
    R[hit] = rng.choice(_BAD, hit.sum())
    return R


def fuzz(rows: int, samples: int, c_samples: int) -> dict:
    rng = np.random.default_rng(3)
    res = {}
    for est in ("ekf", "cf"):
        p = Pipeline("posture", est)
        p.reset(np.tile([0, 0, 0, 0.05, 0, 0, 0], (rows, 1)), np.zeros((rows, 2)))
        nan = big = 0
        for _ in range(samples):
            R = _fuzzed(rng, rows)
            o = p.step(R[:, :8], R[:, 8])
            nan += int(np.sum(~np.isfinite(o.duty)))
            big += int(np.sum(np.abs(o.duty) > 1.0))
        res[f"python_{est}"] = {"samples": rows * samples, "non_finite_duty": nan, "duty_beyond_1": big}
    with tempfile.TemporaryDirectory() as tmp:
        for prec in ("double", "float"):
            c = load_c(export_c(Pipeline("posture", "ekf"), Path(tmp) / prec, precision=prec))
            c.reset([0, 0, 0, 0.05, 0, 0, 0], (0, 0))
            nan = big = 0
            R = _fuzzed(rng, c_samples)
            cnt = rng.integers(-2**40, 2**40, (c_samples, 2)) * (rng.random((c_samples, 2)) < 0.15)
            for r, cn in zip(R, cnt):
                o = c.step(np.r_[r[:6], cn], r[8])
                nan += int(np.sum(~np.isfinite(o.duty)))
                big += int(np.sum(np.abs(o.duty) > 1.0))
            res[f"c_{prec}_ekf"] = {"samples": c_samples, "non_finite_duty": nan, "duty_beyond_1": big}
    return res


def cortex_m4() -> dict:
    from mipctl.export import cortexm
    if not (cortexm.have_cross_compiler() and cortexm.have_qemu()):
        return {"skipped": "arm-none-eabi-gcc or qemu-system-arm not installed"}
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
    from test_safety import walk
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        for est in ("ekf", "cf"):
            for prec in ("float", "double"):
                d = export_c(Pipeline("posture", est, safety=Safety(arm="hold")), Path(tmp) / f"{est}{prec}",
                             precision=prec)
                obj, fw = cortexm.object_sizes(d), cortexm.firmware_sizes(d)
                lines = len((d / "mip_pipeline.c").read_text().splitlines())
                out[f"{est}_posture_{prec}"] = {**obj, **fw, "c_lines": lines,
                                                "ram_with_stack": fw["ram_static"] + obj["stack_step"]}
        R, ovr = walk()
        for prec in ("double", "float"):
            d = export_c(Pipeline("posture", "cf", safety=Safety(arm="hold")), Path(tmp) / f"walk{prec}",
                         precision=prec)
            target = cortexm.run_qemu(d, [0, 0, 0, 0.05, 0, 0, 0], (0, 0), np.c_[R, ovr])
            c = load_c(d)
            c.reset([0, 0, 0, 0.05, 0, 0, 0], (0, 0))
            host = np.array([np.r_[o.duty, o.state, o.reason] for o in (c.step(r, overrun=v) for r, v in zip(R, ovr))])
            out[f"qemu_walk_cf_{prec}"] = {"samples": len(R), "state_and_reason_equal": bool(
                np.array_equal(target[:, [11, 12]], host[:, 2:])), "duty_max_abs_diff": float(
                np.max(np.abs(target[:, :2] - host[:, :2]))), "states": sorted({int(v) for v in host[:, 2]}),
                "reasons": sorted({int(v) for v in host[:, 3]})}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--no-write", action="store_true")
    a = ap.parse_args()
    out = {"safety": Safety().to_dict()}
    for name, fn in (("past_recovery", lambda: past_recovery(a.n)), ("pick_up", lambda: pick_up(a.n)),
                     ("ground", lambda: ground(a.n)), ("fuzz", lambda: fuzz(a.n, 50, 20 * a.n)),
                     ("cortex_m4", cortex_m4)):
        t = time.perf_counter()
        out[name] = fn()
        print(name, out[name], f"({time.perf_counter() - t:.0f} s)", flush=True)
    if not a.no_write and a.n == 1000:
        write("bench_safety", out)


if __name__ == "__main__":
    main()
