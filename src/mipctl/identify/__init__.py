"""System identification from the robot's own logs (``docs/identification.md``).

* :mod:`.log` — the log format, read and written checked (:func:`read_log`, :func:`write_log`);
* :mod:`.experiments` — the bench experiments, their models and simulated logs (:func:`experiment`);
* :mod:`.fit` — the output-error fit of the robot's parameters to its logs (:func:`fit`);
* :mod:`.result` — what a fit returns (:class:`Identification`) and the combinations it reports;
* :mod:`.loops` — the experiments' integrations, compiled;
* :mod:`.report` — the identification written out (params.toml, motor.toml, report.md, figures);
* :mod:`.record` — the log of a closed-loop run (:class:`LogRecorder`, :func:`simulate_logged`);
* :mod:`.spin` — the closed-loop experiments simulated (``spin``, the balance log);
* :mod:`.balance` — every parameter refined on balance logs (:func:`refine`).
"""

from .balance import refine
from .experiments import BALANCE, EXPERIMENTS, KINDS, LOG_KINDS, experiment, robot_values
from .fit import fit
from .log import COLUMNS, OPTIONAL, check_log, read_log, with_kind, write_log
from .record import LOG_COLUMNS, LogRecorder, pipeline_of, simulate_logged
from .result import Identification, combinations

__all__ = ["COLUMNS", "OPTIONAL", "EXPERIMENTS", "KINDS", "BALANCE", "LOG_KINDS", "check_log", "read_log", "write_log",
           "with_kind", "experiment", "robot_values", "fit", "Identification", "combinations", "LOG_COLUMNS",
           "LogRecorder", "pipeline_of", "simulate_logged", "refine"]
