"""Odometry calibration of the robot as built: UMBmark (Borenstein & Feng 1996, "Measurement and
correction of systematic odometry errors in mobile robots", IEEE T-RA 12(6)).

The robot drives a square of side L clockwise and counter-clockwise under its on-board software
(:func:`umbmark`: the posture controller through :func:`mipctl.simulate_batch` with the robot
chain, one leg — a side or a 90° turn on the spot — after the other); a tape measures where it
truly stopped against where it started.  Two systematic errors dominate (derivation in
``docs/robot.md``, "Calibrating odometry: UMBmark"): a track b off by E_b = b_true/b_believed
turns each nominal 90° into 90° − α, and wheels of unequal diameter (E_d = D_R/D_L) curve each
believed-straight side by β.  To first order in α and β, for a square started along +x::

    clockwise:         x = −2L(α + β),   y = −2L(α + β)
    counter-clockwise: x = −2L(α − β),   y = +2L(α − β)

so the centres of gravity of the two clusters of return errors give (Borenstein's eqs., each
from x and from y, averaged) α = [(x_cw + x_ccw) + (y_cw − y_ccw)]/(−8L) and
β = [(x_cw − x_ccw) + (y_cw + y_ccw)]/(−8L); then E_b = 90°/(90° − α), the radius of the
curved side R_c = (L/2)/sin(β/2) and E_d = (R_c + B/2)/(R_c − B/2) (B = 2b the wheelbase).
The correction multiplies what the robot believes: b ← E_b b, E_d ← E_d E_d,believed.  The mean
radius, to which a closed square is blind, comes from the first side of each run: the tape's
length of a side commanded L gives the scale E_s and R ← E_s R (Borenstein's straight-line
calibration).  :func:`correction` holds the formulas (used by :func:`umbmark` and by
``mipctl calibrate odometry``); E_max,syst = max(|c.g. cw|, |c.g. ccw|).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .actuators import DCMotor
from .batch import simulate_batch
from .errors import ParamsError, SimulationError
from .fields import check_fields
from .params import WHEEL_RATIO_RANGE, Params
from .realism import Realism

__all__ = ["Correction", "UMBmark", "UMBmarkSetup", "correction", "umbmark", "square_legs", "TAPE_STD"]

#: standard deviation of a tape-measure reading of a coordinate [m] (a steel tape read to ±1 mm
#: over a few metres, the floor marks included)
TAPE_STD = 1e-3
#: simulated time of a side per metre, and of a turn on the spot [s] (the posture law at rest)
_SIDE_TIME, _SIDE_MIN, _TURN_TIME = 2.0, 6.0, 6.0


@dataclass(frozen=True)
class UMBmarkSetup:
    """The procedure's numbers, checked once: ``side`` [m] > 0, ``runs`` ≥ 1 per direction,
    ``tape_std`` [m] ≥ 0 (the tape's reading noise per coordinate), ``passes`` ≥ 1 corrections."""

    side: float = 4.0
    runs: int = 5
    tape_std: float = TAPE_STD
    passes: int = 2

    def __post_init__(self) -> None:
        check_fields(self, "umbmark", ParamsError, integers=("runs", "passes"), zero_ok=("tape_std",))


@dataclass(frozen=True)
class Correction:
    """What Borenstein's formulas give from the return errors of one procedure.

    Attributes
    ----------
    alpha, beta : the turn error and the curvature of a side [rad]
    E_b, E_d : the track ratio b_true/b_believed and the wheel-diameter ratio D_R/D_L (of the
        true wheels over the believed ones) [-]
    E_s : the scale of the mean radius, true/believed, from the sides' lengths (1: not measured)
    e_max : Borenstein's E_max,syst [m]: the larger distance of the two clusters' centres from the start
    params : the parameters the robot should believe after the correction
    """

    alpha: float
    beta: float
    E_b: float
    E_d: float
    E_s: float
    e_max: float
    params: Params

    def __post_init__(self) -> None:
        check_fields(self, "correction", ParamsError, free=("alpha", "beta"), zero_ok=("e_max",), skip=("params",),
                     ranges={"E_d": WHEEL_RATIO_RANGE})

    @property
    def corrected(self) -> tuple[float, float, float]:
        """(R_r, R_l, b) [m] the on-board odometry uses after the correction."""
        return (*self.params.wheel_radii(), self.params.b)


def _points(name: str, pts) -> np.ndarray:
    try:
        a = np.asarray(pts, dtype=float)
    except (TypeError, ValueError):
        raise ParamsError(f"{name}: must be (x, y) pairs of numbers") from None
    if a.ndim != 2 or a.shape[1] != 2 or a.shape[0] < 1:
        raise ParamsError(f"{name}: must be at least one (x, y) pair, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ParamsError(f"{name}: every coordinate must be finite")
    return a


def correction(cw, ccw, side: float, params: Params, sides=None) -> Correction:
    """Borenstein's correction from the return errors of the squares.

    Parameters
    ----------
    cw, ccw : (n, 2) array_like
        Return-position errors (x, y) [m] of the clockwise and counter-clockwise runs: where the
        robot stopped minus where it started, in the frame of the start (x along the first side).
    side : float
        Side L of the square [m].
    params : Params
        What the robot believed during the runs (its R, E_d and b are corrected).
    sides : array_like, optional
        Tape lengths [m] of sides commanded ``side`` long (the mean radius's scale); None: R kept.

    Returns
    -------
    Correction

    Examples
    --------
    >>> c = correction([[-0.08, -0.08]], [[0.0, 0.0]], 4.0, Params.paper())
    >>> round(c.alpha, 6), round(c.beta, 6)      # x_cw = y_cw = -2L(α + β) = -0.08: α = β = 0.005
    (0.005, 0.005)
    """
    cw, ccw = _points("cw", cw), _points("ccw", ccw)
    L = UMBmarkSetup(side=side).side
    xcw, ycw = cw.mean(axis=0)
    xccw, yccw = ccw.mean(axis=0)
    alpha = ((xcw + xccw) + (ycw - yccw)) / (-8.0 * L)
    beta = ((xcw - xccw) + (ycw + yccw)) / (-8.0 * L)
    if not abs(alpha) < 0.5 * math.pi:
        raise ParamsError(f"cw, ccw: the turn error α = {alpha:.3g} rad is not a small angle (check the signs and "
                          "units of the return errors)")
    E_s = 1.0
    if sides is not None:
        s = np.asarray(sides, dtype=float).reshape(-1)
        if s.size < 1 or not np.all(np.isfinite(s)) or np.any(s <= 0):
            raise ParamsError("sides: must be one or more finite lengths > 0 [m]")
        E_s = float(s.mean()) / L
    # a turn measured by the wheels scales with R/b: 90°/(90° − α) is (b/R)_true/(b/R)_believed
    E_b = 0.5 * math.pi / (0.5 * math.pi - alpha) * E_s
    q = 2.0 * params.b * E_b * math.sin(0.5 * beta) / L     # (B/2)/R_c, B = 2b the true wheelbase
    E_d = (1.0 + q) / (1.0 - q) if abs(q) < 1.0 else math.inf
    e_max = max(math.hypot(xcw, ycw), math.hypot(xccw, yccw))
    lo, hi = WHEEL_RATIO_RANGE
    if not lo <= E_d * params.E_d <= hi:
        raise ParamsError(f"E_d = {E_d * params.E_d:.6g}: must be within [{lo}, {hi}] (the return errors give "
                          f"β = {beta:.3g} rad)")
    new = params.replace(R=params.R * E_s, b=params.b * E_b, E_d=params.E_d * E_d)
    return Correction(alpha=float(alpha), beta=float(beta), E_b=E_b, E_d=E_d, E_s=E_s, e_max=e_max, params=new)


# ------------------------------------------------------------------------------- the procedure
def square_legs(side: float, direction: int) -> list[tuple[float, float, float]]:
    """The goal poses (x, y, θ) of a square of ``side`` [m] from (0, 0, 0): side, turn, side, ...
    (``direction`` +1 counter-clockwise: left turns; −1 clockwise)."""
    legs, x, y, th = [], 0.0, 0.0, 0.0
    for _ in range(4):
        x, y = x + side * math.cos(th), y + side * math.sin(th)
        legs.append((x, y, th))
        th = th + direction * 0.5 * math.pi
        legs.append((x, y, th))
    return legs


def _compose(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Poses (..., 3): a ∘ b (b expressed in the frame of a)."""
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    return np.stack([a[..., 0] + c * b[..., 0] - s * b[..., 1], a[..., 1] + s * b[..., 0] + c * b[..., 1],
                     a[..., 2] + b[..., 2]], axis=-1)


def _relative(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Poses (..., 3): a⁻¹ ∘ b (b in the frame of a)."""
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    dx, dy = b[..., 0] - a[..., 0], b[..., 1] - a[..., 1]
    return np.stack([c * dx + s * dy, -s * dx + c * dy, b[..., 2] - a[..., 2]], axis=-1)


def _drive(realism: Realism, plant: Params, believed: Params, setup: UMBmarkSetup, seed: int):
    """The squares (``runs`` clockwise, then ``runs`` counter-clockwise, one batch row each):
    the true and the believed poses (2 runs, 3) at the end and after the first side.

    Each leg is one batch run from the true state where the last one stopped.  The on-board
    pipeline starts each run from the state it is given, so the leg's goal is moved with the
    robot's belief: the robot believes it is at B and drives toward g, i.e. the motion B⁻¹ ∘ g
    relative to itself; started from its true pose T with the belief reset to T, the goal
    T ∘ B⁻¹ ∘ g commands the same motion (plant, sensors and software do not depend on where the
    square is drawn), and the belief afterwards is B ∘ T⁻¹ ∘ (the run's final estimate)."""
    n = 2 * setup.runs
    direction = np.repeat([-1, 1], setup.runs)
    legs = np.array([square_legs(setup.side, -1), square_legs(setup.side, 1)])[(direction > 0).astype(int)]
    X = np.zeros((n, 7))
    belief = np.zeros((n, 3))
    first = None
    rl = realism.replace(mismatch=None)
    for k in range(legs.shape[1]):
        T = X[:, :3]
        goal = _compose(T, _relative(belief, legs[:, k]))
        duration = max(_SIDE_MIN, _SIDE_TIME * setup.side) if k % 2 == 0 else _TURN_TIME
        b = simulate_batch(X, controller="posture", goal=goal, realism=rl.replace(seed=seed * 8 + k), params=plant,
                           controller_params=believed, duration=duration, mode="trajectories",
                           record_every=int(round(duration / 1e-3)) // 2, progress=False)
        if np.any(b.status != "ok"):
            raise SimulationError(f"umbmark: leg {k} of a square: the robot {b.status[b.status != 'ok'][0]} "
                                  f"(side = {setup.side} m)")
        est = b.estimates[:, -1, :3]
        belief = _compose(belief, _relative(T, est))
        X = b.final_states.copy()
        if k == 0:
            first = (X[:, :3].copy(), belief.copy())
    return X[:, :3], belief, first[0], first[1]


def _measure(setup: UMBmarkSetup, ends, believed_ends, firsts, believed_firsts, rng) -> tuple:
    """What the tape reads against what the odometry says (Borenstein's ε = x_abs − x_calc):
    the return errors (cw, ccw) and the first sides' lengths, scaled to sides of ``side`` as
    believed (the tape's noise on every true coordinate)."""
    e = ends[:, :2] + setup.tape_std * rng.standard_normal((ends.shape[0], 2)) - believed_ends[:, :2]
    f = firsts[:, :2] + setup.tape_std * rng.standard_normal((firsts.shape[0], 2))
    sides = np.hypot(f[:, 0], f[:, 1]) * setup.side / np.hypot(believed_firsts[:, 0], believed_firsts[:, 1])
    return e[:setup.runs], e[setup.runs:], sides


@dataclass(frozen=True)
class UMBmark:
    """The result of :func:`umbmark`.

    Attributes
    ----------
    e_max_before, e_max_after : Borenstein's E_max,syst [m] before and after the correction
        (the second from the procedure run again with the corrected on-board geometry)
    E_d, E_b, E_s : the estimated wheel-diameter ratio, track ratio and radius scale [-] (every
        pass's correction together: the corrected belief over the one before)
    corrected : (R_r, R_l, b) [m] the on-board odometry should use
    params : the corrected parameters the robot believes (give them as ``controller_params``)
    plant : the robot's true parameters (its E_d, R, b: what the estimates aim at)
    before, after : the :class:`Correction` of the first and of the final procedure
    """

    e_max_before: float
    e_max_after: float
    E_d: float
    E_b: float
    E_s: float
    corrected: tuple
    params: Params
    plant: Params
    before: Correction = field(repr=False)
    after: Correction = field(repr=False)

    def __post_init__(self) -> None:
        check_fields(self, "umbmark", ParamsError, zero_ok=("e_max_before", "e_max_after"),
                     vectors={"corrected": 3}, skip=("params", "plant", "before", "after"),
                     ranges={"E_d": WHEEL_RATIO_RANGE})

    @property
    def residual(self) -> tuple[float, float, float]:
        """What the corrected belief leaves: (E_d, E_b, E_s) of the true robot over the belief [-]."""
        return (self.plant.E_d / self.params.E_d, self.plant.b / self.params.b, self.plant.R / self.params.R)


def umbmark(realism: "Realism | str" = "robot", side: float = 4.0, runs: int = 5, seed: int | None = None, *,
            robot: int = 0, plant: Params | None = None, believed: Params | None = None,
            tape_std: float = TAPE_STD, passes: int = 2) -> UMBmark:
    """UMBmark on a simulated robot: squares of ``side`` metres, ``runs`` each way, measured with
    a tape, Borenstein's correction, then the procedure again with the corrected geometry.

    Parameters
    ----------
    realism : Realism or "robot"
        The robot chain (:meth:`mipctl.Realism.robot`); its mismatch draws the robot.
    side : float
        Side of the square [m] (Borenstein: 4 m).
    runs : int
        Runs per direction (Borenstein: 5).
    seed : int, optional
        Seed of the runs' sensor draws and of the tape's noise (default: the realism's seed).
    robot : int
        Which of the realism's robots: the plant of run ``robot`` of its mismatch.
    plant : Params, optional
        The robot's true parameters instead of a draw (Table 2 based; the rotor inertia is added).
    believed : Params, optional
        What the on-board software believes before the calibration (default: Table 2 with the
        rotor inertia on the wheel axle, as the robot preset's controllers).
    tape_std : float
        Standard deviation of the tape's reading of each coordinate [m].
    passes : int
        How many times the procedure is run and its correction applied before the final run
        that measures ``e_max_after`` (Borenstein's formulas are first order in α and β: with
        wheels 1 % apart a 4 m side curves by 0.1 rad, and one correction leaves up to a few
        tenths of a per cent of the track; a second pass measures and removes that).

    Returns
    -------
    UMBmark
    """
    rl = Realism.preset(realism) if isinstance(realism, str) else realism
    if not isinstance(rl, Realism) or not rl.is_robot:
        raise SimulationError("realism: umbmark needs the robot chain (Realism.robot())")
    setup = UMBmarkSetup(side=side, runs=runs, tape_std=tape_std, passes=passes)
    seed = rl.seed if seed is None else seed
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ParamsError(f"umbmark.seed = {seed!r}: must be an integer >= 0")
    motor = rl.motors.motor if isinstance(rl.motors.motor, DCMotor) else DCMotor()
    if believed is None:
        believed = motor.reflected_params(Params.paper())
    if plant is None:
        plant = rl.plant_params(Params.paper(), [robot])[0] if rl.mismatch is not None else Params.paper()
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 7]))
    result, belief = [], believed
    for phase in range(setup.passes + 1):    # the corrections, then the procedure once more to measure
        cw, ccw, sides = _measure(setup, *_drive(rl, plant, belief, setup, 16 * int(seed) + phase), rng)
        result.append(correction(cw, ccw, setup.side, belief, sides))
        belief = result[-1].params if phase < setup.passes else belief
    return UMBmark(e_max_before=result[0].e_max, e_max_after=result[-1].e_max, E_d=belief.E_d / believed.E_d,
                   E_b=belief.b / believed.b, E_s=belief.R / believed.R, corrected=(*belief.wheel_radii(), belief.b),
                   params=belief, plant=plant, before=result[0], after=result[-1])
