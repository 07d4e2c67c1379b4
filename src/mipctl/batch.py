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

from ._kernels import metrics as KM
from .controllers import get_controller
from .engine import BatchInterrupted, BatchResult, ClosedLoop, SimulationError, check_states
from .models import get_model
from .params import Params
from .realism import Realism
from .simulate import removed_keyword

__all__ = ["simulate_batch", "BatchResult", "BatchInterrupted", "check_states"]


def simulate_batch(
    X0,
    *,
    model="full",
    controller: "str | Callable" = "paper",
    goal=None,
    duration: float = 20.0,
    dt: float = 1e-3,
    control_period: float | None = None,
    realism: Realism | None = None,
    mode: str = "metrics",
    record_every: int | None = None,
    params: "Params | Sequence[Params] | None" = None,
    controller_params: "Params | Sequence[Params] | None" = None,
    tolerances: Sequence[float] = (0.05, 0.01),
    pose_tolerance=(KM.TOL_POS, KM.TOL_ANG),
    stop_at_convergence: bool = False,
    convergence_tol: float = 1e-3,
    compiled: bool | None = None,
    fastmath: bool = True,
    threads: int | None = None,
    run_ids=None,
    progress: bool | None = None,
    **removed: Any,
) -> BatchResult:
    """Simulate N closed-loop runs from the rows of ``X0`` (the loop of :func:`mipctl.simulate`).

    Parameters
    ----------
    X0 : (N, 7) initial states (x, y, θ, α, α̇, v, θ̇), |α| < π/2
    model, controller, duration, dt, control_period, realism : as :func:`mipctl.simulate`;
        ``controller`` may also be a list of N built-in controllers of one kind (one per row)
    goal : (3,) or (N, 3) goal poses: the controller's goal(s) and the metrics' reference
    mode : "metrics" — final states, status and metrics only (memory O(N), independent of
        ``duration``); "trajectories" — also the states and torques every ``record_every``
        steps (72·N·R bytes with R = n_steps // record_every + 1)
    record_every : sampling of the trajectories (default: at most 1001 samples per run)
    params : plant parameters: one :class:`~mipctl.Params` (default Table 2) or N (one per
        row, the ODE models)
    controller_params : parameters a controller given by name is built on: one, or N (then
        one controller per row)
    tolerances : position tolerances [m] of ``t_reach`` / ``t_settle``
    pose_tolerance : (distance [m], heading [rad]) of ``t_reach_pose`` / ``t_settle_pose``
    stop_at_convergence : stop a run once its position error is < min(tolerances) and
        |α|, |α̇|, |v|, |θ̇| ≤ ``convergence_tol`` (status "ok", ``converged`` True)
    compiled, fastmath, threads : the compiled loop (default when possible), its fast-math
        build, its cores (default all; 1 = serial)
    run_ids : ids of the rows (default 0..N−1): they seed each row's noise and mismatch
    progress : progress lines on stderr: True from the start, False never, None (default)
        once the batch is going to take more than 15 s; such a batch runs in chunks of rows,
        and Ctrl-C raises :class:`BatchInterrupted` (a ``KeyboardInterrupt``) after the
        current chunk, the runs finished before it in its ``partial`` (a :class:`BatchResult`)

    Returns
    -------
    BatchResult
    """
    removed_keyword(removed, "simulate_batch")
    X = check_states(X0)
    n = X.shape[0]
    plant = model
    plant_params = None
    if isinstance(params, (list, tuple)):
        if not isinstance(model, str) or len(params) != n or not all(isinstance(p, Params) for p in params):
            raise SimulationError(f"params: a list must hold {n} Params (one per row) and the model a name")
        plant = [get_model(model, p) for p in params]
    else:
        plant_params = params
    ctrl = controller
    cparams = controller_params
    if isinstance(controller_params, (list, tuple)):
        if not isinstance(controller, str) or len(controller_params) != n:
            raise SimulationError(f"controller_params: a list must hold {n} Params and the controller be a name")
        G = np.broadcast_to(np.asarray((0.0, 0.0, 0.0) if goal is None else goal, dtype=float), (n, 3))
        ctrl = [get_controller(controller, params=p, goal=tuple(G[i])) for i, p in enumerate(controller_params)]
        cparams = None
    elif controller_params is None and isinstance(params, (list, tuple)):
        cparams = Params.paper()
    loop = ClosedLoop(plant, ctrl, realism, params=plant_params, controller_params=cparams)
    return loop.response(X, duration, dt, goal=goal, control_period=control_period, mode=mode,
                         record_every=record_every, tolerances=tolerances, pose_tolerance=pose_tolerance,
                         stop_at_convergence=stop_at_convergence, convergence_tol=convergence_tol,
                         compiled=compiled, fastmath=fastmath, threads=threads, run_ids=run_ids, progress=progress)
