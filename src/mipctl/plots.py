"""Figures of runs: the panels of the paper's Figs 14-25."""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from .fileio import write_figure

__all__ = ["PANELS", "plot_run", "plot_panel", "series"]

#: (figure number in the paper, quantity key, label, caption)
PANELS = (
    (14, "x", "x [m]", "Position in x direction"),
    (15, "y", "y [m]", "Position in y direction"),
    (16, "xy", "y [m]", "Position in x-y plane"),
    (17, "theta", "θ [rad]", "Orientation of MIP (θ)"),
    (18, "alpha", "α [rad]", "Pendulum angle (α)"),
    (19, "alpha_dot", "α̇ [rad/s]", "Velocity of pendulum angle (α̇)"),
    (20, "theta_dot", "θ̇ [rad/s]", "Angular velocity of orientation angle (θ̇)"),
    (21, "v", "v [m/s]", "Linear velocity (v)"),
    (22, "u1", "u1 [rad/s²]", "Control input u1"),
    (23, "u2", "u2 [rad/s²]", "Control input u2"),
    (24, "tau_r", "τ_r [N m]", "Torque input to right wheel (N m)"),
    (25, "tau_l", "τ_l [N m]", "Torque input to left wheel (N m)"),
)
_COL = {"x": ("states", 0), "y": ("states", 1), "theta": ("states", 2), "alpha": ("states", 3),
        "alpha_dot": ("states", 4), "v": ("states", 5), "theta_dot": ("states", 6),
        "tau_r": ("torques", 0), "tau_l": ("torques", 1), "u1": ("u", 0), "u2": ("u", 1)}


def series(result, key: str) -> np.ndarray:
    arr, i = _COL[key]
    return getattr(result, arr)[:, i]


def plot_panel(ax, results: Sequence, key: str, labels: Sequence[str] | None = None) -> None:
    """Draw one quantity of one or more runs on ``ax``."""
    labels = labels or [None] * len(results)
    for r, lab in zip(results, labels):
        if key == "xy":
            ax.plot(r.states[:, 0], r.states[:, 1], label=lab)
            ax.plot(r.states[0, 0], r.states[0, 1], "o", color="k", ms=4, label="start of the window shown")
            goal = ((r.meta.get("controller") or {}).get("goal", [0, 0, 0])
                    if isinstance(r.meta.get("controller"), dict) else [0, 0, 0])
            ax.plot(goal[0], goal[1], "*", color="r", ms=9, label="goal")
            ax.set_xlabel("x [m]")
            ax.axis("equal")
        else:
            ax.plot(r.t, series(r, key), label=lab, lw=1)
            ax.set_xlabel("t [s]")
    ax.grid(True, alpha=0.3)
    if any(labels):
        handles = {}
        for h, lab in zip(*ax.get_legend_handles_labels()):
            handles.setdefault(lab, h)  # one entry per label, however many runs
        ax.legend(list(handles.values()), list(handles), fontsize=7)


def plot_run(results, path: str | Path | None = None, labels: Sequence[str] | None = None,
             title: str | None = None):
    """All twelve panels of Figs 14-25 for one run (or several overlaid)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not isinstance(results, (list, tuple)):
        results = [results]
    fig, axes = plt.subplots(4, 3, figsize=(13, 12))
    for ax, (num, key, ylabel, caption) in zip(axes.flat, PANELS):
        plot_panel(ax, results, key, labels)
        ax.set_ylabel(ylabel)
        ax.set_title(f"Fig. {num}: {caption}", fontsize=9)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    if path is not None:
        write_figure(path, fig, dpi=110)
        plt.close(fig)
    return fig
