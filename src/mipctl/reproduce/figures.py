"""The report's figures: the paper's Figs 2-25 redrawn from the runs, and the sensitivity plots."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from .. import _kernels as K
from .. import metrics as M
from ..fileio import write_figure
from .plan import HOMING_FIG, MODEL_LABEL, MODEL_STYLE, MODELS, QUADRANT_NAME, QUADRANTS, RULES, TOWARD_FIG
from .store import load_run
from .thin import ANIM_FRAMES, BUCKETS, envelope, path_indices, series, theta_ref_masked, window

#: values below FLOOR, or below FLOOR_REL times the quantity's peak over the whole run, are
#: rounding noise of a converged run (double precision carries ~16 digits), not motion
FLOOR = 1e-9
FLOOR_REL = 1e-8
TITLE = 11      # font size of panel titles
LEGEND = 9      # font size of legends

__all__ = ["FIGURES"]


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, out_dir: Path, stem: str) -> list[str]:
    plt = _plt()
    files = []
    for ext, kw in (("png", {"dpi": 100}), ("svg", {})):
        p = out_dir / f"{stem}.{ext}"
        write_figure(p, fig, **kw)
        files.append(p.name)
    plt.close(fig)
    return files


def _load(runs_dir: Path, key: str):
    return load_run(runs_dir / f"{key}.npz")


def _subset(r, idx):
    from ..simulate import Result

    return Result(r.t[idx], r.states[idx], r.torques[idx], r.u[idx], r.z[idx], r.status, r.t_end, r.meta)


def _fig_legend(fig, axes, ncol: int = 4, y: float = 0.0) -> None:
    """One legend for the whole figure, below the panels (never over the data)."""
    seen: dict[str, Any] = {}
    for ax in axes:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            if lab and not lab.startswith("_"):
                seen.setdefault(lab, h)
    if seen:
        fig.legend(list(seen.values()), list(seen), loc="lower center", ncol=ncol, fontsize=LEGEND,
                   bbox_to_anchor=(0.5, y), frameon=False)


def _quadrant_fig(out_dir: Path, ctx: dict[str, Any], group: str, q: str) -> list[str]:
    plt = _plt()
    runs_dir = Path(ctx["runs_dir"])
    res = {m: _load(runs_dir, ctx["idx"][group][q][m]) for m in MODELS}
    fig, axes = plt.subplots(2, 3, figsize=(13, 8))
    ax = list(axes.flat)
    for model, r in res.items():
        st = MODEL_STYLE[model]
        lab = MODEL_LABEL[model]
        s, t = r.states, r.t
        d = M.distance(s)
        th_ref = theta_ref_masked(s)
        i = path_indices(t, s[:, 0], s[:, 1])
        ax[0].plot(s[i, 0], s[i, 1], lw=1.2, label=lab, **st)
        i = np.union1d(envelope(t, s[:, 2]), envelope(t, th_ref))
        ax[1].plot(t[i], s[i, 2], lw=1.2, **st)
        ax[1].plot(t[i], th_ref[i], lw=0.9, color=st["color"], ls=":",
                   label=f"θ_ref (16), not drawn within {RULES['near'] * 100:g} cm of the target")
        if group == "homing":
            y2, name2 = r.z[:, 2], "z3 = x sinθ − y cosθ [m]"
        else:
            y2, name2 = r.z[:, 1], "z2 = x cosθ + y sinθ [m]"
        for a, y, yl in ((ax[2], y2, name2), (ax[3], s[:, 3], "α [rad]"), (ax[4], s[:, 5], "v [m/s]"),
                         (ax[5], d, "distance to target [m]")):
            i = envelope(t, y)
            a.plot(t[i], y[i], lw=1.0, **st)
            a.set_ylabel(yl)
    x0 = res["paper"].states[0]
    ax[0].plot(x0[0], x0[1], "ko", ms=5, label="start x(0)")
    ax[0].plot(0, 0, "r*", ms=11, label="target")
    ax[0].set_xlabel("x [m]")
    ax[0].set_ylabel("y [m]")
    ax[0].axis("equal")
    ax[1].set_ylabel("θ [rad]")
    for a in ax:
        a.grid(True, alpha=0.3)
        if a is not ax[0]:
            a.set_xlabel("t [s]")
    _fig_legend(fig, ax, ncol=5)
    if group == "homing":
        num, title = HOMING_FIG[q], (f"Fig. {HOMING_FIG[q]}: Response of homing control (17), MIP in quadrant "
                                     f"{QUADRANT_NAME[q]}")
    else:
        num, title = TOWARD_FIG[q], (f"Fig. {TOWARD_FIG[q]}: Response for moving toward the target (24), MIP in "
                                     f"quadrant {QUADRANT_NAME[q]}")
    fig.suptitle(f"{title}   x(0) = {tuple(round(float(v), 3) for v in x0)}", fontsize=12)
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    return _save(fig, out_dir, f"fig{num:02d}_{group}_{q}")


def _arrow_len(s) -> float:
    span = max(np.ptp(s[:, 0]), np.ptp(s[:, 1]), 1.0)
    return 0.06 * span


def _fig02(out_dir: Path, ctx: dict[str, Any]) -> list[str]:
    """Homing geometry: pose at t = 0, line to the target, θ and θ_ref, aligned pose."""
    plt = _plt()
    runs_dir = Path(ctx["runs_dir"])
    fig, axes = plt.subplots(1, 2, figsize=(12, 5.6))
    for ax, q in zip(axes, ("q3", "q1")):
        r = _load(runs_dir, ctx["idx"]["homing"][q]["paper"])
        t_al = ctx["runs"][ctx["idx"]["homing"][q]["paper"]]["metrics"]["t_align"] or r.t[-1]
        s = r.states[r.t <= t_al + 2.0]
        L = 1.2
        x0, y0, th0 = s[0, 0], s[0, 1], s[0, 2]
        ref0 = float(K.theta_ref(x0, y0))
        ext = 1.35 * math.hypot(x0, y0)
        ax.plot([-ext * math.cos(ref0), ext * math.cos(ref0)], [-ext * math.sin(ref0), ext * math.sin(ref0)],
                "k:", lw=1, label="line through the target, θ_ref = tan⁻¹(y/x) (16)")
        ax.plot(s[:, 0], s[:, 1], color="C0", lw=1.2, label="path until aligned (+2 s), paper's model")
        ax.annotate("", xy=(x0 + L * math.cos(th0), y0 + L * math.sin(th0)), xytext=(x0, y0),
                    arrowprops=dict(arrowstyle="->", color="C2", lw=2))
        ax.text(x0 + L * math.cos(th0), y0 + L * math.sin(th0), f"  θ(0) = {th0:.2f}", color="C2", fontsize=8)
        ax.annotate("", xy=(x0 + L * math.cos(ref0), y0 + L * math.sin(ref0)), xytext=(x0, y0),
                    arrowprops=dict(arrowstyle="->", color="C1", lw=2))
        ax.text(x0 + L * math.cos(ref0), y0 + L * math.sin(ref0), f"  θ_ref(0) = {ref0:.2f}", color="C1", fontsize=8)
        xe, ye, the = s[-1, 0], s[-1, 1], s[-1, 2]
        ax.annotate("", xy=(xe + L * math.cos(the), ye + L * math.sin(the)), xytext=(xe, ye),
                    arrowprops=dict(arrowstyle="->", color="C3", lw=2))
        ax.text(xe + L * math.cos(the), ye + L * math.sin(the), f"  θ({r.t[len(s) - 1]:.0f} s) = {the:.2f}",
                color="C3", fontsize=8)
        ax.plot(x0, y0, "ko", ms=5)
        ax.plot(0, 0, "r*", ms=12, label="target")
        px = np.concatenate([s[:, 0], [0.0, x0 + 1.6 * L * math.cos(th0), x0 + 1.6 * L * math.cos(ref0),
                                       xe + 1.8 * L * math.cos(the)]])
        py = np.concatenate([s[:, 1], [0.0, y0 + 1.6 * L * math.sin(th0), y0 + 1.6 * L * math.sin(ref0),
                                       ye + 1.8 * L * math.sin(the)]])
        span = max(np.ptp(px), np.ptp(py)) * 0.6 + 0.5
        cx, cy = 0.5 * (px.max() + px.min()), 0.5 * (py.max() + py.min())
        ax.set_xlim(cx - span, cx + span)
        ax.set_ylim(cy - span, cy + span)
        ax.set_aspect("equal")
        ax.set_title(f"quadrant {QUADRANT_NAME[q]}: x(0) = ({x0:g}, {y0:g}), θ(0) = {th0:g}", fontsize=9)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    fig.suptitle("Fig. 2: Homing of MIP toward the target (drawn from the homing runs; green: heading at t = 0, "
                 "orange: θ_ref at t = 0, red: heading once aligned)", fontsize=9)
    fig.tight_layout()
    return _save(fig, out_dir, "fig02_homing_geometry")


def _fig03(out_dir: Path, ctx: dict[str, Any]) -> list[str]:
    """The trajectory while aligning with z3 = 0, heading arrows along the path, θ_ref(t)."""
    plt = _plt()
    runs_dir = Path(ctx["runs_dir"])
    q = "q3"
    fig, axes = plt.subplots(1, 3, figsize=(15, 5))
    t_win = 0.0
    res = {}
    for model in MODELS:
        key = ctx["idx"]["homing"][q][model]
        t_al = ctx["runs"][key]["metrics"]["t_align"]
        t_win = max(t_win, (t_al or 10.0) + 3.0)
        res[model] = _load(runs_dir, key)
    for model, r in res.items():
        st = MODEL_STYLE[model]
        sel = r.t <= t_win
        s, t = r.states[sel], r.t[sel]
        ax = axes[0] if model == "paper" else axes[1]
        ax.plot(s[:, 0], s[:, 1], lw=1.2, **st, label=f"path, {MODEL_LABEL[model]}")
        pts = np.unique(np.searchsorted(t, np.arange(t[0], t[-1], 1.0)))  # one arrow per second of run
        L = _arrow_len(s)
        ax.quiver(s[pts, 0], s[pts, 1], np.cos(s[pts, 2]), np.sin(s[pts, 2]), angles="xy", scale_units="xy",
                  scale=1.0 / L, width=0.004, color=st["color"], label="heading θ (every 1 s)")
        for p in pts:  # the line to the target (θ_ref(t), folded to point at the target)
            dd = max(math.hypot(s[p, 0], s[p, 1]), 1e-12)
            ax.plot([s[p, 0], s[p, 0] - 2 * L * s[p, 0] / dd], [s[p, 1], s[p, 1] - 2 * L * s[p, 1] / dd],
                    color="0.6", lw=0.6)
        ax.plot([], [], color="0.6", lw=0.6, label="line to the target, direction θ_ref(t)")
        ax.plot(s[0, 0], s[0, 1], "ko", ms=4)
        ax.plot(0, 0, "r*", ms=10)
        ax.set_title(f"{MODEL_LABEL[model]}: 0 ≤ t ≤ {t_win:.0f} s", fontsize=9)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.axis("equal")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
        th_ref = theta_ref_masked(s)
        axes[2].plot(t, s[:, 2], lw=1.2, label=f"θ, {model}", **st)
        axes[2].plot(t, th_ref, lw=1.0, color=st["color"], ls=":", label=f"θ_ref(t) (15)-(16), {model}")
    axes[2].set_xlabel("t [s]")
    axes[2].set_ylabel("[rad]")
    axes[2].grid(True, alpha=0.3)
    axes[2].legend(fontsize=7)
    fig.suptitle(f"Fig. 3: The trajectory followed by the MIP when it aligns with the line z3 = 0 (homing (17), "
                 f"quadrant {QUADRANT_NAME[q]}); θ_ref moves because the robot moves while it turns", fontsize=9)
    fig.tight_layout()
    return _save(fig, out_dir, "fig03_homing_trajectory")


def _fig13(out_dir: Path, ctx: dict[str, Any]) -> list[str]:
    plt = _plt()
    runs_dir = Path(ctx["runs_dir"])
    res = {m: _load(runs_dir, ctx["idx"]["integrated"][m]) for m in MODELS}
    fig, axes = plt.subplots(1, 2, figsize=(13, 5.5))
    amp = max(ctx["runs"][ctx["idx"]["integrated"][m]]["metrics"]["residual"]["z2_amplitude"] for m in MODELS)
    vmax = max(ctx["runs"][ctx["idx"]["integrated"][m]]["metrics"]["residual"]["speed_max"] for m in MODELS)
    for ax, zoom in zip(axes, (False, True)):
        for model, r in res.items():
            sel = window(r.t, "last" if zoom else None)
            t, z2, z5 = r.t[sel], r.z[sel, 1], r.z[sel, 4]
            i = path_indices(t, z2, z5)
            ax.plot(z2[i], z5[i], lw=0.9, label=MODEL_LABEL[model] if not zoom else None, **MODEL_STYLE[model])
            ax.plot(z2[0], z5[0], "o", color=MODEL_STYLE[model]["color"], ms=4)
        if zoom:
            ax.set_xlim(-1.6 * amp, 1.6 * amp)
            ax.set_ylim(-1.6 * vmax, 1.6 * vmax)
        xl, yl = ax.get_xlim(), ax.get_ylim()
        X, Y = max(abs(xl[0]), abs(xl[1])), max(abs(yl[0]), abs(yl[1]))
        ax.fill_between([-X, 0], 0, Y, color="tab:green", alpha=0.12, lw=0)
        ax.fill_between([0, X], -Y, 0, color="tab:green", alpha=0.12, lw=0)
        ax.fill_between([0, X], 0, Y, color="tab:red", alpha=0.10, lw=0)
        ax.fill_between([-X, 0], -Y, 0, color="tab:red", alpha=0.10, lw=0)
        for (px, py, txt) in ((-0.5, 0.85, "II: stable reach\nz2 z5 < 0"),
                              (0.5, -0.85, "IV: stable reach\nz2 z5 < 0"),
                              (0.5, 0.85, "I: repulsive reach\n(pedal)"),
                              (-0.5, -0.85, "III: repulsive reach\n(pedal)")):
            ax.text(px * X, py * Y, txt, ha="center", va="center", fontsize=7, color="0.3")
        ax.set_xlim(-X, X)
        ax.set_ylim(-Y, Y)
        ax.axhline(0, color="k", lw=0.5)
        ax.axvline(0, color="k", lw=0.5)
        ax.set_xlabel("z2 = x cosθ + y sinθ [m]")
        ax.set_ylabel("z5 = v [m/s]")
        ax.grid(True, alpha=0.3)
        ax.set_title("whole run" if not zoom
                     else f"last {round(100 * RULES['fraction'])} % of the run (residual motion)",
                     fontsize=9)
    fig.legend(loc="lower center", ncol=2, fontsize=8)
    fig.suptitle("Fig. 13: Stable reach and repulsive reach region in the z2–z5 plane, with the integrated run (28) "
                 "from the paper's x(0)", fontsize=10)
    fig.tight_layout(rect=(0, 0.06, 1, 1))
    return _save(fig, out_dir, "fig13_z2z5")


def _peak(ys: list[np.ndarray]) -> float:
    finite = [np.abs(y[np.isfinite(y)]) for y in ys]
    return max((float(f.max()) for f in finite if f.size), default=0.0)


def _floor(ax, ys: list[np.ndarray], ylabel: str, run_peak: float) -> None:
    """A window whose values are all rounding noise (below max(FLOOR, FLOOR_REL × the run's
    peak)) is drawn on a ±floor scale and says so, instead of magnifying the noise into spikes."""
    floor = max(FLOOR, FLOOR_REL * run_peak)
    peak = _peak(ys)
    if peak < floor:
        ax.set_ylim(-floor, floor)
        ax.text(0.5, 0.92, f"all |{ylabel.split(' [')[0]}| < {floor:.0e} here: zero up to rounding "
                f"(max {peak:.1e}, peak of the run {run_peak:.2g})",
                transform=ax.transAxes, ha="center", va="top", fontsize=LEGEND,
                bbox=dict(facecolor="white", edgecolor="0.7", alpha=0.9))


def _panel_fig(num: int, key: str, ylabel: str, caption: str):
    def draw(out_dir: Path, ctx: dict[str, Any]) -> list[str]:
        from ..plots import plot_panel

        plt = _plt()
        runs_dir = Path(ctx["runs_dir"])
        res = {m: _load(runs_dir, ctx["idx"]["integrated"][m]) for m in MODELS}
        pct = round(100 * RULES["fraction"])
        views = (("whole run", None), (f"last {pct} % (residual motion)", "last")) if key == "xy" else \
            (("whole run", None), ("first 30 s", "first"), (f"last {pct} % (residual motion)", "last"))
        fig, axes = plt.subplots(1, len(views), figsize=(6.2 * len(views), 4.9))
        run_peak = 0.0 if key == "xy" else _peak([series(r, key) for r in res.values()])
        for ax, (title, view) in zip(axes, views):
            drawn = []
            for model, r in res.items():
                r = _subset(r, window(r.t, view))
                if key == "xy":
                    i = path_indices(r.t, r.states[:, 0], r.states[:, 1])
                else:
                    y = series(r, key)
                    i = envelope(r.t, y)
                    drawn.append(y[i])
                before = len(ax.lines)
                plot_panel(ax, [_subset(r, i)], key, [MODEL_LABEL[model]])
                for ln in ax.lines[before:]:
                    if ln.get_marker() in ("None", None, "") and ln.get_linestyle() not in ("None", ""):
                        ln.set_color(MODEL_STYLE[model]["color"])
                        ln.set_linestyle(MODEL_STYLE[model]["ls"])
            if ax.get_legend() is not None:
                ax.get_legend().remove()
            if drawn:
                _floor(ax, drawn, ylabel, run_peak)
            ax.set_ylabel(ylabel)
            ax.set_title(title, fontsize=TITLE)
        _fig_legend(fig, axes, ncol=4)
        fig.suptitle(f"Fig. {num}: {caption} — integrated controller (28), Table 3 gains, x(0) of the paper",
                     fontsize=12)
        fig.tight_layout(rect=(0, 0.08, 1, 1))
        return _save(fig, out_dir, f"fig{num:02d}_{key}")
    return draw


def _anim_integrated(out_dir: Path, ctx: dict[str, Any]) -> list[str]:
    """Animation (top and side view) of the integrated run on the complete model, the whole
    run in about 20 s of video (GIF for the report, MP4 beside it)."""
    from ..animate import animate

    r = _load(Path(ctx["runs_dir"]), ctx["idx"]["integrated"]["full"])
    r = _subset(r, np.unique(np.searchsorted(r.t, np.linspace(r.t[0], r.t[-1], ANIM_FRAMES)).clip(0, len(r.t) - 1)))
    speed = max(1.0, (r.t[-1] - r.t[0]) / 20.0)
    files = []
    for suffix, size in ((".gif", (640, 320)), (".mp4", (800, 400))):
        animate(r, out_dir / f"anim_integrated{suffix}", speed=speed, fps=10, size=size)
        files.append(f"anim_integrated{suffix}")
    return files


def _sens_k(out_dir: Path, ctx: dict[str, Any]) -> list[str]:
    plt = _plt()
    rows = ctx["studies"]["k5k6"]
    fig, axes = plt.subplots(1, 3, figsize=(16, 6.4))
    offsets = {"paper": ((5, 4), "left", "bottom"), "full": ((-5, -4), "right", "top")}  # labels apart
    for model in MODELS:
        rs = [r for r in rows if r["model"] == model]
        st = MODEL_STYLE[model]
        ks = np.array([r["k5"] for r in rs])
        amp = np.array([r["settled_amplitude"] if r["settled_amplitude"] is not None else np.nan for r in rs], float)
        last = np.array([r["residual_amplitude"] if r["residual_amplitude"] is not None else np.nan for r in rs], float)
        t5 = np.array([r["t_first_5cm"] if r["t_first_5cm"] is not None else np.nan for r in rs], float)
        ts = np.array([r["t_stay_5cm"] if r["t_stay_5cm"] is not None else np.nan for r in rs], float)
        dur = np.array([r["t_end"] for r in rs], float)
        fell = np.array([r["status"] != "ok" for r in rs])
        miss = ~np.isfinite(t5)
        axes[0].plot(amp, t5, "o-", color=st["color"], label=f"first within 5 cm, {model}")
        (dx, dy), ha, va = offsets[model]
        for kk, a, t in zip(ks, amp, t5):
            if np.isfinite(a) and np.isfinite(t):
                axes[0].annotate(f"{kk:g}", (a, t), fontsize=8, xytext=(dx, dy), textcoords="offset points",
                                 ha=ha, va=va, color=st["color"])
        axes[0].plot(last[miss & ~fell], dur[miss & ~fell], "^", color=st["color"], mfc="none", ms=8,
                     label=f"not within 5 cm by T (x: max distance, last 20 %), {model}")
        axes[1].plot(ks, t5, "o-", color=st["color"], label=f"first within 5 cm, {model}")
        axes[1].plot(ks, ts, "s", color=st["color"], mfc="none", ls=st["ls"], label=f"stays within 5 cm, {model}")
        axes[1].plot(ks[miss & ~fell], dur[miss & ~fell], "^", color=st["color"], mfc="none", ms=8,
                     label=f"not within 5 cm by T (plotted at T), {model}")
        axes[2].plot(ks, amp, "o", ls=st["ls"], color=st["color"],
                     label=f"settled amplitude after first within 5 cm, {model}")
        axes[2].plot(ks[miss & ~fell], last[miss & ~fell], "^", color=st["color"], mfc="none", ms=8,
                     label=f"not within 5 cm: max distance over the last 20 %, {model}")
        if fell.any():
            axes[2].plot(ks[fell], last[fell], "x", color=st["color"], ms=9, label=f"fell / diverged, {model}")
    axes[0].set_xlabel("residual oscillation amplitude [m]\n(settled, after first coming within 5 cm; labels: k5)")
    axes[0].set_ylabel("time to come within 5 cm [s]")
    axes[1].set_xlabel("k5 = k6")
    axes[1].set_ylabel("time [s]")
    axes[2].set_xlabel("k5 = k6")
    axes[2].set_ylabel("residual oscillation amplitude [m]")
    axes[2].axhline(RULES["near"], color="k", lw=0.6, ls=":", label="5 cm")
    for a in axes:
        a.set_xscale("log")
        a.set_yscale("log")
        a.grid(True, which="both", alpha=0.3)
        a.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.2), frameon=False)
    fig.suptitle("Sensitivity to k5 = k6 (integrated controller (28), paper's x(0)); horizon T = clip("
                 f"{ctx['config']['sweep_scale']:g}/k5, {ctx['config']['sweep_min']:g}, "
                 f"{ctx['config']['sweep_max']:g}) s",
                 fontsize=12)
    fig.tight_layout()
    return _save(fig, out_dir, "sens_k5k6")


def _bands(t: np.ndarray, y: np.ndarray, n: int = BUCKETS) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(time, min, max) of ``y`` per time bucket (the buckets of :func:`envelope`, so a compact
    run gives the same bands)."""
    span = t[-1] - t[0]
    b = np.minimum(((t - t[0]) * (n / span)).astype(np.int64), n - 1) if span > 0 else np.zeros(len(t), int)
    starts = np.flatnonzero(np.r_[True, b[1:] != b[:-1]])
    yy = np.where(np.isfinite(y), y, np.nan)
    lo = np.fmin.reduceat(yy, starts)
    hi = np.fmax.reduceat(yy, starts)
    mid = 0.5 * (t[starts] + t[np.r_[starts[1:] - 1, len(t) - 1]])
    return mid, lo, hi


def _sens_sampling(out_dir: Path, ctx: dict[str, Any]) -> list[str]:
    plt = _plt()
    runs_dir = Path(ctx["runs_dir"])
    fig, axes = plt.subplots(1, 2, figsize=(13, 5.6), sharey=True)
    for ax, model in zip(axes, MODELS):
        for j, (rate, by_model) in enumerate(ctx["idx"]["sampling"].items()):
            r = _load(runs_dir, by_model[model])
            tm, lo, hi = _bands(r.t, np.maximum(M.distance(r.states), 1e-7))
            label = "continuous-time loop" if rate == "continuous" else f"sampled and held at {rate}"
            ax.fill_between(tm, lo, hi, color=f"C{j}", alpha=0.25, lw=0)
            ax.plot(tm, hi, color=f"C{j}", lw=1.6 if rate == "continuous" else 1.1, label=label)
        ax.set_yscale("log")
        ax.axhline(RULES["near"], color="k", lw=0.6, ls=":", label="5 cm")
        ax.set_xlabel("t [s]")
        ax.set_ylabel("distance to target [m]")
        ax.set_title(MODEL_LABEL[model], fontsize=TITLE)
        ax.grid(True, which="both", alpha=0.3)
    _fig_legend(fig, axes, ncol=5)
    fig.suptitle("Sampled-and-held control (zero-order hold) against the continuous-time loop; integrated "
                 "controller (28), Table 3 gains, paper's x(0)\nline: largest distance per time bucket; band: "
                 "from smallest to largest (the oscillation about the target)", fontsize=11)
    fig.tight_layout(rect=(0, 0.06, 1, 1))
    return _save(fig, out_dir, "sens_sampling")


def _figure_table() -> dict[str, dict[str, Any]]:
    from ..plots import PANELS

    figs: dict[str, dict[str, Any]] = {}

    def deps_q(group, qs=tuple(QUADRANTS)):
        return lambda idx: {idx[group][q][m] for q in qs for m in MODELS}

    figs["fig02_homing_geometry"] = {"draw": _fig02, "deps": deps_q("homing", ("q1", "q3")), "number": 2,
                                     "caption": "Homing of MIP toward the target (geometry of (14)-(16), drawn "
                                                "from the homing runs in quadrants III and I)."}
    figs["fig03_homing_trajectory"] = {"draw": _fig03, "deps": deps_q("homing", ("q3",)), "number": 3,
                                       "caption": "The trajectory followed by the MIP when it aligns with the line "
                                                  "z3 = 0 (homing run, quadrant III; heading arrows every second)."}
    for q in QUADRANTS:
        figs[f"fig{HOMING_FIG[q]:02d}_homing_{q}"] = {
            "draw": (lambda g, qq: (lambda o, c: _quadrant_fig(o, c, g, qq)))("homing", q),
            "deps": deps_q("homing", (q,)), "number": HOMING_FIG[q],
            "caption": f"Response of homing control (17) when the MIP is in quadrant {QUADRANT_NAME[q]}."}
    for q in QUADRANTS:
        figs[f"fig{TOWARD_FIG[q]:02d}_toward_{q}"] = {
            "draw": (lambda g, qq: (lambda o, c: _quadrant_fig(o, c, g, qq)))("toward", q),
            "deps": deps_q("toward", (q,)), "number": TOWARD_FIG[q],
            "caption": f"Response for moving toward the target (24) when the MIP is in quadrant {QUADRANT_NAME[q]}."}
    integ = lambda idx: set(idx["integrated"].values())  # noqa: E731
    figs["fig13_z2z5"] = {"draw": _fig13, "deps": integ, "number": 13,
                          "caption": "Stable reach and repulsive reach region in the z2–z5 plane, with the trajectory "
                                     "of the integrated run (28)."}
    for num, key, ylabel, caption in PANELS:
        figs[f"fig{num:02d}_{key}"] = {"draw": _panel_fig(num, key, ylabel, caption), "deps": integ, "number": num,
                                       "caption": f"{caption} (integrated controller (28), Table 3 gains, "
                                                  "paper's x(0))."}
    figs["anim_integrated"] = {"draw": _anim_integrated, "deps": integ, "number": None,
                               "caption": "Animation of the integrated run (28) on the complete model: top view "
                                          "(path, footprint, goal) and side view (tilt), the whole run sped up."}
    figs["sens_k5k6"] = {"draw": _sens_k,
                         "deps": lambda idx: {idx["sweep"][t][m] for t in idx["sweep"] for m in MODELS},
                         "number": None, "needs_studies": True,
                         "caption": "Sensitivity (a): k5 = k6 over four decades — time to come within 5 cm against the "
                                    "residual oscillation amplitude, and both against k5."}
    figs["sens_sampling"] = {"draw": _sens_sampling,
                             "deps": lambda idx: {v[m] for v in idx["sampling"].values() for m in MODELS},
                             "number": None,
                             "caption": "Sensitivity (b): control sampled and held at 1 kHz, 200 Hz and 100 Hz "
                                        "against the continuous-time loop."}
    return figs


FIGURES = _figure_table()

