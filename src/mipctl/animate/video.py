"""The writing of videos: :func:`animate` (a :class:`~mipctl.animate.scene.Scene` per frame, as a
GIF or an MP4) and :func:`render_mujoco` (the MuJoCo scene), atomically."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path
from typing import Sequence

import numpy as np

from ..engine.results import time_problem
from ..errors import AnimationError, OutputError, RenderUnavailable
from ..fileio import Writer, check_out_file, write_file
from ..params import Params
from .scene import Scene, goal_of, params_of, sample_run, wheel_angles
from .timing import check_fps, frame_count, frame_times

__all__ = ["animate", "render_mujoco", "VIDEO_SUFFIXES", "WRITE_FRAMES"]

VIDEO_SUFFIXES = (".gif", ".mp4")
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
        from ..mujoco import MujocoPlant  # sets MUJOCO_GL=egl when headless, then imports mujoco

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
