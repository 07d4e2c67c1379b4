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
        opts = RunOptions(duration=h * int(substeps), dt=h, control_period=h, mode="metrics")
        self.spec = build(model, HeldTorque(), rl, np.zeros((int(n), 7)), opts, params=params)
        self.n = int(n)
        self.compiled = compiled is not False
        s = self.spec
        self._cfg = np.zeros(B.NCFG)
        self._cfg[B.F_DT] = s.dt
        self._cfg[B.F_LIMIT] = np.inf
        self._cfg[B.F_EXTRA] = s.extra
        fv, fc, fs = s.friction if s.friction is not None else (0.0, 0.0, 1.0)
        self._cfg[B.F_FV], self._cfg[B.F_FC], self._cfg[B.F_FS] = fv, fc, fs
        self._cfg[B.F_CONV_TOL] = -1.0
        self._cfg[B.F_POSE_POS], self._cfg[B.F_POSE_ANG] = 1.0, 1.0
        self._icfg = np.zeros(B.NICFG, dtype=np.int64)
        self._icfg[B.I_NSTEPS] = s.n_steps
        self._icfg[B.I_HOLD] = 1
        self._icfg[B.I_REC_EVERY] = 1
        self._icfg[B.I_FRICTION] = int(s.friction is not None)
        self._X = np.zeros((7, self.n))
        self._QC = np.zeros((B.NC, self.n))
        self._QP = np.ascontiguousarray(s.QP.T)
        self._G = np.zeros((3, self.n))
        self._keys = np.zeros(self.n, dtype=np.uint64)
        self._tol2 = np.array([1.0])
        self._F = np.empty((7, self.n))
        self._O = np.empty((B.NOUT, self.n))
        self._R = np.empty((1, self.n))
        self._L = np.empty((1, self.n))
        self._T = np.empty((0, 0, 7))
        self._U = np.empty((0, 0, 2))
        self._icfg[B.I_IMU_HOLD] = self._icfg[B.I_ENC_HOLD] = 1
        self._RV = np.zeros(B.NRV)
        self._kernel = None
        if self.compiled:
            from . import compiled as CP

            few = self.n < B.ROWS_MAX
            loop = CP.prepare("held", "fast", ("rows",) if few else ("serial", "parallel"))
            small = self.n <= B.BLOCK or self.n * s.n_steps < B.PARALLEL_MIN_WORK
            self._kernel = loop.rows if few else (loop.serial if small else loop.parallel)

    def set_params(self, rows, params: Params) -> None:
        """Rows ``rows`` (an index or indices) get the parameters ``params``."""
        self._QP[:, rows] = params.as_array()[:, None] if np.ndim(rows) else params.as_array()

    def advance(self, X: np.ndarray, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(states after ``substeps`` steps (N, 7), status code per row: 0 ok, 1 fell, 2
        diverged); a row that stopped keeps the state where it stopped."""
        if self._kernel is None:
            C = np.zeros((self.n, B.NC))
            C[:, 0:2] = tau
            s = dataclasses.replace(self.spec, X=np.asarray(X, dtype=float).reshape(self.n, 7), C=C,
                                    QP=self._QP.T)
            out = numpy_loop.run_rows(s)
            return out.final, out.O[B.O_STATUS].astype(np.int64)
        self._X[:] = np.asarray(X, dtype=float).reshape(self.n, 7).T
        self._QC[0:2] = np.asarray(tau, dtype=float).reshape(self.n, 2).T
        self._kernel(self._X, self._QC, self._QP, self._G, self._keys, self._tol2, self._cfg, self._icfg, self._RV,
                     self._F, self._O, self._R, self._L, self._T, self._U, self._T)
        return self._F.T.copy(), self._O[B.O_STATUS].astype(np.int64)
