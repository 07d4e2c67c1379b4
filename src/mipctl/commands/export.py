"""``mipctl export c``: the on-board pipeline (estimator → controller → duty) as C99."""

from __future__ import annotations

from . import UsageError
from ..sensors import FIX_PRESETS
from .common import STATE_BOUND, add_gain_options, check_controller_options, floats, gains_from_args, load_params


def add_parser(sub):
    p = sub.add_parser("export", help="export the on-board software (C99 source and header)",
                       description="Write the on-board pipeline of the robot — estimator, controller law and "
                                   "torque-to-duty with back-EMF compensation — as a self-contained C99 source "
                                   "and header, translated from the kernels the simulator runs, with the "
                                   "parameters and gains baked in.")
    p.add_argument("target", choices=["c"], help="output language (c)")
    p.add_argument("--controller", default="posture",
                   help="controller law: posture (default), paper, lqr or pathak")
    p.add_argument("--estimator", default="ekf", choices=["ekf", "cf"],
                   help="extended Kalman filter (default) or complementary filter")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--precision", default="float", choices=["float", "double"], help="C floating type (default float)")
    p.add_argument("--goal", default="0,0,0", help="goal pose x,y,theta (default 0,0,0)")
    p.add_argument("--stage", default=None, choices=["homing", "toward", "integrated"],
                   help="stage of the paper's law, --controller paper only (default integrated)")
    p.add_argument("--params", default=None,
                   help="TOML file of the robot's parameters, I_wa the wheel's own as every --params option and "
                        "mipctl identify's params.toml mean it (default: Table 2); the robot believes them with the "
                        "motors' rotor inertia on the wheel axle, as the robot preset of the simulator does")
    p.add_argument("--motor", default=None,
                   help="motor.toml of mipctl identify: its [motor] (DCMotor fields) is the motor the firmware's "
                        "torque-to-duty, the EKF's model and the rotor inertia on the wheel axle believe, its "
                        "[friction] the EKF's wheel friction (the complementary filter has none), its "
                        "[compensation] deadband_comp the duty deadband the firmware compensates; default: DCMotor(), "
                        "WheelFriction() and no compensation")
    p.add_argument("--arm", default="hold", choices=["hold", "start"],
                   help="how the firmware arms: hold (default: DISARMED at power-up, armed once held upright for "
                        "0.4 s, as firmware to flash must) or start (armed at once when started upright, as the "
                        "simulator's runs)")
    p.add_argument("--fix", default=None, choices=list(FIX_PRESETS),
                   help="also write the pose filter of an absolute position fix (mip_fix.h, mip_fix.c: "
                        "mip_fix after each mip_step), with --estimator ekf only: mocap (motion capture), uwb "
                        "(UWB beacons) or camera (AprilTags), the PositionFix presets of simulate --realism robot "
                        "--fix; docs/robot.md (default: none)")
    p.add_argument("--fix-ring", default=None, type=int, metavar="N",
                   help="with --fix: the pose history's length [samples] (default: the shortest the preset's "
                        "latency needs, PositionFix.history, printed; at most the Python filter's 32)")
    p.add_argument("--prefix", default="mip_", help="prefix of every C name (default mip_)")
    p.add_argument("--check", action="store_true",
                   help="compile the result (and the fix's, with --fix) with gcc and the warning flags "
                        "(default: off)")
    add_gain_options(p)
    return p


def run(args) -> int:
    from ..actuators import DCMotor
    from ..controllers import get_controller
    from ..estimators import EKFTuning
    from ..export import LAWS, ExportError, FixFilter, Pipeline, compile_shared, export_c, export_fix_c, fix_ring
    from ..safety import Safety
    from ..sensors import PositionFix

    if args.controller not in LAWS:
        raise ExportError(f"--controller: {args.controller!r} is not one of {', '.join(LAWS)}")
    if args.stage is not None and args.controller != "paper":
        raise UsageError(f"--stage: only for --controller paper (not {args.controller})")
    if args.fix is not None and args.estimator != "ekf":
        raise UsageError(f"--fix {args.fix}: only with --estimator ekf (the fix corrects the EKF pipeline's pose)")
    if args.fix_ring is not None and args.fix is None:
        raise UsageError(f"--fix-ring {args.fix_ring}: only with --fix")
    motor, tuning, comp = DCMotor(), None, None
    if args.motor is not None:   # the identified motor, friction and deadband (mipctl identify's motor.toml)
        from ..identify.report import read_compensation, read_motor_toml

        motor, friction = read_motor_toml(args.motor)
        comp = read_compensation(args.motor)
        if args.estimator == "ekf":
            tuning = EKFTuning(friction_viscous=friction.viscous, friction_coulomb=friction.coulomb,
                               friction_smoothing=friction.smoothing)
    # the rotor's N² J on the wheel axle, as `simulate --realism robot --params FILE` believes FILE
    params = motor.reflected_params(load_params(args.params))
    goal = tuple(floats(args.goal, 3, "--goal", most=STATE_BOUND))
    check_controller_options(args, params, goal)
    opts = {"params": params, "goal": goal}
    gains = gains_from_args(args)
    if gains:
        opts["gains"] = gains
    if args.controller == "paper" and args.stage is not None:
        opts["stage"] = args.stage
    pipe = Pipeline(get_controller(args.controller, **opts), args.estimator, params=params, motor=motor,
                    tuning=tuning, safety=Safety(arm=args.arm), imperfections=comp)
    flt = ring = None
    if args.fix is not None:   # checked before anything is written
        flt = FixFilter(pipe, PositionFix.preset(args.fix))
        ring = fix_ring(flt, flt.fix.history(pipe.period) if args.fix_ring is None else args.fix_ring, "--fix-ring")
    out = export_c(pipe, args.out, precision=args.precision, prefix=args.prefix, check=args.check)
    if flt is not None:
        export_fix_c(flt, out, precision=args.precision, prefix=args.prefix, ring=ring)
    files = sorted(p.name for p in out.iterdir() if p.suffix in (".c", ".h", ".json"))
    print(f"wrote {', '.join(files)} to {out}")
    if flt is not None:
        print(f"position fix {args.fix}: the pose filter's history of {ring} samples ({ring * pipe.period:g} s)")
    if args.check:
        for part in ("pipeline",) + (("fix",) if flt is not None else ()):
            lib = compile_shared(out, part=part)
            print(f"compiled {lib.name} with gcc -std=c99 -Wall -Wextra -Werror -pedantic")
    return 0
