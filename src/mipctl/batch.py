"""Many closed-loop runs at once: :func:`simulate_batch`.

The same loop as :func:`mipctl.simulate` (:class:`mipctl.engine.ClosedLoop`), row by row:
with the built-in controllers (paper, posture, lqr, pathak) on the ODE models it runs in
compiled code — blocks of 64 runs processed as SIMD vectors, blocks in parallel on all cores
— else in NumPy, vectorised over the rows.  Each row may have its own goal, plant
parameters and controller; realism (noise, sampling, delay, torque limit, friction,
mismatch) applies to every row, each with its own random draws (seeded by the row's run id).

Example
-------
>>> import numpy as np
>>> from mipctl.batch import simulate_batch
>>> X0 = np.tile([1.0, -5.0, 0.3, -0.25, 0.25, 0.25, 0.25], (3, 1))
>>> X0[:, 0] = [1.0, 2.0, 3.0]
>>> r = simulate_batch(X0, duration=0.5, dt=1e-3)
>>> r.final_states.shape, r.status.tolist()
((3, 7), ['ok', 'ok', 'ok'])
"""

from __future__ import annotations

from typing import Any, Callable, Sequence

import numpy as np

from .controllers import get_controller
from .engine import BatchInterrupted, BatchResult, ClosedLoop, SimulationError, check_states
from .engine.options import RunOptions, resolve_options
from .models import get_model
from .params import Params
from .realism import Realism

__all__ = ["simulate_batch", "BatchResult", "BatchInterrupted", "check_states"]


def _per_row(model, controller, goal, params, controller_params, n: int):
    """(plant, controller, plant params, controller params) of a batch whose rows may have
    their own plant parameters (a list of N Params) or controller parameters."""
    plant, plant_params, ctrl, cparams = model, params, controller, controller_params
    if isinstance(params, (list, tuple)):
        if not isinstance(model, str) or len(params) != n or not all(isinstance(p, Params) for p in params):
            raise SimulationError(f"params: a list must hold {n} Params (one per row) and the model a name")
        plant = [get_model(model, p) for p in params]
        plant_params = None
        if controller_params is None:
            cparams = Params.paper()
    if isinstance(controller_params, (list, tuple)):
        if not isinstance(controller, str) or len(controller_params) != n:
            raise SimulationError(f"controller_params: a list must hold {n} Params and the controller be a name")
        G = np.broadcast_to(np.asarray((0.0, 0.0, 0.0) if goal is None else goal, dtype=float), (n, 3))
        ctrl = [get_controller(controller, params=p, goal=tuple(G[i])) for i, p in enumerate(controller_params)]
        cparams = None
    return plant, ctrl, plant_params, cparams


def simulate_batch(
    X0,
    *,
    model="full",
    controller: "str | Callable" = "paper",
    goal=None,
    realism: Realism | None = None,
    params: "Params | Sequence[Params] | None" = None,
    controller_params: "Params | Sequence[Params] | None" = None,
    run_ids=None,
    options: RunOptions | None = None,
    events=None,
    **run: Any,
) -> BatchResult:
    """Simulate N closed-loop runs from the rows of ``X0`` (the loop of :func:`mipctl.simulate`).

    Parameters
    ----------
    X0 : array_like, (N, 7)
        Initial states (x, y, θ, α, α̇, v, θ̇), |α| < π/2.
    model, controller, realism : as :func:`mipctl.simulate`
        ``controller`` may also be a list of N built-in controllers of one kind (one per row).
    goal : array_like, (3,) or (N, 3), optional
        Goal poses (x_d [m], y_d [m], θ_d [rad]): the controllers' goals and the metrics' reference.
    params : Params or sequence of N Params, optional
        Plant parameters: one (default Table 2) or one per row (the ODE models).
    controller_params : Params or sequence of N Params, optional
        Parameters a controller given by name is built on: one, or N (one controller per row).
    run_ids : array_like of int, (N,), optional
        Ids of the rows (default 0..N−1): they seed each row's noise and mismatch.
    options : RunOptions, optional
        How to run; or its fields as keywords, not both: as :func:`mipctl.simulate`, and
        ``mode`` ("metrics": final states, status and metrics, memory O(N); "trajectories":
        also the samples every ``record_every`` steps, 72·N·R bytes with R the samples per
        run, at most 1001 by default), ``tolerances`` [m] of ``t_reach`` / ``t_settle``,
        ``pose_tolerance`` (distance [m], heading [rad]), ``stop_at_convergence``,
        ``convergence_tol``, ``threads`` (cores; 1 = serial), ``fastmath``, ``progress``
        (progress lines on stderr: True from the start, False never, None once the batch is
        going to take more than 15 s; such a batch runs in chunks of rows, and Ctrl-C raises
        :class:`~mipctl.BatchInterrupted` after the current chunk, with the runs finished
        before it in its ``partial``).

    events : list, optional
        :class:`~mipctl.Push` / :class:`~mipctl.GoalChange` events (as :func:`mipctl.simulate`):
        one list of events for every row, or a list of N lists (one per row, each possibly
        empty).

    Returns
    -------
    BatchResult
    """
    opts = resolve_options(options, run, "simulate_batch")
    X = check_states(X0)
    plant, ctrl, plant_params, cparams = _per_row(model, controller, goal, params, controller_params, X.shape[0])
    loop = ClosedLoop(plant, ctrl, realism, params=plant_params, controller_params=cparams)
    return loop.response(X, opts, goal=goal, run_ids=run_ids, events=events)
