"""The NMPC baseline on the named scenarios, nominal and under realism, and its real-time factor.

    python benchmarks/bench_nmpc.py                  # default options (first warm start from a plan)
    python benchmarks/bench_nmpc.py --warm-start none

Writes (merges into) ``benchmarks/results/bench_nmpc.json``; ``docs/planning.md`` quotes it.
Named scenarios of :func:`mipctl.compare.scenarios` as one batch of
:func:`mipctl.simulate_batch` (rows solved one after the other), 25 s, RK4 dt = 1 ms,
nominal (continuous loop: the offsets are re-optimised every Ts, the pre-stabilising LQR and
the observer act at every RK4 stage) and under :data:`mipctl.realism.REALISTIC`; the
comparison's success rule.  Real-time factor = mean IPOPT solve time / Ts (the first warm
start's planning time is not included: it is reported separately).  Time / T* uses the T* of
``benchmarks/results/bench_plan.json`` (``bench_plan.py planner``).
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
from _common import RESULTS, machine  # noqa: E402

from mipctl import simulate_batch  # noqa: E402
from mipctl.compare import scenarios  # noqa: E402
from mipctl.controllers.nmpc import NMPCController  # noqa: E402
from mipctl.realism import REALISTIC  # noqa: E402
from mipctl.fileio import write_file

OUT = RESULTS / "bench_nmpc.json"


class _Timed:
    """Wraps the planner the NMPC calls for its first warm start, to time it."""

    def __init__(self) -> None:
        from mipctl.plan import min_time

        self.fn, self.times = min_time, []

    def __call__(self, *a, **kw):
        t0 = time.perf_counter()
        try:
            return self.fn(*a, **kw)
        finally:
            self.times.append(time.perf_counter() - t0)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--warm-start", default="plan", choices=["plan", "none"])
    args = ap.parse_args(argv)
    plan_json = RESULTS / "bench_plan.json"
    ts = json.loads(plan_json.read_text())["planner"]["t_star"] if plan_json.exists() else {}
    sc = scenarios()
    names = list(sc)
    X = np.array([sc[k][0] for k in names], float)
    G = np.array([sc[k][1] for k in names], float)
    out = {"command": f"python benchmarks/bench_nmpc.py --warm-start {args.warm_start}", "runs": {}}
    for label, rl in (("nominal", None), ("realism", REALISTIC)):
        planner = _Timed()
        ctrl = NMPCController(warm_start=args.warm_start, planner=planner)
        t0 = time.perf_counter()
        r = simulate_batch(X, controller=ctrl, goal=G, duration=25.0, realism=rl, mode="trajectories",
                           record_every=10)
        wall = time.perf_counter() - t0
        ok = r.success(20.0)
        rows = {}
        for j, n in enumerate(names):
            S = r.states[j]
            tset = float(r.t_settle_pose[j]) if math.isfinite(r.t_settle_pose[j]) else None
            rows[n] = {"success": bool(ok[j]), "t_settle": tset,
                       "ratio": None if (tset is None or n not in ts) else tset / ts[n],
                       "final_pos_err": float(r.final_pos_err[j]),
                       "final_ang_err_deg": float(np.degrees(r.final_ang_err[j])),
                       "peak_tau": float(r.peak_torque[j]), "peak_alpha": float(r.peak_alpha[j]),
                       "peak_v": float(np.nanmax(np.abs(S[:, 5]))), "peak_theta_dot": float(np.nanmax(np.abs(S[:, 6]))),
                       "status": str(r.status[j])}
        st = np.array(ctrl.solve_times)
        out["runs"][label] = {
            "scenarios": rows, "n_success": int(ok.sum()), "wall_s": wall,
            "n_solves": int(len(st)), "solve_mean_s": float(st.mean()), "solve_p95_s": float(np.percentile(st, 95)),
            "solve_max_s": float(st.max()), "real_time_factor": ctrl.real_time_factor(),
            "statuses": ctrl.statuses, "planning_s": planner.times}
        print(f"{label}: {int(ok.sum())}/7 succeed, RTF {ctrl.real_time_factor():.3f} "
              f"(mean solve {1e3 * st.mean():.1f} ms, max {1e3 * st.max():.0f} ms), statuses {ctrl.statuses}",
              flush=True)
        for n, v in rows.items():
            print(f"  {n:13s} {'ok ' if v['success'] else 'NO '} t={v['t_settle']} ratio={v['ratio']}", flush=True)
    out["options"] = ctrl.describe()["options"]
    data = json.loads(OUT.read_text()) if OUT.exists() else {"benchmark": "bench_nmpc"}
    data[f"warm_start_{args.warm_start}"] = out
    data.setdefault("machine", {})[f"warm_start_{args.warm_start}"] = machine()
    OUT.parent.mkdir(parents=True, exist_ok=True)
    write_file(OUT, json.dumps(data, indent=1) + "\n")
    print(f"-> {OUT}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
