"""The baselines (lqr, pathak and their basic variants) on the comparison's random set, by its rules.

    python benchmarks/bench_baselines.py                 # writes benchmarks/results/bench_baselines.json
    python benchmarks/bench_baselines.py --n 40 --controllers lqr --no-write    # a quick look

For each controller and each case — nominal (the ideal loop), ``mipctl.Realism()`` and the robot as
built (``Realism.robot()``, the laws in the on-board pipeline, the believed parameters those of
the motor's reflection, as ``mipctl compare`` runs them) — ``mipctl.simulate_batch`` of the first
``--n`` runs of :func:`mipctl.compare.random_set` (seed 0), 25 s each, and the comparison's success
rule (:meth:`BatchResult.success` by 20 s: within 1 cm and 1° from some time ≤ 20 s to the end,
|τ| ≤ 1.5 N m, |α| ≤ 0.35 rad, no fall): the success rate, the median time to 1 cm / 1° of the
runs that get there, and the median final position and heading errors.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from _common import write

import mipctl
from mipctl.compare import ROBOT, random_set
from mipctl.controllers import get_controller

CONTROLLERS = ("lqr", "pathak", "lqr-basic", "pathak-basic")
CASES = ("nominal", "realism", "robot")
DURATION, BY = 25.0, 20.0


def measure(name: str, case: str, X: np.ndarray, G: np.ndarray, gains: dict | None = None) -> dict:
    """One controller in one case: the success rate and the medians over the runs."""
    realism = {"nominal": None, "realism": mipctl.Realism(), "robot": ROBOT}[case]
    believed = mipctl.Params.paper() if case != "robot" else mipctl.DCMotor().reflected_params(mipctl.Params.paper())
    ctrl = get_controller(name, params=believed, goal=(0.0, 0.0, 0.0), gains=gains)
    t0 = time.perf_counter()
    r = mipctl.simulate_batch(X, controller=ctrl, goal=G, duration=DURATION, realism=realism, progress=False)
    wall = time.perf_counter() - t0
    ok = r.success(BY)
    ts = r.t_settle_pose[np.isfinite(r.t_settle_pose)]
    return {"n": int(len(X)), "success_rate": float(ok.mean()),
            "median_t_settle_s": float(np.median(ts)) if len(ts) else None,
            "median_final_pos_err_m": float(np.median(r.final_pos_err)),
            "median_final_ang_err_deg": float(np.degrees(np.median(r.final_ang_err))),
            "falls": int(np.sum(r.status != "ok")), "wall_s": wall}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=200, help="runs of the random set (seed 0)")
    ap.add_argument("--controllers", default=",".join(CONTROLLERS))
    ap.add_argument("--cases", default=",".join(CASES))
    ap.add_argument("--gains", type=json.loads, default=None, help="gains of every controller, a JSON object")
    ap.add_argument("--no-write", action="store_true", help="print only")
    args = ap.parse_args()
    X, G = random_set(args.n, seed=0)
    out: dict = {}
    for name in args.controllers.split(","):
        out[name] = {}
        for case in args.cases.split(","):
            m = measure(name, case, X, G, args.gains)
            out[name][case] = m
            ts = "-" if m["median_t_settle_s"] is None else f"{m['median_t_settle_s']:.1f} s"
            print(f"{name:13s} {case:8s} success {100 * m['success_rate']:5.1f} %  median t(1 cm/1°) {ts:>7s}  "
                  f"final err {100 * m['median_final_pos_err_m']:.2f} cm {m['median_final_ang_err_deg']:.2f}°  "
                  f"falls {m['falls']}  ({m['wall_s']:.1f} s)", flush=True)
    if not args.no_write:
        write("bench_baselines", {"set": f"mipctl.compare.random_set({args.n}, seed=0)", "duration_s": DURATION,
                                  "success_by_s": BY, "results": out})


if __name__ == "__main__":
    main()
