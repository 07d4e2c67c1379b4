"""The robot as built (``realism="robot"``) against the targets of docs/robot.md.

    python benchmarks/bench_robot.py            # writes benchmarks/results/bench_robot.json
    python benchmarks/bench_robot.py --n 200    # a smaller random set (not for the docs)

1. **Random set**: ``mipctl.compare.random_set(1000, seed=0)`` (|x|, |y| ≤ 5 m, any heading,
   |α| ≤ 0.25, rates ≤ 0.5, random goals), 25 s runs, the posture controller on board,
   ``Realism.robot()`` (seed 0: run i draws its sensors and its plant from (0, i)).
   Success = status ok, within 2 cm and 2° of the goal (true state) from some time ≤ 20 s to
   the end, peak |α| ≤ 0.35 rad.  Cases: the preset with the EKF and with the complementary
   filter (the definition of the target); then, labelled, the preset without the wheel
   radius/track mismatch (masses and inertias ±20 % only), without any mismatch, and with
   the EKF's gyro-aided heading.  Estimation statistics from the same runs (recorded at
   20 Hz): RMS tilt and speed error, final heading error, odometry drift (the estimated
   position's distance to the true one at the end, and per metre of path).
2. **Paper's x(0)**, 25 s: the time from which the robot stays within 2 cm / 2°, for seeds
   0..19 of the preset (each seed another draw of sensors and plant), EKF and CF, and the same
   with masses and inertias only.
3. **Exported C in closed loop** (``load_c``): the paper's x(0), 20 s, the exported double
   pipeline against the Python pipeline on the NumPy path (the same readings: maximum
   difference of the states, estimates and torques); the float pipeline's run and its
   2 cm / 2° time.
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
from mipctl._kernels.laws import wrap_angle  # noqa: E402
from mipctl.compare import random_set  # noqa: E402
from mipctl.estimators import Estimator  # noqa: E402

DURATION, BY, TOL_POS, TOL_ANG, ALPHA_MAX = 25.0, 20.0, 0.02, math.radians(2.0), 0.35
MASSES = {"M_b": 0.2, "M_w": 0.2, "I_x": 0.2, "I_y": 0.2, "I_z": 0.2, "I_wd": 0.2, "I_wa": 0.2}
CASES = {
    "ekf": ("the preset (EKF)", dict()),
    "cf": ("the preset with the complementary filter", dict(estimator="cf")),
    "ekf_no_R_b_mismatch": ("EKF, wheel radius and track exact (masses and inertias ±20 %)", dict(mismatch=MASSES)),
    "cf_no_R_b_mismatch": ("CF, wheel radius and track exact (masses and inertias ±20 %)",
                           dict(estimator="cf", mismatch=MASSES)),
    "ekf_no_mismatch": ("EKF, no parameter mismatch", dict(mismatch=None)),
    "ekf_gyro_heading": ("the preset, EKF with gyro-aided heading",
                         dict(estimator=Estimator("ekf", {"heading": "gyro"}))),
}


def realism(kw: dict, seed: int = 0) -> mipctl.Realism:
    kw = dict(kw)
    est = kw.pop("estimator", "ekf")
    return mipctl.Realism.robot(est, seed=seed, **kw)


def success(b) -> np.ndarray:
    return (b.status_code == 0) & (b.t_settle_pose <= BY) & (b.peak_alpha <= ALPHA_MAX)


def random_case(n: int, kw: dict) -> dict:
    X, G = random_set(n, seed=0)
    R = realism(kw)
    mipctl.simulate_batch(X[:64], controller="posture", goal=G[:64], realism=R, duration=0.1)  # compile / load
    t = time.perf_counter()
    b = mipctl.simulate_batch(X, controller="posture", goal=G, realism=R, duration=DURATION,
                              pose_tolerance=(TOL_POS, TOL_ANG), tolerances=(TOL_POS,), mode="trajectories",
                              record_every=50)
    wall = time.perf_counter() - t
    ok = success(b)
    S, E = b.states, b.estimates
    path = np.nansum(np.hypot(np.diff(S[:, :, 0], axis=1), np.diff(S[:, :, 1], axis=1)), axis=1)
    last = np.array([np.flatnonzero(np.isfinite(S[i, :, 0]))[-1] for i in range(len(S))])
    fin_S, fin_E = S[np.arange(len(S)), last], E[np.arange(len(S)), last]
    drift = np.hypot(fin_E[:, 0] - fin_S[:, 0], fin_E[:, 1] - fin_S[:, 1])
    err = E - S
    tilt = np.sqrt(np.nanmean(err[:, :, 3] ** 2, axis=1))
    vel = np.sqrt(np.nanmean(err[:, :, 5] ** 2, axis=1))
    head = np.abs(wrap_angle(fin_E[:, 2] - fin_S[:, 2]))
    pe, ae = b.final_pos_err, b.final_ang_err
    pct = lambda a: [float(v) for v in np.percentile(a, [50, 90, 100])]  # noqa: E731
    return {
        "n": n, "wall_s": wall, "rk4_steps_per_s": float(np.sum(np.rint(b.t_end / 1e-3)) / wall),
        "engine": b.meta["engine"], "success_rate": float(ok.mean()), "fell": int((b.status_code != 0).sum()),
        "peak_alpha_max": float(b.peak_alpha.max()), "peak_torque_max": float(b.peak_torque.max()),
        "fail_pos_over_2cm_at_end": int((pe >= TOL_POS).sum()), "fail_ang_over_2deg_at_end": int((ae >= TOL_ANG).sum()),
        "fail_settled_after_20s": int((np.isfinite(b.t_settle_pose) & (b.t_settle_pose > BY)).sum()),
        "fail_peak_alpha": int((b.peak_alpha > ALPHA_MAX).sum()),
        "final_pos_err_m_p50_p90_max": pct(pe), "final_ang_err_deg_p50_p90_max": pct(np.degrees(ae)),
        "rms_tilt_err_deg_mean": float(np.degrees(tilt.mean())), "rms_tilt_err_deg_p90": float(np.degrees(
            np.percentile(tilt, 90))),
        "rms_v_err_mm_s_mean": float(1e3 * vel.mean()),
        "odometry_drift_m_p50_p90_max": pct(drift), "odometry_drift_per_m_path_median": float(np.median(drift / path)),
        "final_heading_err_deg_p50_p90_max": pct(np.degrees(head)),
        "path_m_p50_max": [float(np.median(path)), float(path.max())],
    }


def paper_start(seeds: int) -> dict:
    out = {}
    for name in ("ekf", "cf", "ekf_no_R_b_mismatch", "cf_no_R_b_mismatch"):
        kw = CASES[name][1]
        ts, errs, alpha = [], [], []
        for s in range(seeds):
            b = mipctl.simulate_batch(np.array([mipctl.PAPER_X0]), controller="posture", realism=realism(kw, s),
                                      duration=DURATION, pose_tolerance=(TOL_POS, TOL_ANG), tolerances=(TOL_POS,))
            ts.append(float(b.t_settle_pose[0]) if b.status_code[0] == 0 else math.nan)
            errs.append(float(b.final_pos_err[0]))
            alpha.append(float(b.peak_alpha[0]))
        ts = np.array(ts)
        out[name] = {"label": CASES[name][0], "seeds": seeds, "t_within_2cm_2deg": [None if not math.isfinite(v) else v
                                                                                    for v in ts],
                     "fraction_by_12s": float(np.mean(np.nan_to_num(ts, nan=np.inf) <= 12.0)),
                     "seed0_t": None if not math.isfinite(ts[0]) else float(ts[0]), "final_pos_err_m": errs,
                     "peak_alpha_max": float(max(alpha))}
        print(name, out[name]["fraction_by_12s"], ts, file=sys.stderr)
    return out


def exported_c() -> dict:
    from mipctl.export import Pipeline, export_c, load_c

    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        t = time.perf_counter()
        rp = mipctl.simulate(mipctl.PAPER_X0, controller="posture", realism="robot", duration=20.0, compiled=False,
                             record_every=10)
        t_py = time.perf_counter() - t
        for prec in ("double", "float"):
            c = load_c(export_c(Pipeline("posture", "ekf"), Path(tmp) / prec, precision=prec))
            t = time.perf_counter()
            rc = mipctl.simulate(mipctl.PAPER_X0, controller=c, realism="robot", duration=20.0, record_every=10)
            wall = time.perf_counter() - t
            b = mipctl.simulate_batch(np.array([mipctl.PAPER_X0]), controller=c, realism="robot", duration=DURATION,
                                      pose_tolerance=(TOL_POS, TOL_ANG), tolerances=(TOL_POS,))
            out[prec] = {"status": rc.status, "wall_s_20s_run": wall,
                         "max_abs_diff_states_vs_python": float(np.abs(rc.states - rp.states).max()),
                         "max_abs_diff_estimates_vs_python": float(np.abs(rc.estimates - rp.estimates).max()),
                         "max_abs_diff_torques_vs_python": float(np.abs(rc.torques - rp.torques).max()),
                         "t_within_2cm_2deg_25s": float(b.t_settle_pose[0]),
                         "final_pos_err_m": float(b.final_pos_err[0]),
                         "peak_alpha": float(b.peak_alpha[0])}
            print(prec, out[prec], file=sys.stderr)
        # the same without the wheel radius / track mismatch: the task itself
        for prec in ("double", "float"):
            c = load_c(export_c(Pipeline("posture", "ekf"), Path(tmp) / (prec + "m"), precision=prec))
            R = mipctl.Realism.robot(mismatch=MASSES)
            b = mipctl.simulate_batch(np.array([mipctl.PAPER_X0]), controller=c, realism=R, duration=DURATION,
                                      pose_tolerance=(TOL_POS, TOL_ANG), tolerances=(TOL_POS,))
            out[prec]["no_R_b_mismatch_t_within_2cm_2deg"] = float(b.t_settle_pose[0])
    out["python_numpy_wall_s_20s_run"] = t_py
    return out


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--no-write", action="store_true")
    a = ap.parse_args(argv)
    out = {"command": "python benchmarks/bench_robot.py", "duration": DURATION, "success_by": BY,
           "tolerance": {"pos_m": TOL_POS, "ang_deg": math.degrees(TOL_ANG)}, "peak_alpha_max": ALPHA_MAX,
           "realism": mipctl.Realism.robot().describe(), "random": {}}
    for name, (label, kw) in CASES.items():
        r = random_case(a.n, kw)
        r["label"] = label
        out["random"][name] = r
        print(name, {k: r[k] for k in ("success_rate", "fell", "peak_alpha_max", "wall_s")}, file=sys.stderr)
    out["paper_x0"] = paper_start(a.seeds)
    out["exported_c"] = exported_c()
    if not a.no_write and a.n == 1000:
        write("bench_robot", out)
    return out


if __name__ == "__main__":
    main()
