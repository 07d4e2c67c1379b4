"""Benchmark of the posture controller against the targets of issue 5.

    python benchmarks/bench_posture.py                 # full: 1000 random runs, twice
    python benchmarks/bench_posture.py --n 100         # smaller random set

Writes ``benchmarks/results/bench_posture.json`` (or ``--out``).  All runs on the complete
model ("full"), RK4 with dt = 1 ms:

1. the paper's x(0) = mipctl.PAPER_X0 to the origin, continuous-time loop, 20 s, through
   :func:`mipctl.simulate` (NumPy path);
2. ``--n`` seeded random initial conditions and goal poses (:func:`mipctl.compare.random_set`,
   seed 0), 25 s, as one batch (:func:`mipctl.simulate_batch`, compiled); success =
   within 1 cm and 1° from some time ≤ 20 s to the end of the run (25 s), never |τ| > 1.5 N m
   nor |α| > 0.35 rad;
3. the same set under realism (:data:`mipctl.realism.REALISTIC`: 200 Hz sampled control,
   sensor noise, torque limit 1.5 N m, wheel friction, ±20 % plant-parameter mismatch).

Torque total variation TV = Σ_k |τ(t_k) − τ(t_{k−1})| over the applied torque, per wheel
(the larger of the two), over the whole run.
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import sys
import time
from pathlib import Path

import numpy as np

import mipctl
from mipctl.compare import LIMIT_ALPHA, LIMIT_TAU, TOL_ANG, TOL_POS, random_set, success_mask
from mipctl.controllers.posture import PostureController
from mipctl.realism import REALISTIC
from mipctl.fileio import write_file

ROOT = Path(__file__).resolve().parent


def paper_run() -> dict:
    t0 = time.perf_counter()
    res = mipctl.simulate(mipctl.PAPER_X0, model="full", controller=PostureController(), duration=20.0, dt=1e-3)
    wall = time.perf_counter() - t0
    m = res.metrics
    return {"status": res.status, "t_settle": m["t_settle_pose"], "final_pos_err_m": m["final_pos_err"],
            "final_ang_err_deg": float(np.degrees(m["final_ang_err"])), "peak_tau": m["peak_torque"],
            "peak_alpha": m["peak_alpha"], "tv_tau": m["tv_tau"], "int_tau2": m["int_tau2"], "wall_s": wall}


def summarize(r) -> dict:
    ok = success_mask(r, 20.0)
    ts = r.t_settle_pose
    fin = np.isfinite(ts)
    pct = lambda a, q: [float(v) for v in np.percentile(a, q)]  # noqa: E731
    return {
        "n": r.n, "success_rate": float(ok.mean()), "n_success": int(ok.sum()),
        "settled_by_20s": float((ts <= 20.0).mean()),
        "fell_or_diverged": int((r.status_code != 0).sum()),
        "over_torque_limit": int((r.peak_torque > LIMIT_TAU + 1e-9).sum()),
        "over_alpha_limit": int((r.peak_alpha > LIMIT_ALPHA).sum()),
        "t_settle_pct_50_90_99_max": pct(ts[fin], [50, 90, 99, 100]) if fin.any() else None,
        "peak_tau_pct_50_99_max": pct(r.peak_torque, [50, 99, 100]),
        "peak_alpha_pct_50_99_max": pct(r.peak_alpha, [50, 99, 100]),
        "tv_tau_pct_50_99_max": pct(r.tv_tau, [50, 99, 100]),
        "final_pos_err_pct_50_99_max": pct(r.final_pos_err, [50, 99, 100]),
        "final_ang_err_deg_pct_50_99_max": pct(np.degrees(r.final_ang_err), [50, 99, 100]),
        "failures": [int(i) for i in np.flatnonzero(~ok)[:50]],
        "wall_s": r.wall_time, "engine": r.meta.get("engine"),
    }


def compute_time_per_step(n: int = 2000) -> float:
    """Mean wall time of one controller call on a single state [s]."""
    c = PostureController()
    s = np.array(mipctl.PAPER_X0)
    c(0.0, s)
    t0 = time.perf_counter()
    for k in range(n):
        c(k * 0.005, s)
    return (time.perf_counter() - t0) / n


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1000, help="size of the random set (default 1000)")
    ap.add_argument("--out", default=str(ROOT / "results" / "bench_posture.json"))
    args = ap.parse_args(argv)
    x0, goals = random_set(args.n, seed=0)
    out = {"command": "python benchmarks/bench_posture.py" + ("" if args.n == 1000 else f" --n {args.n}"),
           "controller": PostureController().describe(),
           "tolerance": {"pos_m": TOL_POS, "ang_deg": math.degrees(TOL_ANG)},
           "limits": {"tau_Nm": LIMIT_TAU, "alpha_rad": LIMIT_ALPHA},
           "realism": REALISTIC.describe(),
           "python": sys.version.split()[0], "numpy": np.__version__, "machine": platform.machine()}
    print("paper x(0) ...", flush=True)
    out["paper_x0"] = paper_run()
    print(json.dumps(out["paper_x0"]), flush=True)
    print(f"random set, nominal ({args.n} runs) ...", flush=True)
    out["random_nominal"] = summarize(mipctl.simulate_batch(x0, controller=PostureController(), goal=goals,
                                                            duration=25.0))
    print(json.dumps({k: v for k, v in out["random_nominal"].items() if k != "failures"}), flush=True)
    print(f"random set, realism ({args.n} runs) ...", flush=True)
    out["random_realism"] = summarize(mipctl.simulate_batch(x0, controller=PostureController(), goal=goals,
                                                            duration=25.0, realism=REALISTIC))
    print(json.dumps({k: v for k, v in out["random_realism"].items() if k != "failures"}), flush=True)
    out["compute_time_per_step_s"] = compute_time_per_step()
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    write_file(Path(args.out), json.dumps(out, indent=1))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
