"""N plants advanced under held torques by the engine's loop: the stepping of an environment.

:class:`Stepper` runs the closed loop of :mod:`mipctl.engine` with the open-loop law
:class:`~mipctl.controllers.HeldTorque` ("held"): each call advances every row by ``substeps``
RK4 steps of ``h`` with the torque given for it, on the compiled path when possible (the same
kernels, statuses and wheel friction as every other entry point).  The set-up is validated
once; a call only copies the states and torques in and out, so that stepping an
environment costs a few microseconds more than the arithmetic.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..controllers import HeldTorque
from ..params import Params
from ..realism import Realism
from . import layout as B
from . import numpy_loop
from .kernel_args import KernelArgs, choose_kernel, kernels_to_load
from .options import RunOptions
from .spec import SimulationError, build

__all__ = ["Stepper"]


class Stepper:
    """Advance ``n`` plants by ``substeps`` RK4 steps of ``h`` under held torques.

    Parameters
    ----------
    n : number of rows
    h, substeps : RK4 step [s] and steps per call
    model : "full" or "paper"
    params : plant parameters (Table 2 by default); :meth:`set_params` changes rows
    friction : a :class:`~mipctl.WheelFriction` (or its parameters), or None
    compiled : force (True) or forbid (False) the compiled loop; default: compiled

    Examples
    --------
    >>> st = Stepper(2, 1e-3, 10)
    >>> X, code = st.advance(np.zeros((2, 7)), np.array([[0.1, 0.1], [0.0, 0.0]]))
    >>> X.shape, code.tolist(), bool(X[0, 5] > 0)
    ((2, 7), [0, 0], True)
    """

    def __init__(self, n: int, h: float, substeps: int, model: str = "full", params: Params | None = None,
                 friction=None, compiled: bool | None = None) -> None:
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise SimulationError(f"n = {n!r}: must be an integer >= 1")
        if isinstance(substeps, bool) or not isinstance(substeps, (int, np.integer)) or substeps < 1:
            raise SimulationError(f"substeps = {substeps!r}: must be an integer >= 1")
        rl = Realism.ideal().replace(friction=friction)
        # the torque held over each step of h: sampled every step
        opts = RunOptions(duration=h * int(substeps), dt=h, control_period=h, mode="metrics",
                          runaway=None)
        self.spec = build(model, HeldTorque(), rl, np.zeros((int(n), 7)), opts, params=params)
        self.n = int(n)
        self.compiled = compiled is not False
        self._args = KernelArgs.from_spec(self.spec)
        self._kernel = None
        if self.compiled:
            from . import compiled as CP

            kernel = choose_kernel(self.n, self.spec.n_steps, fused=self.n < B.ROWS_MAX)
            now, cached = kernels_to_load(kernel)
            self._kernel = getattr(CP.prepare("held", "fast", now, cached_too=cached), kernel)

    def set_params(self, rows, params: Params) -> None:
        """Rows ``rows`` (an index or indices) get the parameters ``params``."""
        QP = self._args.QP
        QP[:, rows] = params.as_array()[:, None] if np.ndim(rows) else params.as_array()

    def advance(self, X: np.ndarray, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(states after ``substeps`` steps (N, 7), status code per row: 0 ok, 1 fell, 2
        diverged); a row that stopped keeps the state where it stopped."""
        if self._kernel is None:
            C = np.zeros((self.n, B.NC))
            C[:, 0:2] = tau
            s = dataclasses.replace(self.spec, X=np.asarray(X, dtype=float).reshape(self.n, 7), C=C,
                                    QP=self._args.QP.T)
            out = numpy_loop.run_rows(s)
            return out.final, out.O[B.O_STATUS].astype(np.int64)
        a = self._args
        a.X[:] = np.asarray(X, dtype=float).reshape(self.n, 7).T
        a.QC[0:2] = np.asarray(tau, dtype=float).reshape(self.n, 2).T
        self._kernel(*a)
        return a.F.T.copy(), a.O[B.O_STATUS].astype(np.int64)
