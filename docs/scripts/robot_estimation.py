"""Estimation error statistics of docs/robot.md: the EKF and the complementary filter on simulated runs.

Open loop: a torque-controlled run of ``mipctl.simulate`` (the complete model, dt = 1 ms,
torque held over 5 ms samples) is read by the default sensor models (``Sensors.along``) with
``SEEDS`` independent draws of biases and noise (one row per seed); each estimator runs on
those readings (the EKF with the duty cycles that make the held torques, the complementary
filter with its gyro offsets calibrated to the true constant biases, as a builder does at
rest).  Both start from the true pose and tilt with zero rates.  Cases: the paper's x(0) with
the paper's controller, and a posture-controller run to a goal; with exact parameters and with
the estimator believing a wheel radius 0.5 % too large and a track 0.5 % too small (the
calibration error of issue 10's preset).

Run: ``python docs/scripts/robot_estimation.py`` -> prints the table, writes
``docs/robot_estimation.json``.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np

import mipctl
from mipctl._kernels import estimators as KE
from mipctl._kernels.motors import wheel_speeds
from mipctl.actuators import DCMotor
from mipctl.estimators import ComplementaryFilter, EKFTuning, ExtendedKalmanFilter
from mipctl.sensors import Sensors

SEEDS = 10
DURATION = 20.0
CASES = {
    "paper x(0), paper controller": dict(x0=mipctl.PAPER_X0, controller="paper", goal=(0.0, 0.0, 0.0)),
    "rest -> (1, 2, 0.5), posture": dict(x0=(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0), controller="posture",
                                        goal=(1.0, 2.0, 0.5)),
}


def run_case(x0, controller, goal, believed: mipctl.Params) -> dict:
    p = mipctl.Params.paper()
    res = mipctl.simulate(x0, model="full", controller=controller, goal=goal, duration=DURATION, dt=1e-3,
                          params=p,
                          realism=mipctl.Realism.ideal().replace(sampling=0.005, saturation=1.5))
    S, U = res.states, res.torques
    sens = Sensors()
    recs = [sens.along(S, U, 1e-3, p, seed=s) for s in range(SEEDS)]
    idx = recs[0][0]
    R = np.stack([r[1] for r in recs], axis=1)            # (n, seeds, 8)
    bias0 = np.stack([r[3][0] for r in recs])               # (seeds, 6)
    w = np.stack(wheel_speeds(S[:, 4], S[:, 5], S[:, 6], p.as_array()), axis=-1)
    duty = np.zeros((len(idx), 2))
    duty[1:] = DCMotor().duty_for(U[idx[:-1]], w[idx[:-1]])
    truth = S[idx]
    guess = np.repeat(truth[0][None], SEEDS, axis=0)
    guess[:, 4:] = 0.0
    out = {}
    # (these runs have no wheel friction: the EKF's model assumes none either; the closed-loop
    # statistics with friction are benchmarks/bench_robot.py's)
    no_friction = EKFTuning(friction_viscous=0.0, friction_coulomb=0.0)
    for est in (ExtendedKalmanFilter(believed, tuning=no_friction), ComplementaryFilter(believed)):
        if est.name == "cf":
            E = np.repeat(est.vectors["E"][:, None], SEEDS, axis=1)
            E[KE.F_BX:KE.F_BZ + 1] = bias0[:, :3].T
            est.vectors["E"] = E
        est.reset(guess, R[0, :, 6:])
        errs = [est.step(R[j], 14.8, np.repeat(duty[j][None], SEEDS, axis=0)) - truth[j]
                for j in range(1, len(idx))]
        e = np.array(errs)                                    # (n - 1, seeds, 7)
        e[..., 2] = (e[..., 2] + math.pi) % (2 * math.pi) - math.pi
        path = float(np.sum(np.hypot(*np.diff(truth[:, :2], axis=0).T)))
        out[est.name] = {
            "rms_tilt_deg": float(np.degrees(np.sqrt(np.mean(e[..., 3] ** 2)))),
            "max_tilt_deg": float(np.degrees(np.max(np.abs(e[..., 3])))),
            "rms_tilt_rate_deg_s": float(np.degrees(np.sqrt(np.mean(e[..., 4] ** 2)))),
            "rms_speed_mm_s": float(1e3 * np.sqrt(np.mean(e[..., 5] ** 2))),
            "final_position_error_mm": float(1e3 * np.mean(np.hypot(e[-1, :, 0], e[-1, :, 1]))),
            "final_heading_error_deg": float(np.degrees(np.mean(np.abs(e[-1, :, 2])))),
            "path_m": path,
        }
    return out


def main() -> None:
    p = mipctl.Params.paper()
    miscal = p.replace(R=p.R * 1.005, b=p.b * 0.995)
    results = {}
    for name, case in CASES.items():
        for label, believed in (("exact", p), ("R +0.5 %, b -0.5 %", miscal)):
            results[f"{name}; {label}"] = run_case(**case, believed=believed)
            print(f"{name}; {label}: {json.dumps(results[f'{name}; {label}'])}", file=sys.stderr)
    meta = {"seeds": SEEDS, "duration_s": DURATION, "sample_period_s": 0.005, "command": "python docs/scripts/robot_estimation.py"}
    Path(__file__).resolve().parent.parent.joinpath("robot_estimation.json").write_text(
        json.dumps({"meta": meta, "results": results}, indent=1) + "\n")
    print("| case | estimator | RMS tilt error [°] | max tilt error [°] | RMS α̇ error [°/s] | RMS v error [mm/s] "
          "| final position error [mm] | final heading error [°] | path [m] |")
    print("|---|---|---|---|---|---|---|---|---|")
    for case, r in results.items():
        for est, v in r.items():
            print(f"| {case} | {est} | {v['rms_tilt_deg']:.3f} | {v['max_tilt_deg']:.2f} | {v['rms_tilt_rate_deg_s']:.3f} "
                  f"| {v['rms_speed_mm_s']:.1f} | {v['final_position_error_mm']:.1f} | {v['final_heading_error_deg']:.2f} "
                  f"| {v['path_m']:.2f} |")


if __name__ == "__main__":
    main()
