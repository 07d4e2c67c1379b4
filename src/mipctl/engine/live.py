"""A closed loop advanced a few milliseconds at a time, with events as they come: :class:`LiveLoop`
(the run behind ``mipctl serve``'s sessions).

How the whole loop state is carried from one call to the next: by the run itself.  A run of the
engine is a pure function of its set-up (plant, controller, realism, initial state, goal) and
of its events (:mod:`mipctl.engine.events`), and its first k steps do not depend on how long it
goes on.  The compiled kernels keep the loop state (plant state, the law's memory, the sample
clock and the delay ring, the sensors' and the on-board filter's state, the noise's sample
counter) in registers for the length of one call, so a :class:`LiveLoop` does not copy them
out: it keeps the segment's set-up and events and computes the segment ahead of the wall
clock, with :meth:`ClosedLoop.response <mipctl.engine.ClosedLoop.response>` (the compiled
loop, 1 kHz physics, the controller at its period), from the segment's start to a horizon
``lead`` beyond the present.  An event (a push, a goal change) is appended at the step after
the one shown and the segment is computed again from its start with it, so that every sample
shown is a sample of one run of the engine with those events: the run that
``mipctl simulate --events`` replays.  The cost of an event is one run of the segment so far;
a segment is therefore at most ``max_segment`` seconds long: there a new segment starts from
the true state reached (as on a change of controller or realism), and the controller's memory,
the delay ring, the sensors and the filter start afresh from that state.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import SimulationError
from .events import GoalChange, Push
from .loop import ClosedLoop
from .spec import check_state

__all__ = ["LiveLoop"]


class LiveLoop:
    """One closed loop run live: advanced by :meth:`advance`, pushed, given new goals.

    Parameters
    ----------
    x0 : array_like, (7,)
        Initial state (x, y, θ, α, α̇, v, θ̇) [m, m, rad, rad, rad/s, m/s, rad/s], |α| < π/2.
    controller : str or Controller
        What :func:`mipctl.simulate` takes (a name, or a controller object with its gains).
    realism : Realism or str, optional
        The signal chain (None: the ideal loop; "default"; "robot": the robot as built).
    goal : (float, float, float)
        The goal pose (x_d [m], y_d [m], θ_d [rad]) of a controller given by name and of the metrics.
    model : str
        "full" (default) or "paper".
    dt : float
        The RK4 step [s] (1 kHz by default).
    record_every : int
        Steps between two samples kept (and shown): 10 (10 ms) by default.
    max_segment : float
        The longest segment [s] before a new one starts from the state reached.

    Examples
    --------
    >>> live = LiveLoop([0.3, 0, 0, 0, 0, 0, 0], "posture")
    >>> live.advance(0.5)
    >>> f = live.frame()
    >>> f["t"], f["status"], abs(f["state"][0]) < 0.3
    (0.5, 'ok', True)
    """

    def __init__(self, x0, controller="posture", realism=None, goal=(0.0, 0.0, 0.0), *, model: str = "full",
                 dt: float = 1e-3, record_every: int = 10, max_segment: float = 60.0) -> None:
        if not (isinstance(record_every, int) and record_every >= 1):
            raise SimulationError(f"record_every = {record_every!r}: must be an integer >= 1")
        if not (isinstance(max_segment, (int, float)) and 1.0 <= max_segment <= 3600.0):
            raise SimulationError(f"max_segment = {max_segment!r}: must be in [1, 3600] s")
        self.dt = float(dt)
        self.every = record_every
        self.max_steps = int(round(max_segment / self.dt)) // record_every * record_every
        self.model = model
        self.t0 = 0.0
        self._start(check_state(x0), controller, realism, goal)

    # ---- segments
    def _start(self, x0: np.ndarray, controller, realism, goal) -> None:
        self.loop = ClosedLoop(self.model, controller, realism)
        self.x0 = x0
        self.goal = tuple(float(g) for g in goal)
        self.events: list = []
        self.k = 0              # the step shown (a multiple of record_every)
        self._due = 0.0         # wall time not yet turned into steps [s]
        self._res = None
        self._n = 0             # the steps computed ahead
        self._compute()

    def restart(self, x0=None, controller=None, realism=None, goal=None) -> None:
        """A new segment: from ``x0`` (None: the true state reached, at the time reached), with the
        controller, realism and goal given (None: the current ones)."""
        if x0 is None:
            self.t0 = self.time
            x0 = self.state()
        else:
            x0 = check_state(x0)
            self.t0 = 0.0
        self._start(x0, self.loop.controller if controller is None else controller,
                    self.loop.realism if realism is None else realism, self.goal_now if goal is None else goal)

    def _compute(self, lead: float = 1.0) -> None:
        """Compute the segment from its start to ``lead`` [s] past the present (at least the half
        of the time run so far more, so that the work per step stays bounded)."""
        ahead = max(lead, 0.5 * self.k * self.dt)
        n = min(self.max_steps, self.k + int(math.ceil(ahead / self.dt / self.every)) * self.every)
        self._res = self.loop.response(self.x0, duration=n * self.dt, dt=self.dt, goal=self.goal,
                                       events=self.events or None, record_every=self.every)
        self._n = n

    @property
    def ended(self) -> bool:
        """Whether the run has stopped (fell, diverged, ran away) at or before the step shown."""
        return self._res.status != "ok" and self.k * self.dt >= self._res.t_end

    @property
    def time(self) -> float:
        """The time shown [s] since the loop started (over every segment since the last reset)."""
        return self.t0 + self.k * self.dt

    def advance(self, seconds: float) -> None:
        """Move the present on by ``seconds`` [s] of simulated time (in whole samples of
        ``record_every`` steps; what is left over is carried to the next call).  A segment that
        reaches ``max_segment`` goes on as a new segment from the state reached."""
        self._due += seconds
        stride = self.every * self.dt
        n = int(self._due / stride + 1e-9)
        self._due -= n * stride
        while n > 0 and not self.ended:
            room = (self.max_steps - self.k) // self.every
            if room == 0:
                self.restart()
                continue
            m = min(n, room)
            self.k += m * self.every
            n -= m
            if self.k + int(0.25 / self.dt) > self._n and self._n < self.max_steps:   # 0.25 s left: on
                self._compute()
        if self.ended:
            self.k = min(self.k, int(self._res.t_end / self.dt + 0.5))
            self._due = 0.0

    def _event_time(self) -> float:
        if self.ended:
            raise SimulationError(f"the run has stopped (status {self._res.status}): reset it first")
        if self.k + self.every > self.max_steps:   # no room left in this segment: the next one
            self.restart()
        return (self.k + 1) * self.dt   # the step after the one shown

    @property
    def goal_now(self) -> tuple:
        """The goal in force (x_d [m], y_d [m], θ_d [rad]): the segment's, or its latest goal change's."""
        changes = [e.goal for e in self.events if isinstance(e, GoalChange)]
        return tuple(float(g) for g in changes[-1]) if changes else self.goal

    def push(self, impulse: float, yaw: float = 0.0, height: float | None = None) -> Push:
        """A push now (at the step after the one shown): ``impulse`` [N s] along the heading,
        ``yaw`` [N m s], at ``height`` [m] above the axle (None: the centre of mass)."""
        e = Push(self._event_time(), impulse, height=height, yaw=yaw)
        self._add(e)
        return e

    def set_goal(self, goal) -> GoalChange | None:
        """A new goal (x_d [m], y_d [m], θ_d [rad]) now: a goal change of the segment for a
        controller with goal slots, else (the plan tracker) a new segment with that goal.
        Returns the event, or None when a new segment started."""
        try:
            e = GoalChange(self._event_time(), tuple(goal))
            self._add(e)
        except SimulationError as exc:
            if "GoalChange needs" not in str(exc):
                raise
            self.restart(goal=goal)
            return None
        return e

    def _add(self, event) -> None:
        self.events.append(event)
        try:
            self._compute()
        except SimulationError:
            self.events.pop()
            self._compute()
            raise

    # ---- what is shown
    def _index(self) -> int:
        return self.k // self.every

    def state(self) -> np.ndarray:
        """The true state (7,) at the step shown (where the run stopped, after it stopped)."""
        if self.ended:
            return np.array(self._res.final_state, dtype=float)
        return np.array(self._res.states[self._index()], dtype=float)

    def frame(self) -> dict:
        """The present as plain numbers: t [s], state (7; None for an entry that is not finite,
        after a divergence), torques (2) [N m], estimate (7, the robot's on-board estimate, else
        None), status ("ok", "fell", "diverged", "runaway")."""
        r, i = self._res, self._index()
        est = None
        if r.estimates is not None:
            e = r.estimates[min(i, int(r.t_end / (self.every * self.dt)))]
            est = _finite(e)
        tq = r.torques[i] if not self.ended else np.zeros(2)
        return {"t": round(self.time, 9), "state": _finite(self.state()),
                "torques": [float(v) if math.isfinite(v) else 0.0 for v in tq], "estimate": est,
                "status": r.status if self.ended else "ok"}

    def result(self):
        """The segment up to the step shown, as :func:`mipctl.simulate` returns it (every step
        recorded): the run its download holds."""
        n = max(self.k, self.every)
        ev = [e for e in self.events if e.t <= n * self.dt] or None
        return self.loop.response(self.x0, duration=n * self.dt, dt=self.dt, goal=self.goal, events=ev)


def _finite(v) -> list:
    """Plain floats, None where not finite (JSON has no NaN)."""
    return [float(x) if math.isfinite(x) else None for x in v]
