"""``mipctl calibrate odometry``: Borenstein's UMBmark correction from a builder's measured return
errors (:func:`mipctl.calibrate.correction`), written as the parameters file the robot should
believe (docs/robot.md, "Calibrating odometry: UMBmark")."""

from __future__ import annotations

from . import UsageError
from .common import check_out_file, floats, load_params, positive


def add_parser(sub):
    p = sub.add_parser("calibrate", help="calibrate the robot's odometry (UMBmark)",
                       description="Correct the wheel radii and track the robot's odometry believes from the "
                                   "return-position errors of the UMBmark square runs (Borenstein & Feng 1996), "
                                   "measured with a tape: where the robot stopped minus where it started, x along "
                                   "the first side, y to its left.")
    p.add_argument("what", choices=["odometry"], help="what to calibrate (odometry)")
    p.add_argument("--cw", required=True, metavar="X1,Y1,X2,Y2,...",
                   help="return errors [m] of the clockwise runs, x,y per run")
    p.add_argument("--ccw", required=True, metavar="X1,Y1,X2,Y2,...",
                   help="return errors [m] of the counter-clockwise runs, x,y per run")
    p.add_argument("--params", required=True,
                   help="TOML file of the parameters the robot believed during the runs (R, b, E_d are corrected)")
    p.add_argument("--side", type=positive("--side"), default=4.0, help="side of the square [m]")
    p.add_argument("--sides", default=None, metavar="L1,L2,...",
                   help="tape lengths [m] of sides commanded --side long (corrects the mean radius; default: kept)")
    p.add_argument("--out", required=True, help="output TOML file of the corrected parameters")
    return p


def _pairs(text: str, name: str) -> list[tuple[float, float]]:
    n = len(str(text).split(","))
    if n % 2:
        raise UsageError(f"{name}: expected x,y pairs (an even count of numbers), got {n} numbers")
    v = floats(text, n, name)
    return [(v[i], v[i + 1]) for i in range(0, n, 2)]


def run(args) -> int:
    from ..calibrate import correction

    cw, ccw = _pairs(args.cw, "--cw"), _pairs(args.ccw, "--ccw")
    sides = floats(args.sides, len(args.sides.split(",")), "--sides") if args.sides else None
    if sides is not None and min(sides) <= 0:
        raise UsageError("--sides: every length must be > 0")
    out = check_out_file(args.out, "--out", (".toml",))
    params = load_params(args.params)
    c = correction(cw, ccw, args.side, params, sides)
    from ..fileio import write_file

    note = (f"corrected by mipctl calibrate odometry (UMBmark, side {args.side:g} m, {len(cw)} cw and {len(ccw)} ccw "
            f"runs) from {args.params}\nalpha = {c.alpha:.6g} rad, beta = {c.beta:.6g} rad, E_b = {c.E_b:.6g}, "
            f"E_d = {c.E_d:.6g}, E_s = {c.E_s:.6g}, E_max,syst = {c.e_max:.6g} m")
    write_file(out, c.params.to_toml(note))
    r_r, r_l, b = c.corrected
    print(f"E_d = {c.E_d:.6f}, E_b = {c.E_b:.6f}, E_s = {c.E_s:.6f}; E_max,syst = {1e3 * c.e_max:.1f} mm; "
          f"R_r = {r_r:.6g} m, R_l = {r_l:.6g} m, b = {b:.6g} m (track {2 * b:.6g} m): wrote {out}")
    return 0
