"""The figures of the homing and toward runs: the geometry of homing (Fig. 2), its trajectory
(Fig. 3) and the response in each quadrant (Figs 4-7 and 9-12)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from .. import _kernels as K
from .. import metrics as M
from . import fig_common as common
from .plan import HOMING_FIG, MODEL_LABEL, MODEL_STYLE, MODELS, QUADRANT_NAME, RULES, TOWARD_FIG
from .thin import envelope, path_indices, theta_ref_masked

__all__ = ["quadrant_fig", "fig02", "fig03"]


def quadrant_fig(out_dir: Path, ctx: dict[str, Any], group: str, q: str) -> list[str]:
    """The response of the ``group`` runs ("homing" or "toward") in quadrant ``q`` on both models."""
    plt = common.pyplot()
    runs_dir = Path(ctx["runs_dir"])
    res = {m: common.load(runs_dir, ctx["idx"][group][q][m]) for m in MODELS}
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
    common.fig_legend(fig, ax, ncol=5)
    if group == "homing":
        num, title = HOMING_FIG[q], (f"Fig. {HOMING_FIG[q]}: Response of homing control (17), MIP in quadrant "
                                     f"{QUADRANT_NAME[q]}")
    else:
        num, title = TOWARD_FIG[q], (f"Fig. {TOWARD_FIG[q]}: Response for moving toward the target (24), MIP in "
                                     f"quadrant {QUADRANT_NAME[q]}")
    fig.suptitle(f"{title}   x(0) = {tuple(round(float(v), 3) for v in x0)}", fontsize=12)
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    return common.save(fig, out_dir, f"fig{num:02d}_{group}_{q}")


def _arrow_len(s) -> float:
    span = max(np.ptp(s[:, 0]), np.ptp(s[:, 1]), 1.0)
    return 0.06 * span


def fig02(out_dir: Path, ctx: dict[str, Any]) -> list[str]:
    """Homing geometry: pose at t = 0, line to the target, θ and θ_ref, aligned pose."""
    plt = common.pyplot()
    runs_dir = Path(ctx["runs_dir"])
    fig, axes = plt.subplots(1, 2, figsize=(12, 5.6))
    for ax, q in zip(axes, ("q3", "q1")):
        r = common.load(runs_dir, ctx["idx"]["homing"][q]["paper"])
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
    return common.save(fig, out_dir, "fig02_homing_geometry")


def fig03(out_dir: Path, ctx: dict[str, Any]) -> list[str]:
    """The trajectory while aligning with z3 = 0, heading arrows along the path, θ_ref(t)."""
    plt = common.pyplot()
    runs_dir = Path(ctx["runs_dir"])
    q = "q3"
    fig, axes = plt.subplots(1, 3, figsize=(15, 5))
    t_win = 0.0
    res = {}
    for model in MODELS:
        key = ctx["idx"]["homing"][q][model]
        t_al = ctx["runs"][key]["metrics"]["t_align"]
        t_win = max(t_win, (t_al or 10.0) + 3.0)
        res[model] = common.load(runs_dir, key)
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
    return common.save(fig, out_dir, "fig03_homing_trajectory")
