"""Batch throughput in RK4 steps per second: 10 000 closed-loop runs (paper's integrated
controller, complete model, continuous-time loop: controller at all four RK4 stages).

    python benchmarks/bench_batch.py             # writes benchmarks/results/bench_batch.json

* :func:`mipctl.batch.simulate_batch` (metrics mode), fast-math build (default) and plain
  build, on 1 and 2 threads;
* the baseline the SIMD kernel is measured against: the fused single-run kernel of the same
  engine, one trajectory after the other (no SIMD, one thread);
* the NumPy engine (the fallback for vectorised Python controllers) on 1000 runs;
* accuracy: the fast-math batch against the NumPy engine (plain IEEE arithmetic).

Initial conditions: seeded random around the paper's x(0) with |α0| ≤ 0.3, so that no run
falls and every run takes all its steps.
"""

from __future__ import annotations

import argparse

import numpy as np

from _common import best_time, write

from mipctl import PAPER_X0, PaperController
from mipctl.batch import simulate_batch
from mipctl.engine import layout as B
from mipctl.engine.loop import run_spec
from mipctl.engine.options import RunOptions
from mipctl.engine.spec import build


def states(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    X = np.tile(np.asarray(PAPER_X0, float), (n, 1))
    X[:, 0] += rng.uniform(-2, 2, n)
    X[:, 1] += rng.uniform(-2, 2, n)
    X[:, 2] = rng.uniform(-np.pi, np.pi, n)
    X[:, 3] = rng.uniform(-0.3, 0.3, n)
    X[:, 4] = rng.uniform(-0.5, 0.5, n)
    return X


def main(argv=None) -> dict:
    import numba

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=10_000)
    ap.add_argument("--duration", type=float, default=2.0)
    ap.add_argument("--dt", type=float, default=1e-3)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--no-write", action="store_true")
    a = ap.parse_args(argv)
    n, dur, dt = a.n, a.duration, a.dt
    n_steps = int(round(dur / dt))
    X = states(n)
    out: dict = {"n": n, "duration": dur, "dt": dt, "n_steps": n_steps, "block": B.BLOCK,
                 "threading_layer": None, "results": []}

    def steps_of(res):
        return float(np.sum(np.round(res.t_end / dt)))

    ref = None
    for fm in (True, False):
        for threads in (1, 2):
            res = simulate_batch(X, duration=dur, dt=dt, threads=threads, fastmath=fm)
            assert np.all(res.status == "ok")
            t, ts = best_time(lambda: simulate_batch(X, duration=dur, dt=dt, threads=threads, fastmath=fm), a.repeat)
            out["results"].append({"engine": "simulate_batch", "fastmath": fm, "threads": threads, "s": t,
                                   "steps_per_s": steps_of(res) / t,
                                   "ns_per_step_per_core": t * threads / steps_of(res) * 1e9})
            if fm and threads == 2:
                ref = res
    try:
        out["threading_layer"] = numba.threading_layer()
    except ValueError:
        pass
    # baseline: the fused single-run kernel, one trajectory after the other (no SIMD), 1 thread
    spec = build("full", PaperController(), None, X, RunOptions(duration=dur, dt=dt, mode="metrics"))
    run_spec(spec, compiled=True, fused=True)
    t, _ = best_time(lambda: run_spec(spec, compiled=True, fused=True), a.repeat)
    out["results"].append({"engine": "per-trajectory fused loop (no SIMD)", "threads": 1, "s": t,
                           "steps_per_s": steps_of(ref) / t, "ns_per_step_per_core": t / steps_of(ref) * 1e9})
    F = run_spec(spec, compiled=True, fused=True)[0].final
    np.testing.assert_allclose(F, ref.final_states, rtol=0, atol=1e-9)
    # NumPy engine (vectorised Python), 1000 runs
    m = min(n, 1000)
    t, _ = best_time(lambda: simulate_batch(X[:m], duration=dur, dt=dt, compiled=False), 1)
    out["results"].append({"engine": "simulate_batch numpy engine", "n": m, "s": t, "steps_per_s": m * n_steps / t,
                           "runs_per_s": m / t})
    # accuracy of the fast-math build against plain IEEE arithmetic (NumPy engine)
    exact = simulate_batch(X[:m], duration=dur, dt=dt, compiled=False)
    out["fastmath_max_abs_diff_final_state"] = float(np.max(np.abs(ref.final_states[:m] - exact.final_states)))
    plain = simulate_batch(X[:m], duration=dur, dt=dt, fastmath=False)
    out["plain_build_max_abs_diff_final_state"] = float(np.max(np.abs(plain.final_states - exact.final_states)))
    out["targets"] = {"steps_per_s_2_threads": 2e7, "fastmath_within": 1e-9}
    if not a.no_write:
        write("bench_batch", out)
    return out


if __name__ == "__main__":
    import json

    print(json.dumps(main(), indent=1))
