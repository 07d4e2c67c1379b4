"""The two result types of the closed loop: :class:`Result` (one run) and :class:`BatchResult`
(N runs), with labelled signals and files."""

from __future__ import annotations

import csv
import io
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .._kernels import metrics as KM
from .._kernels import paper_inputs
from ..models import STATE_NAMES, TORQUE_NAMES
from ..params import Params, ParamsError
from ..transforms import to_z
from ..errors import ResultFileError
from ..fileio import DATA_SHA256, Writer, read_with_sidecar, write_npz, write_with_sidecar
from .events import events_of

__all__ = ["Result", "BatchResult", "BatchInterrupted", "ResultFileError", "CSV_COLUMNS", "STATUS_NAMES",
           "time_problem", "tolerance_column"]

CSV_COLUMNS = ("t",) + STATE_NAMES + TORQUE_NAMES + ("u1", "u2")
#: status code -> name
STATUS_NAMES = ("ok", "fell", "diverged", "runaway")


def time_problem(t) -> str | None:
    """Why ``t`` cannot be the times of a run's samples (None if it can): each finite, each
    after the one before.  Names the first bad sample, ``t[i]``."""
    t = np.asarray(t, dtype=float).reshape(-1)
    bad = np.flatnonzero(~np.isfinite(t))
    if bad.size:
        return f"t[{bad[0]}] = {float(t[bad[0]])!r}: the times must be finite"
    back = np.flatnonzero(np.diff(t) <= 0.0)
    if back.size:
        i = int(back[0]) + 1
        return f"t[{i}] = {float(t[i])!r} after t[{i - 1}] = {float(t[i - 1])!r}: the times must increase"
    return None


def _status_problem(status: str, t_end: float, t: np.ndarray, states: np.ndarray) -> str | None:
    """Why a saved status cannot be that of the saved samples (None if it can): the run ends
    at a finite t_end not before its first sample, and a run that ended "ok" neither fell
    (:func:`mipctl._kernels.metrics.fallen`) nor diverged in any sample."""
    if not (math.isfinite(t_end) and t_end >= t[0]):
        return f"t_end = {t_end!r}: must be finite and >= t[0] = {float(t[0])!r}"
    if status != "ok":
        return None
    fell = np.flatnonzero(KM.fallen(states[:, 3]))
    if fell.size:
        i = int(fell[0])
        return (f"status 'ok', but |alpha| = {abs(float(states[i, 3])):.4g} >= pi/2 at t[{i}] = {float(t[i])!r}: "
                "the run fell (the status does not belong to these samples)")
    gone = np.flatnonzero(~KM.finite7(*states.T))
    if gone.size:
        i = int(gone[0])
        return f"status 'ok', but the state at t[{i}] = {float(t[i])!r} is not finite: the run diverged"
    return None


def tolerance_column(kind: str, tol: float) -> str:
    """The column of a tolerance's metric in :meth:`BatchResult.columns`: ``kind`` "reach" or
    "settle", e.g. ``t_settle_0.05``."""
    return f"t_{kind}_{tol:g}"


def _paper_inputs(states: np.ndarray, torques: np.ndarray, meta: dict[str, Any]) -> np.ndarray:
    """(u1, u2) of (5) for recorded states and torques, with the plant parameters of ``meta``."""
    try:
        params = Params.from_dict(meta["params"]) if "params" in meta else Params.paper()
    except (ParamsError, TypeError):
        params = Params.paper()
    u = paper_inputs(states[:, 3], states[:, 4], states[:, 5], states[:, 6], torques[:, 0], torques[:, 1],
                     params.as_array())
    return np.stack(np.broadcast_arrays(*u), axis=-1).reshape(-1, 2)


class Result:
    """One simulated run.

    Attributes
    ----------
    t : (N,) times [s]
    states : (N, 7) states (x, y, θ, α, α̇, v, θ̇)
    torques : (N, 2) torques (τ_r, τ_l) applied over the step that starts at ``t`` (NaN at a
        sample where the run stopped between records)
    u : (N, 2) the paper's inputs (u1, u2) = (θ̈, α̈) implied by the torques through (5)
        (computed on first access)
    z : (N, 7) the state in the coordinates (4) (computed on first access)
    status : "ok", "fell" (|α| reached π/2), "diverged" (non-finite state) or "runaway" (the
        run drove off: :attr:`RunOptions.runaway <mipctl.RunOptions>`)
    t_end : time at which the run ended
    meta : set-up of the run (model, controller, realism, integrator, ...)
    metrics : the loop's metrics of the run (the :class:`BatchResult` columns of its row)
    estimates : (N, 7) with the robot chain (``realism="robot"``): what the controller saw,
        the on-board pipeline's estimate (x, y, θ, α, α̇, v, θ̇) held from its latest sample
        (NaN where the run stopped between records); else None
    duty : (N, 2) the duty cycles (right, left) applied over the step that starts at ``t``
        (the robot chain; NaN outside it and where the run stopped between records)
    safety : (N,) with the robot chain: the on-board safety machine's state (0 DISARMED,
        1 ARMING, 2 ARMED, :mod:`mipctl.safety`) after its latest sample; else None.  With it
        ``meta["disarm"]`` is ``{"t": time [s], "reason": "tip-over" ...}`` of the last disarm,
        or None

    Signals by label: ``result["alpha"]``, ``result["tau_r"]``, ``result["u1"]``, ``result["z3"]``.
    """

    def __init__(self, t, states, torques, u=None, z=None, status: str = "ok", t_end: float = 0.0,
                 meta: dict[str, Any] | None = None, metrics: dict[str, Any] | None = None,
                 estimates: np.ndarray | None = None, duty: np.ndarray | None = None,
                 safety: np.ndarray | None = None) -> None:
        self.t = t
        self.estimates = estimates
        self.duty = duty if duty is not None else np.full((np.shape(t)[0], 2), np.nan)
        self.safety = safety
        self.states = states
        self.torques = torques
        self._u = u
        self._z = z
        self.status = status
        self.t_end = t_end
        self.meta = meta if meta is not None else {}
        self.metrics = metrics if metrics is not None else {}

    def __repr__(self) -> str:
        return f"Result(status={self.status!r}, t_end={self.t_end:g}, samples={len(self.t)})"

    @property
    def u(self) -> np.ndarray:
        if self._u is None:
            self._u = _paper_inputs(self.states, self.torques, self.meta)
        return self._u

    @property
    def z(self) -> np.ndarray:
        if self._z is None:
            self._z = to_z(self.states)
        return self._z

    state_labels = STATE_NAMES
    input_labels = TORQUE_NAMES

    @property
    def final_state(self) -> np.ndarray:
        """The state where the run ended (also when that is between two recorded samples)."""
        f = self.metrics.get("final_state")
        return np.asarray(f, dtype=float) if f is not None else self.states[-1]

    @property
    def events(self) -> tuple:
        """The run's events (:class:`~mipctl.Push`, :class:`~mipctl.GoalChange`), from its
        metadata (a loaded run's too); () if none."""
        return events_of(self.meta)

    def __getitem__(self, label: str) -> np.ndarray:
        if label == "t":
            return self.t
        if label in STATE_NAMES:
            return self.states[:, STATE_NAMES.index(label)]
        if label in TORQUE_NAMES:
            return self.torques[:, TORQUE_NAMES.index(label)]
        if label in ("u1", "u2"):
            return self.u[:, int(label[1]) - 1]
        if label in tuple(f"z{i}" for i in range(1, 8)):
            return self.z[:, int(label[1]) - 1]
        if label.endswith("_hat") and label[:-4] in STATE_NAMES and self.estimates is not None:
            return self.estimates[:, STATE_NAMES.index(label[:-4])]
        hat = ", x_hat .. theta_dot_hat" if self.estimates is not None else ""
        raise KeyError(f"signal {label!r}: expected t, {', '.join(STATE_NAMES + TORQUE_NAMES)}, u1, u2, z1..z7{hat}")

    def subset(self, idx) -> "Result":
        """The samples ``idx`` of the run (same status and metadata)."""
        return Result(self.t[idx], self.states[idx], self.torques[idx], None, None, self.status, self.t_end,
                      self.meta, self.metrics, None if self.estimates is None else self.estimates[idx],
                      self.duty[idx], None if self.safety is None else self.safety[idx])

    def table(self) -> np.ndarray:
        """(N, 12) array in the column order of :data:`CSV_COLUMNS`."""
        return np.column_stack([self.t, self.states, self.torques, self.u])

    def to_csv(self, path: str | Path) -> Path:
        """Write ``t,x,y,theta,alpha,alpha_dot,v,theta_dot,tau_r,tau_l,u1,u2`` (header first);
        the metadata goes beside it to ``<path>.meta.json`` with the SHA-256 of the CSV.  The
        two files are written together or not at all (:mod:`mipctl.fileio`; an
        :class:`~mipctl.errors.OutputError` names the file that could not be written)."""
        def rows(fh) -> None:
            w = csv.writer(fh)
            w.writerow(CSV_COLUMNS)
            for row in self.table():
                w.writerow([repr(float(v)) for v in row])

        write_with_sidecar(path, Writer(rows, "text"), self._meta_json())
        return Path(path)

    def to_npz(self, path: str | Path) -> Path:
        """Write t, states, torques, the duty cycles (and the estimates and the safety machine's
        states, if any) and the metadata; u and z are recomputed on loading.  Written atomically
        (:mod:`mipctl.fileio`)."""
        extra = {k: v for k, v in (("estimates", self.estimates), ("safety", self.safety)) if v is not None}
        write_npz(path, t=self.t, states=self.states, torques=self.torques, status=self.status, t_end=self.t_end,
                  duty=self.duty, meta=json.dumps(self._meta_json()), **extra)
        return Path(path)

    def save(self, path: str | Path) -> Path:
        """Write CSV or NPZ by the file's suffix."""
        path = Path(path)
        if path.suffix == ".csv":
            return self.to_csv(path)
        if path.suffix == ".npz":
            return self.to_npz(path)
        raise ResultFileError(f"out {str(path)!r}: must end in .csv or .npz")

    @classmethod
    def load(cls, path: str | Path) -> "Result":
        """Read a file written by :meth:`to_csv` or :meth:`to_npz`, checked: a CSV needs its
        sidecar ``<path>.meta.json`` and must have the SHA-256 the sidecar gives; the times
        must be finite and increase; a run saved as "ok" must not have fallen (|α| ≥ π/2) or
        diverged in its samples.  A :class:`ResultFileError` names the file and what is wrong."""
        path = Path(path)
        try:
            if path.suffix == ".npz":
                with np.load(path, allow_pickle=False) as d:
                    meta = json.loads(str(d["meta"]))
                    t, states, torques = d["t"], d["states"], d["torques"]
                    status, t_end = str(d["status"]), float(d["t_end"])
                    estimates, duty, safety = (d[k] if k in d.files else None for k in ("estimates", "duty", "safety"))
            elif path.suffix == ".csv":
                data, meta = read_with_sidecar(path, ResultFileError)
                meta.pop(DATA_SHA256)
                head, _, body = data.decode("utf-8").partition("\n")
                if tuple(next(csv.reader([head]))) != CSV_COLUMNS:
                    raise ResultFileError(f"{path}: header must be {','.join(CSV_COLUMNS)}")
                data = np.loadtxt(io.StringIO(body), delimiter=",", ndmin=2)
                if data.shape[1] != len(CSV_COLUMNS) or data.shape[0] == 0:
                    raise ResultFileError(f"{path}: must hold rows of {len(CSV_COLUMNS)} numbers")
                t, states, torques = data[:, 0], data[:, 1:8], data[:, 8:10]
                status, t_end = meta.get("status"), float(meta.get("t_end", math.nan))
                estimates = duty = safety = None
            else:
                raise ResultFileError(f"{path}: must end in .csv or .npz")
        except ResultFileError:
            raise
        except OSError as exc:
            raise ResultFileError(f"{path}: cannot read ({exc.strerror or exc})") from None
        except Exception as exc:  # numpy / zipfile / json raise many types for damaged files
            raise ResultFileError(f"{path}: not a readable mipctl run file ({type(exc).__name__})") from None
        if (not isinstance(meta, dict) or t.ndim != 1 or states.shape != (t.size, 7)
                or torques.shape != (t.size, 2) or status not in STATUS_NAMES or t.size == 0
                or (estimates is not None and estimates.shape != (t.size, 7))
                or (duty is not None and duty.shape != (t.size, 2))
                or (safety is not None and (safety.shape != (t.size,) or not np.isin(safety, (0, 1, 2)).all()))):
            raise ResultFileError(f"{path}: not a mipctl run file (inconsistent arrays or status)")
        why = time_problem(t) or _status_problem(status, t_end, t, states)
        if why:
            raise ResultFileError(f"{path}: {why}")
        return cls(t, states, torques, None, None, status, t_end, meta, meta.get("loop_metrics", {}), estimates,
                   duty, safety)

    def _meta_json(self) -> dict[str, Any]:
        return {**self.meta, "status": self.status, "t_end": self.t_end, "loop_metrics": self.metrics}


@dataclass
class BatchResult:
    """Outcome of N closed-loop runs.

    Attributes
    ----------
    final_states : (N, 7) state where each run ended (at ``t_end``)
    status_code : (N,) int8 index into :data:`STATUS_NAMES`; ``status`` the names
    t_end : (N,) time at which each run ended
    converged : (N,) True if the run was stopped by ``stop_at_convergence``
    goals : (N, 3) goal poses of the metrics
    tolerances : position tolerances [m] of ``t_reach`` / ``t_settle``
    t_reach : (N, T) first time the distance to the goal was < each tolerance (NaN: never)
    t_settle : (N, T) time from which it stayed < each tolerance until ``t_end`` (NaN: outside
        at the end, or the run did not end "ok")
    pose_tolerance : (distance [m], heading [rad]) of ``t_reach_pose`` / ``t_settle_pose``
    t_reach_pose, t_settle_pose : (N,) the same for "within the distance and the heading"
    peak_alpha : (N,) max |α| over the run [rad]
    peak_torque : (N,) max over the steps taken of max(|τ_r|, |τ_l|) applied [N m]
    int_tau2 : (N,) ∫ (τ_r² + τ_l²) dt [N² m² s]
    tv_tau : (N,) torque total variation Σ|τ(t_k) − τ(t_{k−1})|, the larger wheel [N m]
    t, states, torques : (R,), (N, R, 7), (N, R, 2) samples every ``record_every`` steps (NaN
        after a run stopped) in mode "trajectories", else None
    estimates : (N, R, 7) with the robot chain in mode "trajectories": the on-board estimates
        at the same samples (see :class:`Result`), else None
    duty, safety : (N, R, 2), (N, R) with the robot chain in mode "trajectories": the duty
        applied and the safety machine's state at the same samples (see :class:`Result`)
    disarm : with the robot chain: ``{"t": (N,) time of each run's last disarm [s] (NaN:
        none), "reason": (N,) its reason ("none", "tip-over", ...)}``, else None
    meta : set-up (engine, model, controller, realism, dt, ...); ``wall_time`` [s]
    """

    final_states: np.ndarray
    status_code: np.ndarray
    t_end: np.ndarray
    converged: np.ndarray
    goals: np.ndarray
    tolerances: tuple
    t_reach: np.ndarray
    t_settle: np.ndarray
    pose_tolerance: tuple
    t_reach_pose: np.ndarray
    t_settle_pose: np.ndarray
    peak_alpha: np.ndarray
    peak_torque: np.ndarray
    int_tau2: np.ndarray
    tv_tau: np.ndarray
    t: np.ndarray | None = None
    states: np.ndarray | None = None
    torques: np.ndarray | None = None
    meta: dict[str, Any] = field(default_factory=dict)
    wall_time: float = 0.0
    estimates: np.ndarray | None = None
    duty: np.ndarray | None = None
    safety: np.ndarray | None = None
    disarm: dict[str, np.ndarray] | None = None

    @property
    def status(self) -> np.ndarray:
        return np.asarray(STATUS_NAMES, dtype=object)[self.status_code].astype(str)

    @property
    def events(self) -> tuple:
        """The batch's events from its metadata: a tuple of events (every row), or of one tuple per row."""
        return events_of(self.meta)

    @property
    def n(self) -> int:
        return int(self.final_states.shape[0])

    def __len__(self) -> int:
        return self.n

    @property
    def final_pos_err(self) -> np.ndarray:
        """(N,) distance of the final position to the goal [m]."""
        d2, _ = KM.pose_errors(self.final_states[:, 0], self.final_states[:, 1], self.final_states[:, 2],
                               self.goals[:, 0], self.goals[:, 1], self.goals[:, 2])
        return np.sqrt(d2)

    @property
    def final_ang_err(self) -> np.ndarray:
        """(N,) |final heading − goal heading| wrapped [rad]."""
        _, dth = KM.pose_errors(self.final_states[:, 0], self.final_states[:, 1], self.final_states[:, 2],
                                self.goals[:, 0], self.goals[:, 1], self.goals[:, 2])
        return np.abs(dth)

    def success(self, by: float, limit_tau: float = KM.LIMIT_TAU, limit_alpha: float = KM.LIMIT_ALPHA) -> np.ndarray:
        """(N,) runs within the pose tolerance from some time ≤ ``by`` to the end, "ok", and
        within the torque and tilt limits (:func:`mipctl._kernels.metrics.success`)."""
        return KM.success(self.t_settle_pose, self.status_code, self.peak_torque, self.peak_alpha, by,
                          limit_tau, limit_alpha)

    def columns(self) -> dict[str, np.ndarray]:
        """Flat per-run columns (final state, status, metrics; with the robot chain the last
        disarm's ``disarm_t`` [s] and ``disarm_reason``), e.g. for a table or Parquet."""
        out: dict[str, np.ndarray] = {}
        for i, name in enumerate(STATE_NAMES):
            out[f"final_{name}"] = self.final_states[:, i]
        out["status"] = self.status
        out["status_code"] = self.status_code
        out["t_end"] = self.t_end
        out["converged"] = self.converged
        out["peak_alpha"] = self.peak_alpha
        out["peak_torque"] = self.peak_torque
        out["int_tau2"] = self.int_tau2
        out["tv_tau"] = self.tv_tau
        for k, tol in enumerate(self.tolerances):
            out[tolerance_column("reach", tol)] = self.t_reach[:, k]
            out[tolerance_column("settle", tol)] = self.t_settle[:, k]
        out["t_reach_pose"] = self.t_reach_pose
        out["t_settle_pose"] = self.t_settle_pose
        out["final_pos_err"] = self.final_pos_err
        out["final_ang_err"] = self.final_ang_err
        if self.disarm is not None:
            out["disarm_t"] = self.disarm["t"]
            out["disarm_reason"] = self.disarm["reason"]
        return out

    def row(self, i: int) -> dict[str, Any]:
        """The metrics of run ``i`` as plain Python values (NaN → None)."""
        out: dict[str, Any] = {}
        for k, v in self.columns().items():
            if k.startswith("final_") and k[6:] in STATE_NAMES:
                continue
            x = v[i].item() if hasattr(v[i], "item") else v[i]
            out[k] = None if isinstance(x, float) and not math.isfinite(x) else x
        return out


class BatchInterrupted(KeyboardInterrupt):
    """Ctrl-C during a batch that ran in chunks (``progress``): the runs finished before it are
    kept in :attr:`partial`, a :class:`BatchResult` of the batch's first ``partial.n`` rows.
    A ``KeyboardInterrupt``, so that code which stops on Ctrl-C still does."""

    def __init__(self, partial: BatchResult, total: int) -> None:
        super().__init__(f"interrupted after {partial.n} of {total} runs (their results: .partial)")
        self.partial = partial
        self.total = total
