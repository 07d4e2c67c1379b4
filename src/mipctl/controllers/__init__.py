"""Controllers.  Each one maps ``(t, state) -> (τ_r, τ_l)`` and never knows its plant."""

from .base import Controller, ControllerLike, GoalFrame
from .paper import STAGES, PaperController, PaperGains

__all__ = ["Controller", "ControllerLike", "GoalFrame", "PaperController", "PaperGains", "STAGES",
           "get_controller", "register_controller"]

_REGISTRY: dict[str, object] = {}


def register_controller(name: str, factory) -> None:
    """Register ``factory(params=..., goal=..., **options) -> Controller`` under ``name``."""
    _REGISTRY[name] = factory


def get_controller(name: str, **options):
    """Build a controller by name (``"paper"`` and every registered one)."""
    if name == "paper":
        return PaperController(**options)
    if name not in _REGISTRY:
        _load_plugins()
    if name not in _REGISTRY:
        raise ValueError(f"controller {name!r}: must be one of {sorted(['paper', *_REGISTRY])}")
    return _REGISTRY[name](**options)


def _load_plugins() -> None:
    """Import the optional controller modules that register themselves."""
    import importlib

    for mod in ("posture", "lqr", "pathak", "nmpc", "track"):
        try:
            importlib.import_module(f"{__name__}.{mod}")
        except ImportError:
            pass
