"""The imperfections builders fight, and what each costs: the ablation of docs/robot.md, "Imperfections".

    python benchmarks/bench_ablation.py            # writes benchmarks/results/bench_ablation.json
    python benchmarks/bench_ablation.py --n 50     # fewer runs (not for the docs)

1. **The target row**: ``Realism.robot(imperfect=True)`` — the calibrated robot with every
   effect of issue 22's items 3–5 on and every compensation on (EKF, posture law; compiled
   loop) — on the first ``n`` (200) runs of ``mipctl.compare.random_set(1000, seed=0)``, 25 s:
   success = status ok, within 2 cm and 2° of the goal (true state) from some time ≤ 20 s to the
   end, peak |α| ≤ 0.35 rad (bench_robot.py's definition); falls; peak |α|. The paper's x(0) to
   the origin on 20 seeds: the time from which it stays within 2 cm / 2° (≤ 12 s counts); and
   the same row on the whole set of 1000 (``target_1000``), the issue's definition.
2. **The ablation**: the same runs with each effect off (the rest on; an effect off takes
   its compensation with it) and with each compensation off (the rest on), and the preset
   without imperfections; then the balance-point trim's choice: the on-line trim at 0.1 and
   0.5 /s with the start-up trim, and the firmware before the start-up trim (on-line at 0.5 /s
   only; with the paper's x(0) too).
3. **Cortex-M4F** (when ``arm-none-eabi-gcc`` and ``qemu-system-arm`` are installed): the sizes
   of the exported EKF + posture pipeline with the compensations (``mipctl.export.cortexm``, as
   bench_safety.py) and without, and the emulated float build against the host's over the
   samples of a recorded run.
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import write  # noqa: E402

import mipctl  # noqa: E402
from mipctl.compare import random_set  # noqa: E402
from mipctl.export import Pipeline, cortexm, export_c, load_c  # noqa: E402
from mipctl.safety import Safety  # noqa: E402
from mipctl.realism import BUILDER, COMPENSATIONS, EFFECTS  # noqa: E402
from mipctl.sensors import IMU, Sensors  # noqa: E402

DURATION, BY, TOL_POS, TOL_ANG, ALPHA_MAX, PAPER_BY = 25.0, 20.0, 0.02, math.radians(2.0), 0.35, 12.0
FULL = mipctl.Realism.robot(imperfect=True)


def cases() -> dict[str, tuple[str, mipctl.Realism]]:
    out = {"all": ("every effect and compensation on (the target row)", FULL),
           "none": ("no imperfection (Realism.robot())", mipctl.Realism.robot())}
    out["effect: gyro power-up bias"] = ("gyro power-up bias off (the residual 0.1 °/s of Sensors())",
                                         FULL.replace(sensors=Sensors(imu=IMU(), encoders=FULL.sensors.encoders)))
    for name, change in EFFECTS.items():
        out[f"effect: {name}"] = (f"{name} off", FULL.replace(imperfections=BUILDER.replace(**change)))
    for name, change in COMPENSATIONS.items():
        out[f"compensation: {name}"] = (f"{name} off", FULL.replace(imperfections=BUILDER.replace(**change)))
    # the balance-point trim's choice: the on-line trim's rate with the start-up trim, and the firmware before it
    for rate in (0.1, 0.5):
        out[f"trim: on-line {rate:g} /s"] = (f"the on-line trim at {rate:g} /s (start-up trim on)",
                                             FULL.replace(imperfections=BUILDER.replace(trim=rate)))
    out["trim: before"] = ("no start-up trim, the on-line trim at 0.5 /s (the firmware before the start-up trim)",
                           FULL.replace(imperfections=BUILDER.replace(startup_trim=False, trim=0.5)))
    return out


def success(b) -> np.ndarray:
    return (b.status_code == 0) & (b.t_settle_pose <= BY) & (b.peak_alpha <= ALPHA_MAX)


def random_case(X, G, R) -> dict:
    t = time.perf_counter()
    b = mipctl.simulate_batch(X, controller="posture", goal=G, realism=R, duration=DURATION,
                              pose_tolerance=(TOL_POS, TOL_ANG), tolerances=(TOL_POS,))
    pe = b.final_pos_err
    return {"n": len(X), "wall_s": time.perf_counter() - t, "success_rate": float(success(b).mean()),
            "fell": int((b.status_code != 0).sum()), "peak_alpha_max": float(b.peak_alpha.max()),
            "fail_peak_alpha": int((b.peak_alpha > ALPHA_MAX).sum()),
            "final_pos_err_mm_p50_p90_max": [float(v) for v in 1e3 * np.percentile(pe, [50, 90, 100])]}


def paper_case(R, seeds: int) -> dict:
    ts = []
    for s in range(seeds):
        b = mipctl.simulate_batch(np.array([mipctl.PAPER_X0]), controller="posture", realism=R.replace(seed=s),
                                  duration=DURATION, pose_tolerance=(TOL_POS, TOL_ANG), tolerances=(TOL_POS,))
        ts.append(float(b.t_settle_pose[0]) if b.status_code[0] == 0 else math.inf)
    ts = np.array(ts)
    return {"seeds": seeds, "within_by_12s": int((ts <= PAPER_BY).sum()),
            "t_within_2cm_2deg": [None if not math.isfinite(v) else v for v in ts]}


def cortex_m4() -> dict:
    if not (cortexm.have_cross_compiler() and cortexm.have_qemu()):
        return {"skipped": "arm-none-eabi-gcc or qemu-system-arm not installed"}
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
    from _robot_data import record
    out = {}
    rec = record(duration=1.0, seed=7)
    with tempfile.TemporaryDirectory() as tmp:
        for imp_name, imp in (("compensations", BUILDER), ("none", None)):
            for prec in ("float", "double"):
                d = export_c(Pipeline("posture", "ekf", safety=Safety(arm="hold"), imperfections=imp),
                             Path(tmp) / f"{imp_name}{prec}", precision=prec)
                obj, fw = cortexm.object_sizes(d), cortexm.firmware_sizes(d)
                out[f"ekf_posture_{prec}_{imp_name}"] = {**obj, **fw, "ram_with_stack": fw["ram_static"] +
                                                         obj["stack_step"]}
        d = export_c(Pipeline("posture", "ekf", imperfections=BUILDER), Path(tmp) / "qemu", precision="float")
        target = cortexm.run_qemu(d, rec.states[0], rec.readings[0, 6:], rec.readings[1:])
        c = load_c(d)
        c.reset(rec.states[0], rec.readings[0, 6:])
        host = np.array([np.r_[o.duty, o.torque, o.estimate] for o in (c.step(r) for r in rec.readings[1:])])
        out["qemu_float_compensations"] = {"samples": len(host), "max_rel_diff": float(
            np.max(np.abs(target[:, :11] - host) / np.maximum(1.0, np.abs(host))))}
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=200)
    ap.add_argument("--seeds", type=int, default=20)
    args = ap.parse_args()
    X, G = random_set(1000, seed=0)
    X, G = X[:args.n], G[:args.n]
    mipctl.simulate_batch(X[:64], controller="posture", goal=G[:64], realism=FULL, duration=0.1)  # compile / load
    rows = {}
    for key, (label, R) in cases().items():
        rows[key] = {"label": label, **random_case(X, G, R)}
        if key in ("all", "none", "trim: before"):
            rows[key]["paper_x0"] = paper_case(R, args.seeds)
        print(f"{key:40s} {rows[key]['success_rate']:.3f} fell {rows[key]['fell']} "
              f"peak {rows[key]['peak_alpha_max']:.3f} {rows[key]['final_pos_err_mm_p50_p90_max']}", file=sys.stderr)
    Xa, Ga = random_set(1000, seed=0)   # the target row on the whole set too
    target = {"label": "every effect and compensation on, random_set(1000, seed=0)", **random_case(Xa, Ga, FULL)}
    print(f"{'all, 1000 runs':40s} {target['success_rate']:.3f} fell {target['fell']} "
          f"peak {target['peak_alpha_max']:.3f} {target['final_pos_err_mm_p50_p90_max']}", file=sys.stderr)
    cm = cortex_m4()
    print("cortex-m4", cm, file=sys.stderr)
    write("bench_ablation", {"command": "python benchmarks/bench_ablation.py", "n": args.n,
                             "set": f"the first {args.n} of mipctl.compare.random_set(1000, seed=0)",
                             "duration": DURATION, "success_by": BY, "builder": BUILDER.to_dict(), "rows": rows,
                             "target_1000": target,
                             "cortex_m4": cm})


if __name__ == "__main__":
    main()
