"""``mipctl simulate``: one closed-loop run, saved as CSV/NPZ and plotted."""

from __future__ import annotations

import json
import math
import sys

from . import UsageError
from ..engine.events import GoalChange
from .._kernels import metrics as KM
from .common import (CONTROLLERS, PAPER_X0_TEXT, PLOT_SUFFIXES, STATE_BOUND, add_gain_options, available_memory,
                     check_controller_options, check_memory, check_out_file, check_steps, floats, gains_from_args,
                     integer, load_params, positive)

MODELS = ("full", "paper", "mujoco")
#: bytes kept per recorded sample: t, states, torques, u, z (float64) and the copies made
#: while the result is assembled and written
_BYTES_PER_SAMPLE = 8 * (1 + 7 + 2 + 2 + 7) * 2 + 8 * 12
#: bytes of the delay line per step of --delay: one torque pair (float64)
_BYTES_PER_DELAY_STEP = 8 * 2


def add_parser(sub):
    p = sub.add_parser("simulate", help="simulate one closed-loop run",
                       description="Simulate one closed-loop run. State order: x,y,theta,alpha,alpha_dot,v,theta_dot. "
                                   "Lists of numbers are comma-separated; a leading minus works either way, "
                                   "e.g. --x0 -1,2,0,0.1,0,0,0 or --x0=-1,2,0,0.1,0,0,0",
                       epilog="Exit status: 0 the run ended ok; 1 the robot fell (|alpha| reached pi/2) or the "
                              "run diverged or ran away (50 m farther from the goal than at the start, or over 10 m/s);"
                              " 2 bad input (one line on stderr naming the option).")
    p.add_argument("--model", default="full", choices=MODELS,
                   help="plant: full (the complete model), paper (eq. 1-2) or mujoco (MuJoCo physics)")
    p.add_argument("--controller", default=None, choices=CONTROLLERS,
                   help="controller (default: paper; posture with --realism robot)")
    p.add_argument("--stage", default=None, choices=["homing", "toward", "integrated"],
                   help="paper controller stage: homing (17), toward (24), integrated (28); --controller paper "
                        "only (default: integrated)")
    p.add_argument("--x0", default=PAPER_X0_TEXT, help="initial state, 7 numbers (default: the paper's x(0))")
    p.add_argument("--goal", default="0,0,0", help="goal pose x,y,theta")
    p.add_argument("--duration", type=positive("--duration"), default=20.0,
                   help="seconds, a whole multiple of --dt")
    p.add_argument("--dt", type=positive("--dt"), default=1e-3, help="RK4 step in seconds")
    p.add_argument("--record-every", type=integer(1), default=1, metavar="N",
                   help="keep every N-th step in the result and its files")
    p.add_argument("--control-period", type=positive("--control-period"), default=None,
                   help="sample-and-hold period in seconds, a whole multiple of --dt (default: continuous)")
    p.add_argument("--torque-limit", type=positive("--torque-limit"), default=None,
                   help="saturation of each torque [N m] (default: none)")
    from .realism_options import add_realism_options

    add_realism_options(p)  # --realism --delay --noise --friction --mismatch --seed
    p.add_argument("--method", default="rk4", choices=["rk4", "adaptive"],
                   help="integrator: rk4 (fixed step --dt) or adaptive (SciPy DOP853, the accuracy reference; "
                        "continuous control only)")
    p.add_argument("--params", default=None, help="TOML file of physical parameters (default: Table 2)")
    p.add_argument("--events", default=None, metavar="FILE",
                   help="JSON list of events during the run: {\"type\": \"push\", \"t\": s, \"impulse\": N s, "
                        "\"height\": m above the axle (default: the centre of mass), \"yaw\": N m s} or "
                        "{\"type\": \"goal\", \"t\": s, \"goal\": [x, y, theta]}; each at the first step whose "
                        "time is >= t (default: none)")
    add_gain_options(p)
    p.add_argument("--out", default=None, help="write the run to a .csv (with .csv.meta.json beside it) or .npz "
                                               "file (default: not written)")
    p.add_argument("--log", default=None, metavar="LOG",
                   help="with --realism robot: write what the robot's sensors read and its pipeline answered, one "
                        "row per control sample, to a .csv or .parquet log (docs/identification.md; the run then "
                        "calls the on-board pipeline from Python: the NumPy path; default: not written)")
    p.add_argument("--plot", default=None, help="draw the panels of Figs 14-25 to an image file, e.g. --plot run.png "
                                                "(default: not drawn)")
    return p


def _goal_text(res, goal) -> str:
    """Whether the run ended at the goal: inside the package's pose tolerance
    (:mod:`mipctl._kernels.metrics`: 1 cm and 1 degree) with status "ok", and how far off it ended
    (distance [m], heading error [rad] wrapped by :func:`mipctl._kernels.laws.wrap_angle`)."""
    s = res.final_state
    d2, dth = KM.pose_errors(s[0], s[1], s[2], goal[0], goal[1], goal[2])
    reached = res.status == "ok" and bool(KM.inside(d2, dth, KM.TOL_POS, KM.TOL_ANG))
    return (f"goal={'reached' if reached else 'not reached'} (distance {math.sqrt(d2):.4f} m, heading error "
            f"{float(dth):.4f} rad; tolerance {100 * KM.TOL_POS:g} cm, {math.degrees(KM.TOL_ANG):g} deg)")


def _title(args, realism, goal) -> str:
    from .realism_options import realism_text

    ctrl = args.controller + (f" ({args.stage or 'integrated'} stage)" if args.controller == "paper" else "")
    if realism is not None and realism.is_robot:
        ctrl += " on board"
    g = ", ".join(f"{v:g}" for v in goal)
    return f"{ctrl} controller to goal ({g}) on the {args.model} model; realism: {realism_text(realism)}"


def _events(path: str | None, duration: float) -> list | None:
    """The events of the JSON file ``path`` (``--events``), every entry and field checked, and
    their times in [0, duration]: one line naming the file, the entry and the field."""
    if path is None:
        return None
    from ..engine.events import check_events, events_from_json

    try:
        with open(path, encoding="utf-8") as fh:
            data = json.load(fh)
    except json.JSONDecodeError as exc:
        raise UsageError(f"--events {path}: not JSON ({exc.msg} at line {exc.lineno}, column {exc.colno})") from None
    except UnicodeDecodeError:
        raise UsageError(f"--events {path}: not a UTF-8 text file") from None
    name = f"--events {path}: events"
    events = events_from_json(data, name)
    check_events(events, 1, duration, name)
    return events


def run(args) -> int:
    from ..controllers import get_controller
    from ..simulate import simulate
    from .realism_options import realism_from_args

    x0 = floats(args.x0, 7, "--x0", most=STATE_BOUND)
    goal = floats(args.goal, 3, "--goal", most=STATE_BOUND)
    n_steps = check_steps(args.duration, args.dt)
    if args.out:
        check_out_file(args.out, "--out", (".csv", ".npz"))
    if args.plot:
        check_out_file(args.plot, "--plot", PLOT_SUFFIXES)
    realism = realism_from_args(args)
    if args.log is not None:
        if realism is None or not realism.is_robot:
            raise UsageError(f"--log {args.log}: a log is what the robot's sensors read; needs --realism robot")
        check_out_file(args.log, "--log", (".csv", ".parquet"))
    n_delay = realism.delay.steps(args.dt) if realism is not None and realism.delay is not None else 0
    if n_delay:   # the delay line holds at most one torque pair per step of the delay
        check_memory(_BYTES_PER_DELAY_STEP * n_delay, f"--delay {args.delay} with --dt {args.dt:g} "
                     f"({n_delay:.3g} steps held)", "use a shorter --delay")
    n_rec = n_steps // args.record_every + 1
    avail = available_memory()
    every = args.record_every
    if avail:
        every = max(every + 1, -(-n_steps * _BYTES_PER_SAMPLE // int(0.25 * avail)))
    check_memory(n_rec * _BYTES_PER_SAMPLE, f"--duration {args.duration:g} with --dt {args.dt:g} "
                 f"({n_rec:.3g} recorded samples)", f"record fewer with --record-every {every} or more")
    params = load_params(args.params)
    events = _events(args.events, args.duration)
    robot = realism is not None and realism.is_robot
    if args.controller is None:
        args.controller = "posture" if robot else "paper"
    if robot and args.model == "mujoco":
        raise UsageError("--model mujoco: the robot chain (--realism robot) runs on the ODE models (full, paper)")
    # on board, the controller believes what a builder identifies: the wheel's axle inertia
    # includes the motors' rotor inertia (as the robot preset assumes for a controller by name)
    cparams = realism.motors.motor.reflected_params(params) if robot else params
    check_controller_options(args, cparams, goal)
    opts = {"params": cparams, "goal": tuple(goal)}
    gains = gains_from_args(args)
    if gains:
        opts["gains"] = gains
    if args.controller == "paper":
        opts["stage"] = args.stage or "integrated"
    ctrl = get_controller(args.controller, **opts)
    if args.log is not None:
        from ..identify.record import LogRecorder, pipeline_of

        ctrl = LogRecorder(pipeline_of(ctrl, realism))
    res = simulate(x0, model=args.model, controller=ctrl, duration=args.duration, dt=args.dt, params=params,
                   method=args.method, record_every=args.record_every, realism=realism, events=events)
    if args.out:
        res.save(args.out)
    if args.log is not None:
        from ..identify import write_log

        write_log(args.log, ctrl.log())
    if args.plot:
        from ..plots import plot_run

        plot_run(res, args.plot, title=_title(args, realism, goal))
    for e in sorted(events or [], key=lambda e: e.t):   # the goal in force at the end
        if isinstance(e, GoalChange) and e.t <= res.t_end:
            goal = list(e.goal)
    s = res.final_state
    print(f"status={res.status} {_goal_text(res, goal)} t_end={res.t_end:.3f} final x={s[0]:.4f} y={s[1]:.4f} "
          f"theta={s[2]:.4f} alpha={s[3]:.2e} v={s[5]:.2e}", file=sys.stdout)
    if res.estimates is not None:
        e = res.estimates[-1] if res.status == "ok" else res.estimates[-2]
        print(f"on-board estimate x={e[0]:.4f} y={e[1]:.4f} theta={e[2]:.4f} alpha={e[3]:.2e} v={e[5]:.2e}",
              file=sys.stdout)
    return 0 if res.status == "ok" else 1
