"""The one closed-loop engine of mipctl.

Parts (each one job): a **plant** (the ODE models, MuJoCo, wrappers), a **controller** (a
kernel law or a Python callable), the **signal chain** between them (:class:`mipctl.Realism`)
and the **runner** (:class:`ClosedLoop`): one RK4 loop with statuses ok / fell / diverged /
converged, recording every n-th step or metrics only, with two paths computing the same
thing — NumPy (:mod:`.numpy_loop`, the reference) and numba (:mod:`.block`, compiled by
:mod:`.compiled`) — plus a stepped variant for physics engines and SciPy's adaptive
integrator as the accuracy reference (:mod:`.adaptive`).  Every entry point
(:func:`mipctl.simulate`, :func:`mipctl.simulate_batch`, sweeps, the comparison, the
Gymnasium environment, the reproduction) runs on it.
"""

from ..limits import run_length
from .events import GoalChange, Push
from .loop import ClosedLoop, run_spec
from .options import RunOptions
from .plants import Plant
from .results import CSV_COLUMNS, STATUS_NAMES, BatchInterrupted, BatchResult, Result, ResultFileError
from .spec import SimulationError, check_state, check_states

__all__ = ["ClosedLoop", "RunOptions", "Plant", "run_spec", "Result", "BatchResult", "BatchInterrupted",
           "ResultFileError", "SimulationError", "check_state", "check_states", "run_length", "CSV_COLUMNS",
           "STATUS_NAMES", "Push", "GoalChange"]
