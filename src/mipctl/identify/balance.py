"""The ``balance`` refinement: every parameter of the complete model refined together on logs of
the robot balancing under its on-board pipeline, started from the bench experiments' estimates.

Prediction error over segments (multiple shooting without continuity constraints): the log is cut
into segments of :data:`SEGMENT` seconds; each segment is simulated from its own initial state
(α, α̇, v, θ̇: per-segment unknowns, started from the on-board estimate logged at its first row)
under the logged duty cycles and battery voltage, through the complete model of the robot as
built (:func:`mipctl._kernels.robot.robot_derivative`: the full model, the motors, the wheel
friction, RK4 at the log's step) and the IMU and encoder models (:func:`mipctl._kernels.sensors.imu_true`
at the accelerations under the duty of the step just ended, plus per-log biases; the counts'
change since the segment's first row, plus a per-segment offset: the wheel's angle at that row,
of which its count is the rounding).  The open loop is unstable; segments short against the
pendulum's divergence keep each prediction close to the log.  Compared (weighted by the sensor
noise of :func:`mipctl.identify.fit` ): ``gyro_y``, ``gyro_z``, ``accel_x``, ``accel_z``,
``counts_r``, ``counts_l``.  Solved by SciPy's ``least_squares`` (Levenberg–Marquardt), the
Jacobian by forward differences, every perturbed column of every segment in one vectorised
simulation.  The robot chain drives both wheels with one motor and one friction: the refined
motor and friction are one for both wheels.
"""

from __future__ import annotations

import math
import time

import numpy as np

from .._kernels import robot as KRB
from .._kernels import sensors as KS
from ..actuators import DCMotor
from ..errors import IdentifyError
from ..params import Params
from ..realism import Imperfections
from ..sensors import Sensors
from .experiments import BALANCE, SIDES, robot_values
from .fit import channel_sigma, known_values, ljung_box
from .log import COLUMNS, check_log
from .result import Identification

__all__ = ["refine", "REFINED", "SEGMENT", "CHANNELS"]

#: the parameters the balance logs refine (one motor, one friction for both wheels)
REFINED = ("c_z", "I_y", "I_z", "I_wa", "torque_constant", "resistance", "viscous", "coulomb")
#: the compared columns and their per-log bias unknowns
CHANNELS = ("gyro_y", "gyro_z", "accel_x", "accel_z", "counts_r", "counts_l")
_BIASED = ("gyro_y", "gyro_z", "accel_x", "accel_z")
#: each biased column's index in what the IMU kernels return (ωx, ωy, ωz, fx, fy, fz): the log's own
#: order of its IMU columns (``COLUMNS[1:7]``)
_IMU = {c: COLUMNS[1:7].index(c) for c in _BIASED}
#: length of a segment [s]
SEGMENT = 0.3


def _mean(values: dict, stem: str) -> float:
    return 0.5 * (values[f"{stem}_r"] + values[f"{stem}_l"])


def _prior(start) -> dict:
    """Relative σ of the refined parameters the start determined (an Identification's estimates):
    the prior the refinement weighs its start with (none for a dict or an undetermined one)."""
    out = {}
    est = getattr(start, "estimates", None) or {}
    for name in REFINED:
        keys = [f"{name}_{s}" for s in SIDES] if f"{name}_r" in robot_values() else [name]
        if all(k in est for k in keys):
            value = float(np.mean([est[k] for k in keys]))
            out[name] = float(np.sqrt(np.mean([start.stderr[k] ** 2 for k in keys]))) / value
    return out


def _start(start) -> dict:
    """The starting values of the refined parameters (an Identification or a dict of robot values)."""
    values = robot_values()
    if start is not None:
        if hasattr(start, "value"):
            values = {k: start.value(k) for k in values}
        else:
            values.update(dict(start))
    out = {k: values[k] for k in ("c_z", "I_y", "I_z", "M_b", "M_w", "b", "I_wd", "R", "g", "gear_ratio",
                                  "efficiency", "current_limit", "rotor_inertia", "smoothing")}
    for stem in ("I_wa", "torque_constant", "resistance", "viscous", "coulomb"):
        out[stem] = _mean(values, stem)
    return out


class _Segments:
    """The logs cut into segments: inputs (n_s, S) per sample, first rows, the measured channels."""

    def __init__(self, logs, sensors: Sensors, length: float):
        self.S = sensors.as_array()
        self.sources = [src for src, _ in logs]
        duty_r, duty_l, vbat, meas, est, log_id, times = [], [], [], [], [], [], []
        for i, (_, df) in enumerate(logs):
            t = np.asarray(df["t"], dtype=float)
            self.dt = float(np.median(np.diff(t)))
            n = max(int(round(length / self.dt)), 3)
            for k0 in range(1, len(df) - n, n):   # (row k0 − 1: the duty applied before the first row)
                rows = slice(k0 - 1, k0 + n)
                duty_r.append(np.asarray(df["duty_r"], float)[rows])
                duty_l.append(np.asarray(df["duty_l"], float)[rows])
                vbat.append(np.asarray(df["vbat"], float)[rows])
                meas.append(np.stack([np.asarray(df[c], float)[k0:k0 + n] for c in CHANNELS]))
                est.append([float(df[c].iloc[k0]) for c in ("est_alpha", "est_alpha_dot", "est_v", "est_theta_dot")])
                log_id.append(i)
                times.append(t[k0:k0 + n])
        if not meas:
            raise IdentifyError(f"balance logs: shorter than one segment ({length:g} s)")
        self.duty_r, self.duty_l = np.array(duty_r).T, np.array(duty_l).T   # (n + 1, S)
        self.vbat = np.array(vbat).T
        self.meas = np.array(meas)   # (S, channels, n)
        self.est = np.array(est)     # (S, 4)
        self.log_id = np.array(log_id)
        self.t = np.array(times)     # (S, n)
        self.n_logs = len(logs)


def _simulate(seg: _Segments, P, M, fric, y0) -> np.ndarray:
    """Predicted channels (N, channels, n) of N = reps × segments columns (the segments tiled):
    P (11, N), M (7, N), fric (viscous, Coulomb, smoothing) (3, N), y0 (4, N) initial (α, α̇, v, θ̇)."""
    n_in = seg.duty_r.shape[0]
    N = y0.shape[1]
    reps = N // seg.duty_r.shape[1]
    dr, dl, vb = (np.tile(a, (1, reps)) for a in (seg.duty_r, seg.duty_l, seg.vbat))
    z = np.zeros(N)
    ip = Imperfections().plant_vector(seg.dt)   # the identified model: a robot without the builder's imperfections
    y = np.vstack([y0, y0[0], y0[0]])   # α, α̇, v, θ̇, φ_r, φ_l: the wheels' angles from α(0) (zero counts)

    def rate(y, j):
        d = KRB.robot_derivative(z, z, z, y[0], y[1], y[2], y[3], y[4], y[5], z, z, dr[j], dl[j], vb[j], P, M, ip,
                                 1.0, fric[0], fric[1], fric[2], 0.0)
        return np.stack(np.broadcast_arrays(*d[3:9]))   # α̇, α̈, v̇, θ̈, φ̇_r, φ̇_l

    out = np.empty((N, len(CHANNELS), n_in - 1))
    k_c = seg.S[KS.S_CPR] / KS.TWO_PI
    h = seg.dt
    for j in range(n_in - 1):
        d = rate(y, j)   # the IMU reads the accelerations under the duty of the step just ended
        imu = KS.imu_true(y[0], y[1], y[2], y[3], d[1], d[2], d[3], seg.S, P[7])
        for c, i in _IMU.items():
            out[:, CHANNELS.index(c), j] = imu[i]
        out[:, 4, j] = seg.S[KS.S_POL_R] * (y[4] - y[0]) * k_c
        out[:, 5, j] = seg.S[KS.S_POL_L] * (y[5] - y[0]) * k_c
        k1 = rate(y, j + 1)
        k2 = rate(y + 0.5 * h * k1, j + 1)
        k3 = rate(y + 0.5 * h * k2, j + 1)
        k4 = rate(y + h * k3, j + 1)
        y = y + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return out


def _vectors(values: dict, n: int):
    """P (11, n), M (7, n), friction (3, n) of n candidate value sets (name -> (n,))."""
    P, M = np.empty((11, n)), np.empty((7, n))
    for j in range(n):
        v = {k: float(a[j]) for k, a in values.items()}
        m = DCMotor(resistance=v["resistance"], torque_constant=v["torque_constant"],
                    emf_constant=v["torque_constant"], gear_ratio=v["gear_ratio"], efficiency=v["efficiency"],
                    current_limit=v["current_limit"], rotor_inertia=v["rotor_inertia"])
        p = Params.paper().replace(M_b=v["M_b"], c_z=v["c_z"], I_y=v["I_y"], I_z=v["I_z"], I_wa=v["I_wa"],
                                   M_w=v["M_w"], b=v["b"], I_wd=v["I_wd"], R=v["R"], g=v["g"])
        P[:, j] = m.reflected_params(p).as_array(wheels=True)   # the plant the motors drive: the rotors on the axle
        M[:, j] = m.as_array()
    F = np.stack([values["viscous"], values["coulomb"], values["smoothing"]])
    return P, M, F


class _Problem:
    def __init__(self, seg: _Segments, base: dict, sensors: Sensors, prior: dict, names: tuple):
        self.seg, self.base, self.names = seg, base, names
        # the start's information: (log θ − log θ_start)/σ_rel per parameter it determined
        self.prior = np.array([1.0 / prior[n] if n in prior and prior[n] > 0.0 else 0.0 for n in names])
        sig = channel_sigma(sensors)
        self.sigma = np.array([sig[c] for c in CHANNELS])
        meas = seg.meas.copy()
        meas[:, 4:6] -= meas[:, 4:6, :1]   # the counts' change since the segment's first row
        self.meas = meas
        self.n_p, self.n_b, self.S = len(names), 4 * seg.n_logs, meas.shape[0]

    @property
    def n_x(self) -> int:
        """Unknowns: the parameters, the per-log biases, per segment its initial state (4) and its
        counts' offsets (2)."""
        return self.n_p + self.n_b + 6 * self.S

    def unpack(self, x):
        vals = dict(self.base)
        for name, u in zip(self.names, x[:self.n_p]):
            vals[name] = self.base[name] * math.exp(min(max(u, -5.0), 5.0))
        bias = x[self.n_p:self.n_p + self.n_b].reshape(self.seg.n_logs, 4)
        k = self.n_p + self.n_b
        y0 = self.seg.est.T + x[k:k + 4 * self.S].reshape(self.S, 4).T
        # the counts at a segment's first row are the wheels' angle there rounded: the angle itself
        # (its offset from that row's count) is an unknown of the segment
        coff = x[k + 4 * self.S:].reshape(self.S, 2)
        return vals, bias, y0, coff

    def residuals(self, pred, bias, coff):
        r = self.meas - pred
        for c in range(4):
            r[:, c] -= bias[self.seg.log_id, c][:, None]
        r[:, 4:6] -= coff[:, :, None]
        return (r / self.sigma[None, :, None]).ravel()

    def evaluate(self, x, jac: bool, step: float = 1e-6):
        vals, bias, y0, coff = self.unpack(x)
        cols = [dict(vals)]
        for name in self.names if jac else ():
            moved = dict(vals)
            moved[name] = vals[name] * math.exp(step)
            cols.append(moved)
        reps = len(cols) + (4 if jac else 0)
        cand = {k: np.repeat([c[k] for c in cols] + [vals[k]] * (reps - len(cols)), self.S) for k in vals}
        Y0 = np.tile(y0, (1, reps))
        hs = np.array([1e-6, 1e-5, 1e-6, 1e-5])
        for i in range(4 if jac else 0):
            Y0[i, (len(cols) + i) * self.S:(len(cols) + i + 1) * self.S] += hs[i]
        P, M, F = _vectors(cand, reps * self.S)
        with np.errstate(all="ignore"):
            pred = _simulate(self.seg, P, M, F, Y0)
        r0 = self.residuals(pred[:self.S], bias, coff)
        r0 = np.where(np.isfinite(r0), r0, 1e12)
        rp = self.prior * x[:self.n_p]
        if not jac:
            return np.concatenate([r0, rp]), None
        J = np.zeros((r0.size + self.n_p, x.size))
        J[r0.size:, :self.n_p] = np.diag(self.prior)
        for m in range(1, len(cols)):
            rm = self.residuals(pred[m * self.S:(m + 1) * self.S], bias, coff)
            J[:r0.size, m - 1] = (rm - r0) / step
        shape = self.meas.shape
        for c in range(4):   # a bias shifts its channel of its log's segments
            for i in range(self.seg.n_logs):
                e = np.zeros(shape)
                e[self.seg.log_id == i, c] = -1.0 / self.sigma[c]
                J[:r0.size, self.n_p + 4 * i + c] = e.ravel()
        for i in range(4):   # segment s's initial state moves its own rows only
            m = len(cols) + i
            d = ((self.residuals(pred[m * self.S:(m + 1) * self.S], bias, coff) - r0) / hs[i]).reshape(shape)
            for s in range(self.S):
                e = np.zeros(shape)
                e[s] = d[s]
                J[:r0.size, self.n_p + self.n_b + 4 * s + i] = e.ravel()
        for s in range(self.S):   # a segment's counts offset shifts its own counts
            for c in range(2):
                e = np.zeros(shape)
                e[s, 4 + c] = -1.0 / self.sigma[4 + c]
                J[:r0.size, self.n_p + self.n_b + 4 * self.S + 2 * s + c] = e.ravel()
        return np.concatenate([r0, rp]), np.where(np.isfinite(J), J, 0.0)


def _key(name: str) -> str:
    """The robot value a refined parameter stands for (the right wheel's for a per-wheel one)."""
    return f"{name}_r" if f"{name}_r" in robot_values() else name


def refine(logs, start=None, known: dict | None = None, *, sensors: Sensors | None = None,
           segment: float = SEGMENT, max_nfev: int = 30) -> Identification:
    """Refine every parameter of the complete model on balance logs (module docstring).

    Parameters
    ----------
    logs : DataFrame or a list of them
        Logs of the robot balancing under its on-board pipeline, with the estimate columns
        (``est_alpha``, ``est_alpha_dot``, ``est_v``, ``est_theta_dot``): e.g.
        :func:`mipctl.identify.spin.balance_log`, ``mipctl simulate --realism robot --log``.
    start : Identification or dict, optional
        Where to start: the bench experiments' fit (:func:`mipctl.identify.fit`), whose estimates
        and standard errors are then also a prior (each determined parameter's residual
        (log θ − log θ_start)/(σ/θ) joins the balance logs'), or values by name (no prior;
        default: the defaults); the per-wheel values are averaged.
    known : dict, optional
        Values taken as known, the names of :func:`mipctl.identify.fit`'s ``known``: the fixed
        fields (``M_b``, ``M_w``, ``b``, ``I_wd``, ``R``, ``g``, the motor's ``gear_ratio``,
        ``efficiency``, ``current_limit``, ``rotor_inertia``, ``smoothing``) and refined ones, which
        are then held (``resistance`` or both ``resistance_r`` and ``resistance_l``: held at their
        mean; one wheel's alone is not held, the refinement's one motor is both wheels'; k_t = k_e).
    sensors : Sensors, optional
        The robot's sensors (default the robot preset's).
    segment : float
        Length of a segment [s].
    max_nfev : int
        Most evaluations of the optimiser.

    Returns
    -------
    Identification
        ``estimates``/``stderr`` of :data:`REFINED` not held (the motor's and the friction's per wheel,
        equal: ``torque_constant_r`` = ``torque_constant_l``, …; ``stderr`` = s² (JᵀJ)⁻¹ over
        all unknowns, the segments' states included), the residuals' RMS and whiteness per column,
        ``traces`` per log (the rows its segments cover: measured and predicted per column).
    """
    from scipy.optimize import least_squares

    t0 = time.perf_counter()
    sensors = Sensors() if sensors is None else sensors
    checked = _checked(logs, sensors)
    base = _start(start)
    given = known_values(known)
    held = _held(given)
    base.update({k: v for k, v in given.items() if k in base})
    base.update(held)
    if not (math.isfinite(segment) and segment > 0.0):
        raise IdentifyError(f"segment = {segment!r}: must be a positive number of seconds")
    names = tuple(n for n in REFINED if n not in held)
    problem = _Problem(_Segments(checked, sensors, segment), base, sensors, _prior(start), names)
    n_x = problem.n_x
    cache = {}

    def run(x):
        key = x.tobytes()
        if key not in cache:
            cache.clear()
            cache[key] = problem.evaluate(x, True)
        return cache[key]

    sol = least_squares(lambda x: run(x)[0], np.zeros(n_x), jac=lambda x: run(x)[1], method="lm", x_scale="jac",
                        ftol=1e-10, xtol=1e-10, gtol=1e-10, max_nfev=max_nfev)
    r, J = run(sol.x)
    return _result(problem, sol, r, J, given, time.perf_counter() - t0)


def _held(given: dict) -> dict:
    """The refined parameters held at known values: a stem known for both wheels, at their mean."""
    out = {}
    for name in REFINED:
        keys = [f"{name}_{s}" for s in SIDES] if _key(name) != name else [name]
        if all(k in given for k in keys):
            out[name] = float(np.mean([given[k] for k in keys]))
    return out


def _checked(logs, sensors: Sensors) -> list:
    """(source, log) of the logs checked (:func:`check_log`), each a balance log (or one that
    names no experiment) with the on-board estimate's columns."""
    items = [logs] if hasattr(logs, "columns") else list(logs)
    checked = []
    for i, df in enumerate(items):
        src = str(df.attrs.get("source", f"<log {i}>"))
        df = check_log(df, src, sensors)
        if df.attrs["experiment"] not in ("", BALANCE):
            raise IdentifyError(f"log {src!r}: experiment {df.attrs['experiment']!r}: the refinement takes balance "
                                "logs (the bench experiments go to mipctl.identify.fit, its start)")
        missing = [c for c in ("est_alpha", "est_alpha_dot", "est_v", "est_theta_dot") if c not in df]
        if missing:
            raise IdentifyError(f"log {src!r}: column {missing[0]!r} missing (a balance log carries the on-board "
                                "estimate: its segments start from it)")
        checked.append((src, df))
    return checked


def _result(problem, sol, r, J, given, seconds) -> Identification:
    n_x = J.shape[1]
    vals, bias, _, _ = problem.unpack(sol.x)
    dof = max(r.size - n_x, 1)
    s2 = float(r @ r) / dof
    cov = s2 * np.linalg.pinv(J.T @ J)[:problem.n_p, :problem.n_p]
    est, err = {}, {}
    for j, name in enumerate(problem.names):
        e = vals[name] * math.sqrt(max(cov[j, j], 0.0))
        for key in ([f"{name}_{s}" for s in SIDES] if _key(name) != name else [name]):
            est[key], err[key] = vals[name], e
    for s in SIDES:
        if f"torque_constant_{s}" in est:   # k_t = k_e
            est[f"emf_constant_{s}"] = est[f"torque_constant_{s}"]
            err[f"emf_constant_{s}"] = err[f"torque_constant_{s}"]
    sd = np.sqrt(np.clip(np.diag(cov), 1e-300, None))
    res = r[:problem.meas.size].reshape(problem.meas.shape) * problem.sigma[None, :, None]
    seg = problem.seg
    rms, white, traces = {}, {}, []
    for i, src in enumerate(seg.sources):
        mine = seg.log_id == i
        channels = {}
        for j, c in enumerate(CHANNELS):
            e = res[mine, j].ravel()
            rms[f"{src}:{c}"], white[f"{src}:{c}"] = float(np.sqrt(np.mean(e ** 2))), ljung_box(e)
            meas = seg.meas[mine, j].ravel()
            channels[c] = (meas, meas - e)   # (measured, predicted): the residual is measured − predicted
        traces.append((src, BALANCE, seg.t[mine].ravel(), channels))
    nuis = {f"bias_{c}[{seg.sources[i]}]": float(bias[i, j]) for i in range(seg.n_logs) for j, c in enumerate(_BIASED)}
    poor = {name: f"the balance logs determine it poorly (σ = {100 * err[_key(name)] / est[_key(name)]:.0f} % of it)"
            for name in problem.names if err[_key(name)] > 0.5 * est[_key(name)]}
    return Identification(estimates=est, stderr=err, names=problem.names, correlation=cov / np.outer(sd, sd),
                          undetermined=poor, known=dict(given), combinations={}, residual_rms=rms, whiteness=white,
                          nuisance=nuis, variance=s2, seconds=seconds, evaluations=int(sol.nfev),
                          converged=bool(sol.status > 0), traces=tuple(traces))
