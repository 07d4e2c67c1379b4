"""The fit of the robot's parameters to its logs: output error by SciPy's ``least_squares``.

Each log's experiment (:mod:`mipctl.identify.experiments`) is simulated at the candidate
parameters from the log's own inputs and compared with the measured columns, each weighted by
its sensor's noise: σ² = white noise per sample + LSB²/12 (counts: 1/12 count²).  The
parameters are fitted in log space (they are positive; the deadbands as they are: they may be
0), the per-log unknowns (initial state, sensor biases) as they are.  Before the fit, the
Jacobian at the starting point (the defaults and the ``known`` values; central differences)
says which parameters the logs determine: in the order of
:data:`~mipctl.identify.experiments.PARAMETERS`, a parameter is kept if its column raises the
rank of the (column-normalised) Jacobian; one that no log involves, that no log excites (its
column is zero) or that enters only in combination with kept ones is reported in
``undetermined`` with the reason and stays at its default.  The standard errors come from the
Jacobian at the optimum scaled by the residual variance, ``cov = s² (JᵀJ)⁻¹`` with
``s² = |r|²/(n − p)``; the whiteness of each channel's residuals is the Ljung–Box statistic
``Q = n (n + 2) Σ_{k=1..m} ρ_k² / (n − k)`` over m = :data:`LAGS` lags with its χ²(m) p-value.
"""

from __future__ import annotations

import dataclasses
import math
import time
from pathlib import Path

import numpy as np

from ..errors import IdentifyError
from ..sensors import Sensors
from .experiments import BALANCE, EXPERIMENTS, KNOWN, LINEAR, PARAMETERS, SIDES, robot_values
from .log import check_log, read_log
from .result import Identification, combinations

__all__ = ["Identification", "fit", "known_values", "LAGS", "HAC_LAGS", "combinations", "channel_sigma", "ljung_box"]

#: a trial value of a parameter is held within a factor e^±BOUND of its start
BOUND = 30.0
#: a trial deadband (:data:`~mipctl.identify.experiments.LINEAR`, fitted as it is) is held within ±this
LINEAR_BOUND = 0.5
#: lags of the Newey–West covariance of the estimates (samples; 1 s at 200 Hz)
HAC_LAGS = 200
#: lags of the Ljung–Box whiteness test
LAGS = 20
#: a normalised Jacobian column that adds a singular value below this is dependent
RANK_TOL = 1e-5
#: a parameter whose Jacobian column is below this (weighted residual units per unit of log θ)
#: is not excited by the logs
ZERO_TOL = 1e-6
_HINT = {"c_z": "pendulum logs bare and with a known added mass (added_mass, added_height)",
         "I_y": "pendulum logs bare and with a known added mass", "M_b": "known={'M_b': ...} (weigh the body)",
         "viscous": "a pendulum or a wheels-free log", "coulomb": "a pendulum or a wheels-free log",
         "torque_constant": "wheels-free logs", "emf_constant": "wheels-free logs",
         "deadband": "wheels-free logs (duty steps of several sizes)",
         "I_wa": "wheels-free logs bare and with a known inertia added to the wheels (added_inertia)",
         "resistance": "wheels-free logs bare and with a known added inertia, or known={'resistance': ...}",
         "I_z": "a spin log with the wheels-free logs (the motors' constants scale the yaw torque)"}


def _hint(name: str) -> str:
    return _HINT.get(name, _HINT.get(name.rsplit("_", 1)[0], "another experiment"))


def channel_sigma(sensors: Sensors) -> dict[str, float]:
    """The weight of each compared column: its sensor's σ per sample, white noise and LSB²/12."""
    g, a = sensors.imu.noise_std()
    sg = math.sqrt(g ** 2 + sensors.imu.gyro_lsb ** 2 / 12.0)
    sa = math.sqrt(a ** 2 + sensors.imu.accel_lsb ** 2 / 12.0)
    return {"gyro_y": sg, "gyro_z": sg, "accel_x": sa, "accel_z": sa, "counts_r": math.sqrt(1.0 / 12.0),
            "counts_l": math.sqrt(1.0 / 12.0)}


def _load(logs, sensors: Sensors) -> list[tuple[str, object]]:
    if isinstance(logs, (str, Path)) or hasattr(logs, "columns"):
        logs = [logs]
    out = []
    for i, item in enumerate(logs):
        if isinstance(item, (str, Path)):
            src, df = str(item), read_log(item, sensors)
        else:
            src = str(item.attrs.get("source", f"<log {i}>"))
            df = check_log(item, src, sensors)
        kind = df.attrs.get("experiment", "")
        if kind == BALANCE:
            raise IdentifyError(f"log {src!r}: a balance log is refined (mipctl.identify.refine, start= this fit), "
                                "not fitted with the bench experiments")
        if kind not in EXPERIMENTS:
            raise IdentifyError(f"log {src!r}: experiment {kind!r}: must be one of {', '.join(EXPERIMENTS)} "
                                "(a CSV's '# experiment = ...' line, df.attrs['experiment'])")
        out.append((src, df))
    if not out:
        raise IdentifyError("logs: give at least one log")
    return out


def known_values(known, tie: bool = True) -> dict[str, float]:
    """The ``known`` values checked (names of the identification, finite and > 0: one
    :class:`IdentifyError` line naming the first that is not), a per-wheel name without ``_r``/``_l``
    given for both wheels, and with ``tie`` k_t = k_e where only one of them is given."""
    out = {}
    for name, value in dict(known or {}).items():
        names = [f"{name}_{s}" for s in SIDES] if f"{name}_r" in PARAMETERS else [name]
        for n in names:
            if n not in PARAMETERS and n not in KNOWN:
                raise IdentifyError(f"known {name!r}: not a parameter of the identification (one of "
                                    f"{', '.join(PARAMETERS + KNOWN)}, or a per-wheel name without _r/_l)")
            try:
                v = float(value)
            except (TypeError, ValueError):
                raise IdentifyError(f"known {name!r} = {value!r}: must be a number") from None
            if n in LINEAR and not (math.isfinite(v) and 0.0 <= v < LINEAR_BOUND):
                raise IdentifyError(f"known {name!r} = {value!r}: must be finite, >= 0 and < {LINEAR_BOUND}")
            if n not in LINEAR and not (math.isfinite(v) and v > 0.0):
                raise IdentifyError(f"known {name!r} = {value!r}: must be finite and > 0")
            out[n] = v
    if tie:
        for s in SIDES:
            if f"emf_constant_{s}" in out and f"torque_constant_{s}" not in out:
                out[f"torque_constant_{s}"] = out[f"emf_constant_{s}"]
            elif f"torque_constant_{s}" in out and f"emf_constant_{s}" not in out:
                out[f"emf_constant_{s}"] = out[f"torque_constant_{s}"]
    return out


class _Problem:
    """The weighted residuals of all logs and their Jacobian (finite differences, every
    candidate column of a log in one simulation)."""

    def __init__(self, logs, base: dict, free: list[str], tie: bool, sensors: Sensors, compiled: bool):
        self.logs, self.base, self.free, self.tie = logs, base, list(free), tie
        self.sensors, self.compiled, self.sigma = sensors, compiled, channel_sigma(sensors)
        self.nuis = []
        for i, (src, df) in enumerate(logs):
            exp = EXPERIMENTS[df.attrs["experiment"]]
            for k, v in exp.nuisance_guess(df).items():
                self.nuis.append((i, k, v))

    def x0(self) -> np.ndarray:
        """The start: x = (log(θ/θ_start) per parameter — θ − θ_start for those of
        :data:`~mipctl.identify.experiments.LINEAR` —, offset from its guess per nuisance) = 0."""
        return np.zeros(len(self.free) + len(self.nuis))

    def values(self, x) -> dict:
        v = dict(self.base)
        for p, u in zip(self.free, x):    # (a trial step far out saturates: every trial stays simulable)
            if p in LINEAR:
                v[p] = self.base[p] + min(max(u, -LINEAR_BOUND), LINEAR_BOUND)
            else:
                v[p] = self.base[p] * math.exp(min(max(u, -BOUND), BOUND))
        return self.tied(v)

    def nuisance(self, x) -> list[float]:
        """The nuisance values at x."""
        nf = len(self.free)
        return [guess + float(x[nf + j]) for j, (_, _, guess) in enumerate(self.nuis)]

    def tied(self, v: dict) -> dict:
        if self.tie:
            for s in SIDES:
                v[f"emf_constant_{s}"] = v[f"torque_constant_{s}"]
        return v

    def _affects(self, p: str, exp) -> bool:
        return p in exp.parameters or (self.tie and p.startswith("torque_constant"))

    def evaluate(self, x, jac: bool = True, step: float = 1e-6, central: bool = False):
        """(residuals, Jacobian or None, predictions per log); a trial far out that diverges gets
        huge residuals (and no slope) and is refused by the optimiser."""
        with np.errstate(all="ignore"):
            r, J, preds = self._evaluate(np.asarray(x, dtype=float), jac, step, central)
        return r, (None if J is None else np.where(np.isfinite(J), J, 0.0)), preds

    def _evaluate(self, x, jac, step, central):
        nf = len(self.free)
        blocks, jblocks, preds = [], [], []
        for i, (src, df) in enumerate(self.logs):
            exp = EXPERIMENTS[df.attrs["experiment"]]
            cols = [j for j, p in enumerate(self.free) if self._affects(p, exp)]
            cols += [nf + j for j, (li, _, _) in enumerate(self.nuis) if li == i]
            xs = [x]
            if jac:
                for j in cols:
                    for sgn in ((1.0, -1.0) if central else (1.0,)):
                        xx = x.copy()
                        xx[j] += sgn * step * (1.0 if j < nf else max(1.0, abs(x[j])))
                        xs.append(xx)
            vals = [self.values(xx) for xx in xs]
            cand = {k: np.array([v[k] for v in vals]) for k in vals[0]}
            for j, (li, name, guess) in enumerate(self.nuis):
                if li == i:
                    cand[name] = np.array([guess + xx[nf + j] for xx in xs])
            pred = exp.predict(df, cand, self.sensors, self.compiled)
            r = np.concatenate([(np.asarray(df[c], dtype=float) - pred[c][:, 0]) / self.sigma[c] for c in exp.channels])
            r = np.where(np.isfinite(r), r, 1e12)
            blocks.append(r)
            preds.append({c: (np.asarray(df[c], dtype=float), pred[c][:, 0]) for c in exp.channels})
            if jac:
                J = np.zeros((r.size, x.size))
                P = np.concatenate([pred[c] / self.sigma[c] for c in exp.channels])
                per = 2 if central else 1
                for m, j in enumerate(cols):
                    h = step * (1.0 if j < nf else max(1.0, abs(x[j])))
                    hi = P[:, 1 + per * m]
                    lo = P[:, 2 + per * m] if central else P[:, 0]
                    J[:, j] = -(hi - lo) / (h * per)
                jblocks.append(J)
        return np.concatenate(blocks), (np.vstack(jblocks) if jac else None), preds


def _rank(problem: _Problem, candidates: list[str], involved: set[str]) -> tuple[list[str], dict, dict]:
    """(kept parameters, undetermined -> reason, undetermined -> null direction over the
    candidates) from the Jacobian at the starting point."""
    undetermined, nulls = {}, {}
    for p in candidates:
        if p not in involved:
            undetermined[p] = f"no log involves it: needs {_hint(p)}"
    cands = [p for p in candidates if p in involved]
    problem.free = cands
    _, J, _ = problem.evaluate(problem.x0(), step=1e-4, central=True)
    nf = len(cands)
    norms = np.linalg.norm(J, axis=0)
    Jn = J / np.where(norms > 0.0, norms, 1.0)
    G = Jn.T @ Jn                                  # (the singular values of Jn are √eig(G))
    kept_cols = list(range(nf, J.shape[1]))       # the nuisance first
    kept = []
    for j, p in enumerate(cands):
        if norms[j] < ZERO_TOL:
            undetermined[p] = "the logs do not excite it (its effect on every logged column is nil)"
            continue
        trial = kept_cols + [j]
        ev, vecs = np.linalg.eigh(G[np.ix_(trial, trial)])
        if ev[0] < RANK_TOL ** 2 * ev[-1]:
            null = vecs[:, 0]
            names = [cands[c] for c, w in zip(trial, null) if c < nf and abs(w) > 0.05 and c != j]
            undetermined[p] = (f"enters only in combination with {', '.join(names) or 'the per-log unknowns'}: "
                               f"needs {_hint(p)} or a known value")
            direction = np.zeros(nf)
            for c, w in zip(trial, null):
                if c < nf:
                    direction[c] = w / norms[c]
            nulls[p] = direction
            continue
        kept_cols.append(j)
        kept.append(p)
    return kept, undetermined, {p: (cands, d) for p, d in nulls.items()}


def _hac(problem, r, J) -> np.ndarray:
    """The covariance of the estimates, ``A⁻¹ S A⁻¹`` with A = JᵀJ and S the Newey–West sum of
    the scores' autocovariances (Bartlett weights over :data:`HAC_LAGS` lags) within each
    column of each log: ``s² A⁻¹`` when the residuals are white, larger when they are not
    (encoder quantisation of a slow or resting wheel is a slow sawtooth)."""
    A = np.linalg.pinv(J.T @ J)
    S = np.zeros_like(A)
    start = 0
    for _, df in problem.logs:
        for _c in EXPERIMENTS[df.attrs["experiment"]].channels:
            G = J[start:start + len(df)] * r[start:start + len(df), None]
            start += len(df)
            S += G.T @ G
            for k in range(1, min(HAC_LAGS, len(df) - 1) + 1):
                C = G[k:].T @ G[:-k]
                S += (1.0 - k / (HAC_LAGS + 1.0)) * (C + C.T)
    return A @ S @ A


def ljung_box(r: np.ndarray) -> tuple[float, float]:
    """Ljung–Box statistic of the residuals ``r`` over :data:`LAGS` lags and its χ² p-value."""
    from scipy.stats import chi2

    n = r.size
    e = r - r.mean()
    den = float(e @ e)
    if n <= LAGS + 1 or den == 0.0:
        return 0.0, 1.0
    rho = np.array([float(e[:-k] @ e[k:]) / den for k in range(1, LAGS + 1)])
    q = float(n * (n + 2) * np.sum(rho ** 2 / (n - np.arange(1, LAGS + 1))))
    return q, float(chi2.sf(q, LAGS))


def fit(logs, known: dict | None = None, *, sensors: Sensors | None = None, tie_kt_ke: bool = True,
        compiled: bool = True) -> Identification:
    """Identify the robot's parameters from its logs.

    Parameters
    ----------
    logs : path, DataFrame or a list of them
        Logs in the format of :mod:`mipctl.identify.log`, each of an experiment of
        :data:`~mipctl.identify.experiments.EXPERIMENTS` (its ``experiment`` metadata).
    known : dict, optional
        Values taken as known, by field name (SI units): e.g. ``{"M_b": 1.2}``, per wheel
        ``"resistance_r"`` or both wheels ``"resistance"``; also the fixed fields
        ``gear_ratio``, ``efficiency``, ``current_limit``, ``rotor_inertia``, ``smoothing``,
        ``g``, ``R`` (default: the defaults of Params, DCMotor, WheelFriction).
    sensors : Sensors, optional
        The robot's sensors (the IMU's position, noise, resolution; the encoders'): default
        the robot preset's.
    tie_kt_ke : bool
        k_t = k_e (SI units; an ideal motor's power balance): the logs then determine k_e
        and with it k_t; False fits them apart (speed alone then gives k_t/R_a only).
    compiled : bool
        Integrate with the compiled loops (False: the NumPy reference).

    Returns
    -------
    Identification
    """
    from scipy.optimize import least_squares

    t0 = time.perf_counter()
    sensors = Sensors() if sensors is None else sensors
    given = known_values(known, tie_kt_ke)
    data = _load(logs, sensors)
    base = robot_values()
    base.update(given)
    involved = set()
    for _, df in data:
        involved |= set(EXPERIMENTS[df.attrs["experiment"]].parameters)
    if tie_kt_ke:
        involved -= {f"emf_constant_{s}" for s in SIDES}
    candidates = [p for p in PARAMETERS if p not in given and not (tie_kt_ke and p.startswith("emf_constant"))]
    problem = _Problem(data, base, [], tie_kt_ke, sensors, compiled)
    kept, undetermined, nulls = _rank(problem, candidates, involved)
    problem.free = kept
    cache = {}

    def run(x):
        key = x.tobytes()
        if key not in cache:
            cache.clear()
            cache[key] = problem.evaluate(x)
        return cache[key]

    # Levenberg–Marquardt (MINPACK): its QR of the tall Jacobian is its own (the SVD of the
    # trust-region method in threaded LAPACK took 40 times as long as the simulations on a shared
    # machine); from x = 0, scaled by the Jacobian's columns
    sol = least_squares(lambda x: run(x)[0], problem.x0(), jac=lambda x: run(x)[1], method="lm", x_scale="jac",
                        ftol=1e-12, xtol=1e-12, gtol=1e-12, max_nfev=60)
    r, J, preds = run(sol.x)
    # the undetermined directions again, at the optimum (they bend with the parameters)
    at_opt = _Problem(data, problem.values(sol.x), [], tie_kt_ke, sensors, compiled)
    at_opt.nuis = [(i, k, v) for (i, k, _), v in zip(problem.nuis, problem.nuisance(sol.x))]
    nulls = _rank(at_opt, candidates, involved)[2]
    idf = _result(problem, sol.x, r, J, preds, undetermined, nulls, given, time.perf_counter() - t0)
    return dataclasses.replace(idf, evaluations=int(sol.nfev), converged=bool(sol.status > 0))


def _result(problem, x, r, J, preds, undetermined, nulls, given, seconds) -> Identification:
    nf = len(problem.free)
    dof = max(r.size - x.size, 1)
    s2 = float(r @ r) / dof
    cov = _hac(problem, r, J) * dof / r.size
    values = problem.values(x)
    est = {p: values[p] for p in problem.free}
    # (d θ = θ d log θ; d θ itself for the parameters fitted as they are)
    err = {p: (1.0 if p in LINEAR else values[p]) * math.sqrt(max(cov[j, j], 0.0)) for j, p in enumerate(problem.free)}
    if problem.tie:
        for s in SIDES:
            if f"torque_constant_{s}" in est:
                est[f"emf_constant_{s}"] = est[f"torque_constant_{s}"]
                err[f"emf_constant_{s}"] = err[f"torque_constant_{s}"]
                undetermined.pop(f"emf_constant_{s}", None)
            elif f"torque_constant_{s}" in undetermined:
                undetermined[f"emf_constant_{s}"] = "tied to torque_constant (k_t = k_e): " + \
                    undetermined[f"torque_constant_{s}"]
    sd = np.sqrt(np.clip(np.diag(cov[:nf, :nf]), 1e-300, None))
    corr = cov[:nf, :nf] / np.outer(sd, sd)
    rms, white, traces = {}, {}, []
    for (src, df), pred in zip(problem.logs, preds):
        for c, (meas, model) in pred.items():
            res = meas - model
            rms[f"{src}:{c}"] = float(np.sqrt(np.mean(res ** 2)))
            white[f"{src}:{c}"] = ljung_box(res)
        traces.append((src, df.attrs["experiment"], np.asarray(df["t"], dtype=float), pred))
    nuis = {f"{name}[{problem.logs[i][0]}]": v for (i, name, _), v in zip(problem.nuis, problem.nuisance(x))}
    return Identification(estimates=est, stderr=err, names=tuple(problem.free), correlation=corr,
                          undetermined=undetermined, known=dict(given),
                          combinations=_combinations(problem, x, cov, undetermined, nulls), residual_rms=rms,
                          whiteness=white, nuisance=nuis, variance=s2, seconds=seconds, traces=tuple(traces))


def _combinations(problem, x, cov, undetermined, nulls) -> dict:
    """The combinations determined — invariant along every undetermined direction (a null
    direction of the Jacobian, or an undetermined parameter alone) — with their standard errors
    by the delta method."""
    nf = len(problem.free)
    values = problem.values(x)
    base = combinations(values)
    moves = [{p: 1.0} for p in undetermined if p not in nulls and p in values]
    moves += [{n: w / np.abs(d).max() for n, w in zip(names, d) if w} for names, d in nulls.values()]
    bad = set()
    for move in moves:
        moved = problem.tied({**values, **{n: values[n] * math.exp(1e-4 * w) for n, w in move.items()}})
        bad |= {k for k, v in combinations(moved).items() if abs(v - base[k]) > 1e-6 * abs(base[k])}
    grads = np.zeros((len(base), nf))
    for j in range(nf):
        xx = x.copy()
        xx[j] += 1e-6
        grads[:, j] = (np.array(list(combinations(problem.values(xx)).values())) - np.array(list(base.values()))) / 1e-6
    return {k: (float(v), float(math.sqrt(max(g @ cov[:nf, :nf] @ g, 0.0))))
            for (k, v), g in zip(base.items(), grads) if k not in bad}
