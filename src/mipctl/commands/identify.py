"""``mipctl identify LOG... --out DIR``: the robot's parameters from its logs (the bench
experiments fitted, then refined on balance logs)."""

from __future__ import annotations

import math

from . import UsageError
from .common import check_out_dir


def add_parser(sub):
    p = sub.add_parser("identify", help="identify the robot's parameters from its logs",
                       description="Fit the centre-of-mass height, the pitch and yaw inertias, the motors' constants, "
                                   "the wheels' inertia and friction to logs of the bench experiments (pendulum, "
                                   "wheels-free, spin; docs/identification.md), refine them all together on balance "
                                   "logs (the robot balancing under its firmware), and write params.toml (for every "
                                   "--params option), motor.toml (for export c --motor), identification.json and "
                                   "report.md with its figures.")
    p.add_argument("logs", nargs="+", metavar="LOG", help="log files (.csv or .parquet) in the log format")
    p.add_argument("--kind", default=None, metavar="KIND[,KIND...]",
                   help="the experiment of the logs: one kind for all or one per log, in order (pendulum, "
                        "wheels-free, spin, balance); default: each log's own (its '# experiment = ...' line, its "
                        "Parquet metadata or its experiment column)")
    p.add_argument("--known", action="append", default=None, metavar="NAME=VALUE[,NAME=VALUE]",
                   help="values taken as known, SI units, e.g. M_b=1.2 (the weighed body), resistance=2.2 (both "
                        "motors) or resistance_r=2.2; repeatable (default: none)")
    p.add_argument("--out", required=True, help="output directory (created if missing)")
    p.add_argument("--separate-kt-ke", action="store_true",
                   help="fit the torque and back-EMF constants apart (default: k_t = k_e, SI units; not with balance "
                        "logs, whose refinement ties them)")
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


def parse_kinds(text: str | None, n: int) -> list[str | None]:
    """``--kind``: one kind for every log or one per log (None: each log's own)."""
    if text is None:
        return [None] * n
    from ..identify import LOG_KINDS

    kinds = [k.strip() for k in str(text).split(",")]
    for k in kinds:
        if k not in LOG_KINDS:
            raise UsageError(f"--kind {k!r}: must be one of {', '.join(LOG_KINDS)}")
    if len(kinds) == 1:
        return kinds * n
    if len(kinds) != n:
        raise UsageError(f"--kind: {len(kinds)} kinds for {n} logs (give one for all or one per log)")
    return kinds


def read_logs(paths, kinds) -> list:
    """The logs read and checked, each with its kind (``--kind`` or its own) and its path in
    ``attrs["source"]``; a log with no kind is refused, naming it."""
    from ..errors import IdentifyError
    from ..identify import LOG_KINDS, read_log, with_kind

    out = []
    for path, kind in zip(paths, kinds):
        df = read_log(path)
        if kind is not None:
            df = with_kind(df, kind, str(path))
        if df.attrs["experiment"] not in LOG_KINDS:
            raise IdentifyError(f"log {str(path)!r}: experiment {df.attrs['experiment']!r}: must be one of "
                                f"{', '.join(LOG_KINDS)} (its '# experiment = ...' line, an experiment column or "
                                "--kind)")
        df.attrs["source"] = str(path)
        out.append(df)
    return out


def _show(idf, title: str) -> None:
    print(title)
    for name, value in idf.estimates.items():
        print(f"{name:>18} = {value:.6g} ± {idf.stderr[name]:.2g}")
    for name, why in idf.undetermined.items():
        print(f"{name:>18}   not determined: {why}")


def run(args) -> int:
    from ..identify import BALANCE, fit, refine
    from ..identify.report import write_identification

    known = parse_known(args.known)
    kinds = parse_kinds(args.kind, len(args.logs))
    out = check_out_dir(args.out, "--out")
    logs = read_logs(args.logs, kinds)
    bench = [df for df in logs if df.attrs["experiment"] != BALANCE]
    balance = [df for df in logs if df.attrs["experiment"] == BALANCE]
    if balance and args.separate_kt_ke:
        raise UsageError("--separate-kt-ke: the balance refinement ties k_t = k_e; fit apart without balance logs")
    idf = fit(bench, known, tie_kt_ke=not args.separate_kt_ke) if bench else None
    if idf is not None:
        _show(idf, f"bench fit of {len(bench)} log(s) ({idf.seconds:.1f} s):")
    final = idf
    if balance:   # every parameter together, started from the bench fit (its prior) or the defaults
        final = refine(balance, start=idf, known=known)
        _show(final, f"refined on {len(balance)} balance log(s) ({final.seconds:.1f} s):")
    written = write_identification(final, out, [str(p) for p in args.logs], figures=not args.no_figures,
                                   bench=idf if balance else None)
    print(f"wrote {', '.join(p.name for p in written)} to {out}")
    return 0
