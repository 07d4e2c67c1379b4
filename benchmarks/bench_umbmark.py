"""Odometry calibration (UMBmark) on many uncalibrated robots, and the calibrated robot preset.

    python benchmarks/bench_umbmark.py                  # writes benchmarks/results/bench_umbmark.json
    python benchmarks/bench_umbmark.py --robots 10 --n 50   # smaller (not for the docs)

1. **UMBmark** (:func:`mipctl.calibrate.umbmark`, 4 m squares, 5 runs each way, a tape of 1 mm
   standard deviation) on robots 0..N−1 of ``Realism.robot(calibrated=False)`` (seed 0: mean
   wheel radius, wheel-diameter ratio and track each within ±1 %; masses and inertias ±20 %):
   E_max,syst before and after the correction, its reduction, and the residual of the
   corrected belief — |E_d − 1|, |E_b − 1|, |E_s − 1| of the true robot over what it then
   believes (median, 90th percentile, max).  Those residuals set the preset's ranges
   (:data:`mipctl.realism.ROBOT_MISMATCH`: ±r of R, E_d, b with r the 90th percentile).
2. **The calibrated preset on the random set** (``mipctl.compare.random_set(n, seed=0)``, 25 s,
   posture on board, ``Realism.robot()``; success as ``bench_robot.py``: no fall, within 2 cm
   and 2° of the goal from some time ≤ 20 s to the end, peak |α| ≤ 0.35 rad), and the same set
   with the uncalibrated robot.
3. The size of what the plant's mean-radius inertia neglects: the wheels' kinetic energy with
   radii R_r ≠ R_l has a cross term m_vθ v θ̇, m_vθ = I_wa b (1/R_r² − 1/R_l²), against the yaw
   inertia b4 and the translational mass b3 of the model.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import RESULTS, write  # noqa: E402

import mipctl  # noqa: E402
from mipctl.actuators import DCMotor  # noqa: E402
from mipctl.calibrate import umbmark  # noqa: E402
from mipctl.compare import random_set  # noqa: E402

DURATION, BY, TOL_POS, TOL_ANG, ALPHA_MAX = 25.0, 20.0, 0.02, math.radians(2.0), 0.35
TABLE2 = mipctl.Params.paper()
#: the robot preset before the calibration (one radius, ±0.5 % of R and b): the runs of bench_robot.json
OLD_PRESET = {"M_b": 0.2, "M_w": 0.2, "R": 0.005, "b": 0.005, "I_x": 0.2, "I_y": 0.2, "I_z": 0.2, "I_wd": 0.2,
              "I_wa": 0.2}


def stats(a) -> dict:
    a = np.asarray(a, dtype=float)
    return {"median": float(np.median(a)), "p90": float(np.percentile(a, 90)), "max": float(a.max())}


def calibrations(n: int) -> dict:
    R = mipctl.Realism.robot(calibrated=False)
    rows = []
    t0 = time.perf_counter()
    for i in range(n):
        u = umbmark(R, side=4.0, runs=5, seed=i, robot=i)
        ed, eb, es = u.residual
        rows.append({"robot": i, "E_d_true": u.plant.E_d, "E_b_true": u.plant.b / TABLE2.b,
                     "E_s_true": u.plant.R / TABLE2.R, "E_d": u.E_d, "E_b": u.E_b, "E_s": u.E_s,
                     "e_max_before": u.e_max_before, "e_max_after": u.e_max_after,
                     "residual_E_d": ed, "residual_E_b": eb, "residual_E_s": es})
        print(f"robot {i}: E_max {1e3 * u.e_max_before:.1f} -> {1e3 * u.e_max_after:.1f} mm, residual E_d-1 "
              f"{ed - 1:+.2e}, E_b-1 {eb - 1:+.2e}, E_s-1 {es - 1:+.2e}", file=sys.stderr)
    before = np.array([r["e_max_before"] for r in rows])
    after = np.array([r["e_max_after"] for r in rows])
    return {"robots": n, "side_m": 4.0, "runs": 5, "tape_std_m": 1e-3, "wall_s": time.perf_counter() - t0,
            "e_max_before_m": stats(before), "e_max_after_m": stats(after),
            "reduction": stats(before / after), "reduction_median": float(np.median(before / after)),
            "abs_residual_E_d": stats([abs(r["residual_E_d"] - 1) for r in rows]),
            "abs_residual_E_b": stats([abs(r["residual_E_b"] - 1) for r in rows]),
            "abs_residual_E_s": stats([abs(r["residual_E_s"] - 1) for r in rows]), "rows": rows}


def random_case(n: int, calibrated: bool, mismatch=None) -> dict:
    X, G = random_set(n, seed=0)
    R = mipctl.Realism.robot(calibrated=calibrated)
    R = R.replace(mismatch=mismatch) if mismatch is not None else R
    mipctl.simulate_batch(X[:64], controller="posture", goal=G[:64], realism=R, duration=0.1)  # compile / load
    t0 = time.perf_counter()
    b = mipctl.simulate_batch(X, controller="posture", goal=G, realism=R, duration=DURATION,
                              pose_tolerance=(TOL_POS, TOL_ANG), tolerances=(TOL_POS,), mode="trajectories",
                              record_every=1000)
    wall = time.perf_counter() - t0
    ok = (b.status_code == 0) & (b.t_settle_pose <= BY) & (b.peak_alpha <= ALPHA_MAX)
    err = np.hypot(b.final_states[:, 0] - G[:, 0], b.final_states[:, 1] - G[:, 1])
    drift = np.hypot(b.estimates[:, -1, 0] - b.states[:, -1, 0], b.estimates[:, -1, 1] - b.states[:, -1, 1])
    return {"n": n, "calibrated": calibrated, "mismatch": R.mismatch.describe(), "success_rate": float(ok.mean()),
            "fell": int((b.status_code != 0).sum()),
            "within_2cm_at_end": float((err < TOL_POS).mean()), "final_position_error_mm": stats(1e3 * err),
            "odometry_drift_mm": stats(1e3 * drift), "peak_alpha_max": float(b.peak_alpha.max()),
            "alpha_over_limit": int((b.peak_alpha > ALPHA_MAX).sum()), "wall_s": wall}


def neglected_inertia(e_d: float = 1.01) -> dict:
    p = DCMotor().reflected_params(mipctl.Params.paper()).replace(E_d=e_d)
    rr, rl = p.wheel_radii()
    m = p.I_wa * p.b * (1 / rr ** 2 - 1 / rl ** 2)
    return {"E_d": e_d, "I_wa_reflected": p.I_wa, "m_v_theta": m, "b3": p.b3, "b4": p.b4,
            "relative_to_sqrt_b3_b4": abs(m) / math.sqrt(p.b3 * p.b4)}


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", type=int, default=100, help="uncalibrated robots calibrated (default 100)")
    ap.add_argument("--n", type=int, default=1000, help="size of the random set (default 1000)")
    ap.add_argument("--skip-calibration", action="store_true", help="only the random set (keeps the last UMBmark part)")
    ap.add_argument("--skip-random", action="store_true", help="only UMBmark (keeps the last random-set part)")
    args = ap.parse_args(argv)
    last = RESULTS / "bench_umbmark.json"
    out = json.loads(last.read_text()) if last.exists() else {}
    out.pop("benchmark", None)
    out.pop("machine", None)
    out["neglected_inertia"] = neglected_inertia()
    if not args.skip_calibration:
        out["umbmark"] = calibrations(args.robots)
    if not args.skip_random:
        out["random_set"] = {"calibrated": random_case(args.n, True), "uncalibrated": random_case(args.n, False),
                             "preset_before": random_case(args.n, True, OLD_PRESET)}
    for k, v in out.get("random_set", {}).items():
        print(f"{k}: success {100 * v['success_rate']:.1f} % of {v['n']}, within 2 cm at the end "
              f"{100 * v['within_2cm_at_end']:.1f} %, {v['wall_s']:.0f} s", file=sys.stderr)
    write("bench_umbmark", out)
    return out


if __name__ == "__main__":
    main()
