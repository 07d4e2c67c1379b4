"""MuJoCo stepping the same robot: :class:`mipctl.mujoco.MujocoPlant` (the repo's
MJCF model of the MIP, generated from Params; RK4 integrator, 0.5 ms engine timestep, soft
high-friction contact) — timed three ways, next to the mipctl compiled loop.

    python benchmarks/bench_mujoco.py            # writes benchmarks/results/bench_mujoco.json

1. raw engine: ``mj_step`` with a constant torque, ``nstep`` at a time (no Python per step);
2. engine + Python controller: the paper's controller sampled every 1 ms (2 engine steps per
   sample, ZOH), ``simulate(..., model=MujocoPlant(), control_period=1e-3)``, 20 s;
3. the ODE equivalent in mipctl: ``simulate(..., control_period=1e-3)`` compiled, dt = 1 ms.

If ``mipctl.mujoco`` cannot be imported, a minimal 2-wheel MJCF built here is timed
instead (said in the output: ``"plant"``).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from _common import best_time, write

from mipctl import PAPER_X0, simulate

MINIMAL_MJCF = """
<mujoco model="mip-minimal">
  <option timestep="0.0005" integrator="RK4"/>
  <worldbody>
    <geom name="floor" type="plane" size="50 50 0.1" friction="2 0.005 0.0001"/>
    <body name="chassis" pos="0 0 0.1025">
      <freejoint/>
      <inertial pos="0 0 0.1" mass="3.9" diaginertia="0.02 0.015 0.01"/>
      <body name="wheel_r" pos="0 -0.162 0">
        <joint name="wheel_r" type="hinge" axis="0 1 0"/>
        <inertial pos="0 0 0" mass="0.375" diaginertia="0.002 0.001 0.002"/>
        <geom type="sphere" size="0.1025" contype="1" conaffinity="1"/>
      </body>
      <body name="wheel_l" pos="0 0.162 0">
        <joint name="wheel_l" type="hinge" axis="0 1 0"/>
        <inertial pos="0 0 0" mass="0.375" diaginertia="0.002 0.001 0.002"/>
        <geom type="sphere" size="0.1025" contype="1" conaffinity="1"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor joint="wheel_r" name="tau_r"/>
    <motor joint="wheel_l" name="tau_l"/>
  </actuator>
</mujoco>
"""


def main(argv=None) -> dict:
    import mujoco

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--no-write", action="store_true")
    a = ap.parse_args(argv)
    dur = a.duration
    out: dict = {"duration": dur, "mujoco": mujoco.__version__}
    try:
        from mipctl.mujoco import MujocoPlant

        plant = MujocoPlant()
        out["plant"] = "mipctl.mujoco.MujocoPlant (repo MJCF)"
        model, data, h = plant.model, plant.data, plant.timestep
    except ImportError:
        MujocoPlant = None
        model = mujoco.MjModel.from_xml_string(MINIMAL_MJCF)
        data = mujoco.MjData(model)
        h = float(model.opt.timestep)
        out["plant"] = "minimal 2-wheel MJCF of this script"
    n_eng = int(round(dur / h))
    out["engine_timestep"] = h
    out["integrator"] = int(model.opt.integrator)

    def raw():
        mujoco.mj_resetData(model, data)
        if MujocoPlant is not None:
            plant.reset(np.zeros(7))
        data.ctrl[:] = 0.0
        mujoco.mj_step(model, data, nstep=n_eng)
    t_raw, _ = best_time(raw, 3)
    out["raw_mj_step"] = {"s": t_raw, "engine_steps": n_eng, "ns_per_engine_step": t_raw / n_eng * 1e9,
                          "ns_per_ms_of_simulated_time": t_raw / (dur * 1e3) * 1e9}
    if MujocoPlant is not None:
        t0 = time.perf_counter()
        r = simulate(PAPER_X0, model=plant, controller="paper", duration=dur, dt=1e-3, control_period=1e-3)
        t_cl = time.perf_counter() - t0
        out["closed_loop_python_controller"] = {"s": t_cl, "status": r.status, "control_period": 1e-3,
                                                "us_per_ms_of_simulated_time": t_cl / (dur * 1e3) * 1e6}
    t_ode, _ = best_time(lambda: simulate(PAPER_X0, duration=dur, dt=1e-3, control_period=1e-3), 5)
    out["mipctl_compiled_zoh_1ms"] = {"s": t_ode, "us_per_ms_of_simulated_time": t_ode / (dur * 1e3) * 1e6}
    if not a.no_write:
        write("bench_mujoco", out)
    return out


if __name__ == "__main__":
    import json

    print(json.dumps(main(), indent=1))
