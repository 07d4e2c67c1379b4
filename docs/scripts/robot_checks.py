"""Numbers of docs/robot.md's checks: the IMU model against MuJoCo's sensors and against finite
differences of a simulated run, the EKF's NEES on its own model (near-linear and turning), and
the exported C on an emulated Cortex-M4 against the host build (needs arm-none-eabi-gcc and
qemu-system-arm).

The tests (tests/test_sensors.py, tests/test_estimators.py) assert bounds on the same
quantities; this prints the values.  Run: ``python docs/scripts/robot_checks.py``.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
from scipy.linalg import solve_continuous_are

import mipctl
from mipctl import FullModel, Params
from mipctl._kernels import accelerations
from mipctl._kernels import estimators as KE
from mipctl.actuators import DCMotor
from mipctl.estimators import EKFTuning, ExtendedKalmanFilter
from mipctl.mujoco import MujocoPlant
from mipctl.sensors import IMU, Sensors

R_IMU = (0.03, 0.02, 0.15)


def _e(a) -> str:
    return "(" + ", ".join(f"{v:.1e}" for v in a) + ")"


def mujoco_check() -> None:
    p = Params.paper()
    plant = MujocoPlant(p, imu=R_IMU)
    sens = Sensors(imu=IMU(position=R_IMU))
    ctrl = mipctl.PaperController(p)
    plant.reset(mipctl.PAPER_X0)
    got, want = [], []
    for k in range(20000):  # 10 s at the engine's 0.5 ms
        s = plant.state()
        tau = ctrl(k * plant.timestep, s)
        plant.data.ctrl[:] = tau
        mujoco.mj_forward(plant.model, plant.data)
        acc = accelerations(s[3], s[4], s[5], s[6], tau[0], tau[1], p.as_array(), 1.0)
        got.append(sens.imu_true(s, acc, g=p.g))
        want.append(plant.imu())
        mujoco.mj_step(plant.model, plant.data)
    got, want = np.array(got)[200:], np.array(want)[200:]
    e = got - want
    print("MuJoCo (10 s of the paper's controller from x(0), IMU at", R_IMU, "m, after 0.1 s):")
    print("  accelerometer |model - MuJoCo| RMS (x, y, z) [m/s²]:", _e(np.sqrt(np.mean(e[:, 3:] ** 2, 0))),
          " max:", _e(np.abs(e[:, 3:]).max(0)), " signal RMS of (fx, fy):", _e(np.sqrt(np.mean(want[:, 3:5] ** 2, 0))))
    print("  gyro |model - MuJoCo| max (x, y, z) [rad/s]:", _e(np.abs(e[:, :3]).max(0)))


def fd_check() -> None:
    p = Params.paper()
    dt = 1e-3
    res = mipctl.simulate(mipctl.PAPER_X0, model="full", controller="paper", duration=10.0, dt=dt)
    S = res.states
    acc = np.stack(accelerations(S[:, 3], S[:, 4], S[:, 5], S[:, 6], res.torques[:, 0], res.torques[:, 1],
                                 p.as_array(), 1.0), axis=-1)
    model = Sensors(imu=IMU(position=R_IMU)).imu_true(S, acc, g=p.g)
    ct, st, ca, sa = np.cos(S[:, 2]), np.sin(S[:, 2]), np.cos(S[:, 3]), np.sin(S[:, 3])
    Rm = np.zeros((len(S), 3, 3))
    Rm[:, 0] = np.column_stack([ct * ca, -st, ct * sa])
    Rm[:, 1] = np.column_stack([st * ca, ct, st * sa])
    Rm[:, 2] = np.column_stack([-sa, 0 * sa, ca])
    pos = np.column_stack([S[:, 0], S[:, 1], np.full(len(S), p.R)]) + Rm @ np.array(R_IMU)
    f_world = (pos[2:] - 2 * pos[1:-1] + pos[:-2]) / dt**2 + np.array([0.0, 0.0, p.g])
    f_body = np.einsum("nji,nj->ni", Rm[1:-1], f_world)
    print("finite differences (10 s of the paper's controller, dt = 1 ms): accelerometer max |model - FD|"
          " [m/s²]:", _e(np.abs(model[1:-1, 3:] - f_body).max(0)))


def nees(q_theta: float, s0_theta_dot: float, steps: int = 300, runs: int = 200) -> tuple[float, np.ndarray]:
    rng = np.random.default_rng(2)
    p = Params.paper()
    P, motor = p.as_array(), DCMotor()
    M = motor.as_array()
    sens = Sensors(imu=IMU(position=(0.02, 0.0, 0.15)))
    S = sens.as_array()
    ekf = ExtendedKalmanFilter(p, sens, motor, EKFTuning(r_accel=1e-3, q_bias=1e-8, q_alpha=0.5, q_v=0.02,
                                                          q_theta=q_theta, s0_theta_dot=s0_theta_dot,
                                                          friction_viscous=0.0, friction_coulomb=0.0))
    E = ekf.vectors["E"]
    T = E[KE.E_T]
    A, B = FullModel(p).linearize()
    idx = [3, 4, 5]
    Al, Bl = A[np.ix_(idx, idx)], B[idx][:, :1] * 2
    Kl = (Bl.T @ solve_continuous_are(Al, Bl, np.diag([10.0, 1.0, 1.0]), np.array([[10.0]])) / 10.0)[0]
    q = np.array([0.0, E[KE.E_Q_AL], E[KE.E_Q_V], E[KE.E_Q_TH], E[KE.E_Q_PHI], E[KE.E_Q_PHI],
                  E[KE.E_Q_B], E[KE.E_Q_B], E[KE.E_Q_B]]) * T
    r = np.array([E[KE.E_R_G]] * 3 + [E[KE.E_R_A]] * 3 + [E[KE.E_R_E]] * 2)
    s0 = E[KE.E_S0_AL:KE.E_S0_B + 1][[0, 1, 2, 3, 4, 4, 5, 5, 5]]
    xi = s0[:, None] * rng.normal(size=(9, runs))
    ekf.reset(np.zeros((runs, 7)), np.zeros((runs, 2)))
    Z = ekf.Z
    out, comp = [], []
    for _ in range(steps):
        tau = -(Kl @ xi[[0, 1, 2]])
        w = np.stack(KE.wheel_speeds(xi[1], xi[2], xi[3], P), -1)
        duty = motor.duty_for(np.stack([tau, tau], -1), w).T
        f = np.array(KE.model_outputs(xi[0], xi[1], xi[2], xi[3], duty[0], duty[1], 14.8, P, M, S, E))
        xi = xi + T * np.array([xi[1], *f[:5], 0 * xi[6], 0 * xi[7], 0 * xi[8]]) + np.sqrt(q)[:, None] * rng.normal(
            size=(9, runs))
        h = np.array(KE.model_outputs(xi[0], xi[1], xi[2], xi[3], duty[0], duty[1], 14.8, P, M, S, E))
        y = np.concatenate([h[5:8] + xi[6:9], h[8:11], [xi[4] - xi[0], xi[5] - xi[0]]])
        y = y + np.sqrt(r)[:, None] * rng.normal(size=(8, runs))
        Z = Z.copy()
        Z[KE.Z_DR], Z[KE.Z_DL] = duty[0], duty[1]
        res = KE.ekf_step(Z, *y[:6], y[6] * 360 / (2 * math.pi), y[7] * 360 / (2 * math.pi), 14.8, P, M, S, E)
        Z = np.stack(np.broadcast_arrays(*res[0]))
        e = xi - Z[:9]
        Pm = Z[KE.Z_P:KE.Z_P + 81].reshape(9, 9, runs).transpose(2, 0, 1)
        out.append(np.einsum("mi,mij,mj->m", e.T, np.linalg.inv(Pm), e.T))
        comp.append(e**2 / np.array([Pm[:, k, k] for k in range(9)]))
    return float(np.mean(out[50:])), np.array(comp)[50:].mean(axis=(0, 2))


def qemu_check() -> None:
    import tempfile
    import time

    from mipctl.export import Pipeline, cortexm, export_c, load_c

    if not (cortexm.have_cross_compiler() and cortexm.have_qemu()):
        print("QEMU check skipped: arm-none-eabi-gcc or qemu-system-arm not installed")
        return
    p = Params.paper()
    res = mipctl.simulate(mipctl.PAPER_X0, model="full", controller="paper", duration=1.0, dt=1e-3,
                          realism=mipctl.Realism.ideal().replace(sampling=0.005, saturation=1.4))
    _, R, _, _ = Sensors().along(res.states, res.torques, 1e-3, p, seed=7)
    x0, c0, R = res.states[0], R[0, 6:], R[1:201]
    for prec in ("double", "float"):
        with tempfile.TemporaryDirectory() as tmp:
            d = export_c(Pipeline("paper", "ekf"), tmp, precision=prec)
            t = time.perf_counter()
            target = cortexm.run_qemu(d, x0, c0, R)
            secs = time.perf_counter() - t
            c = load_c(d)
            c.reset(x0, c0)
            host = np.array([np.r_[o.duty, o.torque, o.estimate] for o in (c.step(r) for r in R)])
        print(f"QEMU mps2-an386, EKF + paper law, {prec}, {len(R)} samples: max |target - host| "
              f"{np.abs(target - host).max():.1e} (build and emulation {secs:.1f} s)")


def main() -> None:
    qemu_check()
    mujoco_check()
    fd_check()
    for label, qt, s0 in (("near-linear (test case)", 1e-4, 1e-3), ("turning, 0.1 rad/s initial yaw-rate error",
                                                                     0.2, 0.1)):
        m, c = nees(qt, s0)
        print(f"EKF NEES on its own model, {label}: mean {m:.2f} (9 expected); per state "
              f"(α, α̇, v, θ̇, φ_r, φ_l, b_x, b_y, b_z): {np.round(c, 2).tolist()}")


if __name__ == "__main__":
    main()
