"""What every figure of the report shares: pyplot on the Agg backend, saving as PNG and SVG,
loading a run, a subset of a run's samples, one legend per figure, fonts and noise floors."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ..fileio import write_figure
from .store import load_run

#: values below FLOOR, or below FLOOR_REL times the quantity's peak over the whole run, are
#: rounding noise of a converged run (double precision carries ~16 digits), not motion
FLOOR = 1e-9
FLOOR_REL = 1e-8
TITLE = 11      # font size of panel titles
LEGEND = 9      # font size of legends

__all__ = ["FLOOR", "FLOOR_REL", "TITLE", "LEGEND", "pyplot", "save", "load", "subset", "fig_legend"]


def pyplot():
    """matplotlib.pyplot, on the Agg backend (no display needed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save(fig, out_dir: Path, stem: str) -> list[str]:
    """Write ``fig`` as ``<stem>.png`` (100 dpi) and ``<stem>.svg`` in ``out_dir`` and close it;
    the file names."""
    plt = pyplot()
    files = []
    for ext, kw in (("png", {"dpi": 100}), ("svg", {})):
        p = out_dir / f"{stem}.{ext}"
        write_figure(p, fig, **kw)
        files.append(p.name)
    plt.close(fig)
    return files


def load(runs_dir: Path, key: str):
    """The run ``key`` of ``runs_dir`` (``<key>.npz``)."""
    return load_run(runs_dir / f"{key}.npz")


def subset(r, idx):
    """The run ``r`` at the samples ``idx`` only."""
    from ..simulate import Result

    return Result(r.t[idx], r.states[idx], r.torques[idx], r.u[idx], r.z[idx], r.status, r.t_end, r.meta)


def fig_legend(fig, axes, ncol: int = 4, y: float = 0.0) -> None:
    """One legend for the whole figure, below the panels (never over the data)."""
    seen: dict[str, Any] = {}
    for ax in axes:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            if lab and not lab.startswith("_"):
                seen.setdefault(lab, h)
    if seen:
        fig.legend(list(seen.values()), list(seen), loc="lower center", ncol=ncol, fontsize=LEGEND,
                   bbox_to_anchor=(0.5, y), frameon=False)
