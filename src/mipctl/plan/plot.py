"""Figure of a plan: path, heading, tilt, speeds and torques, with the bounds."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..fileio import write_figure

__all__ = ["plot_plan"]


def plot_plan(plan, path: str | Path | None = None, title: str | None = None):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    b = plan.bounds
    td, S, U = plan.dense(min(0.01, plan.h / 2))
    fig, axes = plt.subplots(2, 3, figsize=(14, 7.5))
    ax = axes[0, 0]
    ax.plot(S[:, 0], S[:, 1], lw=1.2)
    ax.plot(plan.states[:, 0], plan.states[:, 1], ".", ms=3, color="k", label="nodes")
    ax.plot(plan.states[0, 0], plan.states[0, 1], "o", color="k", ms=5)
    ax.plot(plan.states[-1, 0], plan.states[-1, 1], "*", color="r", ms=11)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(fontsize=8)
    panels = [(axes[0, 1], 2, "θ [rad]", None), (axes[0, 2], 3, "α [rad]", b.alpha_limit),
              (axes[1, 0], 5, "v [m/s]", b.v_max), (axes[1, 1], 6, "θ̇ [rad/s]", b.omega_max)]
    for ax, i, label, lim in panels:
        ax.plot(td, S[:, i], lw=1.2)
        ax.plot(plan.t, plan.states[:, i], ".", ms=3, color="k")
        if lim is not None:
            for sgn in (-1, 1):
                ax.axhline(sgn * lim, color="r", lw=0.8, ls="--")
        ax.set_ylabel(label)
        ax.set_xlabel("t [s]")
    ax = axes[1, 2]
    tt = np.repeat(plan.t, 2)[1:-1]
    for j, name in enumerate(("τ_r", "τ_l")):
        ax.plot(tt, np.repeat(plan.torques[:, j], 2), lw=1.2, label=name)
    for sgn in (-1, 1):
        ax.axhline(sgn * b.torque_limit, color="r", lw=0.8, ls="--")
    ax.set_ylabel("τ [N m]")
    ax.set_xlabel("t [s]")
    ax.legend(fontsize=8)
    for ax in axes.flat:
        ax.grid(alpha=0.3)
    fig.suptitle(title or f"minimum-time plan: T = {plan.T:.3f} s ({plan.status})")
    fig.tight_layout()
    if path is not None:
        write_figure(path, fig, dpi=100)
        plt.close(fig)
    return fig
