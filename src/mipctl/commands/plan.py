"""``mipctl plan``: the minimum-time manoeuvre to a goal pose, saved as NPZ/CSV and plotted."""

from __future__ import annotations

import sys

from . import UsageError
from .common import PAPER_X0_TEXT, PLOT_SUFFIXES, STATE_BOUND, check_out_file, floats, integer, load_params, positive


#: the range of the plan's bounds (torque [N m], tilt [rad], speed [m/s], yaw rate [rad/s], battery [V]):
#: orders of magnitude around the robot's, and inside what IPOPT resolves (its tolerances are
#: 1e-8 and the cost weighs the torques by 1 / torque_limit^2)
BOUND_RANGE = (1e-6, 1e6)


def add_parser(sub):
    p = sub.add_parser(
        "plan", help="minimum-time manoeuvre to a goal pose (CasADi + IPOPT)",
        description="Minimum-time trajectory of the complete model from --x0 to --goal at rest under "
                    "torque, tilt, speed and yaw-rate bounds (multiple shooting, free final time, "
                    "warm-started from a posture-controller run). State order: "
                    "x,y,theta,alpha,alpha_dot,v,theta_dot. See docs/planning.md.")
    p.add_argument("--x0", default=PAPER_X0_TEXT, help=f"start state, 7 numbers (default: the paper's {PAPER_X0_TEXT})")
    p.add_argument("--goal", default="0,0,0", help="goal pose x,y,theta (default 0,0,0)")
    p.add_argument("--torque-limit", type=positive("--torque-limit", *BOUND_RANGE), default=1.5,
                   help="|tau_r|, |tau_l| bound [N m] (default 1.5)")
    p.add_argument("--alpha-limit", type=positive("--alpha-limit", *BOUND_RANGE), default=0.35,
                   help="|alpha| bound [rad] (default 0.35)")
    p.add_argument("--v-max", type=positive("--v-max", *BOUND_RANGE), default=1.5, help="|v| bound [m/s] (default 1.5)")
    p.add_argument("--omega-max", type=positive("--omega-max", *BOUND_RANGE), default=3.0,
                   help="|theta_dot| bound [rad/s] (default 3)")
    p.add_argument("--motor", action="store_true",
                   help="also bound the torque by the DC motors' voltage and current limits (the robot's default "
                        "motor, docs/robot.md; default: off, torque bounds only)")
    p.add_argument("--battery-voltage", type=positive("--battery-voltage", *BOUND_RANGE), default=None,
                   help="battery voltage [V] of --motor (default: the motor's, 14.8 V)")
    p.add_argument("--intervals", type=integer(4), default=60,
                   help="number of intervals N of the grid h = T/N (default 60)")
    p.add_argument("--substeps", type=integer(1), default=6,
                   help="RK4 steps per interval; the bounds also hold at the intermediate steps (default 6)")
    p.add_argument("--starts", type=integer(1), default=1,
                   help="posture warm starts tried, the best plan kept (1-4, default 1)")
    p.add_argument("--no-wrap", action="store_true",
                   help="plan to the goal heading as given (default: its representative modulo 2 pi "
                        "nearest to the start heading)")
    p.add_argument("--params", default=None, help="TOML file of physical parameters (default: Table 2)")
    p.add_argument("--out", default=None, help="write the plan to a .npz or .csv file (default: not written)")
    p.add_argument("--plot", default=None, help="draw the plan to a figure, e.g. --plot plan.png (default: not drawn)")
    return p


def run(args) -> int:
    from ..plan import min_time
    from ..plan.solve import check_size

    x0 = floats(args.x0, 7, "--x0", most=STATE_BOUND)
    goal = floats(args.goal, 3, "--goal", most=STATE_BOUND)
    check_size(args.intervals, args.substeps, ("--intervals", "--substeps"), UsageError)
    if args.out:   # checked before the solve
        check_out_file(args.out, "--out", (".csv", ".npz"))
    if args.plot:
        check_out_file(args.plot, "--plot", PLOT_SUFFIXES)
    params = load_params(args.params)
    motor = None
    if args.battery_voltage is not None and not args.motor:
        raise UsageError("--battery-voltage: only with --motor")
    if args.motor:
        from ..actuators import DCMotor

        motor = DCMotor() if args.battery_voltage is None else DCMotor(battery_voltage=args.battery_voltage)
    plan = min_time(x0, goal, args.torque_limit, args.alpha_limit, args.v_max, args.omega_max,
                    motor=motor, params=params, N=args.intervals, substeps=args.substeps, starts=args.starts,
                    wrap=not args.no_wrap, raise_on_failure=False)
    if args.out:
        plan.save(args.out)
    if args.plot:
        plan.plot(args.plot)
    err = plan.meta.get("consistency_error")
    print(f"status={plan.status} T={plan.T:.4f} N={plan.N} h={plan.h:.4f} "
          f"consistency={'-' if err is None else format(err, '.1e')} "
          f"wall={plan.meta['total_wall_time_s']:.2f}s", file=sys.stdout)
    return 0 if plan.success else 1
