"""Memory and time of the minimum-time planner's NLP against its size (intervals N x RK4 substeps).

    python benchmarks/plan_size.py                      # the default sizes (about 2 minutes, 2 GB at most)
    python benchmarks/plan_size.py --sizes 60x6 960x6   # others (960 x 6: about 7 GB and 3 minutes)

Each size runs in a fresh process: the NLP is built (:func:`mipctl.plan.transcription.transcription`),
its IPOPT solver created and 5 iterations solved from a straight-line guess; the process's peak
resident memory (``VmHWM``) less that of the process before the build, per RK4 step of the grid, is
what :data:`mipctl.plan.solve.BYTES_PER_STEP` must cover.  Writes ``benchmarks/results/plan_size.json``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import RESULTS, machine  # noqa: E402
from mipctl.fileio import write_file  # noqa: E402

OUT = RESULTS / "plan_size.json"
SIZES = ("60x2", "60x6", "60x12", "120x6", "240x6")

ONE = r"""
import json, sys, time
import numpy as np

def peak():
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmHWM"):
                return int(line.split()[1]) * 1024

N, sub = int(sys.argv[1]), int(sys.argv[2])
from mipctl.params import Params
from mipctl.plan.bounds import Bounds
from mipctl.plan.transcription import transcription
base = peak()
t0 = time.perf_counter()
nlp = transcription(Params.paper(), N, sub)
nlp.solver(5, 60.0, 1e-8, False)
t1 = time.perf_counter()
x0, xf = np.array([0.0, 0.2, 0, 0, 0, 0, 0]), np.zeros(7)
nlp.solve(x0, xf, Bounds(), 2.0, np.linspace(x0, xf, N + 1), np.zeros((N, 2)), max_iter=5)
t2 = time.perf_counter()
print(json.dumps({"N": N, "substeps": sub, "peak_bytes": peak() - base, "build_s": t1 - t0, "iterations_5_s": t2 - t1}))
"""


def measure(size: str) -> dict:
    n, sub = (int(v) for v in size.split("x"))
    res = subprocess.run([sys.executable, "-c", ONE, str(n), str(sub)], capture_output=True, text=True, check=True)
    row = json.loads(res.stdout.strip().splitlines()[-1])
    row["bytes_per_step"] = row["peak_bytes"] / (n * sub)
    row["build_s_per_step"] = row["build_s"] / (n * sub)
    return row


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", nargs="+", default=list(SIZES), help="NxSUBSTEPS, e.g. 60x6")
    args = ap.parse_args()
    rows = []
    for size in args.sizes:
        rows.append(measure(size))
        r = rows[-1]
        print(f"N = {r['N']:5d} x {r['substeps']:2d}: {r['peak_bytes'] / 1e6:8.1f} MB "
              f"({r['bytes_per_step'] / 1e6:.2f} MB per step), built in {r['build_s']:.1f} s "
              f"({1e3 * r['build_s_per_step']:.1f} ms per step), 5 iterations in {r['iterations_5_s']:.2f} s",
              flush=True)
    command = "python benchmarks/plan_size.py --sizes " + " ".join(args.sizes)
    write_file(OUT, json.dumps({"machine": machine(), "command": command, "rows": rows}, indent=1))
    print(f"-> {OUT}")


if __name__ == "__main__":
    main()
