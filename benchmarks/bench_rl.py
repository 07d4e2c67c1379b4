"""The learned policy "rl" (``mipctl train``, the shipped weights) on the comparison's random set, and
its compiled controller's speed beside the posture controller's.

    python benchmarks/bench_rl.py                  # writes benchmarks/results/bench_rl.json
    python benchmarks/bench_rl.py --n 40 --no-write

Success (the issue's targets: ≥ 90 % nominal, ≥ 80 % under ``Realism()``): ``mipctl.simulate_batch``
of the first ``--n`` runs of :func:`mipctl.compare.random_set` (seed 0), 25 s each, and
:meth:`BatchResult.success` by 20 s with the pose tolerance 5 cm / 5° (within it from some time
≤ 20 s to the end, |τ| ≤ 1.5 N m, |α| ≤ 0.35 rad, no fall); the comparison's own rule (1 cm /
1°) beside it.  Speed (target ≥ 5e6 steps/s): a batch of ``--rows`` runs of 2 s at dt = 1 ms
(compiled, all cores, warmed: the best of 3), for "rl" and "posture" in one run, with
continuous control (the law at every RK4 stage, as nominal) and sampled at the policy's own
period, 10 ms (the environment's step it was trained at).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from _common import best_time, machine, write

import mipctl
from mipctl.compare import random_set
from mipctl.controllers import get_controller

DURATION, BY = 25.0, 20.0
TOL = (0.05, float(np.radians(5.0)))


#: the cases: nominal (continuous control, as the comparison), nominal sampled at the policy's own
#: period (10 ms, the environment's step it was trained at), Realism() (sampled at 5 ms)
CASES = {"nominal": (None, {}), "nominal, sampled 10 ms": (None, {"control_period": 0.01}),
         "realism": ("realism", {})}


def success(name: str, case: str, X: np.ndarray, G: np.ndarray) -> dict:
    """The success rates (5 cm / 5° and 1 cm / 1°) and medians of controller ``name`` in ``case``."""
    which, kw = CASES[case]
    realism = mipctl.Realism() if which else None
    ctrl = get_controller(name, goal=(0.0, 0.0, 0.0))
    t0 = time.perf_counter()
    r = mipctl.simulate_batch(X, controller=ctrl, goal=G, duration=DURATION, realism=realism, pose_tolerance=TOL,
                              progress=False, **kw)
    wall = time.perf_counter() - t0
    r1 = mipctl.simulate_batch(X, controller=ctrl, goal=G, duration=DURATION, realism=realism, progress=False, **kw)
    return {"n": int(len(X)), "success_5cm_5deg": float(r.success(BY).mean()),
            "success_1cm_1deg": float(r1.success(BY).mean()),
            "median_final_pos_err_m": float(np.median(r.final_pos_err)),
            "median_final_ang_err_deg": float(np.degrees(np.median(r.final_ang_err))),
            "median_start_distance_m": float(np.median(np.hypot(X[:, 0] - G[:, 0], X[:, 1] - G[:, 1]))),
            "falls": int(np.sum(r.status != "ok")), "wall_s": wall}


def speed(name: str, rows: int, period: float | None) -> dict:
    """steps/s of a warmed compiled batch of ``rows`` runs of 2 s (best of 3)."""
    X, G = random_set(rows, seed=1)
    kw = {"control_period": period} if period else {}
    run = lambda: mipctl.simulate_batch(X, controller=name, goal=G, duration=2.0, progress=False, **kw)  # noqa: E731
    r = run()
    t, _ = best_time(run, repeat=3)
    steps = rows * 2000
    return {"rows": rows, "control_period_s": period, "s": t, "steps_per_s": steps / t, "engine": r.meta["engine"]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=200, help="runs of the random set (seed 0)")
    ap.add_argument("--rows", type=int, default=2048, help="rows of the speed batch")
    ap.add_argument("--no-write", action="store_true", help="print only")
    args = ap.parse_args()
    X, G = random_set(args.n, seed=0)
    out: dict = {"set": f"mipctl.compare.random_set({args.n}, seed=0)", "duration_s": DURATION, "success_by_s": BY,
                 "pose_tolerance": {"pos_m": TOL[0], "ang_deg": 5.0},
                 "policy": get_controller("rl").describe(), "training": get_controller("rl").meta,
                 "success": {}, "speed": [], "machine": machine(),
                 "targets": {"success_nominal": 0.9, "success_realism": 0.8, "steps_per_s": 5e6}}
    for case in CASES:
        m = success("rl", case, X, G)
        out["success"][case] = m
        print(f"rl {case:22s} success {100 * m['success_5cm_5deg']:5.1f} % (5 cm/5°), "
              f"{100 * m['success_1cm_1deg']:5.1f} % (1 cm/1°)  final err {100 * m['median_final_pos_err_m']:.1f} cm "
              f"{m['median_final_ang_err_deg']:.1f}°  falls {m['falls']}  ({m['wall_s']:.1f} s)", flush=True)
    for period in (None, 0.01):
        for name in ("rl", "posture"):
            s = speed(name, args.rows, period)
            out["speed"].append({"controller": name, **s})
            print(f"{name:8s} control {'continuous' if period is None else f'every {period * 1e3:g} ms':>14s}: "
                  f"{s['steps_per_s']:.3g} steps/s ({s['rows']} rows x 2000 steps in {s['s']:.3f} s)", flush=True)
    if not args.no_write:
        write("bench_rl", out)


if __name__ == "__main__":
    main()
