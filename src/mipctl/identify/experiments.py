"""The bench experiments of system identification: their models and their simulated logs.

Each experiment (:data:`EXPERIMENTS`, an :class:`Experiment` by kind) says which parameters its
log involves, which columns the fit compares, and predicts those columns from the log's inputs
at candidate values (several candidates at once: every value may be an array over columns).
``experiment(kind, ...)`` simulates it on a robot and returns the log a real robot would write,
read through the robot preset's sensor models (:mod:`mipctl._kernels.sensors`: biases, noise,
quantisation, encoder counts); the ``spin`` log comes from the closed loop of the robot as built
(:mod:`mipctl.identify.spin`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._kernels import bench as KB
from .._kernels import imperfect as KI
from .._kernels import sensors as KS
from ..actuators import DCMotor
from ..errors import IdentifyError
from ..integrators import rk4_step
from ..params import Params
from ..realism import Imperfections, WheelFriction
from ..sensors import Sensors
from . import loops, plant
from .log import COLUMNS, META

__all__ = ["Experiment", "EXPERIMENTS", "KINDS", "BALANCE", "LOG_KINDS", "experiment", "robot_values", "PARAMETERS",
           "LINEAR", "SIDES", "integrate"]

SIDES = ("r", "l")
#: the parameters an identification can estimate, in the order the fit keeps them when logs
#: determine only a combination (the later ones are then reported as undetermined)
PARAMETERS = ("viscous_r", "viscous_l", "coulomb_r", "coulomb_l", "c_z", "I_y", "torque_constant_r",
              "torque_constant_l", "I_wa_r", "I_wa_l", "resistance_r", "resistance_l", "emf_constant_r",
              "emf_constant_l", "deadband_r", "deadband_l", "I_z", "M_b")
#: the parameters fitted as they are, not in log space (they may be 0): the bridges' duty deadband
LINEAR = ("deadband_r", "deadband_l")
#: fields taken as known (their defaults unless given): Params, DCMotor and WheelFriction fields
KNOWN = ("g", "R", "b", "M_w", "I_wd", "gear_ratio", "efficiency", "current_limit", "rotor_inertia", "smoothing")


def robot_values(params: Params | None = None, motor=None, friction=None,
                 imperfections: Imperfections | None = None) -> dict[str, float]:
    """The values an identification speaks of, from a robot: ``params`` (default Table 2),
    ``motor`` a :class:`DCMotor` or a pair (right, left), ``friction`` a :class:`WheelFriction`
    or a pair, ``imperfections`` the bridges' deadband and gains (``deadband_*``, ``bridge_gain_*``;
    default none: 0 and 1).  Per-wheel names end in ``_r`` / ``_l``; ``I_wa_*`` is the wheel's own
    axle inertia (the rotor's N² J is added by the models)."""
    p = Params.paper() if params is None else params
    imp = Imperfections() if imperfections is None else imperfections
    motors = _pair(DCMotor() if motor is None else motor, DCMotor, "motor")
    frictions = _pair(WheelFriction() if friction is None else friction, WheelFriction, "friction")
    out = {"M_b": p.M_b, "c_z": p.c_z, "I_y": p.I_y, "I_z": p.I_z, "g": p.g, "R": p.R, "b": p.b, "M_w": p.M_w,
           "I_wd": p.I_wd}
    for s, m, f, gain in zip(SIDES, motors, frictions, imp.gains):
        out.update({f"torque_constant_{s}": m.torque_constant, f"emf_constant_{s}": m.emf_constant,
                    f"resistance_{s}": m.resistance, f"I_wa_{s}": p.I_wa, f"viscous_{s}": f.viscous,
                    f"coulomb_{s}": f.coulomb, f"deadband_{s}": imp.deadband, f"bridge_gain_{s}": gain})
    m = motors[0]
    out.update({"gear_ratio": m.gear_ratio, "efficiency": m.efficiency, "current_limit": m.current_limit,
                "rotor_inertia": m.rotor_inertia, "smoothing": frictions[0].smoothing})
    return out


def _pair(value, cls, name):
    items = tuple(value) if isinstance(value, (tuple, list)) else (value, value)
    if len(items) != 2 or not all(isinstance(v, cls) for v in items):
        raise IdentifyError(f"{name} = {value!r}: must be a {cls.__name__} or a pair (right, left) of them")
    return items


def _vectors(values: dict, n: int) -> tuple[np.ndarray, dict]:
    """The parameter vector P (10, n) of the candidates and their values as arrays (n,)."""
    arr = {k: np.broadcast_to(np.asarray(v, dtype=float), (n,)) for k, v in values.items()}
    P = np.empty((10, n))
    for j in range(n):
        P[:, j] = Params.paper().replace(M_b=arr["M_b"][j], c_z=arr["c_z"][j], I_y=arr["I_y"][j], g=arr["g"][j],
                                         R=arr["R"][j]).as_array()
    return P, arr


def _motor_vector(arr: dict, side: str, n: int) -> np.ndarray:
    M = np.empty((7, n))
    for j in range(n):
        M[:, j] = DCMotor(resistance=arr[f"resistance_{side}"][j], torque_constant=arr[f"torque_constant_{side}"][j],
                          emf_constant=arr[f"emf_constant_{side}"][j], gear_ratio=arr["gear_ratio"][j],
                          efficiency=arr["efficiency"][j], current_limit=arr["current_limit"][j]).as_array()
    return M


def integrate(rate, s0: np.ndarray, t: np.ndarray, substeps: int, inputs=None) -> np.ndarray:
    """States (len(t), *s0.shape) of ṡ = rate(s, u) from s0 at t[0], RK4 with ``substeps`` per
    sample; ``inputs[k]`` held over [t_k, t_k+1] (zero-order hold)."""
    out = np.empty((len(t),) + s0.shape)
    s = s0
    out[0] = s
    for k in range(len(t) - 1):
        h = (t[k + 1] - t[k]) / substeps
        u = None if inputs is None else inputs[k]
        for _ in range(substeps):
            s = rk4_step(rate, s, u, h)
        out[k + 1] = s
    return out


@dataclass(frozen=True)
class Experiment:
    """One bench experiment: ``parameters`` its log involves, ``channels`` compared by the fit,
    ``nuisance`` the per-log unknowns (initial state, sensor biases), ``substeps`` the RK4 steps
    per sample of its prediction, ``procedure`` one line of what the builder does."""

    kind: str
    parameters: tuple[str, ...]
    channels: tuple[str, ...]
    nuisance: tuple[str, ...]
    substeps: int
    procedure: str

    def nuisance_guess(self, log) -> dict[str, float]:
        """Starting values of the nuisance unknowns, read from the log's first rows."""
        if self.kind == "spin":
            return {"theta_dot0": float(log["gyro_z"].iloc[0]), "bias_gyro_z": 0.0}
        if self.kind == "pendulum":
            return {"alpha0": float(math.atan2(-log["accel_x"].iloc[0], log["accel_z"].iloc[0])),
                    "alpha_dot0": float(log["gyro_y"].iloc[0]), "bias_gyro_y": 0.0, "bias_accel_x": 0.0,
                    "bias_accel_z": 0.0}
        return {}

    def predict(self, log, values: dict, sensors: Sensors, compiled: bool = True) -> dict[str, np.ndarray]:
        """The channels (len(log), n) predicted at n candidates (``values``: name -> value or
        array (n,), nuisance included); ``compiled=False``: the NumPy reference
        (:func:`mipctl.integrators.rk4_step`), else :mod:`mipctl.identify.loops`."""
        n = max(np.size(v) for v in values.values())
        P, arr = _vectors(values, n)
        t = np.asarray(log["t"], dtype=float)
        if self.kind == "spin":
            return _predict_spin(log, t, arr, n, sensors, self.substeps, compiled)
        if self.kind == "pendulum":
            return _predict_pendulum(log, t, P, arr, n, sensors, self.substeps, compiled)
        return _predict_wheels(log, t, P, arr, n, sensors, self.substeps, compiled)


def _pendulum_rate(P, arr, m_add, h_add):
    j_extra = 2.0 * (arr["gear_ratio"] - 1.0) ** 2 * arr["rotor_inertia"]

    def rate(s, u):
        acc = KB.pendulum_accel(s[0], s[1], P, j_extra, m_add, h_add, arr["viscous_r"], arr["coulomb_r"],
                                arr["viscous_l"], arr["coulomb_l"], arr["smoothing"])
        return np.stack([s[1], acc])
    return rate


def _pendulum_states(log, t, P, arr, substeps, compiled):
    """(α, α̇, α̈) (len(t), n) of the pendulum for the candidates."""
    m_add, h_add = log.attrs["added_mass"], log.attrs["added_height"]
    rate = _pendulum_rate(P, arr, m_add, h_add)
    if compiled:
        al, ald = loops.run_pendulum(t, P, arr, m_add, h_add, substeps)
    else:
        n = P.shape[1]
        s0 = np.stack([np.broadcast_to(arr["alpha0"], (n,)), np.broadcast_to(arr["alpha_dot0"], (n,))]).astype(float)
        st = integrate(rate, s0, t, substeps)
        al, ald = st[:, 0], st[:, 1]
    return al, ald, rate(np.stack([al, ald]), None)[1]


def _predict_pendulum(log, t, P, arr, n, sensors, substeps, compiled):
    S = sensors.as_array()
    al, ald, aldd = _pendulum_states(log, t, P, arr, substeps, compiled)
    fx, fy, fz = KS.specific_force(al, ald, 0.0, 0.0, aldd, 0.0, 0.0, S[KS.S_RX], S[KS.S_RY], S[KS.S_RZ], arr["g"])
    wx, wy, wz = KS.body_rates(al, ald, 0.0)
    kc = S[KS.S_CPR] / KS.TWO_PI
    return {"gyro_y": wy + arr["bias_gyro_y"], "accel_x": fx + arr["bias_accel_x"],
            "accel_z": fz + arr["bias_accel_z"],
            "counts_r": S[KS.S_POL_R] * (al[0] - al) * kc, "counts_l": S[KS.S_POL_L] * (al[0] - al) * kc}


def _wheel_rate(side, P, arr, n, added):
    M = _motor_vector(arr, side, n)
    inertia = arr[f"I_wa_{side}"] + arr["gear_ratio"] ** 2 * arr["rotor_inertia"] + added

    def rate(s, u):
        acc = KB.free_wheel_accel(s[1], u[0], u[1], u[2], M, P, inertia, arr[f"viscous_{side}"],
                                  arr[f"coulomb_{side}"], arr["smoothing"], arr[f"bridge_gain_{side}"],
                                  arr[f"deadband_{side}"])
        return np.stack([s[1], acc])
    return rate, M, inertia


def _wheel_angles(log, side, t, P, arr, n, substeps, compiled):
    """The wheel's angle and rate relative to the chassis (len(t), n) from rest, for the candidates."""
    armed = np.asarray(log["armed"], dtype=float) if "armed" in log else np.ones(len(log))
    vbat = np.asarray(log["vbat"], dtype=float)
    duty = np.asarray(log[f"duty_{side}"], dtype=float)
    rate, M, inertia = _wheel_rate(side, P, arr, n, log.attrs["added_inertia"])
    if compiled:
        return loops.run_wheels(t, duty, vbat, armed, M, P, inertia, arr[f"viscous_{side}"], arr[f"coulomb_{side}"],
                                arr["smoothing"], arr[f"bridge_gain_{side}"], arr[f"deadband_{side}"], substeps)
    inputs = np.stack([duty, vbat, armed], axis=1)[:, :, None]
    st = integrate(rate, np.zeros((2, n)), t, substeps, inputs)
    return st[:, 0], st[:, 1]


def _predict_wheels(log, t, P, arr, n, sensors, substeps, compiled):
    S = sensors.as_array()
    kc = S[KS.S_CPR] / KS.TWO_PI
    return {f"counts_{side}": pol * _wheel_angles(log, side, t, P, arr, n, substeps, compiled)[0] * kc
            for side, pol in zip(SIDES, (S[KS.S_POL_R], S[KS.S_POL_L]))}


def _spin_vectors(arr: dict, n: int) -> np.ndarray:
    """P (10, n) of the candidates with their yaw inertia: I_z, and the wheel's axle inertia (the
    mean of the wheels') with the rotor's N² J."""
    P = np.empty((10, n))
    for j in range(n):
        iw = 0.5 * (arr["I_wa_r"][j] + arr["I_wa_l"][j]) + arr["gear_ratio"][j] ** 2 * arr["rotor_inertia"][j]
        P[:, j] = Params.paper().replace(M_b=arr["M_b"][j], c_z=arr["c_z"][j], I_y=arr["I_y"][j], I_z=arr["I_z"][j],
                                         g=arr["g"][j], R=arr["R"][j], b=arr["b"][j], M_w=arr["M_w"][j],
                                         I_wd=arr["I_wd"][j], I_wa=iw).as_array()
    return P


def _predict_spin(log, t, arr, n, sensors, substeps, compiled):
    P = _spin_vectors(arr, n)
    Mr, Ml = _motor_vector(arr, "r", n), _motor_vector(arr, "l", n)
    # the wheels' common speed relative to the chassis, v/R − α̇, taken as 0: balancing in place it is a
    # few hundredths of rad/s (what the encoders' 1-count steps cannot resolve), the turn's b θ̇ / R rad/s
    cols = [np.asarray(log[c], dtype=float) for c in ("duty_r", "duty_l", "vbat")] + [np.zeros(len(log))]
    if compiled:
        _, thd = loops.run_spin(t, *cols, Mr, Ml, P, arr, substeps)
    else:
        def rate(s, u):
            acc = KB.spin_accel(s[1], u[3], u[0], u[1], u[2], Mr, Ml, P, arr["viscous_r"], arr["coulomb_r"],
                                arr["viscous_l"], arr["coulomb_l"], arr["smoothing"])
            return np.stack([s[1], acc])
        s0 = np.stack([np.zeros(n), np.broadcast_to(arr["theta_dot0"], (n,)).astype(float)])
        thd = integrate(rate, s0, t, substeps, np.stack(cols, axis=1)[:, :, None])[:, 1]
    return {"gyro_z": KS.body_rates(0.0, 0.0, thd)[2] + arr["bias_gyro_z"]}


EXPERIMENTS = {
    "pendulum": Experiment(
        "pendulum", ("c_z", "I_y", "M_b", "viscous_r", "viscous_l", "coulomb_r", "coulomb_l"),
        ("gyro_y", "accel_x", "accel_z", "counts_r", "counts_l"),
        ("alpha0", "alpha_dot0", "bias_gyro_y", "bias_accel_x", "bias_accel_z"), 2,
        "the axle held fixed (wheels clamped), the motor driver off, the body hanging down released from "
        "rest about 30° from the vertical; once bare and once with a known mass at a known height"),
    "wheels-free": Experiment(
        "wheels-free", tuple(f"{p}_{s}" for s in SIDES for p in ("torque_constant", "emf_constant", "resistance",
                                                                 "I_wa", "viscous", "coulomb", "deadband")),
        ("counts_r", "counts_l"), (), 5,
        "the body held level, the wheels in the air; duty steps, coasting phases (driver off) and a chirp on "
        "both wheels; once bare and once with a known inertia added to each wheel"),
    "spin": Experiment(
        "spin", ("I_z",) + tuple(f"{p}_{s}" for s in SIDES for p in ("torque_constant", "emf_constant", "resistance",
                                                                     "I_wa", "viscous", "coulomb")),
        ("gyro_z",), ("theta_dot0", "bias_gyro_z"), 1,
        "the robot balancing in place on the ground, turned by heading steps (±0.8 rad, 1.6 rad, back to 0, "
        "1.5 s each) of its goal"),
}
KINDS = tuple(EXPERIMENTS)
#: the closed-loop log that refines every parameter together (:func:`mipctl.identify.refine`)
BALANCE = "balance"
#: every kind of log: the experiments the fit compares (:data:`KINDS`) and the balance log
LOG_KINDS = KINDS + (BALANCE,)
#: the default length of each experiment's log [s]
DURATION = {"pendulum": 8.0, "wheels-free": 16.0, "spin": 12.0, BALANCE: 12.0}


def wheels_profile(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The duty (both wheels) and the driver's state (1 on, 0 coasting) of the wheels-free
    experiment at times ``t`` [s]: steps of 0.3, −0.5, 0.6 and 0.15 with coasting between them,
    a chirp of amplitude 0.35 from 0.2 to 4 Hz over 9.5–15 s, then coasting (repeats every 16 s)."""
    tt = np.asarray(t, dtype=float) % 16.0
    edges = np.array([0.0, 0.5, 2.0, 3.0, 4.5, 5.5, 7.0, 8.5, 9.5, 15.0])
    duty = np.array([0.0, 0.3, 0.0, -0.5, 0.0, 0.6, 0.15, 0.0, 0.0, 0.0])
    armed = np.array([1.0, 1.0, 0.0, 1.0, 0.0, 1.0, 1.0, 0.0, 1.0, 0.0])
    k = np.searchsorted(edges, tt, side="right") - 1
    tc = np.clip(tt - 9.5, 0.0, 5.5)
    chirp = 0.35 * np.sin(2.0 * np.pi * (0.2 * tc + 0.5 * (3.8 / 5.5) * tc ** 2))
    return np.where(k == 8, chirp, duty[k]), armed[k]


def experiment(kind: str, params: Params | None = None, motor=None, seed: int = 0, duration: float | None = None, *,
               friction=None, realism=None, sensors: Sensors | None = None, added=None,
               release: float = 0.5, substeps: int | None = None, noise: bool = True):
    """A simulated log of a bench experiment on a robot, as the robot would write it.

    Parameters
    ----------
    kind : str
        One of :data:`LOG_KINDS`: ``"pendulum"``, ``"wheels-free"``, ``"spin"`` or ``"balance"``
        (procedures in ``docs/identification.md``; ``spin`` and ``balance`` are the closed loop of
        the robot as built: :func:`mipctl.identify.spin.spin_log`, :func:`~mipctl.identify.spin.balance_log`).
    params : Params, optional
        The robot (default Table 2).
    motor : DCMotor or (DCMotor, DCMotor), optional
        Its motors (right, left; default :class:`DCMotor`).
    seed : int
        Seed of the sensors' biases and noise.
    duration : float, optional
        Length of the log [s] (default :data:`DURATION`).
    friction : WheelFriction or a pair, optional
        The wheels' friction (default :class:`WheelFriction`).
    realism : Realism or str, optional
        The robot chain whose sensors read the log and whose plant imperfections
        (:class:`~mipctl.realism.Imperfections`) act: a robot :class:`~mipctl.Realism`
        (e.g. ``Realism.robot(imperfect=True)``) or a preset name ("robot"); default "robot".
        In the bench logs (``pendulum``, ``wheels-free``) the plant side of its imperfections acts
        on the motor driver: each bridge's duty deadband and gain, the battery's open-circuit
        voltage and its sag under the motors' current, read by the battery ADC (its rate and
        resolution) into ``vbat``; the IMU's (drift, mount, centre of mass) are not simulated
        there.  ``spin`` and ``balance`` run the closed loop of this robot chain (its estimator,
        all its imperfections and the firmware's compensations).  The motors and the friction are
        ``motor`` and ``friction``.
    sensors : Sensors, optional
        The sensors alone (those of a robot realism with no imperfection); not with ``realism``.
    added : optional
        The known load: ``(mass [kg], height [m])`` on the body's axis (pendulum), an inertia
        [kg m²] added to each wheel (wheels-free); default none.
    release : float
        Pendulum: the angle from the hanging position it is released from, at rest [rad].
    substeps : int, optional
        RK4 steps per sample (default 4 × the fit's).
    noise : bool
        False: no biases and no white noise (the quantisation stays).

    Returns
    -------
    pandas.DataFrame
        The log (:mod:`mipctl.identify.log`), ``df.attrs["experiment"] = kind`` and the load.
    """
    if kind not in LOG_KINDS:
        raise IdentifyError(f"experiment {kind!r}: must be one of {', '.join(LOG_KINDS)}")
    sensors, imperfections, chain = plant.chain(realism, sensors)
    T = sensors.imu.period
    if abs(sensors.encoders.period - T) > 1e-12 * T:
        raise IdentifyError(f"sensors.encoders.period = {sensors.encoders.period!r}: the experiments log the "
                            f"encoders with the IMU (imu.period = {T!r})")
    dur = DURATION[kind] if duration is None else float(duration)
    if not (math.isfinite(dur) and dur >= 10 * T):
        raise IdentifyError(f"duration = {duration!r}: must be at least 10 samples ({10 * T:g} s)")
    if kind in ("spin", BALANCE):   # the closed loop of the robot as built
        from . import spin

        if not noise:
            raise IdentifyError(f"noise = False: the {kind} log is read by the robot's sensors; give sensors without "
                                "noise")
        make = spin.balance_log if kind == BALANCE else spin.spin_log
        return make(params, motor, seed, dur, friction=friction, sensors=None if chain else sensors, realism=chain)
    sub = 4 * EXPERIMENTS[kind].substeps if substeps is None else int(substeps)
    log, truth = _bench_truth(kind, params, motor, friction, imperfections, sensors, dur, added, release, sub)
    return _read_sensors(log, truth, sensors, np.random.default_rng(seed), noise)


def _bench_truth(kind, params, motor, friction, imperfections, sensors, dur, added, release, sub):
    """The inputs of a bench experiment's log (a DataFrame) and its true motion."""
    import pandas as pd

    values = robot_values(params, motor, friction, imperfections)
    T = sensors.imu.period
    t = np.arange(int(round(dur / T)) + 1) * T
    attrs = dict(META, experiment=kind)
    if kind == "pendulum":
        m, h = (0.0, 0.0) if added is None else (float(added[0]), float(added[1]))
        attrs.update(added_mass=m, added_height=h)
        vbat = _battery(motor) if imperfections is None else float(KI.adc_read(
            imperfections.open_circuit(_battery(motor)), imperfections.adc_lsb))   # (the driver is off: no sag)
        log = pd.DataFrame({"t": t, "vbat": np.full(len(t), vbat)})
        log.attrs = attrs
        values.update(alpha0=math.pi + float(release), alpha_dot0=0.0)
        truth = _pendulum_truth(log, values, sensors, sub)
    else:
        attrs.update(added_inertia=0.0 if added is None else float(added))
        duty, armed = wheels_profile(t)
        log = pd.DataFrame({"t": t, "duty_r": duty, "duty_l": duty, "vbat": _battery(motor), "armed": armed})
        log.attrs = attrs
        truth = _wheels_truth(log, values, sensors, sub, imperfections, motor)
    return log, truth


def _battery(motor) -> float:
    """The battery voltage of the simulated logs [V]: the (right) motor's, read to 10 mV."""
    m = _pair(DCMotor() if motor is None else motor, DCMotor, "motor")[0]
    return round(m.battery_voltage, 2)


def _pendulum_truth(log, values, sensors, substeps):
    P, arr = _vectors(values, 1)
    al, ald, aldd = (x[:, 0] for x in _pendulum_states(log, np.asarray(log["t"]), P, arr, substeps, True))
    # the wheels are held: their absolute angle stays at the start's, φ = α(0)
    return {"al": al, "ald": ald, "aldd": aldd, "phi_r": np.full(len(al), al[0]), "phi_l": np.full(len(al), al[0]),
            "g": values["g"]}


def _wheels_truth(log, values, sensors, substeps, imperfections=None, motor=None):
    """The wheels' true motion; with ``imperfections`` the battery sags under the motors' current
    (the bus voltage of the first pass's speeds drives the second) and ``vbat`` is its ADC reading."""
    P, arr = _vectors(values, 1)
    t = np.asarray(log["t"], dtype=float)
    out = {"al": np.zeros(len(t)), "ald": np.zeros(len(t)), "aldd": np.zeros(len(t)), "g": values["g"]}
    if imperfections is not None:
        IP = imperfections.plant_vector(sensors.imu.period)
        voc = imperfections.open_circuit(_battery(motor))
        log["vbat"] = voc
        speeds = [_wheel_angles(log, s, t, P, arr, 1, substeps, True)[1][:, 0] for s in SIDES]
        log["vbat"] = plant.bus_voltages(np.asarray(log["armed"], dtype=float),
                                         [np.asarray(log[f"duty_{s}"], dtype=float) for s in SIDES], speeds, voc, IP,
                                         [_motor_vector(arr, s, 1)[:, 0] for s in SIDES],
                                         [arr[f"bridge_gain_{s}"][0] for s in SIDES],
                                         [arr[f"deadband_{s}"][0] for s in SIDES])
    for side in SIDES:   # the body is held at α = 0: φ − α is the wheel's turn
        out[f"phi_{side}"] = _wheel_angles(log, side, t, P, arr, 1, substeps, True)[0][:, 0]
    if imperfections is not None:   # what the battery ADC reads of the bus voltage
        log["vbat"] = plant.adc_readings(np.asarray(log["vbat"], dtype=float), voc, IP)
    return out


def _read_sensors(log, truth, sensors: Sensors, rng, noise: bool):
    """The log's sensor columns: the IMU and the encoders read along the true motion through
    the sensor kernels (constant bias + random walk, white noise, quantisation, counts)."""
    S = sensors.as_array()
    n = len(log)
    draw = (lambda: rng.standard_normal(6)) if noise else (lambda: np.zeros(6))
    bias = sensors.initial_bias(draw())
    imu = np.empty((n, 6))
    for k in range(n):
        true = KS.imu_true(truth["al"][k], truth["ald"][k], 0.0, 0.0, truth["aldd"][k], 0.0, 0.0, S, truth["g"])
        imu[k] = KS.imu_sample(*true, *bias, *draw(), S)
        if noise:
            bias = sensors.bias_step(bias, rng.standard_normal(6))
    cr, cl = KS.encoder_counts(truth["phi_r"], truth["phi_l"], truth["al"], S)
    for j, name in enumerate(COLUMNS[1:7]):
        log[name] = imu[:, j]
    log["counts_r"] = cr.astype(np.int64)
    log["counts_l"] = cl.astype(np.int64)
    for side in SIDES:
        if f"duty_{side}" not in log:
            log[f"duty_{side}"] = 0.0
    if "armed" not in log:
        log["armed"] = 0
    log["armed"] = log["armed"].astype(np.int64)
    out = log[list(COLUMNS) + ["armed"]].copy()
    out.attrs = dict(log.attrs)
    return out
