"""Sensor models of the robot as built: a chassis IMU and two wheel encoders.

Frames (those of :mod:`mipctl.derivation`): ``N`` inertial (Z up); ``A`` the vehicle frame,
``N`` turned by the heading θ about Z (A.x forward, A.y along the axle to the left);
``B`` the chassis, ``A`` turned by the pitch α about A.y (B.z up the pendulum; α > 0 leans
forward).  The IMU's axes are those of ``B``; it sits at ``r = (rx, ry, rz)`` in ``B`` from the
axle midpoint O (forward offset, lateral offset to the left, height along the chassis).

Kinematics (derived in ``docs/robot.md``, checked against ``sympy.physics.mechanics`` in
``tests/test_sensors.py``), with s = sin α, c = cos α and the components in ``B``::

    ω   = θ̇ Z + α̇ A.y                   = (−θ̇ s, α̇, θ̇ c)
    ω̇   = θ̈ Z + α̈ A.y − α̇ θ̇ A.x          = (−θ̈ s − α̇ θ̇ c, α̈, θ̈ c − α̇ θ̇ s)
    a_O = v̇ A.x + v θ̇ A.y                 = (v̇ c, v θ̇, v̇ s)
    a_P = a_O + ω̇ × r + ω × (ω × r)
    f   = a_P − g⃗ = a_P + g Z               (specific force: what an accelerometer reads)

(A.x = (c, 0, s) and Z = A.z = (−s, 0, c) in ``B``; O moves at v A.x, no side-slip.)

Wheel angles: the absolute angles φ_r, φ_l of the wheels (about A.y, from the vertical) are
auxiliary states of the plant, with φ̇_r = (v + bθ̇)/R_r, φ̇_l = (v − bθ̇)/R_l (rolling
without slip; :func:`wheel_angle_rates`; the radii R_r, R_l of the wheel-diameter ratio E_d,
:func:`wheel_factors`).  An encoder on the motor shaft sees the wheel turn relative
to the chassis, φ − α; the counts are that angle quantised to ``cpr`` counts per wheel turn,
times a polarity ±1 (mirror-mounted motors count backwards).

Randomness: every kernel here is deterministic; the white noise and the bias random walk
take standard-normal draws ``n*`` as inputs (the simulator owns the seeded generator).

Sensor vector ``S`` (built by :meth:`mipctl.sensors.Sensors.as_array`); indices below.
"""

import numpy as np

from .motors import wheel_speeds

TWO_PI = 2.0 * np.pi

# ---------------------------------------------------------------- layout of S
S_RX = 0            # IMU position in B [m]: forward
S_RY = 1            # ... lateral (to the left)
S_RZ = 2            # ... height along the chassis axis above the axle
S_G_ND = 3          # gyro white-noise density [rad/s/√Hz]
S_G_RW = 4          # gyro bias random walk [rad/s/√s]
S_G_LSB = 5         # gyro resolution [rad/s per count]
S_A_ND = 6          # accelerometer white-noise density [m/s²/√Hz]
S_A_RW = 7          # accelerometer bias random walk [m/s²/√s]
S_A_LSB = 8         # accelerometer resolution [m/s² per count]
S_CMAX = 9          # ADC counts at positive full scale + 1 (2**15 for 16 bits)
S_T_IMU = 10        # IMU sample period [s]
S_CPR = 11          # encoder counts per wheel revolution
S_POL_R = 12        # encoder polarity, right (+1 or −1)
S_POL_L = 13        # encoder polarity, left
S_BG = 14           # 14..16 gyro constant bias, mean [rad/s]
S_BG_STD = 17       # std of the gyro constant bias drawn per run [rad/s]
S_BA = 18           # 18..20 accelerometer constant bias, mean [m/s²]
S_BA_STD = 21       # std of the accelerometer constant bias drawn per run [m/s²]
NS = 22
#: index of the wheel-diameter ratio E_d in the robot chain's parameter vector P (11 entries)
P_ED = 10


def body_rates(al, ald, thd):
    """Angular velocity of the chassis in its own axes: (−θ̇ sin α, α̇, θ̇ cos α) [rad/s]."""
    return -thd * np.sin(al), ald, thd * np.cos(al)


def specific_force(al, ald, v, thd, aldd, vd, thdd, rx, ry, rz, g):
    """Specific force a_P − g⃗ at the point r = (rx, ry, rz) of the chassis, in the chassis
    axes [m/s²]: the translational acceleration of the axle, the tangential ω̇ × r and the
    centripetal ω × (ω × r) terms, and gravity.  ``(vd, aldd, thdd)`` are v̇, α̈, θ̈ (from
    :func:`mipctl._kernels.accelerations`)."""
    s = np.sin(al)
    c = np.cos(al)
    wx = -thd * s
    wy = ald
    wz = thd * c
    dwx = -thdd * s - ald * thd * c
    dwy = aldd
    dwz = thdd * c - ald * thd * s
    # ω × r
    ux = wy * rz - wz * ry
    uy = wz * rx - wx * rz
    uz = wx * ry - wy * rx
    # a_O + ω̇ × r + ω × (ω × r) + g Z
    fx = vd * c + (dwy * rz - dwz * ry) + (wy * uz - wz * uy) - g * s
    fy = v * thd + (dwz * rx - dwx * rz) + (wz * ux - wx * uz)
    fz = vd * s + (dwx * ry - dwy * rx) + (wx * uy - wy * ux) + g * c
    return fx, fy, fz


def wheel_factors(P):
    """(k_r, k_l) = (2E_d/(1 + E_d), 2/(1 + E_d)): the wheel radii over their mean R = P[5],
    R_r = k_r R, R_l = k_l R, from the wheel-diameter ratio E_d = D_R/D_L = P[10] of the robot
    chain's parameter vector (:meth:`mipctl.Params.as_array` with ``wheels=True``); both are
    exactly 1 for E_d = 1."""
    e = P[P_ED]
    return 2.0 * e / (1.0 + e), 2.0 / (1.0 + e)


def wheel_angle_rates(v, thd, P):
    """(φ̇_r, φ̇_l) = ((v + bθ̇)/R_r, (v − bθ̇)/R_l) with b = P[6] and the wheel radii R_r, R_l
    of :func:`wheel_factors`: the derivative of the auxiliary plant state (φ_r, φ_l), the
    absolute wheel angles about the axle [rad/s] (a wheel of radius R_i turning at φ̇_i moves
    its contact point at R_i φ̇_i).  Equal wheels (E_d = 1) select the one-radius formula
    (v ± bθ̇)/R: the same operations as before the radii were split, so that every build
    (fast-math contraction and reciprocals included) gives the numbers it gave."""
    kr, kl = wheel_factors(P)
    one = P[P_ED] == 1.0
    a = v + P[6] * thd
    d = v - P[6] * thd
    return np.where(one, a / P[5], a / (P[5] * kr)), np.where(one, d / P[5], d / (P[5] * kl))


def wheel_rates(ald, v, thd, P):
    """Speeds of the right and left wheel relative to the chassis, (v ± bθ̇)/R_i − α̇ [rad/s]:
    :func:`wheel_angle_rates` less the pitch rate (with equal wheels the one-radius
    :func:`mipctl._kernels.motors.wheel_speeds` itself)."""
    wr, wl = wheel_speeds(ald, v, thd, P)
    pr, pl = wheel_angle_rates(v, thd, P)
    one = P[P_ED] == 1.0
    return np.where(one, wr, pr - ald), np.where(one, wl, pl - ald)


def ground_torques(tau_r, tau_l, P):
    """The wheel torques (τ_r, τ_l) as the torques at the mean radius R that push the ground as
    they do: a wheel of radius R_i = k_i R pushes with τ_i/R_i = (τ_i/k_i)/R (what the model's
    :func:`~mipctl._kernels.dynamics.accelerations` takes); with equal wheels the torques
    themselves.  The model's reaction on the body then reads Σ τ_i/k_i instead of Σ τ_i: off by
    (E_d − 1)(τ_l − τ_r)/2 to first order (``docs/robot.md``)."""
    kr, kl = wheel_factors(P)
    one = P[P_ED] == 1.0
    return np.where(one, tau_r, tau_r / kr), np.where(one, tau_l, tau_l / kl)


def quantise(x, lsb, cmax):
    """An ADC reading: ``x`` rounded to a multiple of ``lsb`` and clipped to the signed range
    [−cmax, cmax − 1] counts (two's complement)."""
    q = np.floor(x / lsb + 0.5)
    q = np.minimum(np.maximum(q, -cmax), cmax - 1.0)
    return q * lsb


def encoder_counts(phi_r, phi_l, al, S):
    """Encoder counts as the counter holds them (floats): round(polarity · (φ − α) · cpr / 2π).

    The counter is zero where the wheel angle relative to the chassis is zero; start the
    plant's wheel angles at φ = α to have zero counts at the start."""
    k = S[S_CPR] / TWO_PI
    return np.floor(S[S_POL_R] * (phi_r - al) * k + 0.5), np.floor(S[S_POL_L] * (phi_l - al) * k + 0.5)


def encoder_angles(cnt_r, cnt_l, S):
    """Wheel angles relative to the chassis [rad] from encoder counts (inverse of the scale
    and polarity of :func:`encoder_counts`)."""
    k = TWO_PI / S[S_CPR]
    return S[S_POL_R] * cnt_r * k, S[S_POL_L] * cnt_l * k


def imu_noise_std(S):
    """Per-sample standard deviations of the white noise (gyro, accelerometer): density ×
    √(f_s / 2), i.e. white noise band-limited to the Nyquist frequency of the IMU's sample
    rate (the MPU-6050's "total RMS noise" is density × √bandwidth)."""
    k = np.sqrt(0.5 / S[S_T_IMU])
    return S[S_G_ND] * k, S[S_A_ND] * k


def imu_bias_init(n0, n1, n2, n3, n4, n5, S):
    """Constant biases of one run: mean + std × draw, gyro (x, y, z) then accelerometer."""
    return (S[S_BG] + S[S_BG_STD] * n0, S[S_BG + 1] + S[S_BG_STD] * n1, S[S_BG + 2] + S[S_BG_STD] * n2,
            S[S_BA] + S[S_BA_STD] * n3, S[S_BA + 1] + S[S_BA_STD] * n4, S[S_BA + 2] + S[S_BA_STD] * n5)


def imu_bias_step(bgx, bgy, bgz, bax, bay, baz, n0, n1, n2, n3, n4, n5, S):
    """The biases one IMU sample later: a random walk with σ = density × √T per sample."""
    kg = S[S_G_RW] * np.sqrt(S[S_T_IMU])
    ka = S[S_A_RW] * np.sqrt(S[S_T_IMU])
    return bgx + kg * n0, bgy + kg * n1, bgz + kg * n2, bax + ka * n3, bay + ka * n4, baz + ka * n5


def imu_sample(wx, wy, wz, fx, fy, fz, bgx, bgy, bgz, bax, bay, baz, n0, n1, n2, n3, n4, n5, S):
    """IMU readings (gyro x, y, z [rad/s], accelerometer x, y, z [m/s²]) from the true body
    rates and specific force: + bias + white noise (draws n0..n5), quantised and clipped."""
    sg, sa = imu_noise_std(S)
    lg = S[S_G_LSB]
    la = S[S_A_LSB]
    cm = S[S_CMAX]
    return (quantise(wx + bgx + sg * n0, lg, cm), quantise(wy + bgy + sg * n1, lg, cm),
            quantise(wz + bgz + sg * n2, lg, cm), quantise(fx + bax + sa * n3, la, cm),
            quantise(fy + bay + sa * n4, la, cm), quantise(fz + baz + sa * n5, la, cm))


def imu_true(al, ald, v, thd, aldd, vd, thdd, S, g):
    """True body rates and specific force at the IMU (no errors): (ωx, ωy, ωz, fx, fy, fz)."""
    wx, wy, wz = body_rates(al, ald, thd)
    fx, fy, fz = specific_force(al, ald, v, thd, aldd, vd, thdd, S[S_RX], S[S_RY], S[S_RZ], g)
    return wx, wy, wz, fx, fy, fz


def sensor_readings(al, ald, v, thd, aldd, vd, thdd, phi_r, phi_l, bgx, bgy, bgz, bax, bay, baz,
                    n0, n1, n2, n3, n4, n5, S, g):
    """Every reading of one sample: gyro (3), accelerometer (3), encoder counts (2).

    ``(vd, aldd, thdd)``: the plant's accelerations at the sampling instant; ``phi_*``: the
    auxiliary wheel-angle states; ``b*``: the current biases; ``n*``: standard-normal draws."""
    wx, wy, wz, fx, fy, fz = imu_true(al, ald, v, thd, aldd, vd, thdd, S, g)
    gx, gy, gz, ax, ay, az = imu_sample(wx, wy, wz, fx, fy, fz, bgx, bgy, bgz, bax, bay, baz,
                                        n0, n1, n2, n3, n4, n5, S)
    cr, cl = encoder_counts(phi_r, phi_l, al, S)
    return gx, gy, gz, ax, ay, az, cr, cl
