"""The frames of a video: how many, at which times of the run, and whether the format can
store the frame rate."""

from __future__ import annotations

import math

import numpy as np

from ..errors import AnimationError

__all__ = ["GIF_MIN_FPS", "frame_count", "check_fps", "frame_bytes", "frame_times"]

#: the lowest frame rate of a GIF: one frame per 655 s (its delay is 16 bits of hundredths of a second)
GIF_MIN_FPS = 1.0 / 655.0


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
