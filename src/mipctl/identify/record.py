"""The robot's log of a closed-loop run: what its sensors read, per sample of the on-board loop.

:class:`LogRecorder` is an on-board pipeline (the ``reset``/``step``/``onboard_info`` protocol of
:mod:`mipctl.engine.robot`) that wraps another — the Python :class:`~mipctl.export.Pipeline`
or the exported C of :func:`mipctl.export.load_c` — and keeps, at every sample, the readings
it was given, the battery voltage, the duty cycles it answered, the safety machine's state and
the estimate: one row of the log format (:mod:`mipctl.identify.log`).  The exported C fills the
same row in its ``mip_log_t`` struct (:func:`mipctl.export.export_c`), by the same rule
(:func:`log_row`).

:func:`pipeline_of` builds the Python pipeline that the robot chain of a
:class:`~mipctl.Realism` runs as its kernel (the same estimator, tuning, sensors, motor,
safety and the controller's law, gains, goal and parameters): with it as the controller the
run is the same run, on the NumPy path (``tests/test_identify_loop.py`` holds it).
:func:`simulate_logged` runs one and returns the result with its log.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import IdentifyError
from .log import COLUMNS, META

__all__ = ["LogRecorder", "LOG_COLUMNS", "ARMED", "log_row", "pipeline_of", "simulate_logged"]

#: the columns of a closed-loop log, in order: the format's and its optional pipeline columns
LOG_COLUMNS = COLUMNS + ("armed", "est_alpha", "est_alpha_dot", "est_v", "est_theta_dot")
#: the safety machine's state in which the motor driver is enabled (``mipctl.safety``: 2 ARMED)
ARMED = 2.0


def log_row(k: int, period: float, readings, vbat: float, out) -> list[float]:
    """Row ``k`` (from 1) of the log: ``t`` = k × period [s], the eight readings (gyro [rad/s],
    accelerometer [m/s²], counts), ``duty`` (right, left) answered, ``vbat`` [V], ``armed``
    (1 where the safety machine's state is ARMED, else 0) and the estimate's α [rad], α̇ [rad/s],
    v [m/s], θ̇ [rad/s] (``out``: a :class:`~mipctl.export.PipelineOutput`)."""
    r = [float(x) for x in readings]
    duty = np.asarray(out.duty, dtype=float).reshape(2)
    est = np.asarray(out.estimate, dtype=float).reshape(7)
    armed = 1.0 if float(np.asarray(out.state).reshape(-1)[0]) == ARMED else 0.0
    return [k * period, *r[:8], float(duty[0]), float(duty[1]), float(vbat), armed, *(float(e) for e in est[3:7])]


class LogRecorder:
    """An on-board pipeline that logs each sample of the pipeline it wraps.

    Parameters
    ----------
    pipeline : an on-board pipeline (``reset``, ``step``, ``onboard_info``): the Python
        :class:`~mipctl.export.Pipeline` or a :class:`~mipctl.export.CPipeline`
    experiment : the log's ``experiment`` metadata (default ``""``)

    Examples
    --------
    >>> from mipctl.export import Pipeline
    >>> rec = LogRecorder(Pipeline("posture", "ekf"))
    >>> rec.reset([0, 0, 0, 0.05, 0, 0, 0])
    >>> _ = rec.step([0, 0, 0, -0.49, 0, 9.79, 0, 0], vbat=14.8)
    >>> rec.log()[["t", "counts_r", "vbat", "armed"]].values.tolist()
    [[0.005, 0.0, 14.8, 1.0]]
    """

    def __init__(self, pipeline, experiment: str = "") -> None:
        if not all(callable(getattr(pipeline, k, None)) for k in ("reset", "step", "onboard_info")):
            raise IdentifyError(f"pipeline {pipeline!r:.60}: must be an on-board pipeline (reset, step, "
                                "onboard_info), e.g. mipctl.export.Pipeline or load_c(DIR)")
        self.pipeline = pipeline
        self.experiment = str(experiment)
        self.period = float(pipeline.onboard_info()["period"])
        self.rows: list[list[float]] = []

    @property
    def Z(self):
        """The wrapped pipeline's state (None where it shows none)."""
        return getattr(self.pipeline, "Z", None)

    def onboard_info(self) -> dict[str, Any]:
        return self.pipeline.onboard_info()

    def reset(self, x0=(0.0,) * 7, counts=(0.0, 0.0), gyro0=(0.0, 0.0, 0.0), accel0=(0.0, 0.0)) -> None:
        """Start the wrapped pipeline (``gyro0``, ``accel0``: the start-up calibration's gyro
        offsets [rad/s] and accelerometer means (x, z) [m/s²], as
        :meth:`mipctl.export.Pipeline.reset` takes them) and an empty log."""
        self.rows = []
        self.pipeline.reset(x0, counts, gyro0, accel0)

    def step(self, readings, vbat: float | None = None, overrun=0.0):
        """One sample of the wrapped pipeline, logged; returns its output."""
        out = self.pipeline.step(readings, vbat, overrun)
        v = vbat if vbat is not None else getattr(self.pipeline, "vbat", None)
        if v is None:
            v = self.pipeline.motor.battery_voltage
        self.rows.append(log_row(len(self.rows) + 1, self.period, readings, float(v), out))
        return out

    def log(self):
        """The samples logged since :meth:`reset`: a ``pandas.DataFrame`` in the log format
        (:data:`LOG_COLUMNS`; counts and ``armed`` integers), ``attrs["experiment"]`` set."""
        import pandas as pd

        data = np.asarray(self.rows, dtype=float).reshape(-1, len(LOG_COLUMNS))
        df = pd.DataFrame(data, columns=list(LOG_COLUMNS))
        for name in ("counts_r", "counts_l", "armed"):
            df[name] = df[name].astype(np.int64)
        df.attrs = dict(META, experiment=self.experiment)
        return df


def _robot(realism):
    """``realism`` as a :class:`~mipctl.Realism` with the robot chain on, or one error line."""
    from ..realism import Realism

    rl = Realism.preset(realism) if isinstance(realism, str) else realism
    if not (isinstance(rl, Realism) and rl.is_robot):
        raise IdentifyError(f"realism {realism!r:.60}: a log is what the robot's sensors read; use the robot chain "
                            "(realism='robot', Realism.robot())")
    return rl


def pipeline_of(controller, realism):
    """The Python on-board pipeline that the robot chain of ``realism`` runs with ``controller``
    (a controller object of a pipeline law, built on the parameters the robot believes): its
    estimator and tuning, sensors, motor, safety machine and the firmware's compensations of its
    imperfections."""
    from ..export import Pipeline
    from ..safety import Safety

    rl = _robot(realism)
    return Pipeline(controller, rl.estimator.kind, sensors=rl.sensors, motor=rl.motors.motor,
                    tuning=rl.estimator.tuning, safety=Safety(arm=rl.arm), imperfections=rl.imperfections)


def simulate_logged(x0, controller="posture", realism="robot", *, params=None, goal=(0.0, 0.0, 0.0),
                    experiment: str = "", **run):
    """One closed-loop run of the robot as built, and its log.

    Parameters
    ----------
    x0 : the initial state (7,) [m, m, rad, rad, rad/s, m/s, rad/s]
    controller : a pipeline law's name (built, as the CLI does, on ``params`` with the motor's
        rotor inertia on the wheel axle, to ``goal``) or its controller object
    realism : the robot chain (``"robot"`` or a :class:`~mipctl.Realism` with the robot's parts)
    params : the plant's parameters (default Table 2)
    goal : (x [m], y [m], θ [rad]) of a controller given by name
    experiment : the log's ``experiment`` metadata
    **run : keywords of :func:`mipctl.simulate` (``duration``, ``dt``, ``events``, ...)

    Returns
    -------
    (Result, pandas.DataFrame)
        The run (the NumPy path: the external pipeline is called from Python) and its log, one row
        per control sample from t = one period (:class:`LogRecorder`).
    """
    from ..controllers import get_controller
    from ..params import Params
    from ..simulate import simulate

    rl = _robot(realism)
    p = Params.paper() if params is None else params
    if isinstance(controller, str):
        controller = get_controller(controller, params=rl.motors.motor.reflected_params(p), goal=tuple(goal))
    rec = LogRecorder(pipeline_of(controller, rl), experiment)
    res = simulate(x0, controller=rec, realism=rl, params=p, **run)
    return res, rec.log()
