"""The figures of the sensitivity studies: the k5 = k6 sweep and sampled-and-held control."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .. import metrics as M
from . import fig_common as common
from .plan import MODEL_LABEL, MODEL_STYLE, MODELS, RULES
from .thin import BUCKETS

__all__ = ["sens_k", "sens_sampling"]


def sens_k(out_dir: Path, ctx: dict[str, Any]) -> list[str]:
    """The k5 = k6 sweep: time to come within 5 cm and residual amplitude, against each other and k5."""
    plt = common.pyplot()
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
    return common.save(fig, out_dir, "sens_k5k6")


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


def sens_sampling(out_dir: Path, ctx: dict[str, Any]) -> list[str]:
    """Sampled-and-held control at each rate against the continuous-time loop."""
    plt = common.pyplot()
    runs_dir = Path(ctx["runs_dir"])
    fig, axes = plt.subplots(1, 2, figsize=(13, 5.6), sharey=True)
    for ax, model in zip(axes, MODELS):
        for j, (rate, by_model) in enumerate(ctx["idx"]["sampling"].items()):
            r = common.load(runs_dir, by_model[model])
            tm, lo, hi = _bands(r.t, np.maximum(M.distance(r.states), 1e-7))
            label = "continuous-time loop" if rate == "continuous" else f"sampled and held at {rate}"
            ax.fill_between(tm, lo, hi, color=f"C{j}", alpha=0.25, lw=0)
            ax.plot(tm, hi, color=f"C{j}", lw=1.6 if rate == "continuous" else 1.1, label=label)
        ax.set_yscale("log")
        ax.axhline(RULES["near"], color="k", lw=0.6, ls=":", label="5 cm")
        ax.set_xlabel("t [s]")
        ax.set_ylabel("distance to target [m]")
        ax.set_title(MODEL_LABEL[model], fontsize=common.TITLE)
        ax.grid(True, which="both", alpha=0.3)
    common.fig_legend(fig, axes, ncol=5)
    fig.suptitle("Sampled-and-held control (zero-order hold) against the continuous-time loop; integrated "
                 "controller (28), Table 3 gains, paper's x(0)\nline: largest distance per time bucket; band: "
                 "from smallest to largest (the oscillation about the target)", fontsize=11)
    fig.tight_layout(rect=(0, 0.06, 1, 1))
    return common.save(fig, out_dir, "sens_sampling")
