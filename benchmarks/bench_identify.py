"""Benchmark of the identification (``docs/identification.md``) on synthetic logs of hidden robots.

    python benchmarks/bench_identify.py              # 20 robots
    python benchmarks/bench_identify.py --n 3        # a quick look
    python benchmarks/bench_identify.py --resummarize   # the summary of the committed runs again

Each hidden robot draws, uniformly and independently: M_b, c_z, I_y, I_wa within ±20 % of Table 2;
per motor k_t = k_e and R_a within ±10 % of the default DCMotor; per wheel the viscous and the
Coulomb friction within ±30 % of the default WheelFriction.  Its four logs are simulated through
the robot preset's sensors (biases, random walk, noise, quantisation, encoder counts; RK4 at 4×
the fit's substeps): ``pendulum`` bare and with 0.5 kg at 0.25 m, ``wheels-free`` bare and with
1.5e-3 kg m² added to each wheel (8 s and 16 s).  Known: M_b (weighed).  Targets: c_z, I_y within
3 %, k_t, R_a within 3 %, friction within 20 % for >= 18 of the 20; every estimate's true error
within 3σ for >= 95 % of the estimates.  Writes ``benchmarks/results/bench_identify.json``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

from _common import RESULTS, write
from mipctl import DCMotor, Params, WheelFriction
from mipctl.identify import experiment, fit, robot_values

GROUPS = {"c_z": ("c_z",), "I_y": ("I_y",), "torque_constant": ("torque_constant_r", "torque_constant_l"),
          "resistance": ("resistance_r", "resistance_l"),
          "friction": ("viscous_r", "viscous_l", "coulomb_r", "coulomb_l")}
TARGET = {"c_z": 0.03, "I_y": 0.03, "torque_constant": 0.03, "resistance": 0.03, "friction": 0.20}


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
    rel = {k: float(v / truth[k] - 1.0) for k, v in idf.estimates.items()}
    z = {k: float((v - truth[k]) / idf.stderr[k]) for k, v in idf.estimates.items()}
    ok = {g: bool(all(abs(rel[n]) <= TARGET[g] for n in names)) for g, names in GROUPS.items()}
    return {"robot": i, "seconds_fit": idf.seconds, "seconds_simulate": t_sim, "rel_error": rel, "z": z,
            "within_target": ok, "variance": idf.variance, "evaluations": idf.evaluations,
            "converged": idf.converged, "undetermined": sorted(idf.undetermined)}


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


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=20, help="hidden robots (default 20)")
    ap.add_argument("--resummarize", action="store_true",
                    help="recompute the summary of the committed results' runs (no fit)")
    args = ap.parse_args(argv)
    if args.resummarize:
        data = json.loads((RESULTS / "bench_identify.json").read_text())
        data["summary"] = summarize(data["runs"])
        (RESULTS / "bench_identify.json").write_text(json.dumps(data, indent=1) + "\n")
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
