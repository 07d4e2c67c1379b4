"""Dynamic models of the MIP: the paper's eq. (1)-(2) and the complete model.

State order (the paper's, everywhere): ``(x, y, θ, α, α̇, v, θ̇)``; torques ``(τ_r, τ_l)``.
Both models share one formula (:func:`mipctl._kernels.accelerations`); they differ only in
the two terms the paper's model omits, switched by ``extra``.  The complete model is derived
from first principles in :mod:`mipctl.derivation` and tested against it.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from . import _kernels as K
from ._kernels.realism import derivative
from .params import Params
from .errors import ModelError

__all__ = ["Model", "PaperModel", "FullModel", "STATE_NAMES", "TORQUE_NAMES", "get_model", "register_model",
           "ModelError", "state_derivative", "model_names"]

STATE_NAMES = ("x", "y", "theta", "alpha", "alpha_dot", "v", "theta_dot")
TORQUE_NAMES = ("tau_r", "tau_l")


def state_derivative(state, torque, P, extra: float) -> np.ndarray:
    """ẋ = f(x) + g1 τ_r + g2 τ_l of (1) (the kernel :func:`mipctl._kernels.realism.derivative`);
    ``P`` may be a (10,) parameter vector or (10, N) for one parameter set per row of a batch."""
    s = np.asarray(state, dtype=float)
    u = np.asarray(torque, dtype=float)
    d = derivative(*(s[..., i] for i in range(7)), u[..., 0], u[..., 1], P, extra)
    shape = np.broadcast_shapes(s.shape, u.shape[:-1] + (7,))
    return np.stack(np.broadcast_arrays(*d), axis=-1).reshape(shape)


class Model:
    """Base class of the ODE plants: ``ẋ = f(x) + g1(x) τ_r + g2(x) τ_l``.

    Parameters
    ----------
    params : Params or None
        The physical parameters (None: Table 2, :meth:`Params.paper`).
    """

    name: ClassVar[str] = "model"
    extra: ClassVar[float] = 0.0
    #: how the engine runs this plant (:mod:`mipctl.engine.plants`): the kernel's right-hand
    #: side, on every path (a subclass that overrides :meth:`derivative` is "vectorised")
    engine_kind: ClassVar[str] = "kernel"

    def __init_subclass__(cls, **kwargs) -> None:
        super().__init_subclass__(**kwargs)
        if "derivative" in vars(cls) and "engine_kind" not in vars(cls):
            cls.engine_kind = "vectorised"

    def __init__(self, params: Params | None = None) -> None:
        self.params = params if params is not None else Params.paper()
        self._P = self.params.as_array()

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.params!r})"

    def derivative(self, state: np.ndarray, torque: np.ndarray) -> np.ndarray:
        """State derivative, vectorised over leading batch dimensions.

        Parameters
        ----------
        state : array_like, shape (..., 7)
            ``(x, y, θ, α, α̇, v, θ̇)``.
        torque : array_like, shape (..., 2)
            ``(τ_r, τ_l)`` [N m].

        Returns
        -------
        ndarray, shape (..., 7)

        Examples
        --------
        >>> m = PaperModel()
        >>> m.derivative([0, 0, 0, 0, 0, 1.0, 0], [0, 0])[:3]
        array([1., 0., 0.])
        """
        return state_derivative(state, torque, self._P, self.extra)

    def energy(self, state: np.ndarray) -> np.ndarray:
        """Total mechanical energy [J]; conserved by both models at zero torque."""
        s = np.asarray(state, dtype=float)
        return K.energy(s[..., 3], s[..., 4], s[..., 5], s[..., 6], self._P)

    def linearize(self, theta: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """(A, B) of the model linearised about the upright equilibrium at rest with heading θ.

        Closed form (both models agree there: the terms that set them apart are quadratic in
        the velocities).  Tested against a finite-difference Jacobian of :meth:`derivative`.
        """
        p = self.params
        b2, b3, b4, b5, R, b, g = p.b2, p.b3, p.b4, p.b5, p.R, p.b, p.g
        T10 = b2 * b3 - b5**2
        A = np.zeros((7, 7))
        B = np.zeros((7, 2))
        A[0, 5] = np.cos(theta)
        A[1, 5] = np.sin(theta)
        A[2, 6] = 1.0
        A[3, 4] = 1.0
        A[4, 3] = b3 * b5 * g / T10
        A[5, 3] = -b5 * b5 * g / T10
        b_al = -(b3 + b5 / R) / T10  # dα̈/dτ for τ = τ_r + τ_l
        b_v = (b2 / R + b5) / T10    # dv̇/dτ
        b_th = b / (R * b4)          # dθ̈/d(τ_r − τ_l)
        B[4] = [b_al, b_al]
        B[5] = [b_v, b_v]
        B[6] = [b_th, -b_th]
        return A, B


class PaperModel(Model):
    """The paper's model, eq. (1)-(2) with (3): Pathak, Franch & Agrawal (2005).

    The g-vectors of (2) are garbled in the paper's text; they are read off the z-form of
    section 3 (see ``docs/transcription.md``)::

        g1 = (0, 0, 0, 0, −g5/(R T1), g6/(R T1),  b/(R T2))
        g2 = (0, 0, 0, 0, −g5/(R T1), g6/(R T1), −b/(R T2))

    Parameters
    ----------
    params : Params or None
        The physical parameters (None: Table 2).
    """

    name = "paper"
    extra = 0.0


class FullModel(Model):
    """The complete model: Kane's equations with rolling-without-slip and no side-slip on
    both wheels, motor torques between body and wheels (derived in :mod:`mipctl.derivation`).

    It adds to the paper's model the centripetal term ``b5 sinα θ̇²`` (forward equation)
    and the gyroscopic term ``b5 sinα v θ̇`` (yaw equation): see ``docs/model.md``.

    Parameters
    ----------
    params : Params or None
        The physical parameters (None: Table 2).
    """

    name = "full"
    extra = 1.0


_MODELS: dict[str, object] = {"paper": PaperModel, "full": FullModel}


def register_model(name: str, factory) -> None:
    """Register ``factory(params) -> plant`` under ``name`` (used by optional plants)."""
    _MODELS[name] = factory


def get_model(model, params: Params | None = None):
    """A plant from a registered name or a plant object.

    Parameters
    ----------
    model : str or object
        ``"paper"``, ``"full"``, a plant registered by an optional package (``"mujoco"`` once
        :mod:`mipctl.mujoco` is imported), or any object with ``derivative(state, torque)`` or
        ``step`` (returned as it is).
    params : Params or None
        The parameters of a named plant (None: Table 2).

    Returns
    -------
    object
        The plant.

    Raises
    ------
    ModelError
        An unknown name, or an object that is not a plant.
    """
    if not isinstance(model, str):
        if hasattr(model, "derivative") or hasattr(model, "step"):
            return model
        raise ModelError(f"model {model!r}: must be a name or a plant with derivative(state, torque)")
    if model in _MODELS:
        return _MODELS[model](params)
    raise ModelError(f"model {model!r}: must be one of {', '.join(model_names())}")


def model_names() -> list[str]:
    """The registered plant names."""
    return sorted(_MODELS)
