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
from .engine import BatchInterrupted, BatchResult, ClosedLoop, Result
from .errors import *  # noqa: F403  (the error family, mipctl.errors.__all__)
from .errors import __all__ as _ERRORS
from .models import STATE_NAMES, TORQUE_NAMES, FullModel, Model, PaperModel, get_model
from .params import PAPER_X0, Params
from .realism import (REALISTIC, Delay, FrictionPlant, ParamMismatch, Realism, Sampler, Saturation,
                      SensorNoise, WheelFriction, perturb_params)
from .simulate import simulate
from .transforms import from_z, inputs_from_torques, to_z, torques_from_inputs

from ._version import __version__  # noqa: F401  (mipctl.__version__)

__all__ = [
    "Params", "PAPER_X0", "Model", "PaperModel", "FullModel", "get_model", "STATE_NAMES",
    "TORQUE_NAMES", "to_z", "from_z", "inputs_from_torques", "torques_from_inputs",
    "PaperController", "PaperGains", "PostureController", "LQRController", "PathakController", "HeldTorque",
    "get_controller",
    "ClosedLoop", "simulate", "simulate_batch", "Result", "BatchResult", "BatchInterrupted",
    "Realism", "Sampler", "Delay", "SensorNoise", "Saturation", "WheelFriction", "ParamMismatch", "REALISTIC",
    "FrictionPlant", "perturb_params",
    *_ERRORS,
]
