"""Animations of runs: a top view (path, robot footprint with heading and wheels, goal pose)
beside a side view (the pendulum's tilt), with a time readout.

* :func:`animate` writes a GIF (Pillow) or an MP4 (the ffmpeg binary shipped by the
  ``imageio-ffmpeg`` wheel, so no system ffmpeg is needed);
* :class:`Scene` draws one frame from one state (also used by the Gymnasium environment's
  ``render``);
* :func:`render_mujoco` replays a run in the MuJoCo scene (headless EGL) and writes it as a
  video; it raises :class:`RenderUnavailable` when no OpenGL context can be made.

Layer: analysis/plots (reads :class:`mipctl.Result`, knows no plant or controller).
"""

from __future__ import annotations

import math
import re
import subprocess
from pathlib import Path
from typing import Sequence

import numpy as np

from .engine.results import time_problem
from .errors import AnimationError, OutputError, RenderUnavailable
from .fileio import Writer, check_out_file, write_file
from .params import Params

__all__ = ["Scene", "animate", "frame_times", "frame_count", "frame_bytes", "check_fps", "GIF_MIN_FPS", "sample_run",
           "render_mujoco", "RenderUnavailable", "goal_of", "wheel_angles"]

VIDEO_SUFFIXES = (".gif", ".mp4")
#: the lowest frame rate of a GIF: one frame per 655 s (its delay is 16 bits of hundredths of a second)
GIF_MIN_FPS = 1.0 / 655.0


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


def frame_count(t_start: float, t_end: float, speed: float = 1.0, fps: float = 25.0) -> int:
    """Number of frames :func:`frame_times` gives, computed without building them (so that a
    huge ``fps`` is refused before anything is allocated).

    Examples
    --------
    >>> frame_count(0.0, 2.0, 1.0, 10), frame_count(0.0, 1.05, 1.0, 10), frame_count(0.0, 10.0, 1.0, 1e9)
    (21, 12, 10000000001)
    """
    if not (math.isfinite(speed) and speed > 0):
        raise AnimationError(f"speed = {speed!r}: must be a finite number > 0")
    if not (math.isfinite(fps) and fps > 0):
        raise AnimationError(f"fps = {fps!r}: must be a finite number > 0")
    step = speed / fps
    if not (math.isfinite(step) and step > 0):   # speed / fps outside the floating-point range
        raise AnimationError(f"speed = {speed!r} with fps = {fps!r}: speed / fps = {step!r} s of run per frame, "
                             "must be a finite number > 0")
    many = (t_end - t_start) / step
    if not math.isfinite(many):
        raise AnimationError(f"speed = {speed!r} with fps = {fps!r}: over 1e308 frames for {t_end - t_start:g} s "
                             "of run")
    n = int(math.floor(many + 1e-9)) + 1
    return n + (1 if t_start + step * (n - 1) < t_end - 1e-9 else 0)


def check_fps(fps: float, suffix: str) -> None:
    """A frame rate the video format can store: a GIF keeps each frame's delay in hundredths
    of a second in 16 bits (at most 655.35 s per frame), so ``fps`` >= :data:`GIF_MIN_FPS`.

    Parameters
    ----------
    fps : frames per second of the video [1/s]
    suffix : the video file's suffix, ".gif" or ".mp4" (an MP4 stores any rate)

    Raises
    ------
    AnimationError
        naming ``fps`` and the lowest rate a GIF can store.
    """
    if suffix.lower() == ".gif" and not fps >= GIF_MIN_FPS:
        raise AnimationError(f"fps = {fps!r}: a GIF shows a frame for at most 655 s, so fps must be >= "
                             f"{GIF_MIN_FPS:.3g} (or write an .mp4)")


def frame_bytes(n_frames: int, size: tuple[int, int], suffix: str) -> int:
    """Memory the writer holds for a video: a GIF keeps every RGBA frame until it is written,
    an MP4 streams them (one frame at a time)."""
    one = 4 * int(size[0]) * int(size[1])
    return one * (n_frames if suffix.lower() == ".gif" else 2)


def frame_times(t_start: float, t_end: float, speed: float = 1.0, fps: float = 25.0) -> np.ndarray:
    """Simulation times shown by the frames of a video played at ``fps`` frames per second,
    ``speed`` simulated seconds per second of video (the last frame shows ``t_end``)."""
    frame_count(t_start, t_end, speed, fps)  # validates speed and fps
    step = speed / fps
    n = int(math.floor((t_end - t_start) / step + 1e-9)) + 1
    times = t_start + step * np.arange(max(n, 1))
    if times[-1] < t_end - 1e-9:
        times = np.append(times, t_end)
    return times


def sample_run(result, times: np.ndarray) -> np.ndarray:
    """States of a run linearly interpolated at ``times`` (θ is unwrapped, so this is safe)."""
    t = np.asarray(result.t, dtype=float)
    s = np.asarray(result.states, dtype=float)
    ok = np.all(np.isfinite(s), axis=1)
    t, s = t[ok], s[ok]
    if len(t) == 0:
        raise AnimationError("run: has no finite state to draw")
    return np.column_stack([np.interp(times, t, s[:, i]) for i in range(7)])


# ---------------------------------------------------------------------------- drawing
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


# ---------------------------------------------------------------------------- videos
#: the time of writing the file after the last frame, in frames drawn (GIF: encoded at the end;
#: MP4: streamed), for the progress lines
WRITE_FRAMES = {".gif": 0.45, ".mp4": 0.0}


def _check_run(result) -> np.ndarray:
    """The times of a run to draw: at least one sample, finite, increasing (names the sample)."""
    t = np.asarray(result.t, dtype=float)
    if len(t) == 0:
        raise AnimationError("run: has no samples")
    why = time_problem(t)
    if why:
        raise AnimationError(f"run: {why}")
    return t


def _encode(out: Path, fn) -> None:
    """Write the video ``out`` atomically with ``fn(temporary path)``; an encoder that fails is
    one :class:`OutputError` line (its last words, not Matplotlib's log of its output), and
    nothing is left behind."""
    import logging

    log = logging.getLogger("matplotlib.animation")
    level = log.level
    log.setLevel(logging.ERROR)
    try:
        write_file(out, Writer(fn, "path"))
    except subprocess.CalledProcessError as exc:
        said = exc.stderr.decode(errors="replace") if isinstance(exc.stderr, bytes) else str(exc.stderr or "")
        last = [re.sub(r"^\[[^]]*\]\s*", "", line.strip()) for line in said.splitlines() if line.strip()]
        raise OutputError(f"{out}: cannot write (ffmpeg exited with status {exc.returncode}"
                          f"{': ' + last[-1] if last else ''})") from None
    finally:
        log.setLevel(level)


def _writer(out: Path, fps: float):
    import matplotlib
    from matplotlib import animation

    if out.suffix.lower() == ".gif":
        return animation.PillowWriter(fps=fps)
    import imageio_ffmpeg

    matplotlib.rcParams["animation.ffmpeg_path"] = imageio_ffmpeg.get_ffmpeg_exe()
    return animation.FFMpegWriter(fps=fps, codec="h264", extra_args=["-pix_fmt", "yuv420p"])


def animate(result, out, speed: float = 1.0, fps: float = 25.0, *, goal=None, params: Params | None = None,
            size: tuple[int, int] = (800, 400), dpi: int = 100, max_frames: int | None = 3000,
            progress=None) -> Path:
    """Write an animation of ``result`` (a :class:`mipctl.Result`) to ``out`` (.gif or .mp4).

    Parameters
    ----------
    result : Result
        The run (``Result.load(path)`` reads a CSV/NPZ run).
    out : path ending in .gif (Pillow) or .mp4 (H.264 through the ffmpeg of imageio-ffmpeg)
    speed : simulated seconds per second of video (2 plays twice as fast)
    fps : frames per second of the video
    goal : goal pose drawn in the top view (default: the controller's goal in the metadata)
    params : robot geometry (default: the parameters in the metadata, else Table 2)
    size, dpi : frame size in pixels (even numbers for MP4) and resolution
    max_frames : refuse runs that would need more frames (raise ``speed`` or lower ``fps``)
    progress : called as ``progress(frames_done, n_frames)``: with 0 once the video is set up, then
        after each frame (the file is written after the last: :data:`WRITE_FRAMES`)

    Returns
    -------
    Path of the written file.  One frame per ``speed / fps`` simulated seconds, the last
    showing the end of the run.
    """
    out = check_out_file(out, "out", VIDEO_SUFFIXES)
    if size[0] % 2 or size[1] % 2:
        raise AnimationError(f"size = {size!r}: width and height must be even")
    t = _check_run(result)
    n_frames = frame_count(float(t[0]), float(t[-1]), speed, fps)
    check_fps(fps, out.suffix)
    if max_frames is not None and n_frames > max_frames:
        raise AnimationError(f"animation: {n_frames} frames exceed max_frames = {max_frames}; "
                         f"raise --speed or lower --fps")
    times = frame_times(float(t[0]), float(t[-1]), speed, fps)
    params = params or params_of(result)
    goal = goal_of(result) if goal is None else np.asarray(goal, dtype=float)
    states = sample_run(result, times)
    finite = np.all(np.isfinite(result.states), axis=1)
    path = np.asarray(result.states)[finite][:, :2]
    phi = wheel_angles(times, states, params).mean(axis=1)
    scene = Scene(params, goal, path=path, size=size, dpi=dpi)
    t_path = np.asarray(result.t)[finite]

    def frames(tmp: Path) -> None:
        writer = _writer(out, fps)
        with writer.saving(scene.fig, str(tmp), dpi):
            if progress is not None:
                progress(0, len(times))
            for k, tk in enumerate(times):
                n = int(np.searchsorted(t_path, tk, side="right"))
                trail = np.vstack([path[:n], states[k, :2][None, :]])
                scene.update(tk, states[k], phi[k], trail)
                writer.grab_frame()
                if progress is not None:
                    progress(k + 1, len(times))

    try:
        _encode(out, frames)
    finally:
        scene.close()
    return out


def render_mujoco(result, out, speed: float = 1.0, fps: float = 25.0, *, params: Params | None = None,
                  size: tuple[int, int] = (640, 480), distance: float = 1.6,
                  max_frames: int | None = 3000) -> Path:
    """Replay ``result`` in the MuJoCo scene (poses set kinematically, wheels turned by
    rolling without slip) and write the frames to ``out`` (.gif or .mp4).

    Needs an OpenGL context: headless, ``MUJOCO_GL=egl`` before ``import mujoco`` (set by
    :mod:`mipctl.mujoco` when there is no display).  Raises :class:`RenderUnavailable`
    when the renderer cannot start.
    """
    out = check_out_file(out, "out", VIDEO_SUFFIXES)
    t = _check_run(result)
    n_frames = frame_count(float(t[0]), float(t[-1]), speed, fps)
    check_fps(fps, out.suffix)
    if max_frames is not None and n_frames > max_frames:
        raise AnimationError(f"animation: {n_frames} frames exceed max_frames = {max_frames}")
    times = frame_times(float(t[0]), float(t[-1]), speed, fps)
    params = params or params_of(result)
    try:
        from .mujoco import MujocoPlant  # sets MUJOCO_GL=egl when headless, then imports mujoco

        import mujoco

        plant = MujocoPlant(params)
        renderer = mujoco.Renderer(plant.model, int(size[1]), int(size[0]))
    except Exception as exc:  # noqa: BLE001 - any GL failure means "no rendering here"
        raise RenderUnavailable(f"MuJoCo renderer unavailable ({type(exc).__name__}: {exc})") from None
    states = sample_run(result, times)
    phi = wheel_angles(times, states, params)
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.distance, cam.elevation, cam.azimuth = distance, -20.0, 135.0
    frames = []
    try:
        for k in range(len(times)):
            s = states[k]
            plant.data.qpos[:] = plant.pose_qpos(s, (phi[k, 0] - s[3], phi[k, 1] - s[3]))
            mujoco.mj_forward(plant.model, plant.data)
            cam.lookat[:] = (s[0], s[1], params.R + params.c_z)
            renderer.update_scene(plant.data, camera=cam)
            frames.append(renderer.render().copy())
    finally:
        renderer.close()
    _encode(out, lambda tmp: _write_frames(tmp, frames, fps))
    return out


def _write_frames(out: Path, frames: Sequence[np.ndarray], fps: float) -> None:
    if out.suffix.lower() == ".gif":
        from PIL import Image

        imgs = [Image.fromarray(f) for f in frames]
        imgs[0].save(out, save_all=True, append_images=imgs[1:], duration=int(round(1000 / fps)), loop=0)
        return
    import imageio_ffmpeg

    h, w = frames[0].shape[:2]
    gen = imageio_ffmpeg.write_frames(str(out), (w, h), fps=fps, codec="libx264", pix_fmt_out="yuv420p",
                                      macro_block_size=2)
    gen.send(None)
    for f in frames:
        gen.send(np.ascontiguousarray(f))
    gen.close()
