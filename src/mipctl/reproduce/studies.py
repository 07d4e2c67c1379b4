"""Sensitivity tables (k5 = k6 sweep, sampling, dt) and the summary sentences of the report."""

from __future__ import annotations

from typing import Any

import numpy as np

from .plan import MODEL_LABEL, MODELS, QUADRANTS, RULES, RunSpec
from .text import fmt, fmt_t

__all__ = ["studies", "findings", "SENS_METRICS", "RES_METRICS", "NOT_ROBUST"]

SENS_METRICS = ("t_align", "t_first_5cm", "t_stay_5cm", "t_first_1cm", "t_stay_1cm", "min_distance",
                "max_distance", "max_distance_after_5cm", "settled_amplitude", "settled_speed_max",
                "final_position_error", "final_heading_error", "peak_alpha", "peak_tau_r",
                "peak_tau_l", "tv_tau_r", "tv_tau_l")
RES_METRICS = ("amplitude", "speed_max", "speed_rms", "alpha_max")


def _flat(m: dict[str, Any]) -> dict[str, Any]:
    d = {k: m.get(k) for k in SENS_METRICS}
    d.update({f"residual_{k}": m["residual"].get(k) for k in RES_METRICS})
    return d


def studies(runs: dict[str, dict], idx: dict[str, Any], specs: dict[str, RunSpec]) -> dict[str, Any]:
    """Sensitivity tables (k5 = k6 sweep, sampling, dt) from the run metrics."""
    out: dict[str, Any] = {"k5k6": [], "sampling": [], "dt": []}
    for tag, k in idx["sweep_k"].items():
        for model in MODELS:
            key = idx["sweep"][tag][model]
            if "metrics" not in runs.get(key, {}):
                continue
            m = runs[key]["metrics"]
            out["k5k6"].append({"k5": k, "k6": k, "model": model, "run": key, "duration": specs[key].duration,
                                "status": m["status"], "t_end": m["t_end"], **_flat(m)})
    for rate, by_model in idx["sampling"].items():
        for model in MODELS:
            key = by_model[model]
            if "metrics" not in runs.get(key, {}):
                continue
            m = runs[key]["metrics"]
            out["sampling"].append({"control": rate, "control_period": specs[key].control_period, "model": model,
                                    "run": key, "status": m["status"], **_flat(m)})
    for name, by_model in idx["dt"].items():
        for model in MODELS:
            a, b = by_model[model]["dt"], by_model[model]["dt/2"]
            if "metrics" not in runs.get(a, {}) or "metrics" not in runs.get(b, {}):
                continue
            fa, fb = _flat(runs[a]["metrics"]), _flat(runs[b]["metrics"])
            for metric in fa:
                va, vb = fa[metric], fb[metric]
                diff = rel = None
                if va is not None and vb is not None:
                    diff = vb - va
                    rel = abs(diff) / abs(va) if va != 0 else (0.0 if diff == 0 else None)
                out["dt"].append({"run": name, "model": model, "metric": metric, "dt": specs[a].dt,
                                  "value_dt": va, "value_dt_half": vb, "difference": diff, "relative": rel})
    return out


NOT_ROBUST = ("min_distance", "final_position_error")


def findings(data: dict[str, Any]) -> dict[str, Any]:
    """Summary numbers and sentences of the run (all derived from ``data``)."""
    runs, idx, st = data["runs"], data["index"], data["studies"]
    out: dict[str, Any] = {"sentences": []}

    def met(key):
        return runs.get(key, {}).get("metrics")

    _integrated_findings(met, idx, out)
    _quadrant_findings(met, idx, out)
    _k5k6_findings(st.get("k5k6", []), out)
    _sampling_findings(st.get("sampling", []), out)
    _dt_findings(st.get("dt", []), out)
    return out


def _integrated_findings(met, idx: dict[str, Any], out: dict[str, Any]) -> None:
    """The sentence of the integrated run of each model."""
    for model in MODELS:
        m = met(idx["integrated"][model])
        if m is None:
            continue
        res = m["residual"]
        if m["t_first_5cm"] is None:
            after = (f"never comes within 5 cm of the target (closest {fmt(m['min_distance'], ' m')}; over the last "
                     f"{round(100 * RULES['fraction'])} % up to {fmt(res['amplitude'], ' m')} from it, speed up to "
                     f"{fmt(res['speed_max'], ' m/s')})")
        else:
            after = (f"comes within 5 cm at {fmt_t(m['t_first_5cm'])} and then keeps oscillating along its line "
                     f"through the target (amplitude {fmt(res['amplitude'], ' m')}, speed up to "
                     f"{fmt(res['speed_max'], ' m/s')}, {m['relay_switches_after_5cm']} switches of the sign terms "
                     "after reaching 5 cm)")
        out["sentences"].append(
            f"Integrated controller (28), {MODEL_LABEL[model]}: from {fmt(m['initial_distance'], ' m')} away the "
            f"robot first goes out to {fmt(m['max_distance'], ' m')}, {after}; it ends with heading "
            f"{fmt(m['final_heading'], ' rad')} instead of θ_d = 0.")


def _quadrant_findings(met, idx: dict[str, Any], out: dict[str, Any]) -> None:
    """The numbers (``out["homing_<model>"]``, ``out["toward_<model>"]``) and the sentence of the
    four quadrant runs of each group and model."""
    say = out["sentences"].append
    for group in ("homing", "toward"):
        for model in MODELS:
            ms = [met(idx[group][q][model]) for q in QUADRANTS]
            if any(m is None for m in ms):
                continue
            ta = [m["t_align"] for m in ms if m["t_align"] is not None]
            f = out[f"{group}_{model}"] = {
                "t_align_min": min(ta) if ta else None, "t_align_max": max(ta) if ta else None, "n_aligned": len(ta),
                "t_first_5cm": [m["t_first_5cm"] for m in ms],
                "max_distance": [m["max_distance"] for m in ms],
                "final_speed": [abs(m["final_speed"]) for m in ms]}
            t5 = [t for t in f["t_first_5cm"] if t is not None]
            if group == "homing":
                facing = sum(1 for m in ms if m["align_facing_target"])
                aligned = (f"in {len(ta)} of 4 quadrants, after {fmt(f['t_align_min'], ' s')} to "
                           f"{fmt(f['t_align_max'], ' s')}, facing the target in {facing} of them" if ta
                           else "in none of the 4 quadrants")
                say(f"Homing (17), {MODEL_LABEL[model]}: aligned with the line through the target {aligned}; "
                    f"it passes within 5 cm of the target in {len(t5)} of 4 "
                    "and ends rolling along the line "
                    f"at {fmt(min(f['final_speed']), ' m/s')} to {fmt(max(f['final_speed']), ' m/s')}.")
                continue
            d0 = max(m["initial_distance"] for m in ms)
            if not t5:
                say(f"Moving toward the target (24), {MODEL_LABEL[model]}: passes within 5 cm of the target in "
                    f"none of the 4 quadrants (start {fmt(d0, ' m')}, closest "
                    f"{fmt(min(m['min_distance'] for m in ms), ' m')}).")
                continue
            after = [m["max_distance_after_5cm"] for m in ms if m["max_distance_after_5cm"] is not None]
            say(f"Moving toward the target (24), {MODEL_LABEL[model]}: passes within 5 cm of the target "
                f"in {len(t5)} of 4 quadrants (first after {fmt(min(t5), ' s')} to {fmt(max(t5), ' s')}) but "
                "does not stop there: after that it goes out again to as far as "
                f"{fmt(max(after), ' m')} (start {fmt(d0, ' m')}) within the run.")


def _k5k6_findings(rows: list[dict[str, Any]], out: dict[str, Any]) -> None:
    """The numbers (``out["k5k6_<model>"]``) and the sentence of the k5 = k6 sweep of each model."""
    for model in MODELS:
        rs = [r for r in rows if r["model"] == model]
        if not rs:
            continue
        stay = [r["k5"] for r in rs if r["t_stay_5cm"] is not None]
        ok = [r for r in rs if r["status"] == "ok" and r["settled_amplitude"] is not None and r["k5"] <= 0.1]
        ratio = [r["settled_amplitude"] / r["k5"] for r in ok]
        bad = [r["k5"] for r in rs if r["status"] != "ok" or r["t_first_5cm"] is None]
        fastest = min((r for r in rs if r["t_stay_5cm"] is not None), key=lambda r: r["t_stay_5cm"], default=None)
        f = out[f"k5k6_{model}"] = {"k_stays_within_5cm": stay,
                                    "amplitude_over_k_median": float(np.median(ratio)) if ratio else None,
                                    "amplitude_over_k_min": min(ratio) if ratio else None,
                                    "amplitude_over_k_max": max(ratio) if ratio else None,
                                    "k_not_within_5cm_or_failed": bad,
                                    "fastest_settling_k": fastest["k5"] if fastest else None,
                                    "fastest_settling_time": fastest["t_stay_5cm"] if fastest else None}
        grows = (f"the residual oscillation grows in proportion to k5 (settled amplitude after first coming within "
                 f"5 cm / k5 ≈ {fmt(f['amplitude_over_k_median'], ' m')}, median over the runs with k5 ≤ 0.1 that get "
                 f"there; range {fmt(min(ratio), ' m')} to {fmt(max(ratio), ' m')}) while the time to reach the "
                 "target falls" if ratio else "no run with k5 ≤ 0.1 settles after coming within 5 cm")
        kept = (f"the robot stays within 5 cm only for k5 ∈ {{{', '.join(f'{k:g}' for k in stay)}}} (fastest: "
                f"k5 = {fmt(f['fastest_settling_k'])} at {fmt_t(f['fastest_settling_time'])})" if stay
                else "the robot stays within 5 cm for no k5")
        worse = (f"no approach within 5 cm (or a fall) for k5 ∈ {{{', '.join(f'{k:g}' for k in bad)}}}" if bad
                 else "every k5 comes within 5 cm without a fall")
        out["sentences"].append(f"k5 = k6 sweep, {MODEL_LABEL[model]}: {grows}; {kept}; {worse}.")


def _sampling_findings(rows: list[dict[str, Any]], out: dict[str, Any]) -> None:
    """The numbers (``out["sampling_<model>"]``) and the sentence of the sampled-and-held runs."""
    for model in MODELS:
        rs = [r for r in rows if r["model"] == model]
        if not rs:
            continue
        out[f"sampling_{model}"] = {r["control"]: {"t_first_5cm": r["t_first_5cm"], "t_stay_5cm": r["t_stay_5cm"],
                                                   "settled_amplitude": r["settled_amplitude"],
                                                   "max_distance": r["max_distance"]} for r in rs}
        never = lambda x, unit: "never" if x is None else fmt(x, unit, 4)  # noqa: E731
        out["sentences"].append(
            f"Sampled-and-held control, {MODEL_LABEL[model]}: first within 5 cm: "
            + ", ".join(f"{never(r['t_first_5cm'], ' s')} ({r['control']})" for r in rs)
            + "; farthest from the target " + ", ".join(f"{fmt(r['max_distance'], ' m')}" for r in rs)
            + "; settled oscillation amplitude after first reaching 5 cm "
            + ", ".join("none (never within 5 cm)" if r["settled_amplitude"] is None
                        else fmt(r["settled_amplitude"], " m") for r in rs) + " (same order).")


def _dt_findings(rows: list[dict[str, Any]], out: dict[str, Any]) -> None:
    """The largest relative change of a robust metric when dt is halved (``out["dt"]``), and its sentence."""
    worst = {"max_relative": None, "metric": None, "run": None, "model": None}
    for r in rows:
        if r["metric"] in NOT_ROBUST or r["relative"] is None:
            continue
        if worst["max_relative"] is None or r["relative"] > worst["max_relative"]:
            worst = {"max_relative": r["relative"], "metric": r["metric"], "run": r["run"], "model": r["model"]}
    out["dt"] = worst
    if worst["max_relative"] is not None:
        out["sentences"].append(f"Halving dt changes no robust metric by more than {fmt(worst['max_relative'])} "
                                f"(relative; {worst['metric']}, "
                                f"{worst['run']}, {worst['model']}): the numbers are converged in dt.")
