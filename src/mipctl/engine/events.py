"""Events of a run: a push on the plant (:class:`Push`) and a new goal for the controller
(:class:`GoalChange`), taken by :func:`mipctl.simulate`, :func:`mipctl.simulate_batch`,
:meth:`mipctl.ClosedLoop.response` (``events=``) and ``mipctl simulate --events FILE``.

The rule of time: an event at ``t`` happens at the start of the first step k whose time
k·dt ≥ t (:func:`event_step`), before the sensors' samples and the control sample of that
step; several events of one step happen in their order.  A push changes the plant's
velocities by the jump :func:`mipctl._kernels.dynamics.push_jump` (positions are continuous);
a goal change writes the new goal (x_d, y_d, θ_d) and its heading's cos and sin into the law's
goal slots (:data:`mipctl._kernels.laws.GOAL_SLOTS`; the law's internal state is kept) and
makes it the metrics' goal from that step on.  On the robot as built (``realism="robot"``) a
push acts on the true plant (the on-board pipeline learns of it only through its sensors) and
a goal change is a command to the on-board law.

In the loops the events of N rows are one table ``EV`` (N, K, :data:`~mipctl.engine.layout.NEV`)
(:func:`event_table`): per row one entry per step with events in its block of rows (the pushes
of a step summed: the jump is linear in them), in step order, then one at step ``EV_NEVER``;
K = 0 without events, and then the loops do no work for them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Union

import numpy as np

from .._kernels import dynamics as KD
from .._kernels.laws import GOAL_SLOTS
from ..controllers.base import place_goal
from ..errors import SimulationError
from ..fields import check_fields
from . import layout as B

__all__ = ["Push", "GoalChange", "Event", "event_step", "check_events", "event_table", "events_from_json",
           "describe_events", "events_of", "apply_events", "final_goals"]


@dataclass(frozen=True)
class Push:
    """A horizontal impulse on the robot.

    Parameters
    ----------
    t : float
        Time [s] (the event happens at the first step whose time is ≥ t).
    impulse : float
        Horizontal impulse [N s] along the body's heading (signed: > 0 pushes forward).
    height : float, optional
        Where it acts [m] above the axle, on the body's axis; None (default): at the body's
        centre of mass (``c_z`` of the true plant).
    yaw : float
        Yaw impulse [N m s] about the vertical (> 0 turns to increasing θ).
    """

    t: float
    impulse: float
    height: float | None = None
    yaw: float = 0.0

    def __post_init__(self) -> None:
        check_fields(self, "push", SimulationError, zero_ok=("t", "height"), free=("impulse", "yaw"))

    def to_dict(self) -> dict[str, Any]:
        return {"type": "push", "t": self.t, "impulse": self.impulse, "height": self.height, "yaw": self.yaw}


@dataclass(frozen=True)
class GoalChange:
    """A new goal pose for the controller and the metrics from time ``t`` on.

    Parameters
    ----------
    t : float
        When [s], ≥ 0 (the first step whose time is ≥ t).
    goal : (float, float, float)
        The goal pose (x_d [m], y_d [m], θ_d [rad]).
    """

    t: float
    goal: tuple

    def __post_init__(self) -> None:
        check_fields(self, "goal_change", SimulationError, zero_ok=("t",), vectors={"goal": 3})

    def to_dict(self) -> dict[str, Any]:
        return {"type": "goal", "t": self.t, "goal": list(self.goal)}


Event = Union[Push, GoalChange]
_TYPES = {"push": (Push, ("t", "impulse", "height", "yaw"), ("t", "impulse")),
          "goal": (GoalChange, ("t", "goal"), ("t", "goal"))}


def event_from_dict(entry: Any, where: str) -> Event:
    """One event from its dictionary (``{"type": "push", "t": ..., "impulse": ..., "height":
    ..., "yaw": ...}`` or ``{"type": "goal", "t": ..., "goal": [x, y, θ]}``), every field
    checked: one :class:`~mipctl.errors.SimulationError` line naming ``where`` and the field."""
    if not isinstance(entry, dict):
        raise SimulationError(f"{where}: must be an object with a \"type\" (push or goal), got {entry!r:.40}")
    kind = entry.get("type")
    if kind not in _TYPES:
        raise SimulationError(f"{where}.type = {kind!r:.40}: must be \"push\" or \"goal\"")
    cls, known, needed = _TYPES[kind]
    for key in entry:
        if key != "type" and key not in known:
            raise SimulationError(f"{where}.{key}: not a field of a {kind} event (fields: {', '.join(known)})")
    for key in needed:
        if key not in entry:
            raise SimulationError(f"{where}.{key}: missing (a {kind} event needs {', '.join(needed)})")
    for key, val in entry.items():   # JSON numbers only (a string "1.0" or true is not one)
        vals = val if key == "goal" and isinstance(val, list) else [val]
        if key != "type" and not (key == "height" and val is None) and not all(
                isinstance(v, (int, float)) and not isinstance(v, bool) for v in vals):
            raise SimulationError(f"{where}.{key} = {val!r:.40}: must be a number" +
                                  (" (three: x, y, theta)" if key == "goal" else ""))
    try:
        return cls(**{k: v for k, v in entry.items() if k != "type"})
    except SimulationError as exc:   # the field's own line, with the entry it is in
        raise SimulationError(f"{where}: {exc}") from None


def events_from_json(data: Any, name: str = "events") -> list[Event]:
    """The events of a parsed JSON list (the file of ``mipctl simulate --events``)."""
    if not isinstance(data, list):
        raise SimulationError(f"{name}: must be a JSON list of events, got {type(data).__name__}")
    return [event_from_dict(e, f"{name}[{i}]") for i, e in enumerate(data)]


def event_step(t: float, dt: float) -> int:
    """The step at which an event at ``t`` [s] happens: the first k with k·dt ≥ t."""
    k = max(0, math.ceil(t / dt))
    while k > 0 and (k - 1) * dt >= t:
        k -= 1
    while k * dt < t:
        k += 1
    return k


def _is_event(e: Any) -> bool:
    return isinstance(e, (Push, GoalChange))


def check_events(events: Any, n: int, duration: float, name: str = "events") -> list[list[Event]] | None:
    """Each row's events from ``events``: None or [] (none), one list of events (every row),
    or a list of N lists (one per row); every time in [0, duration].  None when there are none."""
    if events is None:
        return None
    if isinstance(events, (Push, GoalChange)) or not isinstance(events, (list, tuple)):
        raise SimulationError(f"{name}: must be a list of Push / GoalChange (or, for a batch, a list of "
                              "one such list per row)")
    if all(_is_event(e) for e in events):
        rows, per_row = [list(events)] * n, False
    elif all(isinstance(e, (list, tuple)) for e in events):
        if len(events) != n:
            raise SimulationError(f"{name}: a list of lists must have one list per row ({n}), got {len(events)}")
        rows, per_row = [list(r) for r in events], True
    else:
        raise SimulationError(f"{name}: must be a list of Push / GoalChange, or a list of one such list per row")
    for r, row in enumerate(rows):
        for i, e in enumerate(row):
            where = f"{name}[{r}][{i}]" if per_row else f"{name}[{i}]"
            if not _is_event(e):
                raise SimulationError(f"{where}: must be a mipctl.Push or mipctl.GoalChange, got {e!r:.40}")
            if e.t > duration:
                raise SimulationError(f"{where}.t = {e.t!r}: must be in [0, duration = {duration:g}]")
    return rows if any(rows) else None


def check_applicable(rows: list[list[Event]] | None, *, law: str | None, has_params: bool, stepped: bool,
                     external: bool, adaptive: bool) -> None:
    """Refuse events the run cannot take (one line each): any on a stepped plant or with the
    adaptive integrator; a push without the plant's parameters (a non-kernel plant); a goal
    change for a law without goal slots, a Python controller or an external on-board pipeline."""
    if rows is None:
        return
    if stepped:
        raise SimulationError("events: not on a stepped plant (MuJoCo); use an ODE model")
    if adaptive:
        raise SimulationError("events: the adaptive integrator takes none; use method='rk4'")
    kinds = {type(e) for row in rows for e in row}
    if Push in kinds and not has_params:
        raise SimulationError("events: a Push needs the plant's parameters (the 'full' or 'paper' model, or a Model)")
    if GoalChange in kinds and (law not in GOAL_SLOTS or external):
        raise SimulationError("events: a GoalChange needs a built-in controller with a goal (paper, posture, lqr, "
                              "pathak; the on-board law of realism='robot')")


def event_table(rows: list[list[Event]], dt: float, QP: np.ndarray | None, law: str | None) -> np.ndarray:
    """The loops' table (N, K, NEV) of the rows' events (columns ``layout.EV_*``): per row one
    entry per step with events in its block of ``BLOCK`` rows, in step order, then an entry at
    step ``EV_NEVER``; the pushes of one step summed (impulse, impulse · height with the true
    plant's c_z if height is None, yaw: the jump is linear in them), of its goal changes the
    last.  (A batch's chunks of rows start at whole blocks, :func:`mipctl.engine.loop.chunk_rows`.)"""
    gi, ti = GOAL_SLOTS.get(law, (0, 0))
    per_row = []
    for r, row in enumerate(rows):
        steps: dict[int, np.ndarray] = {}   # step -> its entry
        for e in row:
            k = event_step(e.t, dt)
            ent = steps.setdefault(k, np.zeros(B.NEV))
            if isinstance(e, Push):
                h = QP[r, 9] if e.height is None else e.height
                ent[B.EV_PUSH] = 1.0
                ent[B.EV_F:B.EV_YAW + 1] += (e.impulse, e.impulse * h, e.yaw)
            else:
                ent[B.EV_GOAL] = 1.0
                ent[B.EV_G:B.EV_G + 3] = e.goal
        per_row.append(steps)
    # one column per step with an event in the row's block of BLOCK rows (the same steps for all
    # the rows of a block, an entry without push or goal where a row has none): the block loop
    # reads one column for all its lanes
    n = len(rows)
    blocks = [sorted(set().union(*per_row[a:a + B.BLOCK])) for a in range(0, n, B.BLOCK)]
    EV = np.zeros((n, max(len(b) for b in blocks) + 1, B.NEV))
    EV[:, :, B.EV_STEP] = B.EV_NEVER
    EV[:, :, B.EV_GI], EV[:, :, B.EV_TI] = gi, ti
    for r, steps in enumerate(per_row):
        for k, step in enumerate(blocks[r // B.BLOCK]):
            EV[r, k, B.EV_STEP] = step
            if step in steps:
                EV[r, k, B.EV_PUSH:B.EV_GI] = steps[step][B.EV_PUSH:B.EV_GI]
    return EV


def describe_events(rows: list[list[Event]]) -> list:
    """The events for a run's metadata (JSON): one list of dicts when every row has the
    same, else one list per row."""
    if all(r == rows[0] for r in rows):
        return [e.to_dict() for e in rows[0]]
    return [[e.to_dict() for e in r] for r in rows]


def events_of(meta: dict) -> tuple:
    """The events a run's metadata records (:func:`describe_events`), as events again: a
    tuple of them, or (for a batch with different events per row) a tuple of tuples."""
    data = meta.get("events") or []
    if data and isinstance(data[0], list):
        return tuple(tuple(events_from_json(r, "meta.events")) for r in data)
    return tuple(events_from_json(data, "meta.events"))


def apply_events(EV: np.ndarray, step: int, S: np.ndarray, C: np.ndarray | None, G: np.ndarray, alive: np.ndarray,
                 QP: np.ndarray | None, law: str | None) -> None:
    """The events of ``step`` on the NumPy path, in place, for the running rows: the pushes'
    jump (:func:`~mipctl._kernels.dynamics.impulse_jump`) of the velocities of the states ``S``
    (N, 7), the goal into the law's parameters ``C`` (N, nC) and the metrics' goals ``G`` (N, 3)."""
    for k in range(EV.shape[1]):
        m = alive & (EV[:, k, B.EV_STEP] == step)
        if not m.any():
            continue
        e = EV[:, k]
        rows = np.flatnonzero(m & (e[:, B.EV_PUSH] > 0.5))
        if rows.size:
            jump = KD.impulse_jump(S[rows, 3], e[rows, B.EV_F], e[rows, B.EV_FH], e[rows, B.EV_YAW], QP[rows].T)
            for i in range(3):
                S[rows, 4 + i] = S[rows, 4 + i] + jump[i]
        rows = np.flatnonzero(m & (e[:, B.EV_GOAL] > 0.5))
        if rows.size:
            goals = e[rows, B.EV_G:B.EV_G + 3]
            G[rows] = goals
            sub = C[rows]
            place_goal(sub, law, goals)
            C[rows] = sub


def final_goals(EV: np.ndarray | None, G: np.ndarray, last_step: np.ndarray) -> np.ndarray:
    """The goal in force at each row's last step ``last_step`` (N,): ``G`` (N, 3) changed by the
    row's goal changes up to that step."""
    if EV is None:
        return G
    out = G.copy()
    for k in range(EV.shape[1]):
        m = (EV[:, k, B.EV_GOAL] > 0.5) & (EV[:, k, B.EV_STEP] <= last_step)
        out[m] = EV[m, k, B.EV_G:B.EV_G + 3]
    return out
