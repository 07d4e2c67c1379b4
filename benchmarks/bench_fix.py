"""The uncalibrated robot with an absolute position fix: the targets of issue 22 (docs/robot.md,
"An absolute position fix").

    python benchmarks/bench_fix.py            # writes benchmarks/results/bench_fix.json
    python benchmarks/bench_fix.py --n 50     # fewer runs (not for the docs)

The uncalibrated robot (``Realism.robot(calibrated=False)``: R, E_d and b each ±1 %, masses and
inertias ±20 %; EKF, posture law on board; compiled loop) on the first ``n`` (200) runs of
``mipctl.compare.random_set(1000, seed=0)``, 25 s, without a fix and with each preset of
``mipctl.sensors.PositionFix`` (and, for contrast, the calibrated robot
``Realism.robot(fix="mocap")``).  Success: status ok, within the row's tolerance of the goal
(true state: 2 cm and 2°; UWB 5 cm and 2°, the issue's targets) from some time ≤ 20 s to the
end, peak |α| ≤ 0.35 rad (bench_robot.py's definition).  Also: falls, peak |α|, the final
position and heading errors, and what the pose filter did (fixes accepted and rejected are not
outputs of the loop: the final errors of the estimate against the truth show it).

The controller: the posture law on board with its final mode for a robot with a fix (``PostureGains.r_final``,
``--gain r_final=...``): r_final = half the row's position tolerance, 1 cm for motion capture and the camera, 2 cm
for UWB (``FIX_GAINS``; ``gains`` in each row of the JSON); the rows "..., default law" run the default gains
(r_final = 0, no final mode), as before the final mode existed, for contrast.  Without a fix the default gains.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import write  # noqa: E402

import mipctl  # noqa: E402
from mipctl.compare import random_set  # noqa: E402
from mipctl.controllers.posture import PostureController  # noqa: E402
from mipctl.sensors import FIX_PRESETS  # noqa: E402

DURATION, BY, ALPHA_MAX = 25.0, 20.0, 0.35
DEG2 = math.radians(2.0)
#: the posture gains of a robot with a fix: the final mode within half the position tolerance
FIX_GAINS = {0.02: {"r_final": 0.01}, 0.05: {"r_final": 0.02}}
#: case -> (the fix, the target's position tolerance [m], the target's success rate, the robot calibrated, the
#: posture gains)
CASES = {"none": (None, 0.02, None, False, {}), "mocap": ("mocap", 0.02, 0.99, False, FIX_GAINS[0.02]),
         "uwb": ("uwb", 0.05, 0.95, False, FIX_GAINS[0.05]), "camera": ("camera", 0.02, None, False, FIX_GAINS[0.02]),
         "mocap, calibrated robot": ("mocap", 0.02, None, True, FIX_GAINS[0.02]),
         "mocap, default law": ("mocap", 0.02, None, False, {}), "uwb, default law": ("uwb", 0.05, None, False, {})}


def controller(R, gains):
    """The posture law on the parameters the on-board software believes (those a controller given by name is
    built on: Table 2 with the motors' rotor inertia), with ``gains``."""
    return PostureController(params=R.motors.motor.reflected_params(mipctl.Params.paper()), **gains)


def run_case(X, G, fix, tol, calibrated=False, gains=None) -> dict:
    R = mipctl.Realism.robot(calibrated=calibrated, fix=fix)
    t = time.perf_counter()
    b = mipctl.simulate_batch(X, controller=controller(R, gains or {}), goal=G, realism=R, duration=DURATION,
                              pose_tolerance=(tol, DEG2), tolerances=(0.02, 0.05))
    ok = (b.status_code == 0) & (b.t_settle_pose <= BY) & (b.peak_alpha <= ALPHA_MAX)
    e = b.final_states[:, 2] - G[:, 2]
    he = np.degrees(np.abs((e + np.pi) % (2 * np.pi) - np.pi))
    pe = b.final_pos_err
    return {"n": len(X), "wall_s": time.perf_counter() - t, "tolerance_m": tol, "tolerance_deg": 2.0,
            "success_rate": float(ok.mean()), "fell": int((b.status_code != 0).sum()),
            "peak_alpha_max": float(b.peak_alpha.max()),
            "final_pos_err_mm_p50_p90_max": [float(v) for v in 1e3 * np.percentile(pe, [50, 90, 100])],
            "final_heading_err_deg_p50_p90_max": [float(v) for v in np.percentile(he, [50, 90, 100])],
            "final_within_2cm": float((pe <= 0.02).mean()), "final_within_5cm": float((pe <= 0.05).mean()),
            # the position alone (no heading): stays within 2 cm / 5 cm from some time <= 20 s
            "position_only_2cm": float(pos_ok(b, 0, BY).mean()), "position_only_5cm": float(pos_ok(b, 1, BY).mean()),
            "failed_t_settle_pose": [float(v) for v in b.t_settle_pose[~ok]]}


def wrapped_deg(a) -> np.ndarray:
    return np.degrees(np.abs((a + np.pi) % (2 * np.pi) - np.pi))


def diagnosis(X, G, fix, gains) -> dict:
    """Where the heading error comes from: the estimate against the truth and the estimate (what the
    law sees) against the goal, recorded every 0.5 s (percentiles 50 / 90 / 100 over the runs)."""
    R = mipctl.Realism.robot(calibrated=False, fix=fix)
    b = mipctl.simulate_batch(X, controller=controller(R, gains), goal=G, realism=R, duration=DURATION,
                              mode="trajectories", record_every=500)
    est, st = b.estimates, b.states
    pct = lambda v: [float(x) for x in np.percentile(v, [50, 90, 100])]   # noqa: E731
    late = slice(2, None)   # from 1 s on
    by = slice(int(round(2 * BY)), None)   # from 20 s on: what the success rule sees
    est_by = wrapped_deg(est[:, by, 2] - st[:, by, 2]).max(axis=1)
    return {"n": len(X), "estimate_pos_err_mm_max_from_1s": float(1e3 * np.hypot(
                *(est[:, late, :2] - st[:, late, :2]).transpose(2, 0, 1)).max()),
            "estimate_heading_err_deg_max_from_1s": float(wrapped_deg(est[:, late, 2] - st[:, late, 2]).max()),
            "at_end_estimate_heading_err_deg": pct(wrapped_deg(st[:, -1, 2] - est[:, -1, 2])),
            "at_end_estimate_pos_err_mm": pct(1e3 * np.hypot(*(est[:, -1, :2] - st[:, -1, :2]).T)),
            "at_end_law_heading_from_goal_deg": pct(wrapped_deg(est[:, -1, 2] - G[:, 2])),
            "at_end_law_distance_to_goal_mm": pct(1e3 * np.hypot(*(est[:, -1, :2] - G[:, :2]).T)),
            # from 20 s to the end, the largest error of each run: the estimate's heading against the truth, and the
            # heading the law holds (the estimate against the goal)
            "from_20s_estimate_heading_err_deg_max": pct(est_by), "from_20s_estimate_heading_err_above_2deg":
                float((est_by > 2.0).mean()),
            "from_20s_law_heading_from_goal_deg_max": pct(wrapped_deg(est[:, by, 2] - G[:, 2:3]).max(axis=1))}


def pos_ok(b, k, by) -> np.ndarray:
    return (b.status_code == 0) & (b.t_settle[:, k] <= by) & (b.peak_alpha <= ALPHA_MAX)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=200)
    ap.add_argument("--probe", type=int, default=40, help="runs of the diagnosis (trajectories)")
    args = ap.parse_args()
    X, G = random_set(1000, seed=0)
    X, G = X[:args.n], G[:args.n]
    mipctl.simulate_batch(X[:64], controller="posture", goal=G[:64], realism=mipctl.Realism.robot(fix="mocap"),
                          duration=0.1)  # compile / load
    rows = {}
    for key, (fix, tol, target, cal, gains) in CASES.items():
        rows[key] = {"fix": FIX_PRESETS.get(fix), "target": target, "calibrated": cal, "gains": gains,
                     **run_case(X, G, fix, tol, cal, gains)}
        r = rows[key]
        print(f"{key:8s} {r['success_rate']:.3f} fell {r['fell']} peak {r['peak_alpha_max']:.3f} "
              f"pos {r['final_pos_err_mm_p50_p90_max']} head {r['final_heading_err_deg_p50_p90_max']} "
              f"pos-only {r['position_only_2cm']:.3f} / {r['position_only_5cm']:.3f} {r['wall_s']:.0f} s",
              file=sys.stderr)
        if fix is not None and not cal:
            r["diagnosis"] = diagnosis(X[:args.probe], G[:args.probe], fix, gains)
            print(f"         {r['diagnosis']}", file=sys.stderr)
    write("bench_fix", {"command": "python benchmarks/bench_fix.py", "n": args.n,
                        "set": f"the first {args.n} of mipctl.compare.random_set(1000, seed=0)",
                        "realism": "Realism.robot(calibrated=False, fix=...)", "duration": DURATION,
                        "controller": "posture, gains per row (FIX_GAINS: the final mode with a fix)",
                        "success_by": BY, "rows": rows})


if __name__ == "__main__":
    main()
