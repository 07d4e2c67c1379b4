"""Benchmark of the identification (``docs/identification.md``) on synthetic logs of hidden robots.

    python benchmarks/bench_identify.py              # 20 robots
    python benchmarks/bench_identify.py --n 3        # a quick look
    python benchmarks/bench_identify.py --resummarize   # the summary of the committed runs again
    python benchmarks/bench_identify.py --part spin  # the yaw inertia from spin logs (20 robots)
    python benchmarks/bench_identify.py --part loop --n 5 --starts 1000   # closing the loop
    python benchmarks/bench_identify.py --part deadband   # the bridges' deadband (20 robots)

Each hidden robot draws, uniformly and independently: M_b, c_z, I_y, I_wa within ±20 % of Table 2;
per motor k_t = k_e and R_a within ±10 % of the default DCMotor; per wheel the viscous and the
Coulomb friction within ±30 % of the default WheelFriction.  Its four logs are simulated through
the robot preset's sensors (biases, random walk, noise, quantisation, encoder counts; RK4 at 4×
the fit's substeps): ``pendulum`` bare and with 0.5 kg at 0.25 m, ``wheels-free`` bare and with
1.5e-3 kg m² added to each wheel (8 s and 16 s).  Known: M_b (weighed).  Targets: c_z, I_y within
3 %, k_t, R_a within 3 %, friction within 20 % for >= 18 of the 20; every estimate's true error
within 3σ for >= 95 % of the estimates.  Writes ``benchmarks/results/bench_identify.json``.

``--part spin``: 20 other hidden robots, drawn as above and I_z within ±20 % of Table 2, with one
motor and one friction for both wheels (the closed loop's plant has one of each); their logs:
``wheels-free`` bare and with 1.5e-3 kg m² (16 s each) and ``spin`` (12 s, the closed loop of the
robot as built); one fit of the three, M_b known.  Target: I_z within 5 % for >= 18 of the 20.
Writes ``benchmarks/results/bench_identify_spin.json``.

``--part loop``: the first ``--n`` robots of the spin part; their five logs (the bench's four and
``spin``), one fit (M_b known), ``Identification.to_params()``; then the random set
(``mipctl.compare.random_set(--starts, seed=0)``, 25 s) on each robot (its parameters, motor and
friction; the calibrated preset's geometry residuals, R, b, E_d) with the posture law and the EKF
on board believing the robot's true parameters, and believing the identified ones (both with the
rotor's N² J on the wheel axle; the on-board motor model is the true motor in both: the robot
chain's).  Success as ``bench_robot.py``'s: status ok, within 2 cm and 2° from some time <= 20 s,
peak |α| <= 0.35 rad.  Target: the identified parameters' success rate within 1 percentage point of
the true parameters'.  Also the ``balance`` refinement: a 12 s balance log of each robot
(``mipctl.identify.spin.balance_log``), ``refine`` started from the fit (its prior), the errors
before and after, and the random set on the refined parameters too.
Writes ``benchmarks/results/bench_identify_loop.json``.

``--part deadband``: the bench part's hidden robots (their motors, frictions and I_wa) with a duty
deadband drawn uniformly within 3–6 % (both bridges: ``Realism.robot(imperfections=
Imperfections(deadband=...))``, the robot preset's sensors otherwise); their ``wheels-free`` logs
bare and with 1.5e-3 kg m² (16 s each), one fit.  Target: each wheel's deadband within 20 % for
>= 18 of the 20, its true error inside 3σ.  Writes ``benchmarks/results/bench_identify_deadband.json``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

from _common import RESULTS, write
from mipctl import DCMotor, Params, Realism, WheelFriction
from mipctl.identify import experiment, fit, robot_values
from mipctl.fileio import write_file

GROUPS = {"c_z": ("c_z",), "I_y": ("I_y",), "torque_constant": ("torque_constant_r", "torque_constant_l"),
          "resistance": ("resistance_r", "resistance_l"),
          "friction": ("viscous_r", "viscous_l", "coulomb_r", "coulomb_l")}
TARGET = {"c_z": 0.03, "I_y": 0.03, "torque_constant": 0.03, "resistance": 0.03, "friction": 0.20}
SPIN_TARGET = 0.05
DEADBAND_TARGET = 0.20
DEADBANDS = ("deadband_r", "deadband_l")


def hidden_robot(i: int):
    rng = np.random.default_rng(np.random.SeedSequence([2026, i]))
    u = lambda r: 1.0 + r * (2.0 * rng.random() - 1.0)   # noqa: E731
    p0, m0, f0 = Params.paper(), DCMotor(), WheelFriction()
    p = p0.replace(M_b=p0.M_b * u(0.2), c_z=p0.c_z * u(0.2), I_y=p0.I_y * u(0.2), I_wa=p0.I_wa * u(0.2))
    motors = []
    for _ in range(2):
        k = m0.torque_constant * u(0.1)
        motors.append(DCMotor(torque_constant=k, emf_constant=k, resistance=m0.resistance * u(0.1)))
    frictions = tuple(WheelFriction(f0.viscous * u(0.3), f0.coulomb * u(0.3)) for _ in range(2))
    return p, tuple(motors), frictions


def one(i: int) -> dict:
    p, motors, frictions = hidden_robot(i)
    t0 = time.perf_counter()
    kw = dict(friction=frictions)
    logs = [experiment("pendulum", p, motors, seed=4 * i, **kw),
            experiment("pendulum", p, motors, seed=4 * i + 1, added=(0.5, 0.25), **kw),
            experiment("wheels-free", p, motors, seed=4 * i + 2, **kw),
            experiment("wheels-free", p, motors, seed=4 * i + 3, added=1.5e-3, **kw)]
    t_sim = time.perf_counter() - t0
    idf = fit(logs, known={"M_b": p.M_b})
    truth = robot_values(p, motors, frictions)
    # (the deadbands' truth is 0: their error is absolute, in z)
    rel = {k: float(v / truth[k] - 1.0) for k, v in idf.estimates.items() if truth[k] != 0.0}
    z = {k: float((v - truth[k]) / idf.stderr[k]) for k, v in idf.estimates.items()}
    ok = {g: bool(all(abs(rel[n]) <= TARGET[g] for n in names)) for g, names in GROUPS.items()}
    return {"robot": i, "seconds_fit": idf.seconds, "seconds_simulate": t_sim, "rel_error": rel, "z": z,
            "within_target": ok, "variance": idf.variance, "evaluations": idf.evaluations,
            "converged": idf.converged, "undetermined": sorted(idf.undetermined)}


def spin_robot(i: int):
    """Hidden robot ``i`` of the spin part: one motor and one friction for both wheels."""
    rng = np.random.default_rng(np.random.SeedSequence([2027, i]))
    u = lambda r: 1.0 + r * (2.0 * rng.random() - 1.0)   # noqa: E731
    p0, m0, f0 = Params.paper(), DCMotor(), WheelFriction()
    p = p0.replace(M_b=p0.M_b * u(0.2), c_z=p0.c_z * u(0.2), I_y=p0.I_y * u(0.2), I_z=p0.I_z * u(0.2),
                   I_wa=p0.I_wa * u(0.2))
    k = m0.torque_constant * u(0.1)
    return p, DCMotor(torque_constant=k, emf_constant=k, resistance=m0.resistance * u(0.1)), \
        WheelFriction(f0.viscous * u(0.3), f0.coulomb * u(0.3))


def one_deadband(i: int) -> dict:
    from mipctl.realism import Imperfections

    p, motors, frictions = hidden_robot(i)
    db = float(np.random.default_rng(np.random.SeedSequence([2028, i])).uniform(0.03, 0.06))
    imp = Imperfections(deadband=db)
    kw = dict(friction=frictions, realism=Realism.robot(imperfections=imp))
    logs = [experiment("wheels-free", p, motors, seed=2 * i, **kw),
            experiment("wheels-free", p, motors, seed=2 * i + 1, added=1.5e-3, **kw)]
    idf = fit(logs)
    truth = robot_values(p, motors, frictions, imp)
    rel = {k: float(v / truth[k] - 1.0) for k, v in idf.estimates.items()}
    z = {k: float((v - truth[k]) / idf.stderr[k]) for k, v in idf.estimates.items()}
    return {"robot": i, "deadband": db, "seconds_fit": idf.seconds, "rel_error": rel, "z": z,
            "within_target": bool(all(abs(rel[k]) <= DEADBAND_TARGET for k in DEADBANDS)),
            "evaluations": idf.evaluations, "converged": idf.converged}


def summarize_deadband(rows: list[dict]) -> dict:
    err = [abs(r["rel_error"][k]) for r in rows for k in DEADBANDS]
    zs = [abs(r["z"][k]) for r in rows for k in DEADBANDS]
    others = [abs(v) for r in rows for k, v in r["z"].items() if k not in DEADBANDS and not k.startswith("emf")]
    return {"robots": len(rows), "deadband_within_target": int(sum(r["within_target"] for r in rows)),
            "deadband_max_rel_error": float(max(err)), "deadband_median_rel_error": float(np.median(err)),
            "deadband_inside_3sigma": int(sum(z <= 3.0 for z in zs)), "deadband_estimates": len(zs),
            "others_inside_3sigma": float(np.mean(np.array(others) <= 3.0)),
            "seconds_fit_max": float(max(r["seconds_fit"] for r in rows)),
            "all_converged": bool(all(r["converged"] for r in rows))}


def one_spin(i: int) -> dict:
    p, motor, friction = spin_robot(i)
    t0 = time.perf_counter()
    logs = [experiment("wheels-free", p, motor, seed=3 * i, friction=friction),
            experiment("wheels-free", p, motor, seed=3 * i + 1, added=1.5e-3, friction=friction),
            experiment("spin", p, motor, seed=3 * i + 2, friction=friction)]
    t_sim = time.perf_counter() - t0
    idf = fit(logs, known={"M_b": p.M_b})
    truth = robot_values(p, motor, friction)
    rel = {k: float(v / truth[k] - 1.0) for k, v in idf.estimates.items() if truth[k] != 0.0}
    z = {k: float((v - truth[k]) / idf.stderr[k]) for k, v in idf.estimates.items()}
    return {"robot": i, "seconds_fit": idf.seconds, "seconds_simulate": t_sim, "rel_error": rel, "z": z,
            "within_target": {"I_z": bool(abs(rel["I_z"]) <= SPIN_TARGET)}, "evaluations": idf.evaluations,
            "converged": idf.converged}


def one_loop(i: int, starts: int) -> dict:
    import math
    import warnings

    import mipctl
    from mipctl.actuators import Motors
    from mipctl.compare import random_set
    from mipctl.identify import refine
    from mipctl.identify.fit import channel_sigma
    from mipctl.identify.spin import balance_log
    from mipctl.realism import ROBOT_MISMATCH
    from mipctl.sensors import Sensors

    p, motor, friction = spin_robot(i)
    kw = dict(friction=friction)
    logs = [experiment("pendulum", p, motor, seed=5 * i, **kw),
            experiment("pendulum", p, motor, seed=5 * i + 1, added=(0.5, 0.25), **kw),
            experiment("wheels-free", p, motor, seed=5 * i + 2, **kw),
            experiment("wheels-free", p, motor, seed=5 * i + 3, added=1.5e-3, **kw),
            experiment("spin", p, motor, seed=5 * i + 4, **kw)]
    idf = fit(logs, known={"M_b": p.M_b})
    balance = balance_log(p, motor, seed=5 * i + 5, friction=friction)   # 12 s
    ref = refine([balance], idf, known={"M_b": p.M_b})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mipctl.MipctlWarning)
        ident, refined = idf.to_params(), ref.to_params()
    truth = robot_values(p, motor, friction)
    names = ("c_z", "I_y", "I_z", "I_wa_r", "torque_constant_r", "resistance_r", "viscous_r", "coulomb_r")
    geometry = {k: ROBOT_MISMATCH[k] for k in ("R", "b", "E_d")}
    rl = mipctl.Realism.robot(motors=Motors(motor), friction=friction, mismatch=geometry)
    X, G = random_set(starts, seed=0)
    sigma = channel_sigma(Sensors())
    channel_variance = {k.rsplit(":", 1)[1]: float((v / sigma[k.rsplit(":", 1)[1]]) ** 2)
                        for k, v in ref.residual_rms.items()}
    out = {"robot": i, "seconds_fit": idf.seconds, "seconds_refine": ref.seconds, "refine_converged": ref.converged,
           "refine_evaluations": ref.evaluations, "refine_variance": ref.variance,
           "refine_channel_variance": channel_variance,
           "undetermined": sorted(idf.undetermined), "refine_poor": sorted(ref.undetermined),
           "rel_error_bench": {k: float(idf.value(k) / truth[k] - 1.0) for k in names},
           "rel_error_refined": {k: float(ref.value(k) / truth[k] - 1.0) for k in names},
           "z_refined": {k: float((ref.value(k) - truth[k]) / ref.stderr[k]) for k in names}}
    for name, believed in (("true", p), ("identified", ident), ("refined", refined)):
        b = mipctl.simulate_batch(X, controller="posture", goal=G, realism=rl, params=p,
                                  controller_params=motor.reflected_params(believed), duration=25.0,
                                  pose_tolerance=(0.02, math.radians(2.0)), tolerances=(0.02,))
        ok = (b.status_code == 0) & (b.t_settle_pose <= 20.0) & (b.peak_alpha <= 0.35)
        out[f"success_{name}"] = float(ok.mean())
        out[f"fell_{name}"] = int((b.status_code != 0).sum())
    out["difference_pp"] = 100.0 * (out["success_identified"] - out["success_true"])
    out["difference_refined_pp"] = 100.0 * (out["success_refined"] - out["success_true"])
    return out


def summarize_spin(rows: list[dict]) -> dict:
    err = [abs(r["rel_error"]["I_z"]) for r in rows]
    zs = [abs(r["z"]["I_z"]) for r in rows]
    return {"robots": len(rows), "I_z_within_target": sum(r["within_target"]["I_z"] for r in rows),
            "I_z_max_rel_error": float(max(err)), "I_z_median_rel_error": float(np.median(err)),
            "I_z_inside_3sigma": int(sum(z <= 3.0 for z in zs)),
            "seconds_fit_median": float(np.median([r["seconds_fit"] for r in rows])),
            "seconds_fit_max": float(max(r["seconds_fit"] for r in rows)),
            "seconds_simulate_median": float(np.median([r["seconds_simulate"] for r in rows])),
            "all_converged": bool(all(r["converged"] for r in rows))}


def summarize(rows: list[dict]) -> dict:
    """The targets' counts over the robots; the 3σ coverage over the estimates, the tied
    emf_constant_* (= torque_constant_*) not counted twice."""
    met = {g: sum(r["within_target"][g] for r in rows) for g in GROUPS}
    zs = np.array([abs(v) for r in rows for k, v in r["z"].items() if not k.startswith("emf_constant")])
    max_rel = {g: max(abs(r["rel_error"][n]) for r in rows for n in names) for g, names in GROUPS.items()}
    outside = [f"robot {r['robot']}: {k} {v:.2f}" for r in rows for k, v in r["z"].items()
               if abs(v) > 3.0 and not k.startswith("emf_constant")]
    return {"robots": len(rows), "within_target": met, "max_rel_error": max_rel,
            "inside_3sigma": float(np.mean(zs <= 3.0)), "estimates": int(zs.size), "outside_3sigma": outside,
            "seconds_fit_median": float(np.median([r["seconds_fit"] for r in rows])),
            "seconds_fit_max": float(max(r["seconds_fit"] for r in rows)),
            "evaluations_max": int(max(r["evaluations"] for r in rows)),
            "all_converged": bool(all(r["converged"] for r in rows))}


def _part(n: int, one_robot, line, summarize_rows, name: str, targets: dict) -> int:
    """Run ``one_robot`` on the first ``n`` robots (``line``: the progress line of a row), write
    ``name``'s results with their summary and ``targets``."""
    rows = []
    for i in range(n):
        rows.append(one_robot(i))
        print(f"robot {i}: {line(rows[-1])}", file=sys.stderr)
    summary = summarize_rows(rows)
    print(summary, file=sys.stderr)
    write(name, {"summary": summary, "targets": targets, "runs": rows})
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=20, help="hidden robots (default 20)")
    ap.add_argument("--resummarize", action="store_true",
                    help="recompute the summary of the committed results' runs (no fit)")
    ap.add_argument("--part", default="bench",
                    choices=["bench", "spin", "loop", "deadband"],
                    help="bench: the bench experiments (default); spin: the yaw inertia; loop: closing the loop; "
                         "deadband: the bridges' deadband")
    ap.add_argument("--starts", type=int, default=1000, help="--part loop: starts of the random set (default 1000)")
    args = ap.parse_args(argv)
    if args.part == "loop":
        rows = []
        for i in range(args.n):
            rows.append(one_loop(i, args.starts))
            r = rows[-1]
            print(f"robot {i}: success true {100 * r['success_true']:.1f} %, identified "
                  f"{100 * r['success_identified']:.1f} % ({r['difference_pp']:+.1f} pp), refined "
                  f"{100 * r['success_refined']:.1f} %; refine {r['seconds_refine']:.1f} s, errors bench -> refined "
                  + ", ".join(f"{k} {100 * r['rel_error_bench'][k]:+.2f} -> {100 * r['rel_error_refined'][k]:+.2f} %"
                              for k in r["rel_error_bench"]), file=sys.stderr)
        diffs = [r["difference_pp"] for r in rows]
        dref = [r["difference_refined_pp"] for r in rows]
        names = list(rows[0]["rel_error_bench"])
        summary = {"robots": len(rows), "starts": args.starts, "within_1pp": int(sum(abs(d) <= 1.0 for d in diffs)),
                   "difference_pp_max_abs": float(max(abs(d) for d in diffs)),
                   "refined_within_1pp": int(sum(abs(d) <= 1.0 for d in dref)),
                   "difference_refined_pp_max_abs": float(max(abs(d) for d in dref)),
                   "success_true_mean": float(np.mean([r["success_true"] for r in rows])),
                   "success_identified_mean": float(np.mean([r["success_identified"] for r in rows])),
                   "success_refined_mean": float(np.mean([r["success_refined"] for r in rows])),
                   "max_abs_rel_error_bench": {k: float(max(abs(r["rel_error_bench"][k]) for r in rows))
                                               for k in names},
                   "max_abs_rel_error_refined": {k: float(max(abs(r["rel_error_refined"][k]) for r in rows))
                                                 for k in names},
                   "refined_inside_3sigma": int(sum(abs(v) <= 3.0 for r in rows for v in r["z_refined"].values())),
                   "refined_estimates": int(sum(len(r["z_refined"]) for r in rows)),
                   "seconds_refine_max": float(max(r["seconds_refine"] for r in rows)),
                   "refine_variance_range": [float(min(r["refine_variance"] for r in rows)),
                                             float(max(r["refine_variance"] for r in rows))],
                   "refine_channel_variance_max": {c: float(max(r["refine_channel_variance"][c] for r in rows))
                                                   for c in rows[0]["refine_channel_variance"]},
                   "refine_all_converged": bool(all(r["refine_converged"] for r in rows))}
        print(summary, file=sys.stderr)
        write("bench_identify_loop", {"summary": summary, "target_pp": 1.0, "runs": rows})
        return 0
    if args.part == "deadband":
        return _part(args.n, one_deadband, lambda r: f"deadband {100 * r['deadband']:.2f} %: " + ", ".join(
            f"{k} {100 * r['rel_error'][k]:+.2f} % ({r['z'][k]:+.2f} sigma)" for k in DEADBANDS)
            + f", fit {r['seconds_fit']:.1f} s", summarize_deadband, "bench_identify_deadband",
            {"deadband": DEADBAND_TARGET})
    if args.part == "spin":
        return _part(args.n, one_spin, lambda r: f"I_z {100 * r['rel_error']['I_z']:+.2f} % ({r['z']['I_z']:+.2f} "
                     f"sigma), fit {r['seconds_fit']:.1f} s, simulated in {r['seconds_simulate']:.1f} s",
                     summarize_spin, "bench_identify_spin", {"I_z": SPIN_TARGET})
    if args.resummarize:
        data = json.loads((RESULTS / "bench_identify.json").read_text())
        data["summary"] = summarize(data["runs"])
        write_file((RESULTS / "bench_identify.json"), json.dumps(data, indent=1) + "\n")
        print(data["summary"], file=sys.stderr)
        return 0
    rows = []
    for i in range(args.n):
        rows.append(one(i))
        r = rows[-1]
        worst = max(abs(v) for v in r["z"].values())
        print(f"robot {i}: fit {r['seconds_fit']:.1f} s ({r['evaluations']} evaluations), worst |z| {worst:.2f}, "
              + ", ".join(f"{g} {'ok' if v else 'MISS'}" for g, v in r["within_target"].items()), file=sys.stderr)
    summary = summarize(rows)
    print(summary, file=sys.stderr)
    write("bench_identify", {"summary": summary, "targets": TARGET, "runs": rows})
    return 0


if __name__ == "__main__":
    sys.exit(main())
