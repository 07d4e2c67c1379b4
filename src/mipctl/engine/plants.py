"""The plant of a closed loop: the :class:`Plant` protocol and :func:`resolve_plant`.

A plant says how the engine runs it through its ``engine_kind``:

``"kernel"``
    an ODE model whose right-hand side is the kernel :func:`mipctl._kernels.accelerations`
    (:class:`~mipctl.PaperModel`, :class:`~mipctl.FullModel`): it gives ``params`` and
    ``extra`` and runs on every path, compiled included;
``"vectorised"``
    any object with ``derivative(states (N, 7), torques (N, 2)) -> (N, 7)``: the NumPy path;
``"stepped"``
    a physics engine advanced one step at a time (``reset(state)``, ``step(torque, dt)``,
    ``state``; optionally ``n_substeps(dt)``), e.g. the MuJoCo plant: one run, NumPy path.

An object without ``engine_kind`` is taken by what it has (``reset``/``step``/``state``, else
``derivative``).  A subclass of :class:`~mipctl.models.Model` that overrides ``derivative``
is "vectorised" (its own right-hand side is not the kernel's).
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Any, Callable, Protocol, runtime_checkable

import numpy as np

from ..errors import SimulationError
from ..models import get_model, model_names
from ..params import Params
from ..realism import FrictionPlant, Realism

__all__ = ["Plant", "PlantSpec", "KINDS", "plant_kind", "resolve_plant", "check_plant_name", "PLANT_PACKAGES"]

KINDS = ("kernel", "vectorised", "stepped")

#: plants of optional packages, imported when first named: name -> (package, extra to install)
PLANT_PACKAGES = {"mujoco": ("mipctl.mujoco", "mujoco")}


@runtime_checkable
class Plant(Protocol):
    """What the engine needs of a plant object (see the module's docstring for the kinds)."""

    engine_kind: str


@dataclass(frozen=True)
class PlantSpec:
    """A plant resolved for N rows: what the loops run."""

    name: str
    params: Params | None                   # the plant's parameters (Table 2 for a black box)
    QP: np.ndarray | None                   # (N, 10) parameter vectors of a kernel plant
    extra: float                            # the kernel's switch of the complete model's terms
    friction: tuple | None                  # (viscous, coulomb, smoothing) of the wheels
    derivative: Callable | None             # a vectorised plant's right-hand side
    stepped: Any                            # a stepped engine


def plant_kind(obj) -> str:
    """"kernel", "vectorised" or "stepped" (raises for an object that is none)."""
    kind = getattr(obj, "engine_kind", None)
    if kind is not None:
        if kind not in KINDS:
            raise SimulationError(f"model {obj!r}: engine_kind = {kind!r} must be one of {', '.join(KINDS)}")
        return kind
    if all(hasattr(obj, a) for a in ("reset", "step", "state")):
        return "stepped"
    if hasattr(obj, "derivative"):
        return "vectorised"
    raise SimulationError(f"model {obj!r}: must be a name or a plant with derivative(state, torque) "
                          "or reset/step/state")


def _load_plant_package(name: str) -> None:
    """Import the optional package that registers the plant ``name`` (a clear error if its
    dependency is missing)."""
    if name not in PLANT_PACKAGES or name in model_names():
        return
    package, extra = PLANT_PACKAGES[name]
    try:
        importlib.import_module(package)
    except ImportError as exc:
        raise SimulationError(f"model {name!r}: needs the optional dependency {exc.name!r} "
                              f"(pip install 'mipctl[{extra}]')") from None


def check_plant_name(name: str) -> None:
    """A plant name that exists (its optional package imported)."""
    _load_plant_package(name)
    if name not in model_names():
        names = ", ".join(sorted(set(model_names()) | set(PLANT_PACKAGES)))
        raise SimulationError(f"model {name!r}: must be one of {names}, or a plant object")


def _rows_of_models(models: list, n: int, rl: Realism, robot: bool) -> PlantSpec:
    """One ODE model per row of a batch."""
    if len(models) != n or not all(getattr(m, "engine_kind", None) == "kernel" for m in models):
        raise SimulationError(f"model: a list must hold one ODE model per row ({n})")
    if robot:
        raise SimulationError("model: the robot chain draws its plant per row (realism.mismatch); give one model")
    if len({m.extra for m in models}) != 1:
        raise SimulationError("model: the models of a list must be of one kind (paper or full)")
    if rl.mismatch is not None:
        raise SimulationError("realism.mismatch: not with one model per row (the rows already differ)")
    friction = rl.friction.as_tuple() if rl.friction else None
    QP = np.stack([m.params.as_array() for m in models])
    return PlantSpec(models[0].name, models[0].params, QP, float(models[0].extra), friction, None, None)


def _stepped(obj, given, params, rl: Realism, ids, n: int, dt: float, name: str, friction) -> PlantSpec:
    if n != 1:
        raise SimulationError(f"model {name!r}: a stepped engine runs one row at a time")
    if friction is not None:
        raise SimulationError("friction: only with the ODE models ('paper', 'full')")
    if rl.mismatch is not None:
        if not isinstance(given, str):
            raise SimulationError("realism.mismatch: with a plant object, build it with the drawn parameters "
                                  "yourself (realism.plant_params)")
        obj = get_model(given, rl.plant_params(params or Params.paper(), ids)[0])
    if hasattr(obj, "n_substeps"):
        obj.n_substeps(dt)     # a step the engine can take (raises naming it)
    return PlantSpec(name, getattr(obj, "params", None) or Params.paper(), None, 0.0, None, None, obj)


def resolve_plant(plant, params: Params | None, rl: Realism, ids: np.ndarray, dt: float) -> PlantSpec:
    """The plant ``plant`` (a name, a :class:`Plant`, a :class:`~mipctl.realism.FrictionPlant`
    around one, or a list of ODE models, one per row) for the rows ``ids`` under the realism
    ``rl``: its parameters drawn per row (``rl.mismatch``), the wheel friction, and — on the
    robot as built — the rotor inertia of the motors on the wheel axle."""
    n = len(ids)
    robot = rl.is_robot
    if isinstance(plant, str):
        obj = get_model(plant, params)
    else:
        if params is not None:
            raise SimulationError("params: give them to the model object, not both")
        obj = plant
    if isinstance(obj, (list, tuple)):
        return _rows_of_models(list(obj), n, rl, robot)
    friction = rl.friction.as_tuple() if rl.friction else None
    if isinstance(obj, FrictionPlant):
        if friction is not None:
            raise SimulationError("friction: both a FrictionPlant and realism.friction; give one")
        friction = obj.part.as_tuple()
        obj = obj.base
    kind = plant_kind(obj)
    name = getattr(obj, "name", type(obj).__name__)
    if robot and kind != "kernel":
        raise SimulationError(f"model {name!r}: the robot chain runs on the ODE models ('paper', 'full') only")
    if kind == "kernel":
        base = obj.params
        if robot:   # the plant the motors drive: the rotor inertia on the wheel axle
            base = rl.motors.motor.reflected_params(base)
        QP = np.stack([p.as_array(wheels=robot) for p in rl.plant_params(base, ids)])
        return PlantSpec(name, base, QP, float(obj.extra), friction, None, None)
    if kind == "stepped":
        return _stepped(obj, plant, params, rl, ids, n, dt, name, friction)
    if friction is not None:
        raise SimulationError("friction: only with the ODE models ('paper', 'full')")
    if rl.mismatch is not None:
        raise SimulationError("realism.mismatch: only with the ODE models ('paper', 'full')")
    return PlantSpec(name, getattr(obj, "params", None) or Params.paper(), None, 0.0, None, obj.derivative, None)
