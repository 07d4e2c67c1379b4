"""Odometry calibration (UMBmark) on many uncalibrated robots, and the calibrated robot preset.

    python benchmarks/bench_umbmark.py                  # writes benchmarks/results/bench_umbmark.json
    python benchmarks/bench_umbmark.py --robots 10 --n 50   # smaller (not for the docs)
    python benchmarks/bench_umbmark.py --skip-random        # only part 1 (keeps the JSON's part 2), --skip-calibration

1. **UMBmark** (:func:`mipctl.calibrate.umbmark`, 4 m squares, 5 runs each way, a tape of 1 mm
   standard deviation) on robots 0..N−1 of ``Realism.robot(calibrated=False)`` (seed 0: mean
   wheel radius, wheel-diameter ratio and track each within ±1 %; masses and inertias ±20 %):
   E_max,syst before and after the correction, its reduction, and the residual of the
   corrected belief — |E_d − 1|, |E_b − 1|, |E_s − 1| of the true robot over what it then
   believes (median, 90th percentile, max).  Those residuals set the preset's ranges
   (:data:`mipctl.realism.ROBOT_MISMATCH`: ±r of R, E_d, b with r the 90th percentile).
2. **The calibrated preset on the random set** (``bench_robot.random_case``:
   ``mipctl.compare.random_set(n, seed=0)``, 25 s, posture on board; success: no fall, within
   2 cm and 2° of the goal from some time ≤ 20 s to the end, peak |α| ≤ 0.35 rad):
   ``Realism.robot()``, the uncalibrated robot, and the preset before the calibration (±0.5 %
   of R and b, one radius: the runs of ``bench_robot.json``).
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
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import RESULTS, write  # noqa: E402

import mipctl  # noqa: E402
from mipctl.actuators import DCMotor  # noqa: E402
from mipctl.calibrate import umbmark  # noqa: E402
from bench_robot import random_case  # noqa: E402

TABLE2 = mipctl.Params.paper()
#: the robot preset before the calibration (one radius, ±0.5 % of R and b): the runs of bench_robot.json
OLD_PRESET = {"M_b": 0.2, "M_w": 0.2, "R": 0.005, "b": 0.005, "I_x": 0.2, "I_y": 0.2, "I_z": 0.2, "I_wd": 0.2,
              "I_wa": 0.2}


def stats(a) -> dict:
    a = np.asarray(a, dtype=float)
    return {"median": float(np.median(a)), "p90": float(np.percentile(a, 90)), "max": float(a.max())}


def calibrate_one(i: int) -> dict:
    """UMBmark on robot ``i`` of the uncalibrated preset (seed i for the runs and the tape)."""
    u = umbmark(mipctl.Realism.robot(calibrated=False), side=4.0, runs=5, seed=i, robot=i)
    ed, eb, es = u.residual
    print(f"robot {i}: E_max {1e3 * u.e_max_before:.1f} -> {1e3 * u.e_max_after:.1f} mm, residual E_d-1 "
          f"{ed - 1:+.2e}, E_b-1 {eb - 1:+.2e}, E_s-1 {es - 1:+.2e}", file=sys.stderr, flush=True)
    return {"robot": i, "E_d_true": u.plant.E_d, "E_b_true": u.plant.b / TABLE2.b, "E_s_true": u.plant.R / TABLE2.R,
            "E_d": u.E_d, "E_b": u.E_b, "E_s": u.E_s, "e_max_before": u.e_max_before, "e_max_after": u.e_max_after,
            "residual_E_d": ed, "residual_E_b": eb, "residual_E_s": es}


def calibrations(n: int, jobs: int) -> dict:
    t0 = time.perf_counter()
    if jobs > 1:
        with ProcessPoolExecutor(jobs) as pool:
            rows = list(pool.map(calibrate_one, range(n)))
    else:
        rows = [calibrate_one(i) for i in range(n)]
    before = np.array([r["e_max_before"] for r in rows])
    after = np.array([r["e_max_after"] for r in rows])
    return {"robots": n, "side_m": 4.0, "runs": 5, "tape_std_m": 1e-3, "wall_s": time.perf_counter() - t0,
            "e_max_before_m": stats(before), "e_max_after_m": stats(after),
            "reduction": stats(before / after), "reduction_median": float(np.median(before / after)),
            "abs_residual_E_d": stats([abs(r["residual_E_d"] - 1) for r in rows]),
            "abs_residual_E_b": stats([abs(r["residual_E_b"] - 1) for r in rows]),
            "abs_residual_E_s": stats([abs(r["residual_E_s"] - 1) for r in rows]), "rows": rows}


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
    ap.add_argument("--jobs", type=int, default=2, help="processes for the calibrations (default 2)")
    ap.add_argument("--skip-random", action="store_true", help="only UMBmark (keeps the last random-set part)")
    args = ap.parse_args(argv)
    out = {"neglected_inertia": neglected_inertia()}
    if not args.skip_calibration:
        out["umbmark"] = calibrations(args.robots, args.jobs)
    if not args.skip_random:
        # (bench_robot's random-set case: the same runs, success rule and statistics)
        out["random_set"] = {"calibrated": random_case(args.n, {}),
                             "uncalibrated": random_case(args.n, {"calibrated": False}),
                             "preset_before": random_case(args.n, {"mismatch": OLD_PRESET})}
    for k, v in out.get("random_set", {}).items():
        print(f"{k}: success {100 * v['success_rate']:.1f} % of {v['n']}, {v['wall_s']:.0f} s", file=sys.stderr)
    last = RESULTS / "bench_umbmark.json"      # the part not run now is kept (read when writing)
    kept = json.loads(last.read_text()) if last.exists() else {}
    for k in ("umbmark", "random_set"):
        if k not in out and k in kept:
            out[k] = kept[k]
    write("bench_umbmark", out)
    return out


if __name__ == "__main__":
    main()
