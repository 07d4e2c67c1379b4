"""``mipctl sweep CONFIG.toml``: a resumable sweep of closed-loop runs (docs/sweeps.md)."""

from __future__ import annotations

import sys
from pathlib import Path

from . import UsageError
from .common import check_out_file, integer, positive


def add_parser(sub):
    p = sub.add_parser("sweep", help="run a resumable sweep of closed-loop runs (grid or random sample)",
                       description="Run the sweep described by CONFIG.toml (schema: docs/sweeps.md) in chunks; "
                                   "each finished chunk is one Parquet file in --out. Rerunning the same command "
                                   "resumes.")
    p.add_argument("config", help="sweep config (TOML)")
    p.add_argument("--out", default=None, help="output directory (default: <config stem>-sweep)")
    p.add_argument("--dask", default=None, metavar="tcp://HOST:PORT",
                   help="run the chunks on this Dask scheduler (default: here, on all cores)")
    p.add_argument("--chunk-size", type=integer(1), default=None,
                   help="runs per chunk (default: [sample] chunk_size or 1000)")
    p.add_argument("--threads", type=integer(1), default=None,
                   help="cores per chunk (default: all locally, 1 per task on Dask)")
    p.add_argument("--roa", "--plot", dest="roa", default=None, metavar="PNG",
                   help="draw the region-of-attraction maps (success / time to target) to this file "
                        "(default: not drawn)")
    p.add_argument("--tolerance", type=positive("--tolerance"), default=None,
                   help="position tolerance of the maps (default: the first of [run] tolerances)")
    p.add_argument("--success", default="settled", choices=["settled", "ok"],
                   help="success in the maps: settled within the tolerance or just did not fall")
    p.add_argument("--no-progress", action="store_true", help="no progress lines on stderr")
    return p


def run(args) -> int:
    from ..sweep import SweepError, load_config, read_sweep, run_sweep

    if args.dask is not None and not args.dask.startswith(("tcp://", "tls://", "inproc://", "ucx://")):
        raise UsageError(f"--dask {args.dask!r}: must be a scheduler address like tcp://HOST:PORT")
    if args.roa:
        check_out_file(args.roa, "--roa")
    cfg = load_config(args.config)
    if args.roa:   # the maps' options against the config, before any run
        from ..roa import check_options
        from ..sweep import varying_columns

        try:
            check_options(cfg.run["tolerances"], varying_columns(cfg), tolerance=args.tolerance, success=args.success)
        except SweepError as exc:
            raise UsageError(f"--roa: {exc}") from None
    out = Path(args.out) if args.out else Path(f"{Path(args.config).stem}-sweep")
    rep = run_sweep(cfg, out, chunk_size=args.chunk_size, dask=args.dask, threads=args.threads,
                    progress=not args.no_progress,
                    on_warning=lambda msg: print(f"mipctl sweep: warning: {msg}", file=sys.stderr))
    cols = read_sweep(out)
    import numpy as np

    names, counts = np.unique(cols["status"].astype(str), return_counts=True)
    summary = " ".join(f"{k}={v}" for k, v in zip(names, counts))
    print(f"{rep.n_runs} runs in {rep.n_chunks} chunks ({len(rep.computed)} computed, {rep.skipped} already done, "
          f"{rep.seconds:.1f} s): {summary} -> {out}", file=sys.stdout)
    if args.roa:
        from ..roa import plot_roa

        try:
            plot_roa(cols, args.roa, tolerance=args.tolerance, success=args.success, title=Path(args.config).name)
        except SweepError as exc:
            raise UsageError(f"--roa: {exc}") from None
        print(f"region-of-attraction maps -> {args.roa}", file=sys.stdout)
    return 0
