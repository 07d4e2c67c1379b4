"""Odometry calibration (UMBmark): Borenstein's formulas against a hand-solved square, the
simulated procedure on a robot of known geometry, the plant's unequal wheels (today's numbers
with equal wheels, compiled = NumPy with unequal ones), and ``mipctl calibrate odometry``."""

import math

import numpy as np
import pytest

from mipctl import PAPER_X0, Params, ParamsError, Realism, simulate, simulate_batch
from mipctl.actuators import DCMotor
from mipctl.calibrate import UMBmarkSetup, correction, umbmark
from mipctl.cli import main


def exact_square(direction, side, e_d, e_b, params):
    """Where a differential-drive robot that believes equal wheels and track ``params.b`` truly
    ends after the square (exact arcs, no small-angle step): wheels of radii R_r, R_l with
    R_r/R_l = ``e_d`` (mean R), track 2b·``e_b``.  On a believed-straight side both wheels turn
    L/R; on a believed 90° turn on the spot ±(π/2)b/R."""
    R, b = params.R, params.b
    rr, rl = 2 * R * e_d / (1 + e_d), 2 * R / (1 + e_d)
    bt = b * e_b
    x = y = th = 0.0
    for _ in range(4):
        phi = side / R
        sr, sl = rr * phi, rl * phi
        dth = (sr - sl) / (2 * bt)
        ds = 0.5 * (sr + sl)
        chord = ds if dth == 0 else 2 * ds / dth * math.sin(dth / 2)
        x, y = x + chord * math.cos(th + dth / 2), y + chord * math.sin(th + dth / 2)
        th += dth
        psi = 0.5 * math.pi * b / R
        th += direction * 0.5 * (rr + rl) * psi / bt
        # (unequal wheels also move the axle midpoint by (R_r − R_l)ψ/2 on a turn)
        d = 0.5 * (rr - rl) * psi * direction
        x, y = x + d * math.cos(th), y + d * math.sin(th)
    return x, y


@pytest.mark.parametrize("e_d, e_b", [(1.00084, 0.989), (0.995, 1.006), (1.01, 1.0)])
def test_formulas_give_back_a_hand_solved_square(e_d, e_b):
    """Borenstein's LabMate (E_d = 1.00084, E_b = 0.989) and two others: noiseless return
    errors of the exact square give E_d and E_b back to the small-angle accuracy: the formulas
    are first order in α and β, so the error is within α² + β² (α, β by hand from E_b, E_d)."""
    p, L = Params.paper(), 4.0
    cw = [exact_square(-1, L, e_d, e_b, p)]
    ccw = [exact_square(1, L, e_d, e_b, p)]
    c = correction(cw, ccw, L, p)
    alpha = 0.5 * math.pi * (1 - 1 / e_b)                       # each turn 90°/E_b
    beta = L / p.R * 2 * p.R * (e_d - 1) / (1 + e_d) / (2 * p.b * e_b)   # (R_r − R_l)(L/R)/(2b E_b)
    tol = alpha ** 2 + beta ** 2
    assert abs(c.E_b - e_b) < tol and abs(c.E_d - e_d) < tol
    assert abs(c.alpha - alpha) < tol and abs(c.beta - beta) < tol
    assert c.params.b == pytest.approx(p.b * c.E_b) and c.params.E_d == pytest.approx(c.E_d)
    # the first-order errors by hand: x_cw = -2L(α + β), so α = β = 0.005 from x_cw = y_cw = -0.08
    h = correction([[-0.08, -0.08]], [[0.0, 0.0]], 4.0, p)
    assert (h.alpha, h.beta) == pytest.approx((0.005, 0.005), abs=1e-15)
    assert h.E_b == pytest.approx(0.5 * math.pi / (0.5 * math.pi - 0.005), rel=1e-14)
    rc, half = 2.0 / math.sin(0.0025), p.b * 0.5 * math.pi / (0.5 * math.pi - 0.005)   # R_c, B/2 (the true track)
    assert h.E_d == pytest.approx((rc + half) / (rc - half), rel=1e-14)


@pytest.mark.parametrize("kw, msg", [
    (dict(cw=[[0.0, 0.0, 0.0]]), "cw: must be at least one (x, y) pair"),
    (dict(ccw=[]), "ccw: must be at least one (x, y) pair"),
    (dict(cw=[[np.nan, 0.0]]), "cw: every coordinate must be finite"),
    (dict(side=0.0), "umbmark.side = 0.0: must be finite and > 0"),
    (dict(cw=[[3.0, 0.0]], ccw=[[-3.0, 0.0]], side=1.0), "E_d = 0.787834: must be within"),   # β = -0.75 rad
])
def test_correction_refuses_bad_input(kw, msg):
    args = dict(cw=[[0.01, 0.0]], ccw=[[0.0, 0.01]], side=4.0, params=Params.paper())
    args.update(kw)
    with pytest.raises(ParamsError, match=msg.replace("(", r"\(").replace(")", r"\)")):
        correction(**args)


def test_new_values_are_checked_once():
    with pytest.raises(ParamsError, match=r"^umbmark.runs = 0: must be finite and > 0$"):
        UMBmarkSetup(runs=0)
    with pytest.raises(ParamsError, match=r"^umbmark.runs = 1.5: must be an integer$"):
        UMBmarkSetup(runs=1.5)
    with pytest.raises(ParamsError, match=r"^E_d = 1.2: must be within \[0.9, 1.1\]$"):
        Params.paper().replace(E_d=1.2)
    with pytest.raises(ParamsError, match=r"^umbmark.side = -1: must be finite and > 0$"):
        umbmark(side=-1)


def test_umbmark_recovers_a_known_robot():
    """One robot, wheels 1 % apart and a track 0.8 % short, tape without noise: the procedure
    on the simulated robot (1 m squares, one run each way) finds both and the corrected
    odometry cuts E_max,syst by more than 10×."""
    plant = Params.paper().replace(E_d=1.01, b=0.162 * 0.992)
    u = umbmark(Realism.robot(mismatch=None), side=1.0, runs=1, plant=plant, tape_std=0.0, passes=1)
    believed = DCMotor().reflected_params(Params.paper())
    assert abs(u.E_d - 1.01) < 1e-3 and abs(u.E_b - 0.992) < 1e-3
    assert u.corrected[0] / u.corrected[1] == pytest.approx(u.E_d)
    assert u.corrected[2] == pytest.approx(u.E_b * believed.b)
    assert u.e_max_before > 0.02 and u.e_max_after < u.e_max_before / 10


# ------------------------------------------------------------------ the plant's unequal wheels
OLD_MISMATCH = {"M_b": 0.2, "M_w": 0.2, "R": 0.005, "b": 0.005, "I_x": 0.2, "I_y": 0.2, "I_z": 0.2, "I_wd": 0.2,
                "I_wa": 0.2}
#: saved from main before the wheel radii were split (NumPy path, 0.25 s from the paper's x(0),
#: posture, the ±0.5 % preset of then, seed 3): final true state, estimate and torques
MAIN = {
    "ekf": ([1.0140332216959023, -4.994433891732162, 0.7661329268197099, 0.04375361410763325, 1.015666922100513,
             0.04286245668552241, 2.7085413050715013],
            [1.0143520694098207, -4.994171178185188, 0.7642119659618012, 0.044128576710373874, 1.0091431891696117,
             0.05703582415650745, 2.7142750352319958], [0.19951554069140745, -0.027102941506634254]),
    "cf": ([1.0149703820475506, -4.994910953718839, 0.7667627417299014, 0.013346392437526488, 1.162984707141574,
            -0.0015593993702214168, 2.717253001418283],
           [1.016808752768266, -4.9939953780794655, 0.7638050882614561, 0.029149907842969287, 1.1628422680462984,
            0.01514829328833119, 2.7177567406408287], [0.15935122203933424, -0.06074203996380076]),
}


@pytest.mark.parametrize("est", ["ekf", "cf"])
def test_equal_wheels_give_todays_numbers_bit_for_bit(est):
    r = simulate(PAPER_X0, controller="posture", realism=Realism.robot(est, seed=3, mismatch=OLD_MISMATCH),
                 duration=0.25, compiled=False)
    assert r.states[-1].tolist() == MAIN[est][0]
    assert r.estimates[-1].tolist() == MAIN[est][1]
    assert r.torques[-1].tolist() == MAIN[est][2]


def test_unequal_wheels_compiled_equals_numpy():
    """E_d ≠ 1 in the plant and in the belief: the exact build equals the NumPy path bit for
    bit, a single run and the rows of a batch; the wheels change the run."""
    R = Realism.robot(seed=4, mismatch={"E_d": 0.01, "b": 0.01})
    believed = DCMotor().reflected_params(Params.paper()).replace(E_d=1.004)
    X0 = np.array([PAPER_X0, [0, 0, 0.3, 0.05, 0, 0.2, 0.3]])
    kw = dict(controller="posture", goal=(0.5, 0.2, 0.1), realism=R, controller_params=believed, duration=0.3,
              mode="trajectories", record_every=10)
    a = simulate_batch(X0, compiled=False, **kw)
    b = simulate_batch(X0, compiled=True, fastmath="exact", **kw)
    np.testing.assert_array_equal(a.states, b.states)
    np.testing.assert_array_equal(a.estimates, b.estimates)
    s = simulate(X0[0], controller="posture", goal=(0.5, 0.2, 0.1), realism=R, compiled=True, fastmath="exact",
                 controller_params=believed, duration=0.3)          # run 0: the batch's first row
    np.testing.assert_array_equal(s.states[::10], a.states[0])
    c = simulate_batch(X0, compiled=False, **{**kw, "realism": Realism.robot(seed=4, mismatch={"b": 0.01}),
                                              "controller_params": believed.replace(E_d=1.0)})
    assert np.max(np.abs(c.states - a.states)) > 1e-6


# ------------------------------------------------------------------ the command
def _params_file(tmp_path):
    f = tmp_path / "robot.toml"
    f.write_text(DCMotor().reflected_params(Params.paper()).to_toml())
    return f


def test_cli_calibrate_odometry_writes_the_corrected_params(tmp_path, capsys):
    p = DCMotor().reflected_params(Params.paper())
    cw = [exact_square(-1, 4.0, 1.004, 0.99, p)] * 2
    ccw = [exact_square(1, 4.0, 1.004, 0.99, p)] * 2
    out = tmp_path / "calibrated.toml"
    code = main(["calibrate", "odometry", "--cw", ",".join(f"{v!r}" for xy in cw for v in xy),
                 "--ccw", ",".join(f"{v!r}" for xy in ccw for v in xy), "--params", str(_params_file(tmp_path)),
                 "--side", "4", "--sides", "4.02,4.02", "--out", str(out)])
    assert code == 0 and "wrote" in capsys.readouterr().out
    q = Params.from_toml(out)
    # (first order in α, β: a 4 m side curves by β = 0.05 rad here, the turns are off by 0.016 rad)
    # the sides 0.5 % long: R 0.5 % larger, and the turns (which scale with R/b) then say b is too
    assert abs(q.E_d - 1.004) < 2e-3 and abs(q.b / p.b - 0.99 * 1.005) < 2e-3 and q.R == pytest.approx(p.R * 1.005)
    assert q.M_b == p.M_b and q.I_wa == p.I_wa


@pytest.mark.parametrize("args, msg", [
    (["--cw", "0.01,0.02,0.03"], "--cw: expected x,y pairs (an even count of numbers), got 3 numbers"),
    (["--ccw", "0.01,inf"], "--ccw: 'inf' must be finite"),
    (["--side", "0"], "argument --side: '0' must be a finite number > 0"),
    (["--side", "-2"], "argument --side: '-2' must be a finite number > 0"),
    (["--params", "NOTTOML"], "bad.txt': invalid TOML"),
    (["--params", "NOTPARAMS"], "unknown parameter 'colour'"),
    (["--out", "x.txt"], "x.txt': must end in .toml"),
    (["--cw", "3,0", "--ccw", "-3,0", "--side", "1"], "E_d = 0.787834: must be within [0.9, 1.1]"),
])
def test_cli_calibrate_refuses_bad_input(tmp_path, capsys, args, msg):
    bad = tmp_path / "bad.toml"
    bad.write_text("[params]\ncolour = 'red'\n")
    (tmp_path / "bad.txt").write_bytes(b"\x00\x01 not = = toml")
    base = {"--cw": "0.01,0.0", "--ccw": "0.0,0.01", "--params": str(_params_file(tmp_path)),
            "--out": str(tmp_path / "o.toml")}
    opts = dict(base)
    for k, v in zip(args[::2], args[1::2]):
        named = {"NOTPARAMS": str(bad), "NOTTOML": str(tmp_path / "bad.txt")}
        opts[k] = named.get(v, str(tmp_path / v) if k == "--out" else v)
    argv = ["calibrate", "odometry"] + [s for kv in opts.items() for s in kv]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert msg in err and len(err.splitlines()) == 1
    assert not (tmp_path / "o.toml").exists()
