"""An absolute position fix (motion capture, UWB beacons, a camera and tags): its samples in the
plant, and its fusion on board with the EKF pipeline's odometry pose.

Plant side (:func:`fix_capture`, :func:`fix_deliver`): a sample of the true pose (x, y[, θ])
every fix period, with white noise, dropped with the dropout probability (one decision per
burst of ``burst`` samples: intermittent sight), an outlier with the outlier fraction (the
position moved by the outlier size in a uniformly random direction; the heading is not),
delivered ``latency`` seconds after its capture and stamped with its capture time.  Fix
state ``FS`` (:data:`NFS`): the sample in flight (pose, capture time, due time, 1 while in
flight) and the latest delivered (pose, capture time, number delivered so far).  Draws: the
run's sensor key at counters beyond :data:`FIX_BASE` (disjoint from the IMU's 2m + 1, 2m + 2),
sample m's noise ``state_noise(key, FIX_BASE + m)``, its outlier decision and direction the
uniforms 16 (FIX_BASE + m) + 8 and + 10, the dropout of burst b = ⌊m / burst⌋ the uniform
16 (FIX_BASE + b) + 9 (numbers ``state_noise`` leaves unused).

On board (:func:`fix_init`, :func:`fix_update`, after each sample of the EKF pipeline): the
EKF estimates the body (tilt, rates, wheel angles, gyro biases) and integrates the pose
(x, y, θ) by odometry; the fix corrects that pose.  A pose filter of its own keeps the state
(x, y, θ, s_d, s_θ, κ) — the pose and the odometry's systematic errors: a distance scale
s_d (true path = (1 + s_d) × odometry's), a heading scale s_θ and a curvature κ [1/m]
(true heading increment = (1 + s_θ) dθ + κ ds: an error of the track and of the wheel-diameter
ratio), with its 6×6 covariance.  Each sample it reads the odometry increment (ds, dθ) the
EKF pipeline made since the last sample, adds the scales' correction to the pose, propagates
the covariance (F = ∂ of that step; process noise per metre and per radian, and per second),
and stores the pose in a ring of the last :data:`NR` samples.  A fix (new when its count
grows) is compared with the pose of its capture time, interpolated in the ring: the
innovation ν = z − pose(t_c) against S = P_pose + R; a chi-square gate (2 degrees of freedom
for the position, 1 for the heading) rejects outliers; the update (the three scalar
measurements one at a time, exact for a diagonal R) is applied to the current state, and
the same correction to the ring's poses.  This is sound while the latency is short: the
measurement's Jacobian with respect to the current pose is then the identity up to the
motion since the capture (at most ``NR`` samples), and the covariance's growth over it is
small against R.  Without a new fix only the propagation runs.

Pose filter state ``FZ`` (:data:`NFZ`): the pose after the last sample (0..2), the scales
(3..5), the covariance (6..41, row-major), the fixes consumed, accepted and rejected
(42..44), the ring (45.., x, y, θ of sample k at 3 (k mod NR)).  Configuration ``FV``
(:data:`NFV`): indices ``FV_*``.
"""

import numpy as np

from .estimators import E_HEAD, Z_PX, Z_PY, Z_TH, Z_TH0, heading
from .laws import wrap_angle
from .onboard import K_EKF
from .realism import ring_slot, state_noise, uniform

#: counters of the fix's draws start here (the IMU's are 2m + 1, 2m + 2)
FIX_BASE = np.uint64(1 << 58)
U_OUT = np.uint64(8)
U_DROP = np.uint64(9)
U_DIR = np.uint64(10)
U16 = np.uint64(16)
# ---------------------------------------------------------------- configuration FV
FV_LAT = 0          # latency [s]
FV_NOISE = 1        # position noise std per axis [m]
FV_HNOISE = 2       # heading noise std [rad]
FV_HEAD = 3         # 1: the fix measures the heading
FV_DROP = 4         # dropout probability per burst
FV_OUT = 5          # outlier fraction
FV_OUTMAG = 6       # outlier size [m]
FV_T = 7            # the pipeline's period [s]
FV_RP = 8           # position variance the filter assumes [m²]
FV_RH = 9           # heading variance [rad²]
FV_GATE2 = 10       # chi-square gate, 2 degrees of freedom (position)
FV_GATE1 = 11       # ... 1 degree of freedom (heading)
FV_QP = 12          # position process noise per metre driven [m²/m]
FV_QH = 13          # heading process noise per radian turned [rad²/rad]
FV_QT = 14          # position process noise per second [m²/s]
FV_QTH = 15         # heading process noise per second [rad²/s]
FV_QS = 16          # scales' random walk [1/s]
FV_S0P = 17         # initial std of x, y [m]
FV_S0H = 18         # ... θ [rad]
FV_S0D = 19         # ... s_d
FV_S0T = 20         # ... s_θ
FV_S0K = 21         # ... κ [1/m]
NFV = 22
# ---------------------------------------------------------------- plant-side fix state FS
FS_PX, FS_PY, FS_PTH, FS_PTC, FS_PDUE, FS_PON = 0, 1, 2, 3, 4, 5
FS_X, FS_Y, FS_TH, FS_TC, FS_N = 6, 7, 8, 9, 10
NFS = 11
# ---------------------------------------------------------------- pose filter state FZ
FZ_SD = 3
FZ_P = 6
FZ_N = 42
FZ_ACC = 43
FZ_REJ = 44
FZ_R = 45
NR = 32             # ring of the last NR pipeline samples' poses (160 ms at 200 Hz)
NFZ = 45 + 3 * NR


# ===================================================================== plant side
def fix_start(x, y, th):
    """The fix state at the start: nothing in flight, nothing delivered."""
    z = 0.0 * x
    return [z, z, z, z, z, z, x, y, th, z, z]


def fix_capture(FS, t, x, y, th, key, cm, cb, FV):
    """A fix sample of the true pose (x, y, θ) at time ``t`` [s]: noise of draw ``cm``
    (FIX_BASE + the sample's number), the dropout of draw ``cb`` (FIX_BASE + its burst's
    number); kept, it is in flight until ``t`` + latency.  Returns the new fix state."""
    n = state_noise(key, cm)
    seen = uniform(key, cb * U16 + U_DROP) >= FV[FV_DROP]
    wild = uniform(key, cm * U16 + U_OUT) < FV[FV_OUT]
    a = 2.0 * np.pi * uniform(key, cm * U16 + U_DIR)
    zx = x + FV[FV_NOISE] * n[0] + np.where(wild, FV[FV_OUTMAG] * np.cos(a), 0.0)
    zy = y + FV[FV_NOISE] * n[1] + np.where(wild, FV[FV_OUTMAG] * np.sin(a), 0.0)
    zt = wrap_angle(th + FV[FV_HNOISE] * n[2])
    FSn = [0.0] * NFS
    for i in range(NFS):
        FSn[i] = FS[i]
    FSn[FS_PX] = np.where(seen, zx, FS[FS_PX])
    FSn[FS_PY] = np.where(seen, zy, FS[FS_PY])
    FSn[FS_PTH] = np.where(seen, zt, FS[FS_PTH])
    FSn[FS_PTC] = np.where(seen, t, FS[FS_PTC])
    FSn[FS_PDUE] = np.where(seen, t + FV[FV_LAT], FS[FS_PDUE])
    FSn[FS_PON] = np.where(seen, 1.0, FS[FS_PON])
    return FSn


def fix_deliver(FS, t, dt):
    """The sample in flight delivered once its due time has come (within half a step ``dt``)."""
    due = (FS[FS_PON] > 0.5) & (t >= FS[FS_PDUE] - 0.5 * dt)
    FSn = [0.0] * NFS
    for i in range(NFS):
        FSn[i] = FS[i]
    FSn[FS_X] = np.where(due, FS[FS_PX], FS[FS_X])
    FSn[FS_Y] = np.where(due, FS[FS_PY], FS[FS_Y])
    FSn[FS_TH] = np.where(due, FS[FS_PTH], FS[FS_TH])
    FSn[FS_TC] = np.where(due, FS[FS_PTC], FS[FS_TC])
    FSn[FS_N] = np.where(due, FS[FS_N] + 1.0, FS[FS_N])
    FSn[FS_PON] = np.where(due, 0.0, FS[FS_PON])
    return FSn


# ===================================================================== on board
def pipeline_pose(Z, P, E):
    """The EKF pipeline's pose (x, y, θ) in its state ``Z``: odometry's, or the gyro-aided heading."""
    th = np.where(E[E_HEAD] > 0.5, Z[Z_TH], heading(Z[Z_TH0], Z[4], Z[5], 0.0, P))
    return Z[Z_PX], Z[Z_PY], th


def fix_init(x, y, th, FV):
    """The pose filter's state at the start, from the pipeline's initial pose."""
    F = [0.0] * NFZ
    F[0] = x
    F[1] = y
    F[2] = th
    s0 = [FV[FV_S0P], FV[FV_S0P], FV[FV_S0H], FV[FV_S0D], FV[FV_S0T], FV[FV_S0K]]
    for i in range(6):
        F[FZ_P + 7 * i] = s0[i] * s0[i]
    for i in range(NR):
        F[FZ_R + 3 * i] = x
        F[FZ_R + 3 * i + 1] = y
        F[FZ_R + 3 * i + 2] = th
    return F


def pose_propagate(F, ds, dth, thm, FV):
    """The covariance (36, row-major) after one odometry increment (ds [m], dθ [rad] at the
    mean heading θm) with the scales of ``F``: F P Fᵀ + Q."""
    G = [0.0] * 36
    for i in range(6):
        G[7 * i] = 1.0
    c = np.cos(thm)
    s = np.sin(thm)
    G[2] = 0.0 - (1.0 + F[FZ_SD]) * ds * s
    G[3] = ds * c
    G[8] = (1.0 + F[FZ_SD]) * ds * c
    G[9] = ds * s
    G[16] = dth
    G[17] = ds
    GP = [0.0] * 36
    for i in range(6):
        for j in range(6):
            acc = 0.0
            for k in range(6):
                acc = acc + G[6 * i + k] * F[FZ_P + 6 * k + j]
            GP[6 * i + j] = acc
    Pn = [0.0] * 36
    for i in range(6):
        for j in range(i, 6):
            acc = 0.0
            for k in range(6):
                acc = acc + GP[6 * i + k] * G[6 * j + k]
            Pn[6 * i + j] = acc
            Pn[6 * j + i] = acc
    T = FV[FV_T]
    qp = FV[FV_QP] * np.abs(ds) + FV[FV_QT] * T
    qs = FV[FV_QS] * T
    q = [qp, qp, FV[FV_QH] * np.abs(dth) + FV[FV_QTH] * T, qs, qs, qs]
    for i in range(6):
        Pn[7 * i] = Pn[7 * i] + q[i]
    return Pn


def ring_pose(F, tc, k, per):
    """The pose at time ``tc`` [s], interpolated between the ring's samples (sample k the newest,
    ``per`` the period [s])."""
    j = tc / per
    j0 = np.minimum(np.floor(j), k)
    w = np.where(j0 >= k, 0.0, j - j0)
    s0 = ring_slot(j0, NR)
    s1 = ring_slot(j0 + 1.0, NR)
    x = 0.0 * tc
    y = 0.0 * tc
    th = 0.0 * tc
    for i in range(NR):
        wi = np.where(s0 == i, 1.0 - w, 0.0) + np.where(s1 == i, w, 0.0)
        x = x + wi * F[FZ_R + 3 * i]
        y = y + wi * F[FZ_R + 3 * i + 1]
        th = th + wi * F[FZ_R + 3 * i + 2]
    return x, y, th


def fix_nis(Pp, nx, ny, nth, FV):
    """The innovations' normalised squares: (position, 2 degrees of freedom; heading, 1)."""
    a = Pp[0] + FV[FV_RP]
    b = Pp[1]
    d = Pp[7] + FV[FV_RP]
    det = a * d - b * b
    nis = (d * nx * nx - 2.0 * b * nx * ny + a * ny * ny) / det
    nis_h = nth * nth / (Pp[14] + FV[FV_RH])
    return nis, nis_h


def pose_update(X, Pp, Nu, U, Rv):
    """The three scalar measurements (x, y, θ) of the pose one at a time: (X (6,), P (36,))
    updated where ``U`` (3 flags) is set; ``Nu`` the innovations at X."""
    Xn = [0.0] * 6
    Pn = [0.0] * 36
    for i in range(6):
        Xn[i] = X[i]
    for i in range(36):
        Pn[i] = Pp[i]
    PH = [0.0] * 6
    for m in range(3):
        y = Nu[m] - (Xn[m] - X[m])
        s = Pn[7 * m] + Rv[m]
        for i in range(6):
            PH[i] = Pn[6 * i + m]
        for i in range(6):
            Xn[i] = np.where(U[m] > 0.5, Xn[i] + PH[i] * y / s, Xn[i])
        for i in range(6):
            for j in range(6):
                Pn[6 * i + j] = np.where(U[m] > 0.5, Pn[6 * i + j] - PH[i] * PH[j] / s, Pn[6 * i + j])
    return Xn, Pn


def fix_update(Z, F, fx, fy, fth, ftc, fn, P, E, FV):
    """The pose filter one pipeline sample on (after the EKF pipeline's step, state ``Z``),
    with the latest delivered fix (fx, fy, fθ captured at ``ftc`` [s], ``fn`` the number
    delivered so far): (the pipeline's corrected x, y, θ_0, gyro-aided heading; the new
    pose filter state): the pipeline's pose becomes the filter's."""
    x, y, th = pipeline_pose(Z, P, E)
    dth = th - F[2]
    thm = F[2] + 0.5 * dth
    ds = (x - F[0]) * np.cos(thm) + (y - F[1]) * np.sin(thm)
    Pp = pose_propagate(F, ds, dth, thm, FV)
    # the filter's pose: the odometry's increment with the scales' correction
    X = [F[0] + (1.0 + F[FZ_SD]) * ds * np.cos(thm), F[1] + (1.0 + F[FZ_SD]) * ds * np.sin(thm),
         F[2] + (1.0 + F[FZ_SD + 1]) * dth + F[FZ_SD + 2] * ds, F[FZ_SD], F[FZ_SD + 1], F[FZ_SD + 2]]
    k = Z[K_EKF]
    T = FV[FV_T]
    slot = ring_slot(k, NR)
    Fn = [0.0] * NFZ
    for i in range(NFZ):
        Fn[i] = F[i]
    for i in range(NR):
        Fn[FZ_R + 3 * i] = np.where(slot == i, X[0], F[FZ_R + 3 * i])
        Fn[FZ_R + 3 * i + 1] = np.where(slot == i, X[1], F[FZ_R + 3 * i + 1])
        Fn[FZ_R + 3 * i + 2] = np.where(slot == i, X[2], F[FZ_R + 3 * i + 2])
    new = fn > F[FZ_N] + 0.5
    cx, cy, ct = ring_pose(Fn, ftc, k, T)
    Nu = [fx - cx, fy - cy, wrap_angle(fth - ct)]
    nis, nis_h = fix_nis(Pp, Nu[0], Nu[1], Nu[2], FV)
    up = new & (nis <= FV[FV_GATE2])
    uh = new & (FV[FV_HEAD] > 0.5) & (nis_h <= FV[FV_GATE1])
    U = [np.where(up, 1.0, 0.0), np.where(up, 1.0, 0.0), np.where(uh, 1.0, 0.0)]
    Rv = [FV[FV_RP], FV[FV_RP], FV[FV_RH]]
    Xn, Pn = pose_update(X, Pp, Nu, U, Rv)
    dx = Xn[0] - X[0]
    dy = Xn[1] - X[1]
    dt = Xn[2] - X[2]
    for i in range(NR):
        Fn[FZ_R + 3 * i] = Fn[FZ_R + 3 * i] + dx
        Fn[FZ_R + 3 * i + 1] = Fn[FZ_R + 3 * i + 1] + dy
        Fn[FZ_R + 3 * i + 2] = Fn[FZ_R + 3 * i + 2] + dt
    for i in range(6):
        Fn[i] = Xn[i]
    for i in range(36):
        Fn[FZ_P + i] = Pn[i]
    Fn[FZ_N] = np.where(new, fn, F[FZ_N])
    Fn[FZ_ACC] = np.where(up, F[FZ_ACC] + 1.0, F[FZ_ACC])
    Fn[FZ_REJ] = np.where(new & (nis > FV[FV_GATE2]), F[FZ_REJ] + 1.0, F[FZ_REJ])
    return Xn[0], Xn[1], Z[Z_TH0] + (Xn[2] - th), Z[Z_TH] + (Xn[2] - th), Fn
