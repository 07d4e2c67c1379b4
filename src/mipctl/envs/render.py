"""Frames of ``mipctl/PointStabilize-v0``: the robot's top and side view
(:class:`mipctl.animate.Scene`), as RGB arrays or in a Matplotlib window."""

from __future__ import annotations

import os
import sys

import numpy as np

from ..params import Params

__all__ = ["Renderer", "has_display"]


def has_display() -> bool:
    """Whether a window can be opened ("human" rendering): a display, or macOS or Windows."""
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")) or sys.platform in ("darwin", "win32")


class Renderer:
    """Draws a robot's state toward its goal; the view spans ``start_radius + 0.5`` m about the
    goal.  One scene is kept and drawn again while the goal stays the same.

    Parameters
    ----------
    params : the robot's geometry
    start_radius : radius of the start disc about the goal [m]
    fps : frames per second of the "human" window
    """

    def __init__(self, params: Params, start_radius: float, fps: int) -> None:
        self.params, self.start_radius, self.fps = params, float(start_radius), fps
        self.scene = None
        self.figure = None

    def draw(self, t: float, state: np.ndarray, goal: np.ndarray, trail, figure=None):
        """The scene showing ``state`` at time ``t`` [s] toward ``goal``, with the ``trail`` of
        past positions (k, 2) [m]; ``figure``: draw into that Matplotlib figure (a new scene)."""
        from ..animate import Scene

        if self.scene is None or not np.array_equal(self.scene.goal, goal) or figure is not None:
            r = self.start_radius + 0.5
            ext = (goal[0] - r, goal[0] + r, goal[1] - r, goal[1] + r)
            if self.scene is not None and figure is None:
                self.scene.close()
            self.scene = Scene(self.params, np.array(goal, dtype=float), extent=ext, size=(600, 300), figure=figure)
        trail = np.asarray(trail) if len(trail) else None
        self.scene.update(t, state, 0.0, trail)
        return self.scene

    def rgb(self, t: float, state: np.ndarray, goal: np.ndarray, trail) -> np.ndarray:
        """The frame (height, width, 3) uint8 of :meth:`draw`."""
        return self.draw(t, state, goal, trail).to_array()

    def show(self, t: float, state: np.ndarray, goal: np.ndarray, trail) -> None:
        """:meth:`draw` in a window (opened on the first call, or again once closed)."""
        import matplotlib.pyplot as plt

        if self.figure is None or not plt.fignum_exists(self.figure.number):
            self.figure = plt.figure(figsize=(6, 3))
            self.scene = None
            self.draw(t, state, goal, trail, self.figure)
        else:
            self.draw(t, state, goal, trail)
        self.figure.canvas.draw_idle()
        plt.pause(1.0 / self.fps)

    def close(self) -> None:
        """Close the window and the scene."""
        if self.figure is not None:
            import matplotlib.pyplot as plt

            plt.close(self.figure)
            self.figure = None
        if self.scene is not None:
            self.scene.close()
            self.scene = None
