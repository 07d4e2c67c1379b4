"""The comparison's report: its figures and ``comparison.md``, drawn and written from the results
of :func:`mipctl.compare.compare` (or from a ``comparison.json`` alone: :func:`render_markdown`)."""

from __future__ import annotations

import json
import math
import statistics
from pathlib import Path
from typing import Any, Callable, Sequence

from ._kernels.metrics import LIMIT_ALPHA, LIMIT_TAU
from .fileio import write_figure, write_file

__all__ = ["figures", "t_star_figure", "push_figure", "markdown", "render_markdown", "CASES", "FIGURE_FILES"]

#: the cases of a comparison, in the order of its tables and figures
CASES = ("nominal", "realism", "robot")
_PATHS = "comparison_paths_{}.png"
_PAPER_X0 = "comparison_paper_x0.png"
_T_STAR = "comparison_t_star.png"
_PUSH = "comparison_push.png"
#: every figure file compare writes, in the order it writes them (and comparison.md shows them)
FIGURE_FILES = (*(_PATHS.format(c) for c in CASES), _PAPER_X0, _T_STAR, _PUSH)


def _fmt(x, spec=".3g", none="—"):
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return none
    return format(x, spec)


def figures(traces, names, fig_dir: Path, order: Sequence[str]) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig_dir.mkdir(parents=True, exist_ok=True)
    ctrls = sorted({k[0] for k in traces}, key=lambda c: order.index(c) if c in order else len(order))
    files = []
    for label in CASES:
        if not any(k[1] == label for k in traces):
            continue
        fig, axes = plt.subplots(2, 4, figsize=(16, 8))
        for j, scen in enumerate(names[:8]):
            ax = axes.flat[j]
            for c in ctrls:
                r = traces.get((c, label))
                if r is None or r.states is None or j >= r.states.shape[0]:
                    continue
                ax.plot(r.states[j, :, 0], r.states[j, :, 1], lw=1, label=c)
            ax.plot(0, 0, "*", color="k", ms=10)
            ax.set_title(scen)
            ax.set_xlabel("x [m]")
            ax.set_ylabel("y [m]")
            for get, put in ((ax.get_xlim, ax.set_xlim), (ax.get_ylim, ax.set_ylim)):
                lo, hi = get()
                if hi - lo < 0.2:
                    mid = 0.5 * (lo + hi)
                    put(mid - 0.1, mid + 0.1)
            ax.set_aspect("equal", adjustable="box")
            ax.grid(alpha=0.3)
        axes.flat[0].legend(fontsize=8)
        for ax in axes.flat[len(names):]:
            ax.axis("off")
        fig.suptitle(f"Paths in the goal frame (goal = ★), {label}")
        fig.tight_layout()
        f = fig_dir / _PATHS.format(label)
        write_figure(f, fig, dpi=90)
        plt.close(fig)
        files.append(f.name)
    # torques and pitch on the paper's x(0)
    fig, axes = plt.subplots(2, 2, figsize=(13, 7), sharex=True)
    for col, label in enumerate(("nominal", "realism")):
        for c in ctrls:
            r = traces.get((c, label))
            if r is None or r.states is None:
                continue
            axes[0, col].plot(r.t, r.torques[0, :, 0], lw=0.8, label=c)
            axes[1, col].plot(r.t, r.states[0, :, 3], lw=0.8, label=c)
        axes[0, col].set_title(f"paper x(0), {label}: torque of the right wheel")
        axes[1, col].set_title(f"paper x(0), {label}: tilt")
        axes[0, col].set_ylabel("τ_r [N m]")
        axes[1, col].set_ylabel("α [rad]")
        axes[1, col].set_xlabel("t [s]")   # (and of the panel above: the time axis is shared)
        for ax in axes[:, col]:
            ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    fig.tight_layout()
    f = fig_dir / _PAPER_X0
    write_figure(f, fig, dpi=90)
    plt.close(fig)
    files.append(f.name)
    return files


#: ratios above this are drawn at it (hatched), and "never" above it
_RATIO_CAP = 5.0


def t_star_figure(results: dict[str, Any], fig_dir: Path) -> str:
    """Bars of each controller's time to 1 cm/1° over T*, per named scenario, nominal and realism."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig_dir.mkdir(parents=True, exist_ok=True)
    names = list(results["scenarios"])
    cases = [c for c in ("nominal", "realism")
             if any(c in e.get("runs", {}) for e in results["controllers"].values())]
    ctrls = [c for c, e in results["controllers"].items() if "runs" in e]
    fig, axes = plt.subplots(len(cases), 1, figsize=(14, 4.2 * len(cases)), squeeze=False)
    w = 0.8 / max(len(ctrls), 1)
    for ax, case in zip(axes[:, 0], cases):
        for i, c in enumerate(ctrls):
            run = results["controllers"][c]["runs"].get(case)
            if run is None:
                continue
            xs, hs, capped = [], [], []
            for j, n in enumerate(names):
                m = run["scenarios"].get(n)
                if m is None:
                    continue
                r = m.get("t_over_t_star")
                xs.append(j - 0.4 + (i + 0.5) * w)
                hs.append(_RATIO_CAP if r is None else min(r, _RATIO_CAP))
                capped.append(r is None or r > _RATIO_CAP)
            bars = ax.bar(xs, hs, w, label=c, color=f"C{i}")
            for bar, cap in zip(bars, capped):
                if cap:
                    bar.set_hatch("//")
                    bar.set_alpha(0.5)
        ax.axhline(1.0, color="k", lw=1)
        ax.axhline(1.3, color="k", lw=0.8, ls="--")
        ax.set_xticks(range(len(names)), names)
        ax.set_xlabel("named scenario")
        ax.set_ylim(0, _RATIO_CAP * 1.2)   # headroom for the legend
        ax.set_ylabel("time to 1 cm/1° / T*")
        ax.set_title(f"{case}: each controller against the minimum time T* (hatched: > {_RATIO_CAP:g}× or never; "
                     "dashed: 1.3×)", fontsize=10)
        ax.grid(alpha=0.3, axis="y")
    axes[0, 0].legend(fontsize=9, ncol=len(ctrls), loc="upper left")
    fig.tight_layout()
    f = fig_dir / _T_STAR
    write_figure(f, fig, dpi=90)
    plt.close(fig)
    return f.name


def _push_cell(e: dict[str, Any], label: str) -> str:
    p = e.get("push_survived", {}).get(label)
    if p is None:
        return "—"
    return f"{p['impulse_Ns']:.3g}" + ("+" if p["at_grid_max"] else "")


def push_figure(results: dict[str, Any], fig_dir: Path) -> str:
    """Bars of the largest push each controller survives, per case."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig_dir.mkdir(parents=True, exist_ok=True)
    ctrls = [c for c, e in results["controllers"].items() if "push_survived" in e]
    fig, ax = plt.subplots(figsize=(8, 4))
    w = 0.8 / len(CASES)
    for k, case in enumerate(CASES):
        have = [(i, results["controllers"][c]["push_survived"].get(case)) for i, c in enumerate(ctrls)]
        xs = [i - 0.4 + (k + 0.5) * w for i, p in have if p is not None]
        hs = [p["impulse_Ns"] for _, p in have if p is not None]
        ax.bar(xs, hs, w, label=case, color=f"C{k}")
    p = results["push"]
    ax.set_xticks(range(len(ctrls)), ctrls)
    ax.set_ylabel("largest push survived [N s]")
    ax.set_title(f"push at the centre of mass at t = {p['t']:g} s from rest at the goal: no fall, within "
                 f"{100 * p['pos_m']:g} cm / {p['ang_deg']:g}° at {p['horizon']:g} s", fontsize=9)
    ax.grid(alpha=0.3, axis="y")
    ax.legend(fontsize=9)
    fig.tight_layout()
    f = fig_dir / _PUSH
    write_figure(f, fig, dpi=90)
    plt.close(fig)
    return f.name


def render_markdown(out: str | Path = "docs") -> Path:
    """Rewrite ``comparison.md`` from the ``comparison.json`` in ``out`` (no new runs)."""
    out = Path(out)
    res = json.loads((out / "comparison.json").read_text())
    have = {f.name for f in (out / "figures").glob("comparison_*.png")} if (out / "figures").is_dir() else set()
    # in the order compare writes them, then any other
    figs = [f for f in FIGURE_FILES if f in have] + sorted(have - set(FIGURE_FILES))
    write_file(out / "comparison.md", markdown(res, figs, out))
    return out / "comparison.md"


def _cell_metrics(m: dict[str, Any]) -> str:
    mark = "✓" if m["success"] else "✗"
    return (f"{mark} {_fmt(m['t_settle'], '.1f')} · {m['final_pos_err']:.1e} · {m['final_ang_err_deg']:.2g} · "
            f"{m['peak_tau']:.2f} · {m['peak_alpha']:.2f} · {m['tv_tau']:.3g}"
            + ("" if m["status"] == "ok" else f" ({m['status']})"))


def _cell_ratio(m: dict[str, Any]) -> str:
    r = m.get("t_over_t_star")
    return ("never" if r is None else f"{r:.2f}") + ("" if m["success"] else " ✗")


def _scenario_cells(res: dict[str, Any], label: str, names: Sequence[str], cell: Callable[[dict], str]):
    """(controller, one cell per scenario) of every controller that ran case ``label``."""
    for c, e in res["controllers"].items():
        if "skipped" in e or label not in e["runs"]:
            continue
        sc = e["runs"][label]["scenarios"]
        yield c, [cell(sc[n]) if n in sc else "not run" for n in names]


def _intro(res: dict[str, Any]) -> list[str]:
    """The header: the command, the success rule, the three cases, TV and compute time."""
    L: list[str] = []
    cmd = res["command"]
    L.append("# Controller comparison\n")
    L.append(f"Generated by `{cmd}` (all numbers and figures below; {res['n_random']} random runs). "
             "Complete model (\"full\"), RK4 with dt = 1 ms, "
             f"{res['duration']:g} s per run.  Success = within 1 cm and 1° of the goal pose from some time "
             f"≤ {res['success_by']:g} s until the end of the run, never |τ| > {LIMIT_TAU} N m per wheel nor "
             f"|α| > {LIMIT_ALPHA} rad, no fall.\n")
    rl = res["realism"]
    L.append("*Nominal*: continuous-time loop (the controller evaluated at every RK4 stage), exact "
             "parameters, no noise, no friction, no torque limit.  "
             f"*Realism*: control sampled and held at {1 / rl['control_period']:g} Hz, Gaussian sensor "
             f"noise with std {rl['noise_std']} on (x, y, θ, α, α̇, v, θ̇), torque limit {rl['torque_limit']} N m, "
             f"wheel friction (viscous, Coulomb, tanh scale) = {rl['friction']}, plant parameters drawn "
             f"within ±{100 * rl['mismatch']:g} % of the controller's (one draw per run, seed {rl['seed']}).  "
             "*Robot*: the robot as built (`docs/robot.md`): the controller runs in the on-board pipeline at "
             "200 Hz and sees only the EKF's estimate from a simulated IMU and wheel encoders; DC motors "
             "driven by duty cycles, wheel friction, ±20 % of masses and inertias, the wheel radii and "
             "track as the odometry calibration leaves them (`Realism.robot()`); success is judged on the "
             "true state.\n")
    L.append("Torque total variation TV = Σ|τ(t_k) − τ(t_{k−1})| over the run, the larger of the two "
             "wheels: a smooth response has TV of a few N m; chattering or noise make it grow with "
             "the number of samples.  Compute time: one control step on one state, mean over 200 "
             "steps (NMPC: including its solves every Ts).\n")
    return L


def _summary_table(res: dict[str, Any]) -> list[str]:
    """Per controller and case: the random set's success, the median over the named scenarios
    that succeed of the time to 1 cm/1° over T*, the impulse survived; the compute per step."""
    cases = ("nominal", "realism", "robot")
    L = ["## Summary\n", "Per case: success on the random set · median time to 1 cm/1° over T* on the named "
         "scenarios that succeed (— none, or no T*) · push survived [N·s] (— not run); the sections below have "
         "the details.\n", "| controller | " + " | ".join(cases) + " | compute/step [ms] |",
         "|---|" + "---|" * (len(cases) + 1)]
    for c, e in res["controllers"].items():
        if "skipped" in e:
            continue
        cells = []
        for label in cases:
            run = e["runs"].get(label)
            if run is None:
                cells.append("not run")
                continue
            a = run.get("random")
            r = [m["t_over_t_star"] for m in run.get("scenarios", {}).values()
                 if m["success"] and m.get("t_over_t_star") is not None]
            cells.append(("—" if a is None else f"{100 * a['success_rate']:.1f} %") + " · "
                         + (f"{statistics.median(r):.2f}" if r else "—") + f" · {_push_cell(e, label)}")
        L.append(f"| {c} | " + " | ".join(cells) + f" | {1e3 * e['compute_time_per_step']['mean_s']:.3f} |")
    return L + [""]


def _random_table(res: dict[str, Any]) -> list[str]:
    """The random set's table: one row per controller and case."""
    L: list[str] = []
    # random set table
    L.append(f"## Random set ({res['n_random']} runs: |x0|, |y0| ≤ 5 m, θ0 anywhere, |α0| ≤ 0.25, "
             "|α̇0|, |v0|, |θ̇0| ≤ 0.5, random goals in the same box)\n")
    L.append("| controller | switching | case | success | t 1 cm/1° median / max [s] | final pos err median [m] | "
             "final ang err median [°] | peak abs τ [N m] | ∫τ² dt median [N² m² s] | peak abs α [rad] | "
             "TV median [N m] | fell | compute/step [ms] | push survived [N·s] |")
    L.append("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for c, e in res["controllers"].items():
        if "skipped" in e:
            continue
        for label, run in e["runs"].items():
            a = run.get("random")
            if a is None:
                continue
            L.append(f"| {c} | {e['switching']} | {label} | {100 * a['success_rate']:.1f} % | "
                     f"{_fmt(a['t_settle_median'], '.2f')} / {_fmt(a['t_settle_max'], '.2f')} | "
                     f"{_fmt(a['final_pos_err_median'], '.2e')} | {_fmt(a['final_ang_err_deg_median'], '.2g')} | "
                     f"{a['peak_tau_max']:.2f} | {_fmt(a['int_tau2_median'], '.3g')} | {a['peak_alpha_max']:.3f} | "
                     f"{_fmt(a['tv_tau_median'], '.3g')} | {a['fell']} | "
                     f"{1e3 * e['compute_time_per_step']['mean_s']:.3f} | {_push_cell(e, label)} |")
    L.append("")
    return L


def _push_note(res: dict[str, Any]) -> list[str]:
    """What the push column measures."""
    L: list[str] = []
    if "push" in res:
        p = res["push"]
        L.append(f"*Push survived*: from rest at the goal, a horizontal impulse along the heading at the body's "
                 f"centre of mass at t = {p['t']:g} s (`mipctl.Push`); survived = no fall and within "
                 f"{100 * p['pos_m']:g} cm / {p['ang_deg']:g}° of the goal at {p['horizon']:g} s; the largest "
                 f"survived impulse to {100 * p['rel']:g} % (a bracket from the grid {p['grid']} N·s, then "
                 f"{p['points']} pushes a batch; + : the grid's largest survived; each case's noise and "
                 "mismatch those of run 0).\n")
    return L


def _scenario_tables(res: dict[str, Any]) -> list[str]:
    """The named scenarios: one table per case."""
    L: list[str] = []
    # scenario table
    L.append("## Named scenarios\n")
    L.append("Paper's x(0) = (1, −5, 0.3, −0.25, 0.25, 0.25, 0.25); quadrant starts (±3, ±3) with the "
             "rest of x(0) (as in `mipctl reproduce`); *sideways 1 m*: parking 1 m to the side with the "
             "same heading, at rest; *turn 180°*: turn in place by 180°, at rest.  All to the origin, "
             "heading 0.  Cells: time to 1 cm/1° [s] (— never) · final position error [m] · final "
             "heading error [°] · peak |τ| [N m] · peak |α| [rad] · TV [N m].\n")
    names = list(res["scenarios"])
    present = [lab for lab in CASES
               if any(lab in e.get("runs", {}) for e in res["controllers"].values())]
    for label in present:
        L.append(f"### {label}\n")
        L.append("| controller | " + " | ".join(names) + " |")
        L.append("|---|" + "---|" * len(names))
        for c, cells in _scenario_cells(res, label, names, _cell_metrics):
            L.append(f"| {c} | " + " | ".join(cells) + " |")
        L.append("")
    return L


def _t_star_table(res: dict[str, Any]) -> list[str]:
    """Time against the physical limit T*."""
    L: list[str] = []
    names = list(res["scenarios"])
    ts = res.get("t_star", {})
    if "seconds" in ts:
        bd = ts["bounds"]
        L.append("## Time against the physical limit T*\n")
        L.append(f"T* = the minimum time of the manoeuvre (`mipctl.plan.t_star`: complete model, "
                 f"|τ| ≤ {bd['torque_limit']:g} N m per wheel, |α| ≤ {bd['alpha_limit']:g} rad, "
                 f"|v| ≤ {bd['v_max']:g} m/s, |θ̇| ≤ {bd['omega_max']:g} rad/s, to the goal at rest; "
                 + ("one warm start" if ts["starts"] == 1 else f"the best of {ts['starts']} warm starts")
                 + "; `docs/planning.md`).  Cells: time to 1 cm/1° divided by T* "
                 "(✗: not a success; never: not within 1 cm/1° at the end).\n")
        L.append("| | " + " | ".join(names) + " |")
        L.append("|---|" + "---|" * len(names))
        L.append("| T* [s] | " + " | ".join(_fmt(ts["seconds"].get(n), ".3f", "no plan") for n in names) + " |")
        for label in ("nominal", "realism"):
            for c, cells in _scenario_cells(res, label, names, _cell_ratio):
                L.append(f"| {c}, {label} | " + " | ".join(cells) + " |")
        L.append("")
    elif "skipped" in ts:
        L.append(f"T* skipped: {ts['skipped']}\n")
    return L


def _controller_notes(res: dict[str, Any]) -> list[str]:
    """Controllers skipped or run on the named scenarios only."""
    L: list[str] = []
    for c, e in res["controllers"].items():
        if "skipped" in e:
            L.append(f"{c} skipped: {e['skipped']}\n")
        elif c == "nmpc":
            rtf = [e.get("real_time_factor_nominal"), e.get("real_time_factor_realism")]
            L.append(f"NMPC ran on the named scenarios only ({len(e['runs']['nominal']['scenarios'])} of "
                     f"them; its rows are solved one after the other); real-time factor (mean IPOPT solve time / Ts): "
                     f"nominal {_fmt(rtf[0], '.3f')}, realism {_fmt(rtf[1], '.3f')}"
                     + (f" (solved with {res.get('jobs', 1)} worker processes busy)" if res.get("jobs", 1) > 1 else "")
                     + ".\n")
        elif c == "plan":
            L.append("Plan and track ran on the named scenarios only (each row plans on its first call; its "
                     "random-set results are in `docs/planning.md`).\n")
    return L


def _compute_table(res: dict[str, Any]) -> list[str]:
    """Compute time per control step."""
    L: list[str] = []
    L.append("## Compute time per control step\n")
    L.append("One control step on one state (the paper's x(0)), 200 steps 5 ms apart, NumPy "
             "(NMPC: CasADi/IPOPT, a solve every Ts = 0.1 s included).\n")
    L.append("| controller | mean [ms] | max [ms] |")
    L.append("|---|---|---|")
    for c, e in res["controllers"].items():
        if "compute_time_per_step" in e:
            ct = e["compute_time_per_step"]
            L.append(f"| {c} | {1e3 * ct['mean_s']:.3f} | {1e3 * ct['max_s']:.2f} |")
    L.append("")
    return L


def _notes(res: dict[str, Any]) -> list[str]:
    """The notes on the controllers and the robot rows."""
    L: list[str] = []
    L.append("## Notes\n")
    L.append("* `posture`: the controller of `docs/posture.md` (one law, no modes; pose and "
             "disturbance observers).  `lqr`: LQR about upright with integral action, anti-windup, a "
             "tilt-scheduled gain and a blended final heading; `pathak`: the two-level PFL controller of "
             "Pathak, Franch & Agrawal (2005) with disturbance observers and a blended final heading "
             "(`docs/baselines.md`); `lqr-basic`, `pathak-basic`: the first designs (a go-to-goal outer "
             "loop and an in-place final rotation; the gains are ours).  "
             "`paper`: the integrated controller (28) with Table 3 gains, as published.  `plan`: a "
             "minimum-time plan with margins on the bounds, tracked by a time-varying LQR "
             "(`docs/planning.md`).  `nmpc`: CasADi/IPOPT, a 3 s horizon with move blocking, "
             "multiple shooting, soft state bounds, pre-stabilised by an LQR (`docs/planning.md`).  `rl`: the "
             "learned policy, a network of two layers of 32 tanh units trained with PPO on the Gymnasium "
             "environment with domain randomisation (`mipctl train`, `docs/learned.md`); no model, no "
             "observer, no integral action; not on the robot (its law is not in the on-board pipeline).")
    L.append("* `posture`, `pathak`, `plan` and `nmpc` compensate friction and model error (disturbance "
             "observers), `lqr` by integral action; `lqr-basic`, `pathak-basic` and `paper` have neither.")
    L.append("* The random set of the posture benchmark (1000 runs) is in `docs/posture.md`; this "
             "comparison uses the first runs of the same seeded set.")
    if any("robot" in e.get("runs", {}) for e in res["controllers"].values()):
        L.append("* The *robot* rows depend on the CPU that computed them: rerun on another CPU they can differ "
                 "(a success rate by a few runs of the random set). The robot chain's readings are quantised "
                 "(IMU and encoder counts), so the last-bit differences of the compiled code between CPUs (numba "
                 "compiles for the CPU it runs on, the fast-math build lets LLVM fuse and vectorise for it) "
                 "change a reading by one count some time into a run, and the run from then on "
                 "(`docs/robot.md`, \"Why bit for bit\"). On one CPU the rows are reproduced exactly.")
    L.append("")
    return L


def markdown(res: dict[str, Any], figs: Sequence[str], out: Path) -> str:
    """comparison.md: the sections in order, then the figures."""
    L: list[str] = []
    for section in (_intro, _summary_table, _random_table, _push_note, _scenario_tables, _t_star_table,
                    _controller_notes, _compute_table, _notes):
        L += section(res)
    if figs:
        L.append("## Figures\n")
        for f in figs:
            L.append(f"![{f}](figures/{f})\n")
    return "\n".join(L) + "\n"
