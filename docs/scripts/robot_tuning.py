"""Two choices of the robot preset's EKF, measured (docs/robot.md, "Two choices made on the way").

The first 200 runs of the random set (``mipctl.compare.random_set(1000, seed=0)``), 25 s, the
posture controller on board, ``Realism.robot(mismatch=None)`` (friction, sensors, motors; no
parameter mismatch), success as in ``benchmarks/bench_robot.py``; the EKF

* as the preset has it (its model includes the wheel friction the builder identified);
* without friction in its model (``friction_viscous = friction_coulomb = 0``);
* without friction in its model and with more process noise on v̇ (q_v = 1, 10 instead of 0.1);

and the EKF's mean speed error while driving (|v| > 0.3 m/s) without and with friction.

Run: ``python docs/scripts/robot_tuning.py`` -> prints the lines, writes ``docs/robot_tuning.json``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

import mipctl
from mipctl.compare import random_set
from mipctl.estimators import Estimator

N = 200
NO_FRICTION = {"friction_viscous": 0.0, "friction_coulomb": 0.0}
CASES = {
    "preset EKF (friction in its model)": {},
    "EKF without friction in its model": NO_FRICTION,
    "EKF without friction, q_v = 1": {**NO_FRICTION, "q_v": 1.0},
    "EKF without friction, q_v = 10": {**NO_FRICTION, "q_v": 10.0},
}


def main() -> None:
    X, G = random_set(1000, seed=0)
    X, G = X[:N], G[:N]
    out = {}
    for name, tuning in CASES.items():
        R = mipctl.Realism.robot(Estimator("ekf", tuning), mismatch=None)
        b = mipctl.simulate_batch(X, controller="posture", goal=G, realism=R, duration=25.0,
                                  pose_tolerance=(0.02, math.radians(2.0)), tolerances=(0.02,), mode="trajectories",
                                  record_every=50)
        ok = (b.status_code == 0) & (b.t_settle_pose <= 20.0) & (b.peak_alpha <= 0.35)
        drive = np.abs(b.states[:, :, 5]) > 0.3
        dv = (b.estimates[:, :, 5] - b.states[:, :, 5]) * np.sign(b.states[:, :, 5])
        out[name] = {"n": N, "success_rate": float(ok.mean()), "fell": int((b.status_code != 0).sum()),
                     "speed_error_while_driving_mean_m_s": float(np.nanmean(dv[drive]))}
        print(name, out[name])
    Path(__file__).resolve().parent.parent.joinpath("robot_tuning.json").write_text(
        json.dumps({"command": "python docs/scripts/robot_tuning.py", "results": out}, indent=1) + "\n")


if __name__ == "__main__":
    main()
