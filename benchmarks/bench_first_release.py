"""The paper controller's 20 s run against the first release's, side by side on this machine.

    python benchmarks/bench_first_release.py     # writes benchmarks/results/bench_first_release.json

The engine's target for this run (≤ 200 ns per RK4 step through ``mipctl.simulate``) was set on
another machine as about 1.1× the first release's compiled kernel alone (181 ns there).  This
measures, in alternating fresh processes (the best of ``--repeat`` calls each, ``--rounds``
rounds): the first release (git revision ``--rev``, checked out into a temporary worktree)
end to end through its ``mipctl.simulate`` and its kernel ``_compiled.closed_loop_paper``
alone, and this checkout end to end.  The same run: the paper's x(0), the complete model,
Table 3 gains, integrated controller, dt = 1 ms, continuous-time loop, every step recorded.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from _common import write

ROOT = Path(__file__).resolve().parents[1]

_TIME = r"""
import json, sys, time
import mipctl
repeat = int(sys.argv[1])
kernel = {}
try:
    from mipctl import _compiled as C     # the first release's kernel module
    inner = C.closed_loop_paper

    def timed(*a):
        t = time.perf_counter()
        out = inner(*a)
        kernel["t"] = time.perf_counter() - t
        return out
    C.closed_loop_paper = timed
except ImportError:
    pass
run = lambda: mipctl.simulate(mipctl.PAPER_X0, controller="paper", duration=20.0)
run(); run()                               # warm: compile or load, then once more
best, best_k = float("inf"), float("inf")
for _ in range(repeat):
    t = time.perf_counter()
    r = run()
    best = min(best, time.perf_counter() - t)
    best_k = min(best_k, kernel.get("t", float("inf")))
print(json.dumps({"end_to_end_ns": best / 20000 * 1e9, "status": r.status, "n_samples": len(r.t),
                  "kernel_ns": best_k / 20000 * 1e9 if kernel else None}))
"""


def _measure(src: Path, repeat: int) -> dict:
    env = {**os.environ, "PYTHONPATH": str(src)}
    res = subprocess.run([sys.executable, "-c", _TIME, str(repeat)], capture_output=True, text=True, env=env,
                         check=True)
    return json.loads(res.stdout.strip().splitlines()[-1])


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rev", default="25603b6", help="the first release's revision (default 25603b6)")
    ap.add_argument("--repeat", type=int, default=20)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--no-write", action="store_true")
    a = ap.parse_args(argv)
    out = {"command": "python benchmarks/bench_first_release.py", "rev": a.rev, "load_before": list(os.getloadavg())}
    with tempfile.TemporaryDirectory() as tmp:
        wt = Path(tmp) / "first"
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", "-q", str(wt), a.rev], check=True)
        try:
            rounds = []
            for _ in range(a.rounds):
                first = _measure(wt / "src", a.repeat)
                this = _measure(ROOT / "src", a.repeat)
                rounds.append({"first_release": first, "this": this})
                print(json.dumps(rounds[-1]), file=sys.stderr)
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(wt)], check=False)
    best = lambda who, k: min(r[who][k] for r in rounds)  # noqa: E731
    out["rounds"] = rounds
    out["best"] = {"first_release_kernel_ns": best("first_release", "kernel_ns"),
                   "first_release_end_to_end_ns": best("first_release", "end_to_end_ns"),
                   "this_end_to_end_ns": best("this", "end_to_end_ns")}
    b = out["best"]
    b["this_over_first_release_kernel"] = b["this_end_to_end_ns"] / b["first_release_kernel_ns"]
    b["this_over_first_release_end_to_end"] = b["this_end_to_end_ns"] / b["first_release_end_to_end_ns"]
    out["load_after"] = list(os.getloadavg())
    print(json.dumps(b, indent=1), file=sys.stderr)
    if not a.no_write:
        write("bench_first_release", out)
    return out


if __name__ == "__main__":
    main()
