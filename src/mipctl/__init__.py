"""mipctl: modelling, control and simulation of the mobile inverted pendulum.

Layers, bottom to top: :mod:`~mipctl.params` → :mod:`~mipctl.models` →
:mod:`~mipctl.transforms` → :mod:`~mipctl.controllers` → simulation (:mod:`~mipctl.realism`,
:mod:`~mipctl.engine`, :func:`~mipctl.simulate`, :func:`~mipctl.simulate_batch`) → analysis /
plots → :mod:`~mipctl.cli`.
"""

from .batch import simulate_batch
from .controllers import HeldTorque, PaperController, PaperGains, get_controller
from .controllers.lqr import LQRController
from .controllers.pathak import PathakController
from .controllers.posture import PostureController
from .engine import BatchInterrupted, BatchResult, ClosedLoop, GoalChange, Plant, Push, Result, RunOptions
from .errors import *  # noqa: F403  (the error family, mipctl.errors.__all__)
from .errors import __all__ as _ERRORS
from .models import STATE_NAMES, TORQUE_NAMES, FullModel, Model, PaperModel, get_model
from .params import PAPER_X0, Params
from .actuators import DCMotor, Motors
from .estimators import Estimator
from .realism import (REALISTIC, Delay, FrictionPlant, ParamMismatch, Realism, Sampler, Saturation,
                      SensorNoise, WheelFriction, perturb_params)
from .sensors import IMU, Encoders, Sensors
from .simulate import simulate
from .transforms import from_z, inputs_from_torques, to_z, torques_from_inputs

from ._version import __version__  # noqa: F401  (mipctl.__version__)

__all__ = [
    "Params", "PAPER_X0", "Model", "PaperModel", "FullModel", "get_model", "STATE_NAMES",
    "TORQUE_NAMES", "to_z", "from_z", "inputs_from_torques", "torques_from_inputs",
    "PaperController", "PaperGains", "PostureController", "LQRController", "PathakController", "HeldTorque",
    "get_controller",
    "ClosedLoop", "RunOptions", "Plant", "simulate", "simulate_batch", "Result", "BatchResult", "BatchInterrupted",
    "Push", "GoalChange",
    "Realism", "Sampler", "Delay", "SensorNoise", "Saturation", "WheelFriction", "ParamMismatch", "REALISTIC",
    "FrictionPlant", "perturb_params", "Sensors", "IMU", "Encoders", "DCMotor", "Motors", "Estimator",
    "min_time", "t_star", "random_set",  # noqa: F405  (imported on first use: __getattr__)
    *_ERRORS,
]

#: names of the analysis layer, imported on first use (they pull in CasADi, matplotlib, ...)
_LAZY = {"min_time": "mipctl.plan", "t_star": "mipctl.plan", "random_set": "mipctl.compare"}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'mipctl' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(__all__))
