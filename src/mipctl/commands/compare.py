"""``mipctl compare``: every controller on the scenario set, with and without realism."""

from __future__ import annotations

import sys
import warnings

from . import UsageError
from ..limits import run_length
from .common import MAX_JOBS, check_out_dir, integer, positive


def add_parser(sub):
    p = sub.add_parser("compare", help="compare the controllers (table, figures, JSON)",
                       description="Run every controller (posture, lqr, pathak, paper, nmpc) on the scenario "
                                   "set (the paper's x(0), four quadrant starts, sideways parking, 180° turn, "
                                   "a seeded random set) with and without realism; write comparison.md, "
                                   "comparison.json and figures/ to --out. The repository's docs are "
                                   "regenerated with 'mipctl compare --out docs'.")
    p.add_argument("--out", default="compare_out", help="output directory (created if missing)")
    p.add_argument("--quick", action="store_true",
                   help="small random set (20 runs), NMPC on 3 scenarios, no push scenario")
    p.add_argument("--n-random", type=integer(1), default=None,
                   help="size of the random set (default: 200; 20 with --quick)")
    p.add_argument("--controllers", default=None,
                   help="comma-separated subset of posture,lqr,pathak,paper,nmpc,rl,... (default: all)")
    p.add_argument("--duration", type=positive("--duration"), default=25.0,
                   help="seconds per run, > 20 (success is judged at 20 s)")
    p.add_argument("--jobs", type=integer(1, MAX_JOBS), default=2,
                   help="worker processes for the groups and T* (1 = in this process; default 2)")
    p.add_argument("--no-figures", action="store_true", help="skip the figures")
    p.add_argument("--no-progress", action="store_true", help="no progress lines on stderr")
    return p


def run(args) -> int:
    from ..compare import CONTROLLERS, compare

    ctrls = CONTROLLERS
    if args.controllers is not None:
        ctrls = tuple(dict.fromkeys(c.strip() for c in args.controllers.split(",") if c.strip()))
        bad = [c for c in ctrls if c not in CONTROLLERS]
        if bad:
            raise UsageError(f"--controllers: {bad[0]!r} is not one of {','.join(CONTROLLERS)}")
        if not ctrls:
            raise UsageError(f"--controllers {args.controllers!r}: name at least one of {','.join(CONTROLLERS)}")
    if not args.duration > 20.0:
        raise UsageError(f"--duration {args.duration:g}: must be > 20 (success is judged at 20 s)")
    run_length(args.duration, 1e-3, ("--duration", "dt"), UsageError)   # the runs' step, 1 ms: before any work
    check_out_dir(args.out, "--out")
    say = (lambda msg: print(msg, file=sys.stderr, flush=True)) if not args.no_progress else (lambda msg: None)
    with warnings.catch_warnings(record=True) as caught:  # one line for them, not matplotlib's raw text
        warnings.simplefilter("always")
        compare(args.out, quick=args.quick, n_random=args.n_random, controllers=ctrls,
                duration=args.duration, figures=not args.no_figures, progress=say, jobs=args.jobs)
    if caught:
        first = caught[0]
        print(f"mipctl compare: note: {len(caught)} library warning(s) while computing or drawing, "
              f"first: {first.category.__name__}: {str(first.message).splitlines()[0]}", file=sys.stderr)
    return 0
