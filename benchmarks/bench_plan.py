"""Minimum-time planning: T*, the planner's cost and accuracy, and how close the controllers come.

    python benchmarks/bench_plan.py planner          # T* of the named scenarios, 20 random pairs
    python benchmarks/bench_plan.py track            # plan-and-track: named scenarios + --n-track random
    python benchmarks/bench_plan.py posture          # posture controller, default and other gains
    python benchmarks/bench_plan.py others           # lqr, pathak, paper on the named scenarios
    python benchmarks/bench_plan.py all
    python benchmarks/bench_plan.py track-shard --n-track 1000 --case nominal --shard 0/2   # (and 1/2, realism)
    python benchmarks/bench_plan.py track-merge --n-track 1000   # the shards -> track.random_full
    python benchmarks/bench_plan.py tables           # Markdown tables of docs/planning.md from the JSON

Writes (merges into) ``benchmarks/results/bench_plan.json``; ``docs/planning.md`` quotes it.
All runs on the complete model, RK4 dt = 1 ms, 25 s, the comparison's success rule
(:meth:`mipctl.BatchResult.success`: within 1 cm and 1° from some time ≤ 20 s to the end,
|τ| ≤ 1.5 N m, |α| ≤ 0.35 rad, no fall), nominal (continuous loop) and under
:data:`mipctl.realism.REALISTIC`.  Time / T* uses T* of the ``planner`` part (bounds 1.5 N m,
0.35 rad, 1.5 m/s, 3 rad/s; the best of 3 warm starts).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import RESULTS, machine  # noqa: E402

from mipctl import simulate_batch  # noqa: E402
from mipctl.compare import T_STAR_BOUNDS, random_set, scenarios  # noqa: E402
from mipctl.controllers.posture import PostureController  # noqa: E402
from mipctl.controllers.track import PlanTracker  # noqa: E402
from mipctl.integrators import rk4_step  # noqa: E402
from mipctl.models import FullModel  # noqa: E402
from mipctl.plan import min_time  # noqa: E402
from mipctl.realism import REALISTIC  # noqa: E402
from mipctl.fileio import write_file

OUT = RESULTS / "bench_plan.json"
#: the bounds of T* and of the planner runs: the comparison's (success rule + cruise limits)
BOUNDS = dict(T_STAR_BOUNDS)
#: posture gain sets explored (defaults first); see docs/planning.md
POSTURE_SETS = {
    "defaults": {},
    "fast turn": {"k_theta": 6.0, "k_omega": 15.0},
    "fast turn + a_max 2": {"a_max": 2.0, "k_theta": 6.0, "k_omega": 15.0},
    "fast turn + a_max 1.2, v_sat 0.4, q_p 60": {"a_max": 1.2, "v_sat": 0.4, "q_p": 60.0, "k_theta": 6.0,
                                                 "k_omega": 15.0},
    "aggressive": {"q_p": 100.0, "a_max": 1.2, "v_sat": 0.45, "k_theta": 6.0, "k_omega": 15.0},
}


def _named():
    sc = scenarios()
    names = list(sc)
    return names, np.array([sc[k][0] for k in names], float), np.array([sc[k][1] for k in names], float)


def _load() -> dict:
    return json.loads(OUT.read_text()) if OUT.exists() else {}


def _save(key: str, value) -> None:
    data = _load()
    data[key] = value
    data["benchmark"] = "bench_plan"
    data.setdefault("machine", {})[key] = machine()
    OUT.parent.mkdir(parents=True, exist_ok=True)
    write_file(OUT, json.dumps(data, indent=1, default=float) + "\n")
    print(f"-> {OUT} [{key}]", file=sys.stderr)


def _fin(x):
    return None if x is None or not math.isfinite(float(x)) else float(x)


# ---------------------------------------------------------------------------- planner
def _plan_record(p, wall: float) -> dict:
    f = FullModel(p.params).derivative
    s = p.states[:-1].copy()
    m = 10 * p.substeps
    for _ in range(m):
        s = rk4_step(f, s, p.torques, p.h / m)
    t, S, _ = p.dense(1e-3)
    w = p.states[:, 6]
    big = w[np.abs(w) > 0.5]
    return {"T": p.T, "status": p.status, "success": p.success, "wall_s": wall,
            "iterations": [st for st in p.meta.get("starts", [])],
            "consistency_error": p.meta.get("consistency_error"),
            "fine_integration_error": float(np.max(np.abs(s - p.states[1:]))),
            "node_bound_violation": p.bound_violation(),
            "dense_max": {"alpha": float(np.max(np.abs(S[:, 3]))), "v": float(np.max(np.abs(S[:, 5]))),
                          "theta_dot": float(np.max(np.abs(S[:, 6])))},
            "yaw_sign_changes": int(np.sum(np.diff(np.sign(big)) != 0)) if len(big) else 0}


def part_planner(n_random: int) -> dict:
    names, X, G = _named()
    named = {}
    for i, name in enumerate(names):
        t0 = time.perf_counter()
        p = min_time(X[i], G[i], **BOUNDS, starts=3)
        rec = _plan_record(p, time.perf_counter() - t0)
        t0 = time.perf_counter()
        fine = min_time(X[i], G[i], **BOUNDS, N=120, warm_start=p)
        rec["T_N120"] = fine.T
        rec["wall_N120_s"] = time.perf_counter() - t0
        named[name] = rec
        print(f"{name:14s} T*={p.T:.4f} (N=120: {fine.T:.4f}) wall={rec['wall_s']:.1f}s "
              f"cons={rec['consistency_error']:.1e} fine={rec['fine_integration_error']:.1e} "
              f"dense max alpha={rec['dense_max']['alpha']:.4f}", flush=True)
    Xr, Gr = random_set(n_random, seed=0)
    rnd = []
    for i in range(n_random):
        t0 = time.perf_counter()
        p = min_time(Xr[i], Gr[i], **BOUNDS, raise_on_failure=False)
        wall = time.perf_counter() - t0
        rec = {"i": i, "T": p.T, "status": p.status, "success": p.success, "wall_s": wall,
               "consistency_error": p.meta.get("consistency_error"), "node_bound_violation": p.bound_violation()}
        rnd.append(rec)
        print(f"random {i:2d} T={p.T:.3f} {p.status} wall={wall:.1f}s", flush=True)
    walls = [r["wall_s"] for r in rnd]
    out = {"command": "python benchmarks/bench_plan.py planner", "bounds": BOUNDS,
           "settings": {"N": 60, "substeps": 6, "named_starts": 3, "random_starts": 1},
           "t_star": {k: v["T"] for k, v in named.items()}, "named": named,
           "random": {"n": n_random, "n_success": int(sum(r["success"] for r in rnd)),
                      "wall_max_s": max(walls), "wall_median_s": float(np.median(walls)),
                      "consistency_max": max(r["consistency_error"] or 0.0 for r in rnd), "runs": rnd},
           "named_wall_max_s": max(v["wall_s"] for v in named.values())}
    _save("planner", out)
    return out


def _t_star() -> dict:
    data = _load()
    if "planner" not in data:
        raise SystemExit("run `python benchmarks/bench_plan.py planner` first (T* of the named scenarios)")
    return data["planner"]["t_star"]


# ---------------------------------------------------------------------------- runs
def _named_runs(ctrl_factory, names, X, G, ts, label_realism) -> tuple[dict, dict]:
    out = {}
    extra = {}
    for label, rl in (("nominal", None), ("realism", REALISTIC)):
        ctrl = ctrl_factory()
        t0 = time.perf_counter()
        r = simulate_batch(X, controller=ctrl, goal=G, duration=25.0, realism=rl, mode="trajectories",
                           record_every=10)
        ok = r.success(20.0)
        rows = {}
        for j, n in enumerate(names):
            S = r.states[j]
            e = np.hypot(S[:, 0], S[:, 1])
            within = {}
            for lim in (0.5, 0.1, 0.03):           # last time the run was farther than lim, + one sample
                far = np.flatnonzero(e >= lim)
                within[str(lim)] = float(r.t[far[-1] + 1]) if len(far) and far[-1] + 1 < len(e) else (
                    0.0 if not len(far) else None)
            tset = _fin(r.t_settle_pose[j])
            rows[n] = {"success": bool(ok[j]), "t_settle": tset,
                       "ratio": None if tset is None else tset / ts[n],
                       "final_pos_err": float(r.final_pos_err[j]),
                       "final_ang_err_deg": float(np.degrees(r.final_ang_err[j])),
                       "peak_tau": float(r.peak_torque[j]), "peak_alpha": float(r.peak_alpha[j]),
                       "peak_v": float(np.nanmax(np.abs(S[:, 5]))), "peak_theta_dot": float(np.nanmax(np.abs(S[:, 6]))),
                       "status": str(r.status[j]), "t_within_m": within}
        out[label] = {"wall_s": time.perf_counter() - t0, "scenarios": rows,
                      "max_ratio": max((v["ratio"] if v["ratio"] is not None else math.inf) for v in rows.values()),
                      "n_success": int(ok.sum())}
        extra[label] = ctrl
        print(f"  {label}: " + " ".join(f"{v['ratio']:.2f}{'' if v['success'] else '!'}" if v["ratio"] else "never"
                                        for v in rows.values()), flush=True)
    return out, extra


def _random_runs(ctrl_factory, n: int) -> dict:
    Xr, Gr = random_set(n, seed=0)
    out = {}
    for label, rl in (("nominal", None), ("realism", REALISTIC)):
        t0 = time.perf_counter()
        r = simulate_batch(Xr, controller=ctrl_factory(), goal=Gr, duration=25.0, realism=rl)
        ok = r.success(20.0)
        fin = np.isfinite(r.t_settle_pose)
        out[label] = {"n": n, "success_rate": float(ok.mean()), "n_success": int(ok.sum()),
                      "failures": [int(i) for i in np.flatnonzero(~ok)],
                      "t_settle_median": float(np.median(r.t_settle_pose[fin])) if fin.any() else None,
                      "t_settle_max": float(r.t_settle_pose[fin].max()) if fin.any() else None,
                      "peak_tau_max": float(r.peak_torque.max()), "peak_alpha_max": float(r.peak_alpha.max()),
                      "fell": int((r.status_code != 0).sum()), "wall_s": time.perf_counter() - t0}
        print(f"  random {label}: {100 * ok.mean():.1f} % ({int(ok.sum())}/{n}) in {out[label]['wall_s']:.0f}s",
              flush=True)
    return out


def part_track(n_track: int) -> dict:
    ts = _t_star()
    names, X, G = _named()
    print("plan and track (named)", flush=True)
    named, ctrls = _named_runs(PlanTracker, names, X, G, ts, True)
    named["plans_T"] = {n: float(p.T) for n, p in zip(names, ctrls["nominal"].plans)}
    named["plan_failures"] = [n for n, e in zip(names, ctrls["nominal"].plan_errors) if e]
    out = {"command": f"python benchmarks/bench_plan.py track --n-track {n_track}",
           "options": ctrls["nominal"].describe()["options"], "named": named}
    old = _load().get("track", {})
    for key in ("random_full", "random_full_command"):   # the sharded 1000-run set (track-merge)
        if key in old:
            out[key] = old[key]
    if n_track:
        print(f"plan and track (random {n_track})", flush=True)
        out["random"] = _random_runs(PlanTracker, n_track)
    _save("track", out)
    return out


SHARDS = RESULTS / "bench_plan_shards"


def part_track_shard(n: int, case: str, shard: str) -> dict:
    """Plan-and-track on rows k, k+M, ... of ``random_set(n, seed=0)`` (``shard`` = "k/M"), with
    the same run ids (hence the same noise and plant draws) as one batch of all n rows; written to
    ``bench_plan_shards/`` so that M processes can share the planning (one plan per row)."""
    k, m = (int(v) for v in shard.split("/"))
    Xr, Gr = random_set(n, seed=0)
    idx = np.arange(k, n, m)
    t0 = time.perf_counter()
    r = simulate_batch(Xr[idx], controller=PlanTracker(), goal=Gr[idx], duration=25.0,
                       realism=REALISTIC if case == "realism" else None, run_ids=idx)
    ok = r.success(20.0)
    rec = {"n": n, "case": case, "shard": shard, "rows": idx.tolist(), "success": ok.tolist(),
           "t_settle": [_fin(v) for v in r.t_settle_pose], "peak_tau": r.peak_torque.tolist(),
           "peak_alpha": r.peak_alpha.tolist(), "status": [str(s) for s in r.status],
           "wall_s": time.perf_counter() - t0}
    SHARDS.mkdir(parents=True, exist_ok=True)
    write_file((SHARDS / f"{case}_{n}_{k}of{m}.json"), json.dumps(rec) + "\n")
    print(f"  shard {shard} {case}: {int(ok.sum())}/{len(idx)} in {rec['wall_s']:.0f} s", flush=True)
    return rec


def part_track_merge(n: int) -> dict:
    """The shards of :func:`part_track_shard` as ``track.random_full`` (every row exactly once)."""
    data = _load()
    track = data.get("track", {})
    full = {}
    for case in ("nominal", "realism"):
        recs = [json.loads(f.read_text()) for f in sorted(SHARDS.glob(f"{case}_{n}_*.json"))]
        rows = [i for rc in recs for i in rc["rows"]]
        if sorted(rows) != list(range(n)):
            raise SystemExit(f"{case}: the shards hold {len(rows)} rows, not each of the {n} once")
        ok = np.array([s for rc in recs for s in rc["success"]])
        ts = np.array([np.nan if v is None else v for rc in recs for v in rc["t_settle"]])
        fin = np.isfinite(ts)
        full[case] = {"n": n, "success_rate": float(ok.mean()), "n_success": int(ok.sum()),
                      "failures": sorted(int(i) for rc in recs for i, s in zip(rc["rows"], rc["success"]) if not s),
                      "t_settle_median": float(np.median(ts[fin])) if fin.any() else None,
                      "t_settle_max": float(ts[fin].max()) if fin.any() else None,
                      "peak_tau_max": float(max(v for rc in recs for v in rc["peak_tau"])),
                      "peak_alpha_max": float(max(v for rc in recs for v in rc["peak_alpha"])),
                      "fell": int(sum(s != "ok" for rc in recs for s in rc["status"])),
                      "wall_s_sum": float(sum(rc["wall_s"] for rc in recs)), "shards": len(recs)}
        print(f"  random {case}: {100 * ok.mean():.1f} % ({int(ok.sum())}/{n})", flush=True)
    track["random_full"] = full
    track["random_full_command"] = (f"python benchmarks/bench_plan.py track-shard --n-track {n} --case CASE "
                                    f"--shard K/M (each K, both cases), then track-merge --n-track {n}")
    _save("track", track)
    return full


def part_posture(n_posture: int, sets: list[str]) -> dict:
    ts = _t_star()
    names, X, G = _named()
    data = _load().get("posture", {"sets": {}})
    for key in sets:
        gains = POSTURE_SETS[key]
        print(f"posture {key}: {gains}", flush=True)
        named, _ = _named_runs(lambda: PostureController(gains=gains), names, X, G, ts, True)
        rec = {"gains": gains, "named": named}
        if n_posture:
            rec["random"] = _random_runs(lambda: PostureController(gains=gains), n_posture)
        elif "random" in data["sets"].get(key, {}):
            rec["random"] = data["sets"][key]["random"]      # --n-posture 0: keep the random results
        data["sets"][key] = rec
        if n_posture:
            data["command"] = f"python benchmarks/bench_plan.py posture --n-posture {n_posture}"
        _save("posture", data)
    return data


def part_others() -> dict:
    from mipctl.controllers import get_controller
    from mipctl.params import Params

    ts = _t_star()
    names, X, G = _named()
    data = {"command": "python benchmarks/bench_plan.py others", "controllers": {}}
    for name in ("lqr", "pathak", "paper"):
        print(name, flush=True)
        named, _ = _named_runs(lambda: get_controller(name, params=Params.paper(), goal=(0.0, 0.0, 0.0)),
                               names, X, G, ts, True)
        data["controllers"][name] = {"named": named}
    _save("others", data)
    return data


# ---------------------------------------------------------------------------- tables
def _r(x, spec=".2f"):
    return "never" if x is None else format(x, spec)


def tables() -> dict[str, str]:
    """The tables of docs/planning.md (by section), from bench_plan.json and bench_nmpc.json."""
    data = _load()
    out: dict[str, str] = {}
    pl = data.get("planner")
    if pl:
        L = ["| scenario | T* [s] | T (N = 120) [s] | wall, 3 starts [s] | consistency | RK4 ×10 error | "
             "max abs α between nodes | yaw sign changes |", "|---|---|---|---|---|---|---|---|"]
        for n, v in pl["named"].items():
            L.append(f"| {n} | {v['T']:.4f} | {v['T_N120']:.4f} | {v['wall_s']:.1f} | {v['consistency_error']:.0e} | "
                     f"{v['fine_integration_error']:.0e} | {v['dense_max']['alpha']:.4f} | {v['yaw_sign_changes']} |")
        rnd = pl["random"]
        L += ["", f"Random pairs: {rnd['n_success']}/{rnd['n']} solved, wall median {rnd['wall_median_s']:.1f} s, "
              f"max {rnd['wall_max_s']:.1f} s, consistency ≤ {rnd['consistency_max']:.0e}; named: wall max "
              f"{pl['named_wall_max_s']:.1f} s."]
        out["planner"] = "\n".join(L)
    rows = []
    tr = data.get("track")
    if tr:
        rows.append(("plan and track", tr["named"]))
    for key, rec in data.get("posture", {}).get("sets", {}).items():
        rows.append((f"posture: {key}", rec["named"]))
    for key, rec in data.get("others", {}).get("controllers", {}).items():
        rows.append((key, rec["named"]))
    nm = json.loads((RESULTS / "bench_nmpc.json").read_text()) if (RESULTS / "bench_nmpc.json").exists() else {}
    for key in ("warm_start_plan", "warm_start_none"):
        if key in nm:
            rows.append((f"nmpc ({key.replace('_', ' ')})", nm[key]["runs"]))
    if rows and pl:
        names = list(pl["t_star"])
        L = []
        for label in ("nominal", "realism"):
            L += [f"**{label}** (✗: not a success; the peaks are over the seven runs):", "",
                  "| controller | " + " | ".join(names) + " | max | peak abs v | peak abs θ̇ |",
                  "|---|" + "---|" * (len(names) + 3)]
            for name, runs in rows:
                sc = runs[label]["scenarios"]
                cells = [(_r(sc[n]["ratio"]) + ("" if sc[n]["success"] else " ✗")) for n in names]
                ratios = [sc[n]["ratio"] if sc[n]["ratio"] is not None else math.inf for n in names]
                L.append(f"| {name} | " + " | ".join(cells)
                         + f" | {_r(max(ratios) if max(ratios) < math.inf else None)} | "
                         f"{max(sc[n]['peak_v'] for n in names):.2f} | "
                         f"{max(sc[n]['peak_theta_dot'] for n in names):.2f} |")
            L.append("")
        out["ratios"] = "\n".join(L).rstrip()
    rand = []
    if tr and ("random_full" in tr or "random" in tr):
        rand.append(("plan and track", tr.get("random_full", tr.get("random"))))
    for key, rec in data.get("posture", {}).get("sets", {}).items():
        if "random" in rec:
            rand.append((f"posture: {key}", rec["random"]))
    if rand:
        L = ["| controller | runs | success nominal | success realism | t 1 cm/1° median nominal / realism [s] |",
             "|---|---|---|---|---|"]
        for name, r in rand:
            a, b = r["nominal"], r["realism"]
            L.append(f"| {name} | {a['n']} | {100 * a['success_rate']:.1f} % | {100 * b['success_rate']:.1f} % | "
                     f"{_r(a['t_settle_median'])} / {_r(b['t_settle_median'])} |")
        out["random"] = "\n".join(L)
    if nm:
        L = ["| first warm start | case | named successes | real-time factor | solve mean / p95 / max [ms] | "
             "planning [s] |", "|---|---|---|---|---|---|"]
        for key in ("warm_start_plan", "warm_start_none"):
            if key not in nm:
                continue
            for label, r in nm[key]["runs"].items():
                plan_s = f"{min(r['planning_s']):.1f}–{max(r['planning_s']):.1f}" if r["planning_s"] else "—"
                L.append(f"| {key.split('_')[-1]} | {label} | {r['n_success']}/7 | {r['real_time_factor']:.3f} | "
                         f"{1e3 * r['solve_mean_s']:.1f} / {1e3 * r['solve_p95_s']:.0f} / "
                         f"{1e3 * r['solve_max_s']:.0f} | "
                         f"{plan_s} |")
        out["nmpc"] = "\n".join(L)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("part", choices=["planner", "track", "track-shard", "track-merge", "posture", "others", "all",
                                     "tables"])
    ap.add_argument("--case", choices=["nominal", "realism"], default="nominal", help="track-shard: the case")
    ap.add_argument("--shard", default="0/1", help="track-shard: rows K, K+M, ... of the random set (K/M)")
    ap.add_argument("--n-random", type=int, default=20, help="random start/goal pairs planned (default 20)")
    ap.add_argument("--n-track", type=int, default=50, help="random runs of plan-and-track (default 50)")
    ap.add_argument("--n-posture", type=int, default=200, help="random runs per posture gain set (default 200)")
    ap.add_argument("--sets", default=";".join(POSTURE_SETS), help="posture gain sets (names separated by ';')")
    args = ap.parse_args(argv)
    if args.part == "tables":
        for key, text in tables().items():
            print(f"<!-- {key} -->\n{text}\n")
        return 0
    if args.part in ("planner", "all"):
        part_planner(args.n_random)
    if args.part in ("track", "all"):
        part_track(args.n_track)
    if args.part == "track-shard":
        part_track_shard(args.n_track, args.case, args.shard)
    if args.part == "track-merge":
        part_track_merge(args.n_track)
    if args.part in ("posture", "all"):
        part_posture(args.n_posture, [s.strip() for s in args.sets.split(";") if s.strip()])
    if args.part in ("others", "all"):
        part_others()
    return 0


if __name__ == "__main__":
    sys.exit(main())
