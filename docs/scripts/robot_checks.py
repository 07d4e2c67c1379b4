"""Numbers of docs/robot.md's checks: the IMU model against MuJoCo's sensors and against finite
differences of a simulated run, the EKF's NEES on its own model (near-linear and turning), and
the exported C on an emulated Cortex-M4 against the host build (needs arm-none-eabi-gcc and
qemu-system-arm).

The tests (tests/test_sensors.py, tests/test_estimators.py) assert bounds on the same
quantities; this prints the values.  Run: ``python docs/scripts/robot_checks.py``.
"""

from __future__ import annotations

import mujoco
import numpy as np

import mipctl
from mipctl import Params
from mipctl._kernels import accelerations
from mipctl.estimators import ekf_consistency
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
    """Mean NEES and per-state ratio after the first 50 samples (the runs of the test)."""
    r = ekf_consistency(q_theta, s0_theta_dot, steps=steps, runs=runs)
    return float(np.mean(r.nees[50:])), r.ratios[50:].mean(axis=(0, 2))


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
              f"{np.abs(target[:, :11] - host).max():.1e} (build and emulation {secs:.1f} s)")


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
