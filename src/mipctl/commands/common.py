"""Argument parsing and checking helpers shared by the CLI commands: everything is checked
before the work starts (values, output paths, memory), and every error names its option."""

from __future__ import annotations

import argparse
import math
from dataclasses import fields, is_dataclass

from . import UsageError
from .. import limits
from ..fileio import check_out_dir, check_out_file
from ..limits import available_memory, run_length, size_text
from ..params import PAPER_X0, Params

__all__ = ["floats", "positive", "integer", "load_params", "add_gain_options", "gains_from_args", "CONTROLLERS",
           "GAINS", "check_controller_options", "check_out_file", "check_out_dir", "check_memory",
           "available_memory", "check_steps", "size_text"]
__all__ += ["STATE_BOUND", "MAX_INTEGER"]

#: the built-in controllers (``mipctl.get_controller`` names)
CONTROLLERS = ("paper", "posture", "lqr", "pathak", "nmpc", "plan", "lqr-basic", "pathak-basic", "rl")
GAINS = ("k1", "k2", "k3", "k4", "k5", "k6")


#: the largest magnitude of an entry of a state or a pose on the command line (``--x0``,
#: ``--goal``): the engine's (:data:`mipctl.limits.STATE_BOUND`)
STATE_BOUND = limits.STATE_BOUND
#: the largest integer option (the loops' 32-bit counters, :data:`mipctl.limits.MAX_STEPS`)
MAX_INTEGER = limits.MAX_STEPS
#: most worker processes a command starts (--jobs)
MAX_JOBS = 256

#: the paper's x(0) as an option's default (``--x0``)
PAPER_X0_TEXT = ",".join(f"{v:g}" for v in PAPER_X0)

#: the figure formats Matplotlib writes (``--plot``)
PLOT_SUFFIXES = (".png", ".pdf", ".svg", ".jpg", ".jpeg", ".tif", ".tiff", ".webp", ".eps", ".ps")


def floats(text: str, n: int | tuple[int, ...], name: str, most: float | None = None) -> list[float]:
    """Parse ``n`` (or any count in the tuple ``n``) comma-separated finite numbers, naming
    ``name`` in the error; with ``most``, each at most ``most`` in magnitude."""
    counts = (n,) if isinstance(n, int) else tuple(n)
    parts = [p.strip() for p in str(text).split(",")]
    if len(parts) not in counts:
        want = " or ".join(map(str, counts))
        raise UsageError(f"{name}: expected {want} comma-separated number{'s' if counts != (1,) else ''}, "
                         f"got {len(parts)}")
    out = []
    for p in parts:
        try:
            v = float(p)
        except ValueError:
            raise UsageError(f"{name}: {p!r} is not a number") from None
        if not math.isfinite(v):
            raise UsageError(f"{name}: {p!r} must be finite")
        if most is not None and abs(v) > most:
            raise UsageError(f"{name}: {p!r} must be at most {most:g} in magnitude")
        out.append(v)
    return out


def positive(name: str, least: float | None = None, most: float | None = None):
    """argparse type: a finite number > 0 (with ``least`` / ``most``: within [least, most])."""
    def conv(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
        if not (math.isfinite(v) and v > 0):
            raise argparse.ArgumentTypeError(f"{text!r} must be a finite number > 0")
        if not (least is None or v >= least) or not (most is None or v <= most):
            raise argparse.ArgumentTypeError(f"{text!r} must be a number from {least or 0:g} to {most or math.inf:g}")
        return v
    return conv


def integer(minimum: int = 0, maximum: int | None = MAX_INTEGER):
    """argparse type: an integer from ``minimum`` to ``maximum`` (None: no upper bound, for an
    option that is only compared, never counted to)."""
    def conv(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
        if v < minimum:
            raise argparse.ArgumentTypeError(f"{text!r} must be an integer >= {minimum}")
        if maximum is not None and v > maximum:
            raise argparse.ArgumentTypeError(f"{text!r} must be an integer <= {maximum}")
        return v
    return conv


def load_params(path: str | None) -> Params:
    return Params.from_toml(path) if path else Params.paper()


# ----------------------------------------------------------------------------- gains
def add_gain_options(p) -> None:
    for k in GAINS:
        p.add_argument(f"--{k}", type=float, default=None,
                       help=f"paper gain {k}, --controller paper only (default: Table 3)")
    p.add_argument("--gain", action="append", default=[], metavar="NAME=VALUE",
                   help="any gain of the chosen controller by name, e.g. --controller posture --gain v_max=0.5 "
                        "(repeatable; default: the controller's own gains)")


def gains_from_args(args) -> dict[str, float] | None:
    g = {k: getattr(args, k) for k in GAINS if getattr(args, k, None) is not None}
    for item in getattr(args, "gain", []) or []:
        name, sep, value = item.partition("=")
        if not sep or not name.strip():
            raise UsageError(f"--gain {item!r}: must be NAME=VALUE")
        g[name.strip()] = floats(value, 1, f"--gain {name.strip()}")[0]
    return g or None


def _gain_fields(ctrl) -> list[str]:
    for attr in ("gains", "options"):
        obj = getattr(ctrl, attr, None)
        if is_dataclass(obj):
            return [f.name for f in fields(obj)]
    return []


def check_controller_options(args, params: Params, goal) -> None:
    """Options that do not apply to ``--controller`` are errors; gain names and values are
    checked by building the controller once (dry), before the run."""
    from ..controllers import get_controller

    name = args.controller
    if name != "paper":
        given = [f"--{k}" for k in GAINS if getattr(args, k, None) is not None]
        if given:
            raise UsageError(f"{given[0]}: a gain of the paper's controller, not of --controller {name} "
                             "(use --gain NAME=VALUE)")
        if getattr(args, "stage", None) is not None:
            raise UsageError(f"--stage {args.stage}: only with --controller paper (not {name})")
    gains = gains_from_args(args)
    if not gains:
        return
    opts = {"params": params, "goal": goal}
    try:
        default = get_controller(name, **opts)
    except ImportError as exc:
        raise UsageError(f"--controller {name}: {exc}") from None
    known = _gain_fields(default)
    for k in gains:
        if k not in known:
            raise UsageError(f"--gain {k}: not a gain of --controller {name} (one of {', '.join(known)})")
    try:
        get_controller(name, gains=gains, **opts)
    except (TypeError, ValueError) as exc:
        raise UsageError(f"--gain: {str(exc).splitlines()[0]}") from None


# ----------------------------------------------------------------------------- run length, memory
def check_steps(duration: float, dt: float) -> int:
    """The number of RK4 steps of ``--duration`` at ``--dt`` (the engine's rule,
    :func:`mipctl.limits.run_length`: a whole multiple, at least one step, not too many)."""
    return run_length(duration, dt, ("--duration", "--dt"), UsageError)[2]


def check_memory(nbytes: float, what: str, hint: str) -> None:
    """Refuse work whose arrays would not fit in memory (:func:`mipctl.limits.check_memory`)."""
    limits.check_memory(nbytes, what, hint, UsageError)


# ----------------------------------------------------------------------------- outputs
# check_out_file, check_out_dir: the one check of output files and directories of the package
# (mipctl.fileio; an OutputError, answered by the CLI as bad input: one line, exit 2)
