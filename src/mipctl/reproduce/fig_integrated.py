"""The figures of the integrated run: the z2-z5 plane (Fig. 13), one panel figure per recorded
quantity (Figs 14-25) and the animation."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from . import fig_common as common
from .plan import MODEL_LABEL, MODEL_STYLE, MODELS, RULES
from .thin import ANIM_FRAMES, envelope, path_indices, series, window

__all__ = ["fig13", "noise_floor", "panel_fig", "anim_integrated"]


def fig13(out_dir: Path, ctx: dict[str, Any]) -> list[str]:
    """The z2-z5 plane with the trajectory of the integrated run on both models."""
    plt = common.pyplot()
    runs_dir = Path(ctx["runs_dir"])
    res = {m: common.load(runs_dir, ctx["idx"]["integrated"][m]) for m in MODELS}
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
    return common.save(fig, out_dir, "fig13_z2z5")


def _peak(ys: list[np.ndarray]) -> float:
    finite = [np.abs(y[np.isfinite(y)]) for y in ys]
    return max((float(f.max()) for f in finite if f.size), default=0.0)


def noise_floor(ax, ys: list[np.ndarray], ylabel: str, run_peak: float) -> None:
    """A window whose values are all rounding noise (below max(FLOOR, FLOOR_REL × the run's
    peak)) is drawn on a ±floor scale and says so, instead of magnifying the noise into spikes."""
    floor = max(common.FLOOR, common.FLOOR_REL * run_peak)
    peak = _peak(ys)
    if peak < floor:
        ax.set_ylim(-floor, floor)
        ax.text(0.5, 0.92, f"all |{ylabel.split(' [')[0]}| < {floor:.0e} here: zero up to rounding "
                f"(max {peak:.1e}, peak of the run {run_peak:.2g})",
                transform=ax.transAxes, ha="center", va="top", fontsize=common.LEGEND,
                bbox=dict(facecolor="white", edgecolor="0.7", alpha=0.9))


def panel_fig(num: int, key: str, ylabel: str, caption: str):
    """The drawing function of Fig. ``num``: the quantity ``key`` of the integrated run on both models."""
    def draw(out_dir: Path, ctx: dict[str, Any]) -> list[str]:
        from ..plots import plot_panel

        plt = common.pyplot()
        runs_dir = Path(ctx["runs_dir"])
        res = {m: common.load(runs_dir, ctx["idx"]["integrated"][m]) for m in MODELS}
        pct = round(100 * RULES["fraction"])
        views = (("whole run", None), (f"last {pct} % (residual motion)", "last")) if key == "xy" else \
            (("whole run", None), ("first 30 s", "first"), (f"last {pct} % (residual motion)", "last"))
        fig, axes = plt.subplots(1, len(views), figsize=(6.2 * len(views), 4.9))
        run_peak = 0.0 if key == "xy" else _peak([series(r, key) for r in res.values()])
        for ax, (title, view) in zip(axes, views):
            drawn = []
            for model, r in res.items():
                r = common.subset(r, window(r.t, view))
                if key == "xy":
                    i = path_indices(r.t, r.states[:, 0], r.states[:, 1])
                else:
                    y = series(r, key)
                    i = envelope(r.t, y)
                    drawn.append(y[i])
                before = len(ax.lines)
                plot_panel(ax, [common.subset(r, i)], key, [MODEL_LABEL[model]])
                for ln in ax.lines[before:]:
                    if ln.get_marker() in ("None", None, "") and ln.get_linestyle() not in ("None", ""):
                        ln.set_color(MODEL_STYLE[model]["color"])
                        ln.set_linestyle(MODEL_STYLE[model]["ls"])
            if ax.get_legend() is not None:
                ax.get_legend().remove()
            if drawn:
                noise_floor(ax, drawn, ylabel, run_peak)
            ax.set_ylabel(ylabel)
            ax.set_title(title, fontsize=common.TITLE)
        common.fig_legend(fig, axes, ncol=4)
        fig.suptitle(f"Fig. {num}: {caption} — integrated controller (28), Table 3 gains, x(0) of the paper",
                     fontsize=12)
        fig.tight_layout(rect=(0, 0.08, 1, 1))
        return common.save(fig, out_dir, f"fig{num:02d}_{key}")
    return draw


def anim_integrated(out_dir: Path, ctx: dict[str, Any]) -> list[str]:
    """Animation (top and side view) of the integrated run on the complete model, the whole
    run in about 20 s of video (GIF for the report, MP4 beside it)."""
    from ..animate import animate

    r = common.load(Path(ctx["runs_dir"]), ctx["idx"]["integrated"]["full"])
    r = common.subset(r, np.unique(np.searchsorted(r.t, np.linspace(r.t[0], r.t[-1], ANIM_FRAMES))
                                   .clip(0, len(r.t) - 1)))
    speed = max(1.0, (r.t[-1] - r.t[0]) / 20.0)
    files = []
    for suffix, size in ((".gif", (640, 320)), (".mp4", (800, 400))):
        animate(r, out_dir / f"anim_integrated{suffix}", speed=speed, fps=10, size=size)
        files.append(f"anim_integrated{suffix}")
    return files
