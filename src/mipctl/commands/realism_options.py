"""CLI options for the realism parts of :mod:`mipctl.realism` (``mipctl simulate``)."""

from __future__ import annotations

from typing import Any

from . import UsageError
from ..limits import whole_steps
from ..realism import DEFAULT_NOISE_STD, REALISTIC, Realism, RealismError
from ..sensors import FIX_PRESETS
from .common import floats

__all__ = ["add_realism_options", "realism_from_args", "realism_text"]


def _profile_text() -> str:
    d = REALISTIC.describe()
    fr = d.get("friction") or ()
    parts = [f"--control-period {d['control_period']:g}" if d.get("control_period") else None,
             f"--torque-limit {d['torque_limit']:g}" if d.get("torque_limit") else None,
             "--noise default" if d.get("noise_std") is not None else None,
             f"--friction {','.join(f'{v:g}' for v in fr)}" if fr else None,
             f"--mismatch {d['mismatch']:g}" if d.get("mismatch") else None,
             f"--delay {d['delay']:g}" if d.get("delay") else None,
             f"--seed {d['seed']}"]
    return " ".join(p for p in parts if p)


def add_realism_options(p) -> None:
    """Add the realism options to an argparse parser (``mipctl simulate``).

    ``--control-period`` and ``--torque-limit`` are expected to exist already.
    """
    p.add_argument("--realism", nargs="?", const="default", default=None, choices=("default", "robot"),
                   metavar="PROFILE",
                   help=f"the benchmark's realism profile, i.e. {_profile_text()} (sampled control, sensor "
                        "noise, torque limit, wheel friction, plant-parameter mismatch), with --realism alone or "
                        "--realism default; --realism robot: the robot as built (IMU and encoders, the on-board "
                        "estimator and controller at "
                        "200 Hz, DC motors, wheel friction, ±20 %% mass and inertia, ±0.5 %% wheel radius and "
                        "track; docs/robot.md); the single options below override parts (default: none)")
    p.add_argument("--estimator", default=None, choices=("ekf", "cf"),
                   help="the robot's on-board estimator, with --realism robot: ekf (default) or cf "
                        "(complementary filter)")
    p.add_argument("--fix", default=None, metavar="KIND",
                   help="an absolute position fix fused by the robot's EKF, with --realism robot: mocap (motion "
                        "capture, 0.5 mm at 200 Hz, with heading), uwb (UWB beacons, 15 cm at 10 Hz) or camera "
                        "(AprilTags, 1 cm at 20 Hz, seen intermittently); docs/robot.md (default: none)")
    p.add_argument("--imperfect", action="store_true",
                   help="with --realism robot: the robot with every imperfection builders fight and the firmware's "
                        "compensation of each (gyro power-up bias and drift, IMU mount and balance point, duty "
                        "deadband, motor gain mismatch, battery sag: Realism.robot(imperfect=True), docs/robot.md)")
    p.add_argument("--delay", default=None,
                   help="computation delay [s], a whole multiple of --dt (default: none)")
    p.add_argument("--noise", default=None,
                   help="sensor noise std: one number for every state or 7 comma-separated numbers for "
                        "x,y,theta,alpha,alpha_dot,v,theta_dot, or 'default' (= %s) (default: none)"
                        % ",".join(map(str, DEFAULT_NOISE_STD)))
    p.add_argument("--friction", default=None,
                   help="wheel friction viscous,coulomb[,smoothing] [N m s/rad, N m, rad/s] (default: none)")
    p.add_argument("--mismatch", default=None,
                   help="plant parameters drawn within ±REL of the controller's, 0 <= REL < 1 (default: none)")
    p.add_argument("--seed", default=None,
                   help="seed of the noise and mismatch draws, an integer >= 0 (default: 0)")


def _multiple_of_dt(value: float, option: str, dt: float | None, minimum: int) -> None:
    """``value`` a whole number of steps of ``--dt``, at least ``minimum`` (0 or 1) and not too
    many: the package's one rule of periods and delays (:func:`mipctl.limits.whole_steps`)."""
    if dt is not None:
        whole_steps(option, value, dt, minimum, UsageError, of=f"--dt {dt:g}")


def realism_from_args(args) -> Realism | None:
    """The :class:`~mipctl.Realism` of parsed CLI options (None when none is given):
    ``--realism`` starts from the benchmark's profile, the single options set or override
    parts (``--control-period`` the sampling, ``--torque-limit`` the saturation).  Periods
    are checked against ``args.dt`` when it exists."""
    dt = getattr(args, "dt", None)
    if getattr(args, "control_period", None) is not None:
        _multiple_of_dt(args.control_period, "--control-period", dt, 1)
    parts: dict[str, Any] = {}
    if getattr(args, "control_period", None) is not None:
        parts["sampling"] = args.control_period
    if getattr(args, "torque_limit", None) is not None:
        parts["saturation"] = args.torque_limit
    if getattr(args, "delay", None) is not None:
        parts["delay"] = floats(args.delay, 1, "--delay")[0]
        if parts["delay"] < 0:
            raise UsageError(f"--delay {args.delay}: must be >= 0")
        _multiple_of_dt(parts["delay"], "--delay", dt, 0)
    if getattr(args, "noise", None) is not None:
        if args.noise == "default":
            parts["noise"] = DEFAULT_NOISE_STD
        else:
            vals = floats(args.noise, (1, 7), "--noise")
            if min(vals) < 0:
                raise UsageError(f"--noise {args.noise}: must be >= 0")
            parts["noise"] = vals[0] if len(vals) == 1 else tuple(vals)
    if getattr(args, "friction", None) is not None:
        vals = floats(args.friction, (2, 3), "--friction")
        if min(vals) < 0:
            raise UsageError(f"--friction {args.friction}: must be >= 0")
        parts["friction"] = tuple(vals)
    if getattr(args, "mismatch", None) is not None:
        rel = floats(args.mismatch, 1, "--mismatch")[0]
        if not 0 <= rel < 1:
            raise UsageError(f"--mismatch {args.mismatch}: must be >= 0 and < 1")
        parts["mismatch"] = rel or None
    if getattr(args, "seed", None) is not None:
        try:
            seed = int(args.seed)
        except ValueError:
            raise UsageError(f"--seed {args.seed!r}: must be an integer >= 0") from None
        if seed < 0:
            raise UsageError(f"--seed {args.seed}: must be an integer >= 0")
        parts["seed"] = seed
    profile = getattr(args, "realism", None)
    if profile is True:   # (a caller that still sets the old flag)
        profile = "default"
    est = getattr(args, "estimator", None)
    if est is not None and profile != "robot":
        raise UsageError(f"--estimator {est}: only with --realism robot")
    fix = getattr(args, "fix", None)
    if fix is not None:
        if profile != "robot" or (est or "ekf") != "ekf":
            raise UsageError(f"--fix {fix}: only with --realism robot and its EKF")
        if fix not in FIX_PRESETS:
            raise UsageError(f"--fix {fix}: must be one of {', '.join(FIX_PRESETS)}")
    imperfect = bool(getattr(args, "imperfect", False))
    if imperfect and profile != "robot":
        raise UsageError("--imperfect: only with --realism robot (the imperfections are the robot's)")
    if profile == "robot":
        for part, option, why in (("saturation", "--torque-limit", "the motors' current limit and the battery "
                                   "bound the torque"), ("noise", "--noise", "the robot's sensors model the noise"),
                                  ("sampling", "--control-period", "the on-board pipeline runs at its estimator's "
                                   "period, 0.005 s")):
            if part in parts:
                raise UsageError(f"{option}: not with --realism robot ({why})")
    try:
        if profile == "robot":
            return Realism.robot(est or "ekf", fix=fix, imperfect=imperfect).replace(**parts)
        if profile == "default":
            return REALISTIC.replace(**parts)
        if not parts or set(parts) == {"seed"}:
            return None
        return Realism.ideal().replace(**parts)
    except RealismError as exc:
        raise UsageError(f"--realism {profile or ''}: {exc}".replace("--realism : ", "")) from None


def realism_text(realism: Realism | None) -> str:
    """A short description of a realism for titles (``"none"`` if ideal)."""
    if realism is None or realism.is_ideal:
        return "none"
    d = realism.describe()
    parts = []
    if realism.is_robot:
        parts.append(f"robot ({realism.estimator.kind.upper()}, IMU and encoders, DC motors)")
        if realism.fix is not None:
            parts.append(f"position fix {realism.fix.rate:g} Hz")
        if realism.imperfections is not None:
            parts.append("imperfections")
    if d.get("control_period"):
        parts.append(f"sampled {1 / d['control_period']:.0f} Hz")
    if d.get("delay"):
        parts.append(f"delay {d['delay']:g} s")
    if d.get("noise_std") is not None:
        parts.append("noise")
    if d.get("torque_limit"):
        parts.append(f"|τ| ≤ {d['torque_limit']:g} N m")
    if d.get("friction"):
        parts.append("friction")
    mm = d.get("mismatch")
    if isinstance(mm, dict):
        parts.append("mismatch " + ", ".join(f"{k} ±{100 * v:g} %" for k, v in mm.items()))
    elif mm:
        parts.append(f"mismatch ±{100 * mm:.0f} %")
    return ", ".join(parts)
