"""The closed loop in NumPy: the reference path, vectorised over the rows of a batch.

:func:`run_rows` is the definition of one step of mipctl's closed loop; the compiled loop
(:mod:`mipctl.engine.block`) performs the same operations on a block of rows, and a test holds
the two equal.  At step k (t = k·dt), for every row still running:

0. **events** of the step (:mod:`mipctl.engine.events`: a push's velocity jump, a new goal
   into the law's parameters and the metrics), before anything else;
1. **control sample** (every ``hold`` steps; every step and every RK4 stage when
   ``hold = 0``, the continuous-time loop): the controller sees the state (plus sensor noise
   drawn for this sample), its internal state Z is initialised at the first sample, the torque
   is saturated; with a delay of ``nd`` steps, the command of the latest sample taken at or
   before step k − nd is applied (zero before the first; the delay ring of
   :func:`~mipctl._kernels.realism.delayed_slot`);
2. **record** every ``record_every`` steps: the state and the torque applied over the step;
3. **status and metrics** of the state at the step start: diverged (non-finite), fell
   (|α| ≥ π/2), converged (optional), or the horizon reached stop the row; tolerances, peaks,
   effort over the torques actually applied;
4. **RK4 step** of the plant (wheel friction optional), the torque held over the step, or
   the controller re-evaluated at the three later stages (continuous-time loop).

The plant is the kernel :func:`~mipctl._kernels.realism.derivative` (the ODE models, one
parameter vector per row), any object with a vectorised ``derivative(states, torques)``, or
a stepped engine (:func:`run_stepped`).  The controller is a kernel law (``law`` with its
parameter rows ``C``) or any vectorised callable ``(t, states (N, 7)) -> torques (N, 2)``.

The robot as built (``spec.robot``, :mod:`mipctl.engine.robot`) changes the step as follows:

0. **sensors**, before the control sample: at each IMU sample the readings of the true state
   and of the plant's accelerations under the duty applied over the step just ended (the left
   limit), with the run's biases and draws, then the bias walk; at each encoder sample the
   counts of the wheel angles (:mod:`mipctl._kernels.robot`);
   These kernels, and the pipeline's, run with the C library's elementary functions
   (:mod:`mipctl.engine.libm`): the same numbers as the exported C and the exact compiled
   build, bit for bit;
1. the control sample runs the **on-board pipeline** on the latest readings (estimator → law
   → duty; at step 0 it was initialised from the initial state and the counts, and applies
   zero duty for the first period): its duty cycles are the command (delay as above; no
   torque saturation — the motors limit the torque);
2. the torques recorded and measured are the **motor torques** at the step start;
4. the RK4 step integrates the plant, the wheel angles and (with inductance) the motor
   currents under the held duty (:func:`~mipctl._kernels.robot.robot_derivative`).
"""

from __future__ import annotations

import numpy as np

from .._kernels import laws as KL
from .._kernels import metrics as KM
from .._kernels import realism as KR
from .._kernels import robot as KRB
from ..integrators import rk4_step
from . import layout as B
from . import libm
from .events import apply_events
from .robot import last_disarm
from ..errors import ControllerOutputError

__all__ = ["run_rows", "run_stepped", "Outputs", "controller_of", "plant_derivative", "ControllerOutputError"]


class Outputs:
    """Raw results of a loop: ``final`` (N, 7), ``O`` (NOUT, N) (rows :mod:`.block` ``O_*``),
    ``reach``/``last`` (T, N) steps (−1: never), ``traj`` (N, R, 7) / ``ttrq`` (N, R, 2) or None,
    ``test`` (N, R, 10) the robot chain's samples (the on-board estimate (7), the duty applied
    (2), the safety machine's state) or None."""

    def __init__(self, final, O, reach, last, traj, ttrq, test=None):
        self.final, self.O, self.reach, self.last, self.traj, self.ttrq = final, O, reach, last, traj, ttrq
        self.test = test


def _cols(a):
    return tuple(a[:, i] for i in range(a.shape[1]))


class _Law:
    """A kernel law called on all rows at once (``C`` (nC, N), ``Z`` a tuple of NZ rows)."""

    def __init__(self, name, C):
        fn, init, _ = KL.LAWS[name]
        if name == "rl":   # the learned policy: its kernel with the shipped weights bound
            from ..controllers.rl import numpy_law

            self.fn, self.init = numpy_law()
        else:
            self.fn, self.init = getattr(KL, fn), getattr(KL, init)
        self.C = C
        self.Z = None

    def __call__(self, t, s, first):
        cols = _cols(s)
        t = np.full(s.shape[0], float(t))
        if first:
            self.Z = tuple(np.broadcast_to(z, t.shape) for z in self.init(t, *cols, self.C))
        out = self.fn(t, *cols, self.C, self.Z)
        self.Z = out[2:]
        return np.stack(np.broadcast_arrays(out[0], out[1]), axis=-1)


class _Callable:
    """A Python controller ``ctrl(t, states) -> torques``, output shape checked."""

    def __init__(self, ctrl, n, single):
        self.ctrl, self.n, self.single = ctrl, n, single

    def __call__(self, t, s, first):
        arg = s[0] if self.single else s   # one run: the state (7,), as the protocol says
        try:
            out = self.ctrl(t, arg)
        except Exception as exc:  # a user's controller: say when and where it failed
            where = ", ".join(f"{v:.4g}" for v in np.asarray(s[0], dtype=float))
            raise ControllerOutputError(f"controller raised at t = {t:g} (state [{where}]): "
                                        f"{type(exc).__name__}: {exc}".splitlines()[0]) from exc
        try:
            if out is None:
                raise TypeError
            u = np.asarray(out, dtype=float)
        except (TypeError, ValueError):
            raise ControllerOutputError(f"controller at t = {t:g}: returned {out!r:.60}, not torques "
                                        "(tau_r, tau_l)") from None
        if self.n == 1 and u.shape in ((2,), (1, 2)):
            return u.reshape(1, 2)
        if u.shape != (self.n, 2):
            raise ControllerOutputError(f"controller at t = {t:g}: must return torques of shape "
                                        f"{(self.n, 2) if self.n > 1 else (2,)}, got {u.shape}")
        return u


def _rows_of(values, n):
    """A kernel's tuple of results (scalars or rows) as an (len, n) array."""
    return np.stack([np.broadcast_to(np.asarray(v, dtype=float), (n,)) for v in values])


class _Onboard:
    """The on-board pipeline kernel of :mod:`mipctl._kernels.onboard` on all rows."""

    def __init__(self, rb, C, n):
        KO = libm.kernels().onboard
        self.init_fn = getattr(KO, f"init_{rb.estimator}")
        self.step_fn = getattr(KO, f"step_{rb.estimator}")
        self.rb, self.C, self.n = rb, C, n
        self.Z = self.F = None

    def init(self, s, cnt_r, cnt_l, cal):
        rb = self.rb
        self.Z = _rows_of(self.init_fn(*_cols(s), cnt_r, cnt_l, *cal, rb.PB, rb.SB, rb.EB, rb.SF, self.C, rb.W, rb.law),
                          self.n)
        if rb.FV is not None:   # the pose filter of the position fix
            KF = libm.kernels().fix
            self.F = _rows_of(KF.fix_init(*KF.pipeline_pose(self.Z, rb.PB, rb.EB), rb.FV), self.n)
        return self.Z[self.Z.shape[0] - B.NQ + B.Q_ST]

    def step(self, SS, FS=None):
        """(duty (N, 2), estimate (N, 7), the safety machine's state (N,)); no overrun in simulation;
        ``FS`` the position fix's state (with a fix)."""
        rb = self.rb
        out = self.step_fn(self.Z, *(SS[KRB.SS_IMU + i] for i in range(8)), SS[KRB.SS_VB], 0.0, rb.PB, rb.MB, rb.SB,
                           rb.EB, rb.SF, self.C, rb.W, rb.law)
        self.Z = _rows_of(out[0], self.n)
        if self.F is not None:   # the fix corrects the pipeline's pose
            KF = libm.kernels().fix
            fo = KF.fix_update(self.Z, self.F, *(FS[KF.FS_X + i] for i in range(5)), rb.PB, rb.EB, rb.FV)
            self.Z[[KF.Z_PX, KF.Z_PY, KF.Z_TH0, KF.Z_TH]] = _rows_of(fo[:4], self.n)
            self.F = _rows_of(fo[4], self.n)
        return _rows_of(out[1:3], self.n).T, _rows_of(out[5:12], self.n).T, _rows_of(out[12:13], self.n)[0]

    def disarm(self):
        """(sample number, reason code) of each row's last disarm."""
        return last_disarm(self.Z.T)


class _External:
    """An external on-board pipeline (one row), called with the same readings."""

    def __init__(self, pipe):
        self.pipe = pipe

    def init(self, s, cnt_r, cnt_l, cal):
        g0 = tuple(float(c[0]) for c in cal[:3])   # (given only with a start-up calibration: the protocol's reset)
        a0 = tuple(float(c[0]) for c in cal[3:])
        self.pipe.reset(np.asarray(s[0], dtype=float), (float(cnt_r[0]), float(cnt_l[0])),
                        **({"gyro0": g0, "accel0": a0} if any(g0) else {}))
        self.k, self.prev, self.dis = 0, np.nan, (np.array([-1.0]), np.array([0.0]))
        Z = getattr(self.pipe, "Z", None)   # (the protocol has no state: NaN unless it shows one)
        return np.array([np.nan]) if Z is None else np.asarray(Z, dtype=float).reshape(-1)[-B.NQ + B.Q_ST:][:1]

    def step(self, SS, FS=None):
        out = self.pipe.step([float(SS[KRB.SS_IMU + i][0]) for i in range(8)], float(SS[KRB.SS_VB][0]))
        self.k += 1
        st, why = float(getattr(out, "state", np.nan)), float(getattr(out, "reason", 0.0))
        if st == 0.0 and not self.prev == 0.0 and why != 0.0:   # a disarm at this sample
            self.dis = (np.array([float(self.k)]), np.array([why]))
        self.prev = st
        return (np.asarray(out.duty, dtype=float).reshape(1, 2), np.asarray(out.estimate, dtype=float).reshape(1, 7),
                np.array([st]))

    def disarm(self):
        return self.dis


def _robot_deriv(spec, y, duty):
    """The robot's plant (N, 11) under the duty cycles: derivative (N, 11), motor torques (N, 2) and the
    battery's terminal voltage (N,)."""
    rb = spec.robot
    fv, fc, fs = spec.friction if spec.friction is not None else (0.0, 0.0, 1.0)
    K = libm.kernels().robot
    k = (K.geared_derivative if rb.backlash else K.robot_derivative)(*_cols(y), duty[:, 0], duty[:, 1], rb.vbat,
                                                                     spec.QP.T, rb.MT, rb.IP, spec.extra, fv, fc,
                                                                     fs, 1.0 if rb.inductive else 0.0)
    n = y.shape[0]
    return _rows_of(k[:11], n).T, _rows_of(k[11:13], n).T, _rows_of(k[13:14], n)[0]


def controller_of(spec, n, C=None):
    """The controller of ``spec`` on ``n`` rows (a kernel law on the parameter rows ``C`` (N, nC),
    ``spec.C`` by default, or the Python callable)."""
    C = spec.C if C is None else C
    return _Law(spec.law, C.T) if spec.law is not None else _Callable(spec.controller, n, spec.single)


def plant_derivative(spec, y, tau):
    """ẏ for the rows ``y`` under ``tau``: the kernel (optionally with friction) or the plant object."""
    if spec.plant_fn is not None:
        return np.asarray(spec.plant_fn(y, tau), dtype=float)
    P = spec.QP.T
    cols = _cols(y)
    if spec.friction is not None:
        fv, fc, fs = spec.friction
        k = KR.derivative_friction(*cols, tau[:, 0], tau[:, 1], P, spec.extra, fv, fc, fs)
    else:
        k = KR.derivative(*cols, tau[:, 0], tau[:, 1], P, spec.extra)
    return np.stack(np.broadcast_arrays(*k), axis=-1)


def run_rows(spec, report=None) -> Outputs:
    """The closed loop of ``spec`` (:class:`mipctl.engine.spec.LoopSpec`) on all rows at once;
    ``report(k)``, if given, is told after each step how many of the n_steps + 1 are done."""
    with np.errstate(all="ignore"):  # rows that stopped are still evaluated; their values are unused
        return _run(spec, advance=None, report=report)


def run_stepped(spec, plant, report=None) -> Outputs:
    """The closed loop on a stepped plant (``reset(state)``, ``step(torque, dt)``,
    ``state()``, ``diverged``; one row): the plant replaces the RK4 step; the controller is
    sampled and held over each ``dt`` (``hold = 0`` samples it every step)."""
    plant.reset(spec.X[0])

    def advance(S, tau):
        plant.step(tau[0], spec.dt)
        s = np.asarray(plant.state(), dtype=float).reshape(1, 7)
        if getattr(plant, "diverged", False):
            s = np.full((1, 7), np.nan)  # the engine flagged a bad state (MuJoCo resets silently)
        return s

    with np.errstate(all="ignore"):
        return _run(spec, advance=advance, report=report)


def _blank_outputs(spec, n: int):
    """The outputs before the first step: metrics O, tolerance steps (-1: none yet), the recorded
    samples (NaN until recorded; None when not recording)."""
    ntol = spec.tol2.shape[0]
    O = np.zeros((B.NOUT, n))
    O[B.O_REACH_POSE] = O[B.O_LAST_POSE] = O[B.O_DIS_K] = -1.0
    reach = np.full((ntol, n), -1.0)
    last = np.full((ntol, n), -1.0)
    traj = ttrq = test = None
    if spec.record:
        R = spec.n_steps // spec.record_every + 1
        traj = np.full((n, R, 7), np.nan)
        ttrq = np.full((n, R, 2), np.nan)
        if spec.robot is not None:
            test = np.full((n, R, B.NREC_ROBOT), np.nan)
    return O, reach, last, traj, ttrq, test


def _bookkeeping(spec, S, trq, G, alive, step: int, prev, O, reach, last):
    """Status and metrics of the state at the step start (:func:`mipctl._kernels.metrics.status_step`,
    ``O``, ``reach`` and ``last`` updated in place): (the rows that take the step, the torques
    applied now, the previous torques of the next step)."""
    fstep = float(step)
    cfg = (spec.conv_tol >= 0.0, spec.conv_pos, spec.conv_tol, spec.pose_tol[0], spec.pose_tol[1], spec.dt,
           spec.away[0], spec.away[1])
    m = (O[B.O_STATUS], O[B.O_TE], O[B.O_CONV], O[B.O_PEAK_A], O[B.O_PEAK_T], O[B.O_INT_T2], O[B.O_TV_R],
         O[B.O_TV_L], prev[:, 0], prev[:, 1], O[B.O_REACH_POSE], O[B.O_LAST_POSE])
    go, d2, m = KM.status_step(_cols(S), trq[:, 0], trq[:, 1], (G[:, 0], G[:, 1], G[:, 2]), alive, step == 0,
                               step == spec.n_steps, cfg, fstep, m)
    for i in range(8):
        O[i] = m[i]
    O[B.O_REACH_POSE], O[B.O_LAST_POSE] = m[10], m[11]
    for k in range(spec.tol2.shape[0]):
        reach[k], last[k] = KM.tolerance_step(d2, spec.tol2[k], alive, fstep, reach[k], last[k])
    return go, np.stack([m[8], m[9]], axis=-1)


def _robot_start(spec, S, Cw, n: int):
    """The robot at the start: auxiliary plant states (φ_r, φ_l from α(0): zero counts; no
    current), its kernels (the C library's elementary functions, see :mod:`.libm`), the sensor
    state, the pipeline started from the initial state and counts, its safety state, the
    position fix's state (None without one)."""
    rb = spec.robot
    A = np.zeros((n, KRB.NAUX))
    A[:, 0] = A[:, 1] = S[:, 3]
    LK = libm.kernels().robot
    SS = _rows_of(LK.sensors_start(A[:, 0], A[:, 1], S[:, 3], spec.keys, np.zeros(n, dtype=np.uint64), rb.ST, rb.IP,
                                   rb.vbat, rb.PB[7]), n)
    pipe = _Onboard(rb, Cw.T, n) if rb.pipeline is None else _External(rb.pipeline)
    saf = pipe.init(S, SS[KRB.SS_CNT], SS[KRB.SS_CNT + 1], [SS[KRB.SS_CAL + i] for i in range(3)]
                    + [SS[KRB.SS_CAL_A], SS[KRB.SS_CAL_A + 1]])
    FS = _rows_of(libm.kernels().fix.fix_start(S[:, 0], S[:, 1], S[:, 2]), n) if rb.FV is not None else None
    return A, LK, SS, pipe, saf, FS


def _fix_sample(rb, FS, S, keys, step: int, dt: float):
    """The position fix's state after this step's sample (every ``fix_hold`` steps) and delivery
    (None without a fix)."""
    if FS is None:
        return None
    KF = libm.kernels().fix
    n = S.shape[0]
    if step % rb.fix_hold == 0:
        m = step // rb.fix_hold
        cm = np.full(n, KF.FIX_BASE + np.uint64(m), dtype=np.uint64)
        cb = np.full(n, KF.FIX_BASE + np.uint64(m // rb.fix_burst), dtype=np.uint64)
        FS = _rows_of(KF.fix_capture(FS, step * dt, S[:, 0], S[:, 1], S[:, 2], keys, cm, cb, rb.FV), n)
    return _rows_of(KF.fix_deliver(FS, step * dt, dt), n)


def _command(spec, ctrl, S, t: float, first: bool, sample: int):
    """The controller's torques at a control sample, on the state it sees (with the run's noise
    of sample ``sample``), saturated."""
    seen = S
    if spec.noise is not None:
        nz = KR.state_noise(spec.keys, np.full(S.shape[0], sample, dtype=np.uint64))
        seen = np.stack([S[:, i] + spec.noise[i] * nz[i] for i in range(7)], axis=-1)
    return KR.saturate(ctrl(t, seen, first), spec.limit)


def _record(r: int, alive, *pairs) -> None:
    """Sample ``r`` of the rows still running: each (recorded array, value now) pair (the robot's:
    the estimate, the duty applied, the safety machine's state; None without the robot)."""
    for arr, val in pairs:
        if arr is not None:
            arr[alive, r] = val[alive]


def _run(spec, advance, report=None) -> Outputs:
    n = spec.X.shape[0]
    S = spec.X.copy()
    rb = spec.robot
    EV = spec.events
    # with events the law's parameters and the metrics' goals change during the run: copies
    Cw = spec.C.copy() if EV is not None and spec.C is not None else spec.C
    G = spec.G.copy() if EV is not None else spec.G
    ctrl = controller_of(spec, n, Cw) if rb is None else None
    O, reach, last, traj, ttrq, test = _blank_outputs(spec, n)
    alive = np.ones(n, dtype=bool)
    tau = np.zeros((n, 2))
    prev = np.zeros((n, 2))
    ring = np.zeros((max(spec.cap, 1), n, 2))
    dt, hold, nd, limit, keys = spec.dt, spec.hold, spec.n_delay, spec.limit, spec.keys
    cont = hold == 0
    sample = 0
    if rb is not None:
        A, LK, SS, pipe, saf, FS = _robot_start(spec, S, Cw, n)
        est, dprev = S.copy(), np.zeros((n, 2))
        m_imu = 0
        g = spec.QP[:, 7]
    for step in range(spec.n_steps + 1):
        if report is not None and step:
            report(step)
        t = step * dt
        if EV is not None:   # ---- the events of this step (a push, a new goal), before anything else
            apply_events(EV, step, S, Cw, G, alive, spec.QP, spec.law)
        if rb is not None:   # ---- the sensors' samples (before the control sample)
            if step % rb.imu_hold == 0:
                k, _, vb = _robot_deriv(spec, np.hstack([S, A]), dprev)
                cw = np.full(n, 2 * m_imu + 1, dtype=np.uint64)
                SS = _rows_of(LK.imu_read(SS, S[:, 3], S[:, 4], S[:, 5], S[:, 6], k[:, 4], k[:, 5], k[:, 6], vb,
                                          keys, cw, cw + np.uint64(1), rb.ST, rb.IP, g), n)
                m_imu += 1
            if step % rb.enc_hold == 0:
                SS = _rows_of(LK.encoders_read(SS, A[:, 0], A[:, 1], S[:, 3], rb.ST, rb.IP), n)
            FS = _fix_sample(rb, FS, S, keys, step, dt)
        if cont or step % hold == 0:
            if rb is not None:   # the on-board pipeline on the readings (zero duty until its first step)
                cmd = np.zeros((n, 2))
                if step > 0:
                    cmd, est, saf = pipe.step(SS, FS)
            else:
                cmd = _command(spec, ctrl, S, t, step == 0, sample)
            if nd > 0:
                ring[int(KR.ring_slot(sample, spec.cap))] = cmd
            else:
                tau = cmd
            sample += 1
        if nd > 0:   # the delay ring (its definition: _kernels.realism.delayed_slot)
            slot, arrived = KR.delayed_slot(step, nd, hold, spec.cap)
            tau = ring[int(slot)] if arrived else np.zeros((n, 2))
        trq = tau
        if rb is not None:   # the motor torques at the step start
            _, trq, _ = _robot_deriv(spec, np.hstack([S, A]), tau)
        if spec.record and step % spec.record_every == 0:
            _record(step // spec.record_every, alive, (traj, S), (ttrq, trq),
                    (test, None if test is None else np.hstack([est, tau, saf[:, None]])))
        # ---- status and metrics of the state at the step start
        alive, prev = _bookkeeping(spec, S, trq, G, alive, step, prev, O, reach, last)
        if not alive.any():
            break
        # ---- the step
        if advance is not None:
            S = advance(S, tau)
            continue
        if rb is not None:   # plant and auxiliary states under the held duty
            Y = rk4_step(lambda y, u: _robot_deriv(spec, y, u)[0], np.hstack([S, A]), tau, dt)
            Y = np.where(alive[:, None], Y, np.hstack([S, A]))
            S, A = Y[:, :7].copy(), Y[:, 7:].copy()
            dprev = tau
            continue
        command = (lambda tt, y: KR.saturate(ctrl(tt, y, False), limit)) if cont else None
        S = np.where(alive[:, None], rk4_step(lambda y, u: plant_derivative(spec, y, u), S, tau, dt, command, t), S)
    if report is not None:
        report(spec.n_steps + 1)
    if rb is not None:
        O[B.O_DIS_K], O[B.O_DIS_WHY] = pipe.disarm()
    return Outputs(S, O, reach, last, traj, ttrq, test)
