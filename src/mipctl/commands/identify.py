"""``mipctl identify LOG... --out DIR``: the robot's parameters from its bench logs."""

from __future__ import annotations

import math

from . import UsageError
from .common import check_out_dir


def add_parser(sub):
    p = sub.add_parser("identify", help="identify the robot's parameters from its logs",
                       description="Fit the centre-of-mass height, the pitch inertia, the motors' constants, the "
                                   "wheels' inertia and friction to logs of the bench experiments (pendulum, "
                                   "wheels-free; docs/identification.md) and write params.toml (for every --params "
                                   "option), motor.toml, identification.json and report.md with its figures.")
    p.add_argument("logs", nargs="+", metavar="LOG", help="log files (.csv or .parquet) in the log format")
    p.add_argument("--known", action="append", default=None, metavar="NAME=VALUE[,NAME=VALUE]",
                   help="values taken as known, SI units, e.g. M_b=1.2 (the weighed body), resistance=2.2 (both "
                        "motors) or resistance_r=2.2; repeatable (default: none)")
    p.add_argument("--out", required=True, help="output directory (created if missing)")
    p.add_argument("--separate-kt-ke", action="store_true",
                   help="fit the torque and back-EMF constants apart (default: k_t = k_e, SI units)")
    p.add_argument("--no-figures", action="store_true", help="write no figures (default: one per log)")
    return p


def parse_known(items) -> dict[str, float]:
    """``--known`` values: ``NAME=VALUE`` pairs, comma-separated, the option repeatable."""
    out: dict[str, float] = {}
    for item in items or []:
        for part in str(item).split(","):
            name, sep, text = part.partition("=")
            name = name.strip()
            if not sep or not name:
                raise UsageError(f"--known {part.strip()!r}: expected NAME=VALUE (e.g. M_b=1.2)")
            try:
                value = float(text)
            except ValueError:
                raise UsageError(f"--known {name}={text.strip()!r}: the value is not a number") from None
            if not math.isfinite(value) or value <= 0.0:
                raise UsageError(f"--known {name}={text.strip()}: must be finite and > 0")
            out[name] = value
    return out


def run(args) -> int:
    from ..identify import fit
    from ..identify.report import write_identification

    known = parse_known(args.known)
    out = check_out_dir(args.out, "--out")
    idf = fit(args.logs, known, tie_kt_ke=not args.separate_kt_ke)
    written = write_identification(idf, out, args.logs, figures=not args.no_figures)
    for name, value in idf.estimates.items():
        print(f"{name:>18} = {value:.6g} ± {idf.stderr[name]:.2g}")
    for name, why in idf.undetermined.items():
        print(f"{name:>18}   not determined: {why}")
    print(f"wrote {', '.join(p.name for p in written)} to {out} (fit in {idf.seconds:.1f} s)")
    return 0
