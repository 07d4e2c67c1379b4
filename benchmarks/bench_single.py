"""One 20 s closed-loop run at dt = 1 ms: the paper's integrated controller on the complete
model from the paper's x(0), four ways, side by side.

    python benchmarks/bench_single.py            # writes benchmarks/results/bench_single.json

1. mipctl compiled: ``simulate(..., compiled=True)`` end to end, and the engine's compiled
   loop alone (``mipctl.engine.loop.run_spec`` on a prepared spec: the fused single-run kernel),
   in ns per RK4 step (controller evaluated at all four stages);
2. mipctl NumPy path: ``simulate(..., compiled=False)``;
3. a straightforward SciPy ``solve_ivp`` (RK45) with a Python right-hand side
   ``model.derivative(s, controller(t, s))``, ``max_step = dt``;
4. python-control: the same right-hand side as a ``control.nlsys`` and
   ``control.input_output_response`` (``solve_ivp`` RK45 inside, ``max_step = dt``).

Accuracy of each: largest state error on the 1 ms grid against a DOP853 reference
(rtol 1e-12, atol 1e-14).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from _common import best_time, write

from mipctl import PAPER_X0, FullModel, PaperController, simulate


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--dt", type=float, default=1e-3)
    ap.add_argument("--repeat", type=int, default=15)
    ap.add_argument("--no-write", action="store_true")
    a = ap.parse_args(argv)
    dur, dt = a.duration, a.dt
    n_steps = int(round(dur / dt))
    x0 = np.asarray(PAPER_X0, float)
    out: dict = {"duration": dur, "dt": dt, "n_steps": n_steps, "x0": list(PAPER_X0),
                 "controller": "paper integrated (28), Table 3 gains", "model": "full"}

    # reference for the accuracy column
    ref = simulate(x0, duration=dur, dt=dt, method="adaptive", rtol=1e-12, atol=1e-14)
    grid = ref.states

    def err(states):
        m = min(len(states), len(grid))
        return float(np.max(np.abs(states[:m] - grid[:m])))

    # 1. compiled
    from mipctl.engine.loop import run_spec
    from mipctl.engine.options import RunOptions
    from mipctl.engine.spec import build

    t_sim, _ = best_time(lambda: simulate(x0, duration=dur, dt=dt, compiled=True), a.repeat)
    r_c = simulate(x0, duration=dur, dt=dt, compiled=True)
    spec = build("full", PaperController(), None, x0[None], RunOptions(duration=dur, dt=dt), single=True)

    def kern():
        run_spec(spec, compiled=True, fused=True)
    t_k, ts = best_time(kern, a.repeat, min_total=2.0)
    out["compiled"] = {"simulate_s": t_sim, "kernel_s": t_k, "kernel_ns_per_step": t_k / n_steps * 1e9,
                       "kernel_ns_per_step_median": float(np.median(ts)) / n_steps * 1e9,
                       "max_error": err(r_c.states)}

    # 2. NumPy path
    t_np, _ = best_time(lambda: simulate(x0, duration=dur, dt=dt, compiled=False), 2)
    r_np = simulate(x0, duration=dur, dt=dt, compiled=False)
    out["numpy_path"] = {"simulate_s": t_np, "ns_per_step": t_np / n_steps * 1e9, "max_error": err(r_np.states),
                         "max_diff_vs_compiled": float(np.max(np.abs(r_np.states - r_c.states)))}

    # 3. SciPy solve_ivp with a Python RHS
    from scipy.integrate import solve_ivp

    plant, ctrl = FullModel(), PaperController()

    def rhs(t, s):
        return plant.derivative(s, ctrl(t, s))
    t_eval = np.arange(n_steps + 1) * dt
    t_eval[-1] = min(t_eval[-1], dur)

    def scipy_run():
        return solve_ivp(rhs, (0.0, dur), x0, method="RK45", t_eval=t_eval, max_step=dt, rtol=1e-9, atol=1e-12)
    t0 = time.perf_counter()
    sol = scipy_run()
    t_sp = time.perf_counter() - t0
    out["scipy_solve_ivp"] = {"s": t_sp, "method": "RK45", "max_step": dt, "rtol": 1e-9, "atol": 1e-12,
                              "nfev": int(sol.nfev), "max_error": err(sol.y.T)}

    # 4. python-control
    try:
        import control as ct

        sys_ = ct.nlsys(lambda t, x, u, params: rhs(t, x), None, inputs=0, states=7, outputs=7, name="mip")
        t0 = time.perf_counter()
        resp = ct.input_output_response(sys_, T=t_eval, X0=x0, solve_ivp_method="RK45",
                                        solve_ivp_kwargs={"max_step": dt, "rtol": 1e-9, "atol": 1e-12})
        t_ct = time.perf_counter() - t0
        out["python_control"] = {"s": t_ct, "version": ct.__version__, "max_error": err(np.asarray(resp.states).T)}
    except ImportError as exc:  # pragma: no cover
        out["python_control"] = {"error": str(exc)}

    out["speedup_compiled_vs_scipy"] = t_sp / t_sim
    out["speedup_kernel_vs_scipy"] = t_sp / t_k
    if "s" in out["python_control"]:
        out["speedup_compiled_vs_python_control"] = out["python_control"]["s"] / t_sim
    out["speedup_compiled_vs_numpy_path"] = t_np / t_sim
    out["targets"] = {"kernel_ns_per_step": 200, "speedup_vs_scipy": 500}
    if not a.no_write:
        write("bench_single", out)
    return out


if __name__ == "__main__":
    import json

    print(json.dumps(main(), indent=1))
