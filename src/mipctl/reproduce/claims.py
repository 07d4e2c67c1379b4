"""The paper's claims and the explicit rules that decide their verdicts from the run metrics."""

from __future__ import annotations

import math
from typing import Any

from .. import metrics as M
from .plan import MODELS, QUADRANT_NAME, QUADRANTS, RULES, VERDICTS
from .text import at, fmt, fmt_t, stays

__all__ = ["CLAIMS", "CLAIM_RULES", "evaluate_claims", "rules_text"]


def _v(ok: bool, caveat: bool) -> str:
    return VERDICTS[0] if ok else (VERDICTS[1] if caveat else VERDICTS[2])


CLAIMS: tuple[tuple[str, str, str], ...] = (
    ("C1", "Homing (17) orients the robot toward the target in finite time.", "§4; Figs 4–7"),
    ("C2", "Moving toward the target (24) moves the robot to the origin.", "§3.4, §4; Figs 9–12"),
    ("C3", "The integrated controller (28) moves the robot toward the origin.", "§3.5, §4; Figs 14–16"),
    ("C4", "It stops the robot at the target point.", "§3.5, §4; Figs 14–16, 21"),
    ("C5", "It ends in the required orientation.", "§1, §4; Fig 17"),
    ("C6", "All four configuration variables (x, y, θ, α) are stabilised.", "Abstract, §3.6; Figs 14–18"),
    ("C7", "The internal dynamics (z2, z5) are stable: z2, z5 → 0.", "§3.6, eqs (30)–(35); Fig 13"),
    ("C8", "No switching between controllers is needed.", "Abstract, §5"),
)

CLAIM_RULES: dict[str, str] = {
    "C1": ("holds: in all four quadrants the robot becomes aligned with the line through the target "
           "(|z3| < {align_z3} m and |θ − θ_ref| mod π < {align_angle} rad until the end of the run, not tested within "
           "{near} m of the target) before it gets within {near} m of the target; with caveats: aligned in all four "
           "but in some only once at or past the target, or aligned in only some; does not hold: aligned in none. "
           "Facing or backing (the one-argument arctangent (16) accepts both) and the motion afterwards are reported, "
           "not judged: the paper says homing alone need not bring the robot to the target (§3.2)."),
    "C2": ("holds: within {near} m of the target in all four quadrants and never farther than "
           "{excursion}× the initial distance; with caveats: within {near} m in all four but farther than "
           "{excursion}× the initial distance at some time, or within {near} m in only some; does not hold: in none."),
    "C3": ("holds: within {near} m of the target and never farther than {excursion}× the initial distance; "
           "with caveats: within {near} m after going farther than that; does not hold: never within {near} m."),
    "C4": ("holds: stays within {close} m from some time on and the residual speed (last {pct} % of the run) "
           "is < {stop_speed} m/s; with caveats: stays within {near} m from some time on but keeps moving; "
           "does not hold: otherwise."),
    "C5": ("holds: |θ(T) − θ_d| (wrapped) < {heading_tol} rad and the residual |θ̇| < {turn_rate_tol} rad/s; "
           "with caveats: |θ(T) − θ_d| < {heading_loose} rad; does not hold: otherwise."),
    "C6": ("holds: C4 and C5 hold and the residual |α| < {alpha_tol} rad; with caveats: over the last {pct} % "
           "x, y stay within {near} m, |θ − θ_d| < {heading_loose} rad and |α| < {alpha_loose} rad; does not "
           "hold: otherwise (the variables that fail are named)."),
    "C7": ("holds: over the last {pct} % |z2| < {close} m and |z5| < {stop_speed} m/s; with caveats: "
           "|z2| < {near} m and |z5| < {speed_loose} m/s (bounded, not convergent); does not hold: otherwise."),
    "C8": ("holds: the single law (28) completes the task (run ok, within {near} m) and its terms "
           "k5 sign(z2) + k6 sign(z5) stop switching once within {near} m; with caveats: the single law completes "
           "the task but its sign terms keep switching (counted on the recorded samples); does not hold: the run "
           "falls or diverges, or never comes within {near} m."),
}


def rules_text() -> dict[str, str]:
    vals = {**RULES, **{k: M.DEFAULTS[k] for k in ("align_z3", "align_angle")}, "pct": round(100 * RULES["fraction"])}
    return {k: v.format(**vals) for k, v in CLAIM_RULES.items()}


def evaluate_claims(runs: dict[str, dict], idx: dict[str, Any]) -> list[dict[str, Any]]:
    """Verdict per claim and model, decided from the metrics by the rules of :data:`CLAIM_RULES`.

    ``runs[key]["metrics"]`` are the outputs of :func:`mipctl.metrics.summarize`.
    """
    R = RULES
    rules = rules_text()
    out = []
    for cid, text, source in CLAIMS:
        entry: dict[str, Any] = {"id": cid, "claim": text, "source": source, "rule": rules[cid], "models": {}}
        for model in MODELS:
            try:
                entry["models"][model] = _judge(cid, model, runs, idx, R)
            except KeyError as exc:  # a run is missing (failed)
                entry["models"][model] = {"verdict": "not evaluated", "why": f"run {exc} missing", "numbers": {}}
        out.append(entry)
    return out


def _m(runs, key) -> dict[str, Any]:
    r = runs[key]
    if "metrics" not in r:
        raise KeyError(key)
    return r["metrics"]


def _reach(m: dict[str, Any]) -> str:
    """When a run first comes within 5 cm and within 1 cm of the target, or that it never does."""
    if m["t_first_5cm"] is None:
        return at(None, "within 5 cm")
    return f"{at(m['t_first_5cm'], 'within 5 cm')}, {at(m['t_first_1cm'], 'within 1 cm')}"


def _stay(m: dict[str, Any]) -> str:
    """From when a run stays within 5 cm and within 1 cm of the target, or that it does not."""
    if m["t_stay_5cm"] is None:
        return stays(None, "within 5 cm (nor 1 cm) of the target")
    return f"{stays(m['t_stay_5cm'], 'within 5 cm')} and {stays(m['t_stay_1cm'], 'within 1 cm')}"


def _c1(ms: dict[str, dict], R: dict[str, float]) -> tuple[str, list[str], dict]:
    """C1, homing orients the robot: the verdict, one sentence per quadrant, the numbers."""
    aligned = [q for q in QUADRANTS if ms[q]["t_align"] is not None]
    late = [q for q in aligned if (ms[q]["align_distance"] or 0.0) < R["near"]
            or (ms[q]["t_first_5cm"] is not None and ms[q]["t_first_5cm"] < ms[q]["t_align"])]
    verdict = _v(len(aligned) == 4 and not late, len(aligned) > 0)
    parts = []
    for q in QUADRANTS:
        mq = ms[q]
        if mq["t_align"] is None:
            parts.append(f"{QUADRANT_NAME[q]}: not aligned by the end ({fmt(mq['t_end'], ' s')})")
            continue
        txt = (f"{QUADRANT_NAME[q]}: aligned at {fmt_t(mq['t_align'])}, "
               f"{'facing' if mq['align_facing_target'] else 'with its back to'} the target "
               f"{fmt(mq['align_distance'], ' m')} away")
        if mq["t_first_5cm"] is not None:
            txt += f", passes within {fmt(mq['min_distance'], ' m')} of it at {fmt_t(mq['t_min_distance'])}"
        txt += (", ends "
                f"{'moving away from' if (mq['final_radial_speed'] or 0) > 0 else 'moving toward'} it at "
                f"{fmt(abs(mq['final_radial_speed'] or 0.0), ' m/s')}")
        parts.append(txt)
    numbers = {q: {k: ms[q][k] for k in ("t_align", "align_facing_target", "align_distance", "min_distance",
                                         "t_min_distance", "final_radial_speed")} for q in QUADRANTS}
    return verdict, parts, numbers


def _c2(ms: dict[str, dict], R: dict[str, float]) -> tuple[str, list[str], dict]:
    """C2, moving toward the target reaches it: the verdict, one sentence per quadrant, the numbers."""
    reached = [q for q in QUADRANTS if ms[q]["t_first_5cm"] is not None]
    far = [q for q in QUADRANTS if ms[q]["max_distance"] > R["excursion"] * ms[q]["initial_distance"]]
    verdict = _v(len(reached) == 4 and not far, len(reached) > 0)
    parts = [f"{QUADRANT_NAME[q]}: {_reach(ms[q])}, closest {fmt(ms[q]['min_distance'], ' m')}, farthest "
             f"{fmt(ms[q]['max_distance'], ' m')} (start {fmt(ms[q]['initial_distance'], ' m')})"
             for q in QUADRANTS]
    numbers = {q: {k: ms[q][k] for k in ("t_first_5cm", "t_first_1cm", "min_distance", "max_distance",
                                         "initial_distance", "max_distance_after_5cm")} for q in QUADRANTS}
    return verdict, parts, numbers


def _c3(m: dict, res: dict, ok_run: bool, R: dict[str, float]) -> tuple[str, str, dict]:
    """C3, the integrated controller moves the robot toward the origin."""
    reached = m["t_first_5cm"] is not None
    far = m["max_distance"] > R["excursion"] * m["initial_distance"]
    why = (f"{_reach(m)}; starts "
           f"{fmt(m['initial_distance'], ' m')} away and goes out to {fmt(m['max_distance'], ' m')} first.")
    return (_v(reached and not far, reached), why,
            {k: m[k] for k in ("t_first_5cm", "t_first_1cm", "initial_distance", "max_distance")})


def _c4(m: dict, res: dict, ok_run: bool, R: dict[str, float]) -> tuple[str, str, dict]:
    """C4, it stops the robot at the target."""
    stop = m["t_stay_1cm"] is not None and res["speed_max"] < R["stop_speed"]
    why = (f"{_stay(m)}; over the "
           f"last {round(100 * R['fraction'])} % the distance reaches {fmt(res['amplitude'], ' m')} and the speed "
           f"{fmt(res['speed_max'], ' m/s')} (rms {fmt(res['speed_rms'], ' m/s')}); final error "
           f"{fmt(m['final_position_error'], ' m')}; peak |τ_r|, |τ_l| = {fmt(m['peak_tau_r'], ' N m')}, "
           f"{fmt(m['peak_tau_l'], ' N m')}.")
    numbers = {"t_stay_5cm": m["t_stay_5cm"], "t_stay_1cm": m["t_stay_1cm"], "residual_amplitude": res["amplitude"],
               "residual_speed_max": res["speed_max"], "residual_speed_rms": res["speed_rms"],
               "final_position_error": m["final_position_error"]}
    return _v(stop, m["t_stay_5cm"] is not None), why, numbers


def _c5(m: dict, res: dict, ok_run: bool, R: dict[str, float]) -> tuple[str, str, dict]:
    """C5, it ends in the required orientation."""
    e = abs(m["final_heading_error"])
    verdict = _v(e < R["heading_tol"] and res["theta_dot_max"] < R["turn_rate_tol"], e < R["heading_loose"])
    why = (f"θ(T) = {fmt(m['final_heading'], ' rad')} against θ_d = {fmt(m['goal'][2], ' rad')}: error "
           f"{fmt(m['final_heading_error'], ' rad')} ({fmt(math.degrees(m['final_heading_error']), '°')}); "
           f"residual |θ̇| {fmt(res['theta_dot_max'], ' rad/s')}.")
    numbers = {"final_heading": m["final_heading"], "final_heading_error": m["final_heading_error"],
               "residual_theta_dot_max": res["theta_dot_max"]}
    return verdict, why, numbers


def _c6(m: dict, res: dict, ok_run: bool, R: dict[str, float]) -> tuple[str, str, dict]:
    """C6, all four configuration variables are stabilised (those that are not are named)."""
    e = abs(m["final_heading_error"])
    c4 = m["t_stay_1cm"] is not None and res["speed_max"] < R["stop_speed"]
    c5 = e < R["heading_tol"] and res["theta_dot_max"] < R["turn_rate_tol"]
    fails = []
    if not res["amplitude"] < R["near"]:
        fails.append("x, y")
    if not e < R["heading_loose"]:
        fails.append("θ")
    if not res["alpha_max"] < R["alpha_loose"]:
        fails.append("α")
    verdict = _v(c4 and c5 and res["alpha_max"] < R["alpha_tol"] and ok_run, not fails and ok_run)
    why = (f"last {round(100 * R['fraction'])} %: distance ≤ {fmt(res['amplitude'], ' m')}, |θ − θ_d| = "
           f"{fmt(e, ' rad')}, |α| ≤ {fmt(res['alpha_max'], ' rad')}; peak |α| {fmt(m['peak_alpha'], ' rad')}"
           + (f"; not stabilised: {', '.join(fails)}" if fails else "") + ".")
    numbers = {"residual_amplitude": res["amplitude"], "final_heading_error": m["final_heading_error"],
               "residual_alpha_max": res["alpha_max"], "peak_alpha": m["peak_alpha"], "not_stabilised": fails}
    return verdict, why, numbers


def _c7(m: dict, res: dict, ok_run: bool, R: dict[str, float]) -> tuple[str, str, dict]:
    """C7, the internal dynamics (z2, z5) are stable."""
    z2, z5 = res["z2_amplitude"], res["speed_max"]
    verdict = _v(z2 < R["close"] and z5 < R["stop_speed"], z2 < R["near"] and z5 < R["speed_loose"])
    why = (f"last {round(100 * R['fraction'])} %: |z2| ≤ {fmt(z2, ' m')}, |z5| ≤ {fmt(z5, ' m/s')}; "
           f"V = (z1² + z2² + z5²)/2 of (33) goes from {fmt(m['lyapunov_V0'])} to {fmt(m['lyapunov_Vend'])}.")
    numbers = {"residual_z2_amplitude": z2, "residual_z5_max": z5, "V0": m["lyapunov_V0"],
               "Vend": m["lyapunov_Vend"]}
    return verdict, why, numbers


def _c8(m: dict, res: dict, ok_run: bool, R: dict[str, float]) -> tuple[str, str, dict]:
    """C8, no switching between controllers is needed."""
    reached = m["t_first_5cm"] is not None
    after = m["relay_switches_after_5cm"]
    verdict = _v(ok_run and reached and after == 0, ok_run and reached)
    why = (f"one law throughout (run status {m['status']}); its sign terms switch {m['relay_switches']} times in "
           "the run, " + (f"{after} of them after first coming within 5 cm" if after is not None
                          else "and it never comes within 5 cm")
           + f" (recorded every {fmt(m['record_interval'], ' s')}).")
    numbers = {"status": m["status"], "relay_switches": m["relay_switches"], "relay_switches_after_5cm": after}
    return verdict, why, numbers


#: the claims judged on the four quadrant runs of a group, and the group
_QUADRANT_CLAIMS = {"C1": ("homing", _c1), "C2": ("toward", _c2)}
#: the claims judged on the integrated run
_INTEGRATED_CLAIMS = {"C3": _c3, "C4": _c4, "C5": _c5, "C6": _c6, "C7": _c7, "C8": _c8}


def _judge(cid: str, model: str, runs, idx, R) -> dict[str, Any]:
    if cid in _QUADRANT_CLAIMS:
        group, judge = _QUADRANT_CLAIMS[cid]
        ms = {q: _m(runs, idx[group][q][model]) for q in QUADRANTS}
        verdict, parts, numbers = judge(ms, R)
        return {"verdict": verdict, "why": "; ".join(parts) + ".", "numbers": numbers}
    m = _m(runs, idx["integrated"][model])
    if cid not in _INTEGRATED_CLAIMS:  # pragma: no cover
        raise ValueError(cid)
    verdict, why, numbers = _INTEGRATED_CLAIMS[cid](m, m["residual"], m["status"] == "ok", R)
    return {"verdict": verdict, "why": why, "numbers": numbers}
