"""The drawing of a run: :class:`Scene` (top view beside side view, time readout) and what it
reads from a run (goal, parameters, wheel angles, states at the frame times)."""

from __future__ import annotations

import math

import numpy as np

from ..errors import AnimationError
from ..params import Params

__all__ = ["Scene", "goal_of", "params_of", "wheel_angles", "sample_run"]


def goal_of(result, default=(0.0, 0.0, 0.0)) -> np.ndarray:
    """The goal pose recorded in a run's metadata (the controller's ``goal``), else ``default``."""
    ctrl = (getattr(result, "meta", None) or {}).get("controller")
    goal = ctrl.get("goal") if isinstance(ctrl, dict) else None
    try:
        g = np.asarray(goal if goal is not None else default, dtype=float)
    except (TypeError, ValueError):
        g = np.asarray(default, dtype=float)
    return g if g.shape == (3,) and np.all(np.isfinite(g)) else np.asarray(default, dtype=float)


def params_of(result) -> Params:
    """The plant parameters recorded in a run's metadata, else Table 2."""
    d = (getattr(result, "meta", None) or {}).get("params")
    try:
        return Params.from_dict(d) if isinstance(d, dict) else Params.paper()
    except ValueError:
        return Params.paper()


def wheel_angles(t: np.ndarray, states: np.ndarray, params: Params) -> np.ndarray:
    """Absolute spin angles (φ_r, φ_l) of the wheels, integrated (trapezoid) from rolling
    without slip: φ̇ = (v ± b θ̇)/R, zero at the first sample.  Shape (N, 2)."""
    t = np.asarray(t, dtype=float)
    s = np.asarray(states, dtype=float)
    rates = np.column_stack([(s[:, 5] + params.b * s[:, 6]) / params.R,
                             (s[:, 5] - params.b * s[:, 6]) / params.R])
    out = np.zeros_like(rates)
    if len(t) > 1:
        out[1:] = np.cumsum(0.5 * (rates[1:] + rates[:-1]) * np.diff(t)[:, None], axis=0)
    return out


def sample_run(result, times: np.ndarray) -> np.ndarray:
    """States of a run linearly interpolated at ``times`` (θ is unwrapped, so this is safe)."""
    t = np.asarray(result.t, dtype=float)
    s = np.asarray(result.states, dtype=float)
    ok = np.all(np.isfinite(s), axis=1)
    t, s = t[ok], s[ok]
    if len(t) == 0:
        raise AnimationError("run: has no finite state to draw")
    return np.column_stack([np.interp(times, t, s[:, i]) for i in range(7)])


class Scene:
    """A two-panel drawing of the robot: top view and side view.

    Parameters
    ----------
    params : Params
        Robot geometry (R, b, c_z).
    goal : (x_d, y_d, θ_d)
        Goal pose, drawn as a star with an arrow for its heading.
    path : (N, 2) array, optional
        The whole path, drawn faintly (the travelled part is drawn as the run advances);
        also sets the extent of the top view.
    extent : (x_min, x_max, y_min, y_max), optional
        Top-view limits (default: the path and the goal with a margin).
    size : (width, height) in pixels; ``dpi`` dots per inch.
    figure : a Matplotlib figure to draw into (default: a new off-screen Agg figure).

    Examples
    --------
    >>> sc = Scene(Params.paper(), goal=(0, 0, 0))
    >>> sc.update(0.0, [1.0, -0.5, 0.3, 0.1, 0, 0, 0])
    >>> sc.to_array().shape
    (400, 800, 3)
    """

    def __init__(self, params: Params | None = None, goal=(0.0, 0.0, 0.0), path=None, extent=None,
                 size: tuple[int, int] = (800, 400), dpi: int = 100, figure=None) -> None:
        from matplotlib.figure import Figure
        from matplotlib.patches import Circle, Polygon

        self.params = p = params if params is not None else Params.paper()
        self.goal = np.asarray(goal, dtype=float)
        w, h = int(size[0]), int(size[1])
        if figure is None:
            from matplotlib.backends.backend_agg import FigureCanvasAgg

            figure = Figure(figsize=(w / dpi, h / dpi), dpi=dpi)
            FigureCanvasAgg(figure)
        self.fig = fig = figure
        hpx = fig.get_figheight() * fig.dpi
        wpx = fig.get_figwidth() * fig.dpi
        gs = fig.add_gridspec(1, 2, width_ratios=(1.6, 1.0), left=min(0.2, 60 / wpx), right=0.98,
                              bottom=min(0.3, 48 / hpx), top=1.0 - min(0.3, 48 / hpx), wspace=0.25)
        self.ax_top = at = fig.add_subplot(gs[0])
        self.ax_side = asd = fig.add_subplot(gs[1])
        # ---- top view
        self.path = None if path is None else np.asarray(path, dtype=float)
        if extent is None:
            pts = [self.goal[:2][None, :]]
            if self.path is not None and len(self.path):
                pts.append(self.path[np.all(np.isfinite(self.path), axis=1)])
            pts = np.vstack(pts)
            lo, hi = pts.min(0), pts.max(0)
            centre, half = 0.5 * (lo + hi), 0.5 * max(float(np.max(hi - lo)), 0.0) + 4.0 * p.b + 0.3
            extent = (centre[0] - half, centre[0] + half, centre[1] - half, centre[1] + half)
        at.set_xlim(extent[0], extent[1])
        at.set_ylim(extent[2], extent[3])
        at.set_aspect("equal", adjustable="box")
        at.set_xlabel("x [m]")
        at.set_ylabel("y [m]")
        at.set_title("top view", fontsize=10)
        at.grid(True, alpha=0.3)
        if self.path is not None and len(self.path):
            at.plot(self.path[:, 0], self.path[:, 1], color="0.75", lw=1, zorder=1)
        self._trail, = at.plot([], [], color="tab:blue", lw=1.5, zorder=2)
        gx, gy, gth = self.goal
        arrow = 0.1 * (extent[1] - extent[0])
        at.plot([gx], [gy], marker="*", color="tab:red", ms=11, zorder=3, ls="none", label="goal")
        at.annotate("", xy=(gx + arrow * math.cos(gth), gy + arrow * math.sin(gth)), xytext=(gx, gy),
                    arrowprops={"arrowstyle": "->", "color": "tab:red", "lw": 1.5}, zorder=3)
        self._body = Polygon(np.zeros((4, 2)), closed=True, fc="tab:blue", ec="k", alpha=0.6, zorder=4)
        self._wheel_r = Polygon(np.zeros((4, 2)), closed=True, fc="0.15", ec="k", zorder=5)
        self._wheel_l = Polygon(np.zeros((4, 2)), closed=True, fc="0.15", ec="k", zorder=5)
        for patch in (self._body, self._wheel_r, self._wheel_l):
            at.add_patch(patch)
        self._axle, = at.plot([], [], color="k", lw=1.5, zorder=5)
        self._heading, = at.plot([], [], color="tab:orange", lw=2.5, zorder=6)
        # ---- side view (in the robot's vertical plane, forward to the right)
        L = max(2.0 * p.c_z, 0.05)
        span = max(1.6 * (L + p.R), 4 * p.R)
        asd.set_xlim(-span / 2, span / 2)
        asd.set_ylim(-0.05 * span, 0.95 * span)
        asd.set_aspect("equal", adjustable="box")
        asd.set_title("side view (tilt α)", fontsize=10)
        asd.set_xlabel("forward [m]")
        asd.axhline(0.0, color="0.3", lw=2)
        asd.plot([0, 0], [p.R, p.R + 1.1 * L], color="0.6", ls="--", lw=1)
        self._L = L
        self._width = 0.35 * L if L > 0 else 0.05
        asd.add_patch(Circle((0.0, p.R), p.R, fc="0.3", ec="k", zorder=2))
        self._side_body = Polygon(np.zeros((4, 2)), closed=True, fc="tab:blue", ec="k", alpha=0.8, zorder=3)
        asd.add_patch(self._side_body)
        self._spoke, = asd.plot([], [], color="tab:orange", lw=2, zorder=4)
        self._com, = asd.plot([], [], "o", color="tab:red", ms=6, zorder=5)
        self._side_text = asd.text(0.03, 0.95, "", transform=asd.transAxes, va="top", fontsize=9)
        self._time = fig.text(0.01, 0.99, "", ha="left", va="top", fontsize=11, family="monospace")

    # ------------------------------------------------------------------ one frame
    def update(self, t: float, state, wheel_angle: float = 0.0, trail=None) -> None:
        """Draw the robot at ``state`` (x, y, θ, α, α̇, v, θ̇) at time ``t``; ``trail`` (M, 2)
        is the travelled path; ``wheel_angle`` turns the spoke of the side view."""
        p = self.params
        x, y, th, al, ald, v, thd = (float(c) for c in np.asarray(state, dtype=float)[:7])
        c, s = math.cos(th), math.sin(th)
        fwd, left = np.array([c, s]), np.array([-s, c])
        ctr = np.array([x, y])

        def rect(centre, half_fwd, half_left):
            return np.array([centre + sf * half_fwd * fwd + sl * half_left * left
                             for sf, sl in ((1, 1), (1, -1), (-1, -1), (-1, 1))])
        # footprint: the body's projection (its COM sits c_z sinα ahead of the axle)
        depth = 0.06 + abs(self._L * math.sin(al)) / 2
        shift = 0.5 * self._L * math.sin(al)
        self._body.set_xy(rect(ctr + shift * fwd, depth / 2 + 0.02, 0.8 * p.b))
        self._wheel_r.set_xy(rect(ctr - p.b * left, p.R, 0.025))
        self._wheel_l.set_xy(rect(ctr + p.b * left, p.R, 0.025))
        a, b_ = ctr - p.b * left, ctr + p.b * left
        self._axle.set_data([a[0], b_[0]], [a[1], b_[1]])
        tip = ctr + 2.5 * p.b * fwd
        self._heading.set_data([x, tip[0]], [y, tip[1]])
        if trail is not None and len(trail):
            tr = np.asarray(trail, dtype=float)
            self._trail.set_data(tr[:, 0], tr[:, 1])
        # side view
        axle = np.array([0.0, p.R])
        up = np.array([math.sin(al), math.cos(al)])
        nrm = np.array([math.cos(al), -math.sin(al)])
        hw = self._width / 2
        self._side_body.set_xy(np.array([axle - hw * nrm, axle + hw * nrm,
                                         axle + hw * nrm + self._L * up, axle - hw * nrm + self._L * up]))
        com = axle + p.c_z * up
        self._com.set_data([com[0]], [com[1]])
        ang = -wheel_angle  # forward rolling turns the wheel clockwise in this view
        self._spoke.set_data([axle[0] - p.R * math.cos(ang), axle[0] + p.R * math.cos(ang)],
                             [axle[1] - p.R * math.sin(ang), axle[1] + p.R * math.sin(ang)])
        self._side_text.set_text(f"α = {al:+.3f} rad\nv = {v:+.3f} m/s\nθ̇ = {thd:+.3f} rad/s")
        self._time.set_text(f"t = {t:.2f} s")

    def to_array(self) -> np.ndarray:
        """The current frame as an (H, W, 3) uint8 array."""
        self.fig.canvas.draw()
        return np.asarray(self.fig.canvas.buffer_rgba())[..., :3].copy()

    def close(self) -> None:
        self.fig.clear()
