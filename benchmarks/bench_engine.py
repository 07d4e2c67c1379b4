"""The one closed-loop engine against its targets, through the public API, end to end.

    python benchmarks/bench_engine.py            # writes benchmarks/results/bench_engine.json

1. One 20 s run (complete model, dt = 1 ms, continuous-time loop, the controller at every
   RK4 stage) from the paper's x(0) through ``mipctl.simulate`` for each compiled controller
   (paper, posture, lqr, pathak), side by side in this process in interleaved rounds (the
   best of at least 20 each): ns per RK4 step, and the ratio to the paper controller's run;
   and the open loop (zero torque held, no law: the model, RK4 and the loop alone).
2. ``mipctl.simulate_batch`` with the posture controller: 4000 random starts and goals
   (:func:`mipctl.compare.random_set`, seed 1: |x|, |y| ≤ 5 m, any heading, random goals),
   5 s each, nominal and with ``mipctl.Realism()``; the paper controller on a hard random
   set (the same starts with |α0| ≤ 1 rad, |α̇0| ≤ 3 rad/s: about 12 % fall).  RK4 steps per
   second counts the steps actually taken (runs that fall stop early), 2 threads.
3. Small batches: 1, 5, 17 and 64 posture runs of 5 s through ``simulate_batch``, the time
   per run against one run through ``simulate`` (a short block computes its rows rounded up
   to 16 lanes).
4. The first batch call of a process: a warm call with N = 10 and then N = 4000 is as fast
   as the steady state (both kernels are loaded up front), measured in a fresh process.
5. ``gym.make("mipctl/PointStabilize-v0")``: steps per second of one environment (random
   actions, resets included) and of the vector environment with 1024 copies.

Each figure is the best of ``--repeat`` after a warm-up call of exactly the path timed; the
machine's load average is recorded (the machine may be shared).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np

from _common import best_time, write

import mipctl
from mipctl.compare import random_set

LAWS = ("paper", "posture", "lqr", "pathak")


#: the reference run without a law: zero torque held from an upright state rolling at
#: 0.1 m/s and turning at 0.1 rad/s (the model, RK4 and the loop's bookkeeping alone)
OPEN_LOOP_X0 = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.1, 0.1])


def single_runs(repeat: int) -> dict:
    """The four controllers' 20 s runs and the open loop in interleaved rounds (each the best
    of at least 20): a drift of the machine's speed reaches all of them alike."""
    runs = {law: (mipctl.PAPER_X0, law) for law in LAWS}
    runs["open_loop"] = (OPEN_LOOP_X0, mipctl.HeldTorque((0.0, 0.0)))
    for x0, ctrl in runs.values():
        mipctl.simulate(x0, controller=ctrl, duration=0.1)          # warm: compile or load
        mipctl.simulate(x0, controller=ctrl, duration=20.0)
    best = dict.fromkeys(runs, float("inf"))
    for _ in range(max(repeat, 20)):
        for name, (x0, ctrl) in runs.items():
            t = time.perf_counter()
            mipctl.simulate(x0, controller=ctrl, duration=20.0)
            best[name] = min(best[name], time.perf_counter() - t)
    out = {}
    for name, (x0, ctrl) in runs.items():
        r = mipctl.simulate(x0, controller=ctrl, duration=20.0)
        assert len(r.t) == 20001, (name, r.status)   # every run takes its 20 000 steps
        out[name] = {"seconds": best[name], "ns_per_step": best[name] / 20000 * 1e9, "status": r.status,
                     "engine": r.meta["engine"], "ratio_to_paper": best[name] / best["paper"]}
    return out


def _steps(r, dt=1e-3) -> int:
    return int(np.sum(np.rint(r.t_end / dt)))


def batches(repeat: int) -> dict:
    X, G = random_set(4000, seed=1)
    # the paper controller's hard set: the same starts with |α0| ≤ 1 rad and |α̇0| ≤ 3 rad/s
    # (about 12 % of them fall)
    Xh = X.copy()
    rng = np.random.default_rng(2)
    Xh[:, 3] = rng.uniform(-1.0, 1.0, len(X))
    Xh[:, 4] = rng.uniform(-3.0, 3.0, len(X))
    cases = {
        "posture_nominal": (X, dict(controller="posture", goal=G, realism=None)),
        "posture_realism": (X, dict(controller="posture", goal=G, realism=mipctl.Realism())),
        "paper_hard_set": (Xh, dict(controller="paper", goal=None, realism=None)),
    }
    out = {}
    for name, (X, kw) in cases.items():
        mipctl.simulate_batch(X[:200], duration=0.2, **{**kw, "goal": None if kw["goal"] is None else kw["goal"][:200]})
        t, _ = best_time(lambda: mipctl.simulate_batch(X, duration=5.0, **kw), repeat)
        r = mipctl.simulate_batch(X, duration=5.0, **kw)
        n = _steps(r)
        out[name] = {"n": len(X), "duration": 5.0, "seconds": t, "rk4_steps": n, "steps_per_s": n / t,
                     "fell": int((r.status_code != 0).sum()), "engine": r.meta["engine"]}
    return out


def small_batches(repeat: int) -> dict:
    """simulate_batch with a few posture rows (5 s each; a short block computes its rows
    rounded up to 16 lanes, not all 64), against the single run through simulate."""
    X, G = random_set(64, seed=1)
    mipctl.simulate_batch(X[:2], controller="posture", goal=G[:2], duration=0.1)   # warm: serial kernel
    mipctl.simulate(X[0], controller="posture", goal=G[0], duration=0.1)           # warm: the fused row
    t1, _ = best_time(lambda: mipctl.simulate(X[0], controller="posture", goal=G[0], duration=5.0), repeat)
    out = {"single_run_s": t1}
    for n in (1, 5, 17, 64):
        t, _ = best_time(lambda: mipctl.simulate_batch(X[:n], controller="posture", goal=G[:n], duration=5.0),
                         repeat)
        out[f"n{n}"] = {"seconds": t, "per_run_s": t / n, "per_run_over_single_run": t / n / t1}
    return out


_FIRST_CALL = r"""
import time, numpy as np, mipctl
from mipctl.compare import random_set
X, G = random_set(4000, seed=1)
t = time.perf_counter(); mipctl.simulate_batch(X[:10], controller="posture", goal=G[:10], duration=0.1)
t_first = time.perf_counter() - t
times = []
for _ in range(3):
    t = time.perf_counter(); r = mipctl.simulate_batch(X, controller="posture", goal=G, duration=1.0)
    times.append(time.perf_counter() - t)
print({"first_small_call_s": t_first, "large_call_s": times})
"""


def first_call() -> dict:
    """A fresh process: small warm call, then the large call three times."""
    res = subprocess.run([sys.executable, "-c", _FIRST_CALL], capture_output=True, text=True, check=True)
    d = eval(res.stdout.strip().splitlines()[-1])  # noqa: S307 - our own output
    d["large_first_over_best"] = d["large_call_s"][0] / min(d["large_call_s"])
    d["stderr"] = res.stderr.strip().splitlines()
    return d


def envs(repeat: int) -> dict:
    import gymnasium as gym

    import mipctl.envs  # noqa: F401

    env = gym.make("mipctl/PointStabilize-v0")
    rng = np.random.default_rng(0)
    acts = rng.uniform(-0.3, 0.3, (2000, 2)).astype(np.float32)

    def run_single():
        env.reset(seed=0)
        for a in acts:
            _, _, term, trunc, _ = env.step(a)
            if term or trunc:
                env.reset()

    t1, _ = best_time(run_single, repeat)
    venv = gym.make_vec("mipctl/PointStabilize-v0", num_envs=1024, vectorization_mode="vector_entry_point")
    vacts = rng.uniform(-0.3, 0.3, (200, 1024, 2)).astype(np.float32)

    def run_vec():
        venv.reset(seed=0)
        for a in vacts:
            venv.step(a)

    tv, _ = best_time(run_vec, repeat)
    return {"single_steps_per_s": len(acts) / t1, "vector_1024_env_steps_per_s": vacts.shape[0] * 1024 / tv}


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--no-write", action="store_true")
    a = ap.parse_args(argv)
    out = {"command": "python benchmarks/bench_engine.py", "load_before": list(os.getloadavg())}
    out["single_20s"] = single_runs(a.repeat)
    print(json.dumps(out["single_20s"], indent=1), file=sys.stderr)
    out["batch_4000x5s"] = batches(a.repeat)
    print(json.dumps(out["batch_4000x5s"], indent=1), file=sys.stderr)
    out["small_batches"] = small_batches(a.repeat)
    print(json.dumps(out["small_batches"], indent=1), file=sys.stderr)
    out["first_batch_call"] = first_call()
    print(json.dumps(out["first_batch_call"], indent=1), file=sys.stderr)
    out["gym"] = envs(a.repeat)
    print(json.dumps(out["gym"], indent=1), file=sys.stderr)
    out["load_after"] = list(os.getloadavg())
    if not a.no_write:
        write("bench_engine", out)
    return out


if __name__ == "__main__":
    main()
