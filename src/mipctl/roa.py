"""Region-of-attraction maps from a sweep: success and time-to-target over (x0, y0) and over
(α0, α̇0).

A run *succeeds* when it ended "ok" and settled within the chosen position tolerance
(``t_settle`` finite; ``success="ok"``: did not fall or diverge).  Its *time to target* is
``t_settle`` for that tolerance.  On a grid the runs that share a cell (other quantities
varying) are aggregated: success fraction and median time of the successful ones; a random
sample is drawn as coloured points.
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable, Iterable, Mapping, Sequence

import numpy as np

from .engine.results import tolerance_column
from .errors import SweepError
from .fileio import write_figure

__all__ = ["PAIRS", "SUCCESS", "success_and_time", "grid_map", "plot_roa", "roa_figure", "check_options", "NO_TARGET"]

#: colour of a cell in which no run reached the target (distinct from every time on the scale)
NO_TARGET = "0.82"
#: annotate the cells with "reached / runs" up to this many cells per axis
_ANNOTATE = 15

#: (x column, y column, axis labels)
PAIRS = (("x0", "y0", ("x₀ [m]", "y₀ [m]")), ("alpha0", "alpha_dot0", ("α₀ [rad]", "α̇₀ [rad/s]")))


#: the success rules of the maps
SUCCESS = ("settled", "ok")


def _tolerance_key(cols: Iterable[str], tolerance: float | None) -> str:
    """The ``t_settle`` column of ``tolerance`` among the column names ``cols`` (the first one
    when None)."""
    keys = [k for k in cols if k.startswith("t_settle_")]
    if not keys:
        raise SweepError("sweep table has no t_settle_* column")
    if tolerance is None:
        return keys[0]
    key = tolerance_column("settle", tolerance)
    if key not in keys:
        raise SweepError(f"tolerance {tolerance:g}: not in the sweep (have {', '.join(k[9:] for k in keys)})")
    return key


def _check_success(success: str) -> None:
    if success not in SUCCESS:
        raise SweepError(f"success = {success!r}: must be 'settled' or 'ok'")


def _pairs_that_vary(pairs: Sequence, varies: Callable[[str], bool]) -> list:
    use = [(a, b, lab) for a, b, lab in pairs if varies(a) and varies(b)]
    if not use:
        raise SweepError("no (x0, y0) or (alpha0, alpha_dot0) pair varies in this sweep")
    return use


def check_options(tolerances: Sequence[float], varying: Iterable[str], tolerance: float | None = None,
                  success: str = "settled", pairs: Sequence = PAIRS) -> None:
    """The options of :func:`plot_roa` against a sweep before it runs: ``tolerances`` its
    ``[run] tolerances`` [m], ``varying`` the input columns that take more than one value.
    Raises the :class:`SweepError` that drawing the maps after the sweep would raise."""
    _tolerance_key([tolerance_column("settle", t) for t in tolerances], tolerance)
    _check_success(success)
    varying = set(varying)
    _pairs_that_vary(pairs, varying.__contains__)


def success_and_time(cols: Mapping[str, np.ndarray], tolerance: float | None = None,
                     success: str = "settled") -> tuple[np.ndarray, np.ndarray]:
    """(success boolean, time to target [s] or NaN) per run."""
    key = _tolerance_key(cols, tolerance)
    _check_success(success)
    ok = np.asarray(cols["status"]).astype(str) == "ok"
    t = np.asarray(cols[key], float)
    s = ok if success == "ok" else ok & np.isfinite(t)
    return s, np.where(s, t, np.nan)


def grid_map(xs: np.ndarray, ys: np.ndarray, values: np.ndarray, how: str = "mean"):
    """Aggregate ``values`` on the grid of the unique (x, y): returns (ux, uy, Z[len(uy), len(ux)]).

    ``how``: "mean", "median" (of the finite values; NaN if none), "count" (finite values) or
    "size" (all values); a cell without runs is NaN."""
    ux, ix = np.unique(xs, return_inverse=True)
    uy, iy = np.unique(ys, return_inverse=True)
    Z = np.full((len(uy), len(ux)), np.nan)
    flat = iy * len(ux) + ix
    for cell in np.unique(flat):
        v = values[flat == cell]
        if how == "mean":
            Z.flat[cell] = np.mean(v)
        elif how == "count":
            Z.flat[cell] = np.count_nonzero(np.isfinite(v))
        elif how == "size":
            Z.flat[cell] = v.size
        else:
            v = v[np.isfinite(v)]
            Z.flat[cell] = np.median(v) if len(v) else np.nan
    return ux, uy, Z


def _is_grid(xs, ys) -> bool:
    nx, ny = len(np.unique(xs)), len(np.unique(ys))
    return nx * ny <= len(xs) and nx <= 400 and ny <= 400


def plot_roa(cols: Mapping[str, np.ndarray], path: str | Path, *, tolerance: float | None = None,
             success: str = "settled", pairs: Sequence = PAIRS, title: str | None = None) -> Path:
    """Draw success / time-to-target maps for each pair of initial-state columns that varies
    in the sweep; write a PNG (or any format matplotlib knows from the suffix)."""
    import matplotlib.pyplot as plt

    fig = roa_figure(cols, tolerance=tolerance, success=success, pairs=pairs, title=title)
    path = Path(path)
    write_figure(path, fig, dpi=110)
    plt.close(fig)
    return path


def roa_figure(cols: Mapping[str, np.ndarray], *, tolerance: float | None = None, success: str = "settled",
               pairs: Sequence = PAIRS, title: str | None = None):
    """The figure of :func:`plot_roa`.  Time-to-target maps: one colour scale from 0 to the run
    length, no interpolation (one flat cell per grid point), cells where no run reached the
    target in :data:`NO_TARGET` grey, and (on small grids) each cell labelled "reached/runs"."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    ok, tt = success_and_time(cols, tolerance, success)
    use = _pairs_that_vary(pairs, lambda c: c in cols and len(np.unique(cols[c])) > 1)
    key = _tolerance_key(cols, tolerance)
    t_end = np.asarray(cols.get("t_end", tt), float)
    tmax = float(np.nanmax(t_end)) if np.isfinite(t_end).any() else 1.0
    cmap_t = plt.get_cmap("viridis").with_extremes(bad=NO_TARGET)
    fig, axes = plt.subplots(len(use), 2, figsize=(11, 4.8 * len(use)), squeeze=False)
    for row, (a, b, (la, lb)) in enumerate(use):
        xs, ys = np.asarray(cols[a], float), np.asarray(cols[b], float)
        ax_s, ax_t = axes[row]
        if _is_grid(xs, ys):
            ux, uy, Zs = grid_map(xs, ys, ok.astype(float), "mean")
            _, _, Zt = grid_map(xs, ys, tt, "median")
            m1 = ax_s.pcolormesh(ux, uy, Zs, shading="nearest", cmap="RdYlGn", vmin=0, vmax=1)
            m2 = ax_t.pcolormesh(ux, uy, np.ma.masked_invalid(Zt), shading="nearest", cmap=cmap_t, vmin=0,
                                 vmax=tmax)
            if len(ux) <= _ANNOTATE and len(uy) <= _ANNOTATE:
                _, _, n_hit = grid_map(xs, ys, tt, "count")
                _, _, n_all = grid_map(xs, ys, tt, "size")
                for j, yv in enumerate(uy):
                    for i, xv in enumerate(ux):
                        if np.isfinite(n_all[j, i]):
                            ax_t.text(xv, yv, f"{int(n_hit[j, i])}/{int(n_all[j, i])}", ha="center", va="center",
                                      fontsize=7, color="k" if not np.isfinite(Zt[j, i]) or Zt[j, i] > 0.6 * tmax
                                      else "w")
            what = "median of the runs that reached it; label: reached/runs"
        else:
            m1 = ax_s.scatter(xs, ys, c=ok.astype(float), s=8, cmap="RdYlGn", vmin=0, vmax=1)
            sel = np.isfinite(tt)
            ax_t.scatter(xs[~sel], ys[~sel], c=NO_TARGET, s=6)
            m2 = ax_t.scatter(xs[sel], ys[sel], c=tt[sel], s=8, cmap=cmap_t, vmin=0, vmax=tmax)
            what = "one point per run"
        fig.colorbar(m1, ax=ax_s, label="success fraction")
        fig.colorbar(m2, ax=ax_t, label=f"time to target [s] (within {key[9:]} m)")
        for ax in (ax_s, ax_t):
            ax.set_xlabel(la)
            ax.set_ylabel(lb)
        ax_s.set_title(f"success ({success}): {ok.mean():.0%} of {len(ok)} runs", fontsize=10)
        ax_t.set_title(f"time to target ({what})", fontsize=9)
        ax_t.legend(handles=[Patch(facecolor=NO_TARGET, label="no run reached the target")], loc="upper center",
                    bbox_to_anchor=(0.5, -0.13), fontsize=8, frameon=False)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig
