"""Two source trees of mipctl side by side, in alternating fresh processes (the machine may be shared).

    python benchmarks/bench_side_by_side.py OLD_SRC NEW_SRC [--rounds 4]

Each round runs, for each tree (put first on PYTHONPATH), one process that warms exactly the
timed paths and then reports the best of 3 calls of ``simulate_batch`` (posture, 4000 random
starts and goals of ``random_set(4000, seed=1)``, 5 s, 2 threads: RK4 steps per second) and the
best of 5 single runs (paper controller, 20 s from the paper's x(0): ns per RK4 step), with the
load average.  Prints one JSON line per process and the lists at the end.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

CHILD = r"""
import json, time
import numpy as np
import mipctl
from mipctl.compare import random_set
X, G = random_set(4000, seed=1)
batch = lambda: mipctl.simulate_batch(X, controller="posture", goal=G, duration=5.0, threads=2)
single = lambda: mipctl.simulate(mipctl.PAPER_X0, controller="paper", duration=20.0)
def best(f, k):
    out = []
    for _ in range(k):
        t = time.perf_counter(); f(); out.append(time.perf_counter() - t)
    return min(out)
batch(); single()
tb, ts = best(batch, 3), best(single, 5)
steps = float(np.sum(np.round(batch().t_end / 1e-3)))
print("RESULT " + json.dumps({"batch_steps_per_s": steps / tb, "single_ns_per_step": ts / 20000 * 1e9}))
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("old")
    ap.add_argument("new")
    ap.add_argument("--rounds", type=int, default=4)
    a = ap.parse_args()
    out: dict[str, list] = {"old": [], "new": []}
    for rnd in range(a.rounds):
        for name, src in (("old", a.old), ("new", a.new)):
            p = subprocess.run([sys.executable, "-c", CHILD], env={**os.environ, "PYTHONPATH": src},
                               capture_output=True, text=True)
            line = [x for x in p.stdout.splitlines() if x.startswith("RESULT ")]
            r = json.loads(line[0][7:]) if line else {"error": p.stderr[-300:]}
            r["load"] = os.getloadavg()[0]
            out[name].append(r)
            print(rnd, name, json.dumps(r), flush=True)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
