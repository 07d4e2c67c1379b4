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
(:data:`LEAD`) beyond the present.  An event (a push, a goal change) is appended at the step after
the one shown and the segment is computed again from its start with it, so that every sample
shown is a sample of one run of the engine with those events: the run that
``mipctl simulate --events`` replays.  The cost of an event is one run of the segment so far;
a segment is therefore at most ``max_segment`` seconds long: there a new segment starts from
the true state reached (as on a change of controller or realism), and the controller's memory,
the delay ring, the sensors and the filter start afresh from that state.

Where that run is computed: by default on the caller's thread, in the call that needs it.  With
``defer=True`` (the server's sessions) no call computes beyond a short first horizon: an event
or a present near the horizon leaves a :class:`Job` in :attr:`LiveLoop.pending`, for the caller
to run on a worker thread (the compiled kernels release the GIL) and to hand back with
:meth:`LiveLoop.install`.  Meanwhile the present is held at the last sample the new run shares
with the old one (the step before the event), the wall time due carried, so that a shown sample
is still a sample of the one run with those events and the clock catches up when the run lands.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import SimulationError
from .events import GoalChange, Push
from .loop import ClosedLoop
from .spec import check_state

__all__ = ["LiveLoop", "Job"]

#: the most wall time [s] carried while the present is held for a deferred run (beyond it the
#: simulated time falls behind: a compile, a stalled worker)
HOLD_MAX = 2.0
#: a run reaches at least LEAD [s] past the present, and the next is asked for when the present
#: is within ASK [s] of the horizon (time for a worker to make it: ``defer``)
LEAD, ASK = 2.0, 1.0


class Job:
    """A run of a segment asked for by a :class:`LiveLoop` (its set-up taken when asked, so that
    :meth:`run` may run on any thread while the loop goes on): ``n`` steps with ``events``."""

    def __init__(self, loop: ClosedLoop, x0: np.ndarray, goal: tuple, events: tuple, n: int, dt: float,
                 every: int | None, gen: int) -> None:
        self.loop, self.x0, self.goal, self.events = loop, x0, goal, events
        self.n, self.dt, self.every, self.gen = n, dt, every, gen

    def _options(self) -> dict:
        opts = {} if self.every is None else {"record_every": self.every}
        return dict(duration=self.n * self.dt, dt=self.dt, goal=self.goal, events=list(self.events) or None, **opts)

    def run(self):
        """The segment's run (:meth:`ClosedLoop.response <mipctl.engine.ClosedLoop.response>`):
        a :class:`~mipctl.Result`."""
        return self.loop.response(self.x0, **self._options())

    def check(self) -> None:
        """The run's checks without the run (:meth:`ClosedLoop.check <mipctl.engine.ClosedLoop.check>`)."""
        self.loop.check(self.x0, **self._options())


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
    defer : bool
        False (default): every call computes what it needs.  True: the runs an event or the
        horizon asks for are left in :attr:`pending` for the caller (see the module's text).

    Examples
    --------
    >>> live = LiveLoop([0.3, 0, 0, 0, 0, 0, 0], "posture")
    >>> live.advance(0.5)
    >>> f = live.frame()
    >>> f["t"], f["status"], abs(f["state"][0]) < 0.3
    (0.5, 'ok', True)
    """

    def __init__(self, x0, controller="posture", realism=None, goal=(0.0, 0.0, 0.0), *, model: str = "full",
                 dt: float = 1e-3, record_every: int = 10, max_segment: float = 60.0, defer: bool = False) -> None:
        if not (isinstance(record_every, int) and record_every >= 1):
            raise SimulationError(f"record_every = {record_every!r}: must be an integer >= 1")
        if not (isinstance(max_segment, (int, float)) and 1.0 <= max_segment <= 3600.0):
            raise SimulationError(f"max_segment = {max_segment!r}: must be in [1, 3600] s")
        if not isinstance(defer, bool):
            raise SimulationError(f"defer = {defer!r}: must be True or False")
        self.defer = defer
        self._gen = 0           # the set-up's generation: a new segment or event makes the next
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
        self._gen += 1
        self.pending: Job | None = None   #: the run this loop waits for (``defer``), or None
        self._install(self._job(), None)  # (a short first horizon: on this thread)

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

    def _job(self, lead: float = LEAD, events: list | None = None) -> Job:
        """The segment from its start to ``lead`` [s] past the present (at least the half of the
        time run so far more, so that the work per step stays bounded), with ``events`` (None:
        the segment's)."""
        ahead = max(lead, 0.5 * self.k * self.dt)
        n = min(self.max_steps, self.k + int(math.ceil(ahead / self.dt / self.every)) * self.every)
        return Job(self.loop, self.x0, self.goal, tuple(self.events if events is None else events), n, self.dt,
                   self.every, self._gen)

    def _ask(self) -> None:
        """A run of the segment as it now is: computed now, or (``defer``) left in :attr:`pending`."""
        if self.defer and self.pending is not None and self.pending.gen == self._gen:
            return   # (one is asked for already: it reaches at least a second past when it was asked)
        job = self._job()
        if self.defer:
            self.pending = job
        else:
            self._install(job, None)

    def install(self, job: Job, result) -> bool:
        """Take ``result``, the run of ``job`` (a :attr:`pending` job run by the caller): True if
        it is the run of the segment as it now is, False (dropped) if the segment changed since."""
        if job.gen != self._gen:
            return False
        self._install(job, result)
        return True

    def _install(self, job: Job, result) -> None:
        self._res = job.run() if result is None else result
        self._n = job.n
        self._shown = job.n     # the steps that may be shown: the run is the segment's as it is
        if self.pending is not None and self.pending.gen == job.gen and self.pending.n <= job.n:
            self.pending = None

    @property
    def ended(self) -> bool:
        """Whether the run has stopped (fell, diverged, ran away) at or before the step shown."""
        return self._res.status != "ok" and self.k * self.dt >= self._res.t_end

    @property
    def held(self) -> bool:
        """Whether the present waits for the :attr:`pending` run (``defer``: an event's, or the
        horizon reached)."""
        return self.pending is not None and self.k + self.every > self._shown

    @property
    def time(self) -> float:
        """The time shown [s] since the loop started (over every segment since the last reset)."""
        return self.t0 + self.k * self.dt

    def advance(self, seconds: float) -> None:
        """Move the present on by ``seconds`` [s] of simulated time (in whole samples of
        ``record_every`` steps; what is left over is carried to the next call).  A segment that
        reaches ``max_segment`` goes on as a new segment from the state reached.  (``defer``: no
        further than the run computed for the segment as it is; the rest is carried, up to
        :data:`HOLD_MAX`.)"""
        self._due += seconds
        stride = self.every * self.dt
        n = int(self._due / stride + 1e-9)
        self._due -= n * stride
        while n > 0 and not self.ended:
            room = (self.max_steps - self.k) // self.every
            if room == 0:
                self.restart()
                continue
            m = min(n, room, (self._shown - self.k) // self.every)
            if m <= 0:          # held for the run pending
                break
            self.k += m * self.every
            n -= m
            if self.k + int(ASK / self.dt) > self._n and self._n < self.max_steps:   # the horizon near: on
                self._ask()
        self._due = min(self._due + n * stride, HOLD_MAX)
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
        events = [*self.events, event]
        job = self._job(events=events)
        if self.defer:   # the run's checks, at once (the run itself later)
            job.check()
            self.events = events
            self._gen += 1
            self._shown = min(self._shown, self.k)   # what the run with the event shares with this one
            self._ask()
            return
        self._install(job, None)   # (raises before anything changed)
        self.events = events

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
        return self.result_job().run()

    def warm_job(self) -> Job:
        """A run of two samples of the segment's set-up with an event (a push of nothing): run
        on a worker, it compiles or loads the loop with events before the first event needs it."""
        return Job(self.loop, self.x0, self.goal, (Push(self.dt, 0.0),), 2 * self.every, self.dt, self.every,
                   self._gen)

    def result_job(self) -> Job:
        """The run :meth:`result` returns, as a :class:`Job` (to run on another thread)."""
        n = max(self.k, self.every)
        ev = tuple(e for e in self.events if e.t <= n * self.dt)
        return Job(self.loop, self.x0, self.goal, ev, n, self.dt, None, self._gen)


def _finite(v) -> list:
    """Plain floats, None where not finite (JSON has no NaN)."""
    return [float(x) if math.isfinite(x) else None for x in v]
