"""The comparison's scenarios (``mipctl compare``): the seeded random set (:func:`random_set`),
the named scenarios (:func:`scenarios`) and the push scenario (:data:`PUSH`): the largest push
each controller survives from standstill at the goal (:class:`mipctl.Push`,
:mod:`mipctl.engine.events`), found by a bracket on a grid and k-section, each step one batch
(:func:`largest_survived`)."""

from __future__ import annotations

import math
import time
from typing import Any, Callable, Sequence

import numpy as np

from .batch import simulate_batch
from .engine import Push
from .params import PAPER_X0
from .taskpool import Task

__all__ = ["random_set", "scenarios", "QUADRANT_RADIUS", "PUSH", "largest_survived", "push_recovery", "push_tasks",
           "push_entry"]

#: the paper's quadrant starts (as in :mod:`mipctl.reproduce`): (±3, ±3) with the rest of x(0)
QUADRANT_RADIUS = 3.0


def random_set(n: int = 1000, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """The seeded random set: (x0 (n, 7), goals (n, 3)).

    |x0|, |y0| ≤ 5 m, θ0 ∈ [−π, π), |α0| ≤ 0.25 rad, |α̇0|, |v0|, |θ̇0| ≤ 0.5; goals
    uniform in |x_d|, |y_d| ≤ 5 m, θ_d ∈ [−π, π).  The first k runs of a set of n are the set
    of k.

    Parameters
    ----------
    n : int
        Number of runs.
    seed : int
        Seed of NumPy's default generator.

    Returns
    -------
    x0 : ndarray, (n, 7)
        Start states (x, y, θ, α, α̇, v, θ̇).
    goals : ndarray, (n, 3)
        Goal poses (x_d [m], y_d [m], θ_d [rad]).

    Examples
    --------
    >>> X0, G = random_set(3)
    >>> X0.shape, G.shape, bool((random_set(2)[0] == X0[:2]).all())
    ((3, 7), (3, 3), True)
    """
    u = np.random.default_rng(seed).uniform(-1.0, 1.0, size=(n, 10))   # row i = run i, any n
    x0 = np.empty((n, 7))
    x0[:, 0:2] = 5.0 * u[:, 0:2]
    x0[:, 2] = np.pi * u[:, 2]
    x0[:, 3] = 0.25 * u[:, 3]
    x0[:, 4:7] = 0.5 * u[:, 4:7]
    goals = np.empty((n, 3))
    goals[:, 0:2] = 5.0 * u[:, 7:9]
    goals[:, 2] = np.pi * u[:, 9]
    return x0, goals


def scenarios() -> dict[str, tuple[tuple[float, ...], tuple[float, float, float]]]:
    """name -> (x0, goal) of the named scenarios."""
    rest = tuple(PAPER_X0[2:])
    r = QUADRANT_RADIUS
    return {
        "paper x(0)": (tuple(PAPER_X0), (0.0, 0.0, 0.0)),
        "quadrant I": ((r, r) + rest, (0.0, 0.0, 0.0)),
        "quadrant II": ((-r, r) + rest, (0.0, 0.0, 0.0)),
        "quadrant III": ((-r, -r) + rest, (0.0, 0.0, 0.0)),
        "quadrant IV": ((r, -r) + rest, (0.0, 0.0, 0.0)),
        "sideways 1 m": ((0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),
        "turn 180°": ((0.0, 0.0, math.pi, 0.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),
    }


#: the push scenario: from standstill at the goal (the origin), a horizontal impulse along the
#: heading at the body's centre of mass at ``t`` [s]; survived = no fall and, at the end of the
#: ``horizon`` [s], within ``pos_m`` / ``ang_deg`` of the goal; the largest survived impulse
#: [N s] found from a ``grid`` bracket to ``rel`` (1 %) by k-section (``points`` a batch)
PUSH = {"t": 0.2, "horizon": 6.0, "pos_m": 0.05, "ang_deg": 5.0, "grid": (0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0),
        "rel": 0.01, "points": 7}


def largest_survived(survives: Callable[[np.ndarray], np.ndarray], grid: Sequence[float], rel: float = 0.01,
                     points: int = 7) -> tuple[float, float, int]:
    """The largest value that ``survives`` (a batch of values (k,) → survived (k,) bool; taken
    monotone: survival up to a threshold), to ``rel``: the grid's values in one call, then the
    bracket (the last survivor, the next value) cut into ``points`` + 1 parts per call until
    (hi − lo) ≤ rel · lo.  Returns (the value: 0 if the grid's first fails, the grid's last if
    that survives; the smallest failure above it, inf if none; the number of calls)."""
    g = np.asarray(grid, dtype=float)
    ok = np.asarray(survives(g), dtype=bool)
    calls = 1
    if not ok[0]:
        return 0.0, float(g[0]), calls
    i = int(np.argmin(ok)) - 1 if not ok.all() else len(g) - 1
    if i == len(g) - 1:
        return float(g[-1]), math.inf, calls
    lo, hi = float(g[i]), float(g[i + 1])
    while hi - lo > rel * lo:
        x = lo + (hi - lo) * np.arange(1, points + 1) / (points + 1)
        ok = np.asarray(survives(x), dtype=bool)
        calls += 1
        lo = float(x[ok].max()) if ok.any() else lo   # (a survivor past a failure: the largest one)
        above = x[(~ok) & (x > lo)]
        hi = float(above.min()) if above.size else hi
    return lo, hi, calls


def push_recovery(name: str, label: str, scenario: dict[str, Any] = PUSH) -> dict[str, Any]:
    """The largest push (``scenario``, :data:`PUSH`) controller ``name`` survives in case
    ``label`` (nominal, realism, robot): each step of the search one batch of pushes, every row
    with the noise and mismatch of run 0."""
    from .compare import case_parts   # (compare imports this module)

    ctrl, realism = case_parts(name, label)
    t0 = time.perf_counter()

    def survives(impulses: np.ndarray) -> np.ndarray:
        n = len(impulses)
        r = simulate_batch(np.zeros((n, 7)), controller=ctrl, goal=(0.0, 0.0, 0.0), duration=scenario["horizon"],
                           realism=realism, run_ids=np.zeros(n, dtype=np.int64), progress=False,
                           events=[[Push(scenario["t"], float(j))] for j in impulses])
        return ((r.status_code == 0) & (r.final_pos_err <= scenario["pos_m"])
                & (np.degrees(r.final_ang_err) <= scenario["ang_deg"]))

    value, fails, calls = largest_survived(survives, scenario["grid"], scenario["rel"], scenario["points"])
    return {"impulse_Ns": value, "fails_Ns": fails if math.isfinite(fails) else None,
            "at_grid_max": value == scenario["grid"][-1], "batches": calls,
            "wall_s": time.perf_counter() - t0}


def push_tasks(tasks: Sequence[Task], skip: Sequence[str], jobs: int) -> list[Task]:
    """A push task for each group task of ``tasks`` (a controller in a case) but those of the
    controllers ``skip``, after the same compiles; payload (function, args, estimated seconds)."""
    out = []
    for t in tasks:
        name, _, label = t.name.partition(" / ")
        if t.kind == "group" and name not in skip:
            cost = t.payload[2] / 30.0   # (~4 batches of 7 runs of 6 s: a 30th of a group's 207 runs of 25 s)
            out.append(Task("push", f"push {t.name}", t.deps, cost if jobs > 1 else 0.0,
                            (push_recovery, (name, label), cost)))
    return out


def push_entry(done: dict[str, Any], name: str, labels: Sequence[str]) -> dict[str, Any]:
    """``{"push_survived": {case: push_recovery's result}}`` of controller ``name`` from the
    finished tasks ``done`` ({} if it ran no push)."""
    got = {label: done[f"push {name} / {label}"] for label in labels if f"push {name} / {label}" in done}
    return {"push_survived": got} if got else {}
