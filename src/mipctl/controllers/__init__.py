"""Controllers.  Each one maps ``(t, state) -> (τ_r, τ_l)`` and never knows its plant."""

from .base import Controller, ControllerError, ControllerLike, GoalFrame, HeldTorque
from .paper import STAGES, PaperController, PaperGains

__all__ = ["Controller", "ControllerError", "ControllerLike", "GoalFrame", "HeldTorque", "PaperController",
           "PaperGains", "STAGES", "get_controller", "register_controller", "controller_names",
           "check_controller_name", "RLController"]

_REGISTRY: dict[str, object] = {}
#: modules of the built-in controllers that register themselves on import
_BUILT_IN = ("posture", "lqr", "pathak", "lqr_basic", "pathak_basic", "nmpc", "track", "rl")


def register_controller(name: str, factory) -> None:
    """Register ``factory(params=..., goal=..., **options) -> Controller`` under ``name``."""
    _REGISTRY[name] = factory


def _load_built_in() -> None:
    import importlib

    for mod in _BUILT_IN:
        importlib.import_module(f"{__name__}.{mod}")


def controller_names() -> list[str]:
    """Names :func:`get_controller` accepts."""
    _load_built_in()
    return ["paper", *sorted(_REGISTRY)]


def check_controller_name(name: str) -> None:
    """Raise :class:`ControllerError` unless :func:`get_controller` knows ``name``."""
    if name == "paper":
        return
    if name not in _REGISTRY:
        _load_built_in()
    if name not in _REGISTRY:
        raise ControllerError(f"controller {name!r}: must be one of {', '.join(controller_names())}")


def get_controller(name: str, **options):
    """Build a controller by name.

    Parameters
    ----------
    name : str
        ``"paper"`` or a registered controller (:func:`controller_names`).
    **options
        The controller's keywords (``params``, ``goal``, ``gains``, ...; each checked by it).

    Returns
    -------
    Controller
        The controller.

    Raises
    ------
    ControllerError
        An unknown name, or options the controller refuses.

    Examples
    --------
    >>> get_controller("posture").name
    'posture'
    """
    check_controller_name(name)
    if name == "paper":
        return PaperController(**options)
    return _REGISTRY[name](**options)


def __getattr__(name: str):
    """:class:`~mipctl.controllers.rl.RLController` (the learned policy), imported on first use."""
    if name == "RLController":
        from .rl import RLController

        return RLController
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
