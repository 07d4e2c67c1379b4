"""The plan returned by :func:`mipctl.plan.min_time`: grid, states, torques, checks, files."""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..fileio import DATA_SHA256, Writer, read_with_sidecar, write_npz, write_with_sidecar
from ..integrators import rk4_step
from ..models import STATE_NAMES, TORQUE_NAMES, FullModel
from ..params import Params
from .._kernels import motors as KM
from .bounds import Bounds, PlanError

__all__ = ["Plan", "PLAN_COLUMNS"]

PLAN_COLUMNS = ("t",) + STATE_NAMES + TORQUE_NAMES


@dataclass
class Plan:
    """A minimum-time plan on the complete model.

    Attributes
    ----------
    T : final time [s] (T* when ``success``)
    t : (N+1,) node times, ``t_k = k T/N``
    states : (N+1, 7) planned states at the nodes (x, y, θ, α, α̇, v, θ̇)
    torques : (N, 2) torques (τ_r, τ_l) held over interval k, [t_k, t_{k+1})
    x0, goal : start state and goal pose as given; ``states[-1]`` is the goal at rest with
        the heading representative actually planned to
    bounds : the bounds the plan respects at every node
    substeps : RK4 steps per interval (the dynamics constraint and :meth:`consistency_error`)
    status, success : IPOPT's return status; ``success`` also requires the consistency check
    meta : solver statistics and settings
    """

    T: float
    t: np.ndarray
    states: np.ndarray
    torques: np.ndarray
    x0: np.ndarray
    goal: np.ndarray
    bounds: Bounds
    substeps: int
    params: Params
    status: str
    success: bool
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def N(self) -> int:
        return int(self.torques.shape[0])

    @property
    def h(self) -> float:
        return self.T / self.N

    # ------------------------------------------------------------------ checks
    def reintegrate(self) -> np.ndarray:
        """(N, 7): each interval re-integrated from the planned state with the planned torque,
        ``substeps`` steps of :func:`mipctl.integrators.rk4_step` on
        :meth:`mipctl.models.FullModel.derivative` (NumPy, independent of CasADi)."""
        f = FullModel(self.params).derivative
        s = self.states[:-1].copy()
        for _ in range(self.substeps):
            s = rk4_step(f, s, self.torques, self.h / self.substeps)
        return s

    def consistency_error(self) -> float:
        """max over intervals and components of |re-integrated − planned next state|."""
        return float(np.max(np.abs(self.reintegrate() - self.states[1:])))

    def bound_violation(self) -> float:
        """Largest excess of |τ|, |α|, |α̇|, |v|, |θ̇| and of the motors' voltage line
        |τ + slope·ω| over its bound at the nodes (≤ 0: respected; the tilt is checked after the
        relaxed start of ``alpha_ramp`` intervals, if any; the motor line at both ends of each
        interval, under the interval's torque)."""
        b = self.bounds
        k0 = int(self.meta.get("alpha_ramp", 0))
        motor = -np.inf
        if np.isfinite(b.motor_stall):
            P = self.params.as_array()
            for S in (self.states[:-1], self.states[1:]):
                w = np.column_stack(KM.wheel_speeds(S[:, 4], S[:, 5], S[:, 6], P))
                motor = max(motor, float(np.max(np.abs(self.torques + b.motor_slope * w))) - b.motor_stall)
        return float(max(motor, np.max(np.abs(self.torques)) - b.torque_limit,
                         np.max(np.abs(self.states[k0:, 3])) - b.alpha_limit,
                         np.max(np.abs(self.states[:, 4])) - b.alpha_dot_max,
                         np.max(np.abs(self.states[:, 5])) - b.v_max,
                         np.max(np.abs(self.states[:, 6])) - b.omega_max))

    # ------------------------------------------------------------------ dense evaluation
    def torque_at(self, t) -> np.ndarray:
        """Planned torque at time(s) ``t`` (zero after T: the goal at rest is an equilibrium)."""
        t = np.asarray(t, dtype=float)
        k = np.clip(np.floor(t / self.h).astype(int), 0, self.N - 1)
        tau = self.torques[k]
        return np.where(((t >= 0) & (t < self.T))[..., None], tau, 0.0)

    def dense(self, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(t, states, torques) every ``dt`` (a divisor of h is not needed): each interval is
        integrated from its node with its torque (RK4 steps ≤ h/substeps), so the samples lie
        on the model's trajectory, not on an interpolation."""
        if not dt > 0:
            raise PlanError(f"dt = {dt!r}: must be > 0")
        f = FullModel(self.params).derivative
        ts = np.arange(0.0, self.T + 0.5 * dt, dt)
        ts = ts[ts <= self.T + 1e-12]
        S = np.empty((len(ts), 7))
        for i, t in enumerate(ts):
            k = min(int(t / self.h), self.N)
            s = self.states[k].copy()
            r = t - k * self.h
            if k < self.N and r > 1e-12:
                m = max(1, int(np.ceil(self.substeps * r / self.h)))
                for _ in range(m):
                    s = rk4_step(f, s, self.torques[k], r / m)
            S[i] = s
        return ts, S, self.torque_at(ts)

    # ------------------------------------------------------------------ files
    def describe(self) -> dict[str, Any]:
        return {"T": self.T, "N": self.N, "substeps": self.substeps, "x0": self.x0.tolist(),
                "goal": self.goal.tolist(), "final_state": self.states[-1].tolist(),
                "bounds": self.bounds.to_dict(), "params": self.params.to_dict(),
                "status": self.status, "success": self.success, **self.meta}

    def save(self, path: str | Path) -> Path:
        """Write ``.npz`` (arrays + metadata) or ``.csv`` (columns ``t, x, …, theta_dot,
        tau_r, tau_l``; the torque of the last row, at T, is empty: the plan ends there;
        metadata and the CSV's SHA-256 beside it in ``<path>.meta.json``, the two written
        together).  Atomic: a failed write leaves no partial file (:mod:`mipctl.fileio`)."""
        path = Path(path)
        if path.suffix == ".npz":
            write_npz(path, t=self.t, states=self.states, torques=self.torques, meta=json.dumps(self.describe()))
        elif path.suffix == ".csv":
            def rows(fh) -> None:
                w = csv.writer(fh)
                w.writerow(PLAN_COLUMNS)
                for k, t in enumerate(self.t):
                    tau = [repr(float(v)) for v in self.torques[k]] if k < self.N else ["", ""]
                    w.writerow([repr(float(t))] + [repr(float(v)) for v in self.states[k]] + tau)

            write_with_sidecar(path, Writer(rows, "text"), self.describe())
        else:
            raise PlanError(f"out {str(path)!r}: must end in .npz or .csv")
        return path

    @classmethod
    def load(cls, path: str | Path) -> "Plan":
        """Read a file written by :meth:`save` (a CSV with its sidecar, checked by its SHA-256)."""
        path = Path(path)
        if path.suffix == ".npz":
            d = np.load(path, allow_pickle=False)
            meta = json.loads(str(d["meta"]))
            t, states, torques = d["t"], d["states"], d["torques"]
        elif path.suffix == ".csv":
            data, meta = read_with_sidecar(path, PlanError)
            lines = data.decode("utf-8").splitlines()
            header = next(csv.reader(lines[:1]), [])
            if tuple(header) != PLAN_COLUMNS:
                raise PlanError(f"{path}: header must be {','.join(PLAN_COLUMNS)}")
            rows = [r for r in csv.reader(lines[1:]) if r]
            t = np.array([float(r[0]) for r in rows])
            states = np.array([[float(v) for v in r[1:8]] for r in rows])
            torques = np.array([[float(v) for v in r[8:10]] for r in rows[:-1]])
        else:
            raise PlanError(f"{path}: must end in .npz or .csv")
        extra = {k: v for k, v in meta.items() if k not in
                 ("T", "N", "substeps", "x0", "goal", "final_state", "bounds", "params", "status", "success",
                  DATA_SHA256)}
        return cls(float(meta["T"]), t, states, torques, np.asarray(meta["x0"]), np.asarray(meta["goal"]),
                   Bounds(**meta["bounds"]), int(meta["substeps"]), Params.from_dict(meta["params"]),
                   meta["status"], bool(meta["success"]), extra)

    def plot(self, path: str | Path | None = None, title: str | None = None):
        """Path, heading, tilt, speeds and torques against time, with the bounds."""
        from .plot import plot_plan

        return plot_plan(self, path, title)
