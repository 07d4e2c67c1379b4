"""Animations of runs: a top view (path, robot footprint with heading and wheels, goal pose)
beside a side view (the pendulum's tilt), with a time readout.

* :func:`animate` writes a GIF (Pillow) or an MP4 (the ffmpeg binary shipped by the
  ``imageio-ffmpeg`` wheel, so no system ffmpeg is needed);
* :class:`Scene` draws one frame from one state (also used by the Gymnasium environment's
  ``render``);
* :func:`render_mujoco` replays a run in the MuJoCo scene (headless EGL) and writes it as a
  video; it raises :class:`RenderUnavailable` when no OpenGL context can be made.

The package: :mod:`~mipctl.animate.scene` (the drawing and the run's data it needs),
:mod:`~mipctl.animate.timing` (how many frames, at which times, whether the format can store
the rate), :mod:`~mipctl.animate.video` (the writing of the video files).

Layer: analysis/plots (reads :class:`mipctl.Result`, knows no plant or controller).
"""

from ..errors import AnimationError, OutputError, RenderUnavailable  # noqa: F401  (importable here as before)
from .scene import Scene, goal_of, params_of, sample_run, wheel_angles  # noqa: F401  (params_of: as before)
from .timing import GIF_MIN_FPS, check_fps, frame_bytes, frame_count, frame_times
from .video import VIDEO_SUFFIXES, WRITE_FRAMES, animate, render_mujoco  # noqa: F401  (importable as before)

__all__ = ["Scene", "animate", "frame_times", "frame_count", "frame_bytes", "check_fps", "GIF_MIN_FPS", "sample_run",
           "render_mujoco", "RenderUnavailable", "goal_of", "wheel_angles"]
