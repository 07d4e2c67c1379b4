r"""The errors of mipctl: one family, :class:`MipctlError`.

Every error the package raises on purpose derives from :class:`MipctlError`, so that
``except mipctl.MipctlError`` catches bad input and failed runs and nothing else: any other
exception escaping from mipctl is a bug.  Each class also keeps the built-in side callers
rely on: :class:`ValueError` for bad input (a value, a file, a name), :class:`RuntimeError`
for work that was started with good input and could not be done (a solver that fails, a
renderer or a compiler that is missing).

Outside the family stand the interrupts, :class:`KeyboardInterrupt`\ s on purpose (deriving
them from :class:`Exception` would let every ``except Exception`` swallow a Ctrl-C):
:class:`~mipctl.BatchInterrupted` carries the finished runs of a batch stopped by Ctrl-C, and
:class:`Terminated` is SIGTERM while a command runs (exit code 143).

Every message is one line that names the field (or file) and the rule it broke.

>>> import mipctl
>>> try:
...     mipctl.Params.paper().replace(M_b=-1.0)
... except mipctl.MipctlError as exc:
...     print(type(exc).__name__, "|", exc)
ParamsError | M_b = -1.0: must be finite and > 0
"""

from __future__ import annotations

__all__ = [
    "MipctlError", "MipctlWarning", "SweepWarning", "ParamsError", "SensorError", "ActuatorError", "EstimatorError",
    "SafetyError", "ModelError",
    "ControllerError", "RealismError", "SimulationError", "ControllerOutputError", "ResultFileError", "SweepError",
    "PlanError", "PlanFailed", "ExportError", "KernelSyntaxError", "MjcfError", "RenderUnavailable", "AnimationError",
    "EnvError", "CompareError", "ReproduceError", "CompileError", "UsageError", "OutputError", "Terminated",
    "IdentifyError", "PlaygroundError",
]


class MipctlError(Exception):
    """Base of every error mipctl raises on purpose (bad input, a run or a tool that failed)."""


class MipctlWarning(UserWarning):
    """Base of mipctl's warnings (something worked, but maybe not as meant)."""


class SweepWarning(MipctlWarning):
    """A chunk file of a sweep that failed its check on resume and is recomputed."""


# ---- parameters and models


class ParamsError(MipctlError, ValueError):
    """A bad physical parameter (names the field and the rule)."""


class SensorError(ParamsError):
    """A bad sensor parameter (:mod:`mipctl.sensors`)."""


class ActuatorError(ParamsError):
    """A bad motor or driver parameter (:mod:`mipctl.actuators`)."""


class EstimatorError(ParamsError):
    """A bad estimator parameter (:mod:`mipctl.estimators`)."""


class SafetyError(ParamsError):
    """A bad threshold of the on-board safety machine (:mod:`mipctl.safety`)."""


class ModelError(MipctlError, ValueError):
    """A model name that does not exist, or a model used outside its domain."""


# ---- controllers, realism, the closed loop


class ControllerError(MipctlError, ValueError):
    """A bad controller name, gain or goal."""


class RealismError(MipctlError, ValueError):
    """A bad part of the signal chain (:class:`mipctl.Realism`)."""


class SimulationError(MipctlError, ValueError):
    """Bad simulation input (names the field and the rule)."""


class ControllerOutputError(MipctlError, ValueError):
    """A Python controller returned something that is not torques of the right shape."""


class ResultFileError(MipctlError, ValueError):
    """A result file that cannot be read as one (names the file and what is wrong)."""


class CompileError(MipctlError, RuntimeError):
    """The compiled loop could not be built or loaded (names the build and why)."""


# ---- analysis and tools


class SweepError(MipctlError, ValueError):
    """A bad sweep configuration, output directory or chunk file."""


class PlanError(MipctlError, ValueError):
    """Bad input of the minimum-time planner."""


class PlanFailed(MipctlError, RuntimeError):
    """The minimum-time planner found no plan that meets the constraints (good input; the
    solver gave up): carries the plan it ended with in ``plan``."""

    def __init__(self, message: str, plan=None) -> None:
        super().__init__(message)
        self.plan = plan


class ExportError(MipctlError, ValueError):
    """Bad input of the C export, or generated code that failed its check."""


class KernelSyntaxError(MipctlError, ValueError):
    """A kernel uses a construct the C translator does not handle (names the line)."""


class MjcfError(MipctlError, ValueError):
    """Bad input of the MuJoCo model (MJCF) builder."""


class RenderUnavailable(MipctlError, RuntimeError):
    """No renderer for a figure or a video on this machine (says what to install)."""


class AnimationError(MipctlError, ValueError):
    """Bad input of an animation (speed, frame rate, size, a run with nothing to draw)."""


class EnvError(MipctlError, ValueError):
    """Bad input of the Gymnasium environments."""


class CompareError(MipctlError, ValueError):
    """Bad input of the comparison (:mod:`mipctl.compare`)."""


class ReproduceError(MipctlError, ValueError):
    """Bad input of the reproduction (:mod:`mipctl.reproduce`)."""


class IdentifyError(MipctlError, ValueError):
    """A log that cannot be read as one, or bad input of the identification
    (:mod:`mipctl.identify`): names the file, the column and the row, and the rule."""


class PlaygroundError(MipctlError, ValueError):
    """A message of the playground's protocol that is refused (:mod:`mipctl.playground`): names
    the field (``field``) and the rule; the server answers it with an error frame and the
    session goes on."""

    def __init__(self, field: str, message: str) -> None:
        super().__init__(f"{field}: {message}")
        self.field = field
        self.rule = message


class UsageError(MipctlError, ValueError):
    """Bad command-line input (the CLI prints its one line and exits with code 2)."""


class OutputError(MipctlError, ValueError):
    """An output file or directory that cannot be written: a path that is refused before the
    work (a wrong suffix, a missing or unwritable directory) or a write that failed (disk
    full, permissions, a failing encoder); names the path, and nothing partial is left
    (:mod:`mipctl.fileio`)."""


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread while a command (or a process pool of mipctl) runs,
    so that the work unwinds as it does on Ctrl-C: finished results kept, no partial file, no
    worker left.  The CLI exits with 143 on it (130 on Ctrl-C)."""
