"""The arguments of the compiled loop's kernels, made in one place, and the choice of kernel.

Every kernel of a compiled loop (``rows``, ``serial``, ``parallel``: ``row.run_rows``,
``block.run_serial``, ``block.run_parallel``) takes the seventeen arrays of :class:`KernelArgs`,
in that order.  :meth:`KernelArgs.from_spec` makes them from a
:class:`~mipctl.engine.spec.LoopSpec` (single runs, batches, the environment's
:class:`~mipctl.engine.stepper.Stepper`), :meth:`KernelArgs.blank` the two-row problem that
compiles a kernel (:func:`mipctl.engine.compiled.prepare`); :func:`choose_kernel` picks the
kernel for a number of rows.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from . import layout as B
from .robot import robot_vector

__all__ = ["KernelArgs", "configuration", "choose_kernel", "kernels_to_load"]


def _c(a: np.ndarray) -> np.ndarray:
    # C-contiguous and writeable (a read-only array would be another signature: another compile)
    return np.require(a, requirements=["C", "W"])


class KernelArgs(NamedTuple):
    """The arrays a kernel of the compiled loop takes (N rows, T tolerances, R recorded samples)."""

    X: np.ndarray      #: (7, N) initial states
    QC: np.ndarray     #: (NC, N) law parameters (the loop's goal pass writes cos θ_d, sin θ_d into it)
    QP: np.ndarray     #: (10, N) plant parameters (11 with the robot chain: the wheel-diameter ratio)
    G: np.ndarray      #: (3, N) goals of the metrics
    keys: np.ndarray   #: (N,) uint64 keys of the noise (or of the robot's sensors)
    tol2: np.ndarray   #: (T,) squared position tolerances
    cfg: np.ndarray    #: (NCFG,) the float configuration (``layout.F_*``)
    icfg: np.ndarray   #: (NICFG,) the integer configuration (``layout.I_*``)
    RV: np.ndarray     #: (NRV,) the robot chain's vector (zeros without one)
    EV: np.ndarray     #: (N, K, NEV) the events' table (``engine/events.py``; K = 0: none); goals written into QC
    F: np.ndarray      #: out (7, N): the state where each run stopped
    O: np.ndarray      #: out (NOUT, N): status and metrics (``layout.O_*``)
    RE: np.ndarray     #: out (T, N): first step inside each tolerance (-1: never)
    LA: np.ndarray     #: out (T, N): last step outside each tolerance
    TRAJ: np.ndarray   #: out (N, R, 7): the recorded states ((0, 0, 7) when not recording)
    TTRQ: np.ndarray   #: out (N, R, 2): the recorded torques
    TEST: np.ndarray   #: out (N, R, 10): the robot chain's estimate (7), duty (2), safety state ((0, 0, 7) without)

    @classmethod
    def from_spec(cls, spec) -> KernelArgs:
        """The arguments of the loop ``spec`` (a :class:`~mipctl.engine.spec.LoopSpec`; fresh
        arrays, ``spec`` is not changed)."""
        n = spec.n
        rb = spec.robot
        cfg, icfg = configuration(
            dt=spec.dt, limit=spec.limit, extra=spec.extra, friction=spec.friction, conv_pos=spec.conv_pos,
            conv_tol=spec.conv_tol, pose_tol=spec.pose_tol, away=spec.away, noise=spec.noise, n_steps=spec.n_steps,
            hold=spec.hold, n_delay=spec.n_delay, cap=spec.cap, record_every=spec.record_every, record=spec.record,
            imu_hold=rb.imu_hold if rb is not None else 1, enc_hold=rb.enc_hold if rb is not None else 1)
        T = len(spec.tolerances)
        if spec.record:   # (the samples after a run stopped are set to NaN afterwards: loop._nan_tails)
            R = spec.n_steps // spec.record_every + 1
            TRAJ, TTRQ = np.empty((n, R, 7)), np.empty((n, R, 2))
        else:
            TRAJ, TTRQ = np.empty((0, 0, 7)), np.empty((0, 0, 2))
        TEST = (np.full(TRAJ.shape[:2] + (B.NREC_ROBOT,), np.nan) if rb is not None and spec.record
                else np.empty((0, 0, 7)))
        return cls(_c(spec.X.T), np.array(spec.C.T, order="C"), _c(spec.QP.T), _c(spec.G.T), _c(spec.keys),
                   _c(spec.tol2), cfg, icfg, robot_vector(rb) if rb is not None else np.zeros(B.NRV),
                   np.zeros((n, 0, B.NEV)) if spec.events is None else _c(spec.events.copy()), np.empty((7, n)),
                   np.empty((B.NOUT, n)), np.empty((T, n)), np.empty((T, n)), TRAJ, TTRQ, TEST)

    @classmethod
    def blank(cls, n: int = 2) -> KernelArgs:
        """``n`` rows at rest, one step: what compiles (or loads) a kernel for the types of
        every real call (:func:`mipctl.engine.compiled.prepare`)."""
        cfg, icfg = configuration(dt=1e-3, limit=np.inf, extra=0.0, friction=None, conv_pos=0.0, conv_tol=-1.0,
                                  pose_tol=(0.0, 0.0), away=(np.inf, np.inf), noise=None, n_steps=1, hold=1,
                                  n_delay=0, cap=0, record_every=1, record=False, imu_hold=1, enc_hold=1)
        rv = np.ones(B.NRV)
        rv[B.RV_IND] = 0.0
        T = np.empty((0, 0, 7))
        return cls(np.zeros((7, n)), np.zeros((B.NC, n)), np.ones((B.NPR, n)), np.zeros((3, n)),   # (11: the robot's)
                   np.zeros(n, dtype=np.uint64), np.array([1e-4]), cfg, icfg, rv, np.zeros((n, 0, B.NEV)),
                   np.empty((7, n)), np.empty((B.NOUT, n)), np.empty((1, n)), np.empty((1, n)), T, np.empty((0, 0, 2)),
                   T.copy())

    def rows(self, a: int, b: int) -> KernelArgs:
        """The arguments of rows ``a`` to ``b - 1`` (copies of the inputs, fresh outputs, views of
        the recorded samples): a chunk of a batch."""
        k = b - a
        return self._replace(X=_c(self.X[:, a:b]), QC=_c(self.QC[:, a:b]), QP=_c(self.QP[:, a:b]),
                             G=_c(self.G[:, a:b]), keys=_c(self.keys[a:b]), EV=_c(self.EV[a:b]), F=np.empty((7, k)),
                             O=np.empty((self.O.shape[0], k)), RE=np.empty((self.RE.shape[0], k)),
                             LA=np.empty((self.LA.shape[0], k)),
                             **{f: getattr(self, f)[a:b] if getattr(self, f).shape[0] else getattr(self, f)
                                for f in ("TRAJ", "TTRQ", "TEST")})

    def store(self, part: KernelArgs, a: int, b: int) -> None:
        """The outputs of the chunk ``part`` (rows ``a`` to ``b - 1``) into these."""
        for f in ("F", "O", "RE", "LA"):
            getattr(self, f)[:, a:b] = getattr(part, f)


def configuration(*, dt, limit, extra, friction, conv_pos, conv_tol, pose_tol, away, noise, n_steps, hold, n_delay, cap,
                  record_every, record, imu_hold, enc_hold) -> tuple[np.ndarray, np.ndarray]:
    """The float and integer configuration vectors (``layout.F_*``, ``layout.I_*``)."""
    cfg = np.zeros(B.NCFG)
    cfg[B.F_DT] = dt
    cfg[B.F_LIMIT] = limit
    cfg[B.F_EXTRA] = extra
    cfg[B.F_FV], cfg[B.F_FC], cfg[B.F_FS] = friction if friction is not None else (0.0, 0.0, 1.0)
    cfg[B.F_CONV_POS] = conv_pos
    cfg[B.F_CONV_TOL] = conv_tol
    cfg[B.F_POSE_POS], cfg[B.F_POSE_ANG] = pose_tol
    cfg[B.F_AWAY_D2], cfg[B.F_AWAY_V] = away
    if noise is not None:
        cfg[B.F_STD:B.F_STD + 7] = noise
    icfg = np.zeros(B.NICFG, dtype=np.int64)
    icfg[B.I_NSTEPS] = n_steps
    icfg[B.I_HOLD] = hold
    icfg[B.I_NDELAY] = n_delay
    icfg[B.I_CAP] = cap
    icfg[B.I_REC_EVERY] = record_every
    icfg[B.I_RECORD] = int(record)
    icfg[B.I_CONV] = int(conv_tol >= 0.0)
    icfg[B.I_NOISE] = int(noise is not None)
    icfg[B.I_FRICTION] = int(friction is not None)
    icfg[B.I_IMU_HOLD] = imu_hold
    icfg[B.I_ENC_HOLD] = enc_hold
    return cfg, icfg


def choose_kernel(rows: int, n_steps: int, threads: int | None = None, fused: bool = False) -> str:
    """The kernel for ``rows`` runs of ``n_steps``: ``"rows"`` when ``fused`` (one run: latency;
    a few rows of the environment), else SIMD blocks, on threads only for enough work
    (:data:`~mipctl.engine.layout.PARALLEL_MIN_WORK`) and more than one block."""
    if fused:
        return "rows"
    small = rows <= B.BLOCK or rows * n_steps < B.PARALLEL_MIN_WORK
    return "serial" if (small or threads == 1) else "parallel"


def kernels_to_load(kernel: str) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """The kernels a call of ``kernel`` prepares: (those compiled or loaded now, those loaded too
    when the compile cache already holds them).  A batch loads the serial and the threaded kernel
    together once both are cached, so that a later call of the other size pays nothing; it never
    compiles the one it does not run (a process of small batches compiles no threaded kernel)."""
    if kernel == "rows":
        return ("rows",), ()
    return (kernel,), (("parallel",) if kernel == "serial" else ("serial",))
