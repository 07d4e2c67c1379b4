"""The playground's messages (page → server): each checked whole before it acts (:func:`parse`).

A message is one JSON object of at most :data:`MAX_BYTES` bytes with a ``"type"`` and that
type's fields (:data:`MESSAGES`), no other; numbers are JSON numbers (not strings, not
booleans), finite and within their range.  A refused message raises one
:class:`~mipctl.errors.PlaygroundError` naming the field and the rule (the server answers it
with an error frame; the session goes on).  docs/playground.md lists the protocol.
"""

from __future__ import annotations

import json
import math
from typing import Any

from ..errors import PlaygroundError

__all__ = ["MAX_BYTES", "RATE", "CONTROLLERS", "REALISMS", "MESSAGES", "parse", "check_number"]

#: the longest message [bytes] (UTF-8)
MAX_BYTES = 4096
#: the most messages a session takes in one second
RATE = 100
#: the controllers a session runs (the built-in laws with goal slots; "plan" is not live:
#: its tracker runs on the NumPy path, several times slower than real time)
CONTROLLERS = ("paper", "posture", "lqr", "pathak")
#: the realisms: the ideal loop, Realism() (``"default"``), the robot as built with its EKF
REALISMS = ("ideal", "default", "robot")
#: the bound of a position [m] (goals, x0)
POS_BOUND = 100.0

# type -> {field: (kind, required, range)}; kinds: num, str, bool, gains, state, obj
MESSAGES: dict[str, dict[str, tuple]] = {
    "hello": {"config": ("obj", False, None)},
    "set_goal": {"x": ("num", True, POS_BOUND), "y": ("num", True, POS_BOUND), "theta": ("num", False, 100.0)},
    "push": {"impulse": ("num", True, 50.0), "yaw": ("num", False, 10.0)},
    "set_controller": {"name": ("str", True, CONTROLLERS)},
    "set_realism": {"name": ("str", True, REALISMS)},
    "set_gains": {"gains": ("gains", True, None)},
    "reset": {"x0": ("state", False, None)},
    "pause": {},
    "resume": {},
    "step": {"ms": ("num", False, (1.0, 1000.0))},
    "speed": {"value": ("num", True, (0.25, 4.0))},
    "download": {"format": ("str", True, ("csv", "npz"))},
}
#: the fields of a hello's configuration (the page's URL): each as the message that sets it
CONFIG = {"controller": ("str", False, CONTROLLERS), "realism": ("str", False, REALISMS),
          "goal": ("state3", False, None), "x0": ("state", False, None), "speed": ("num", False, (0.25, 4.0)),
          "gains": ("gains", False, None), "paused": ("bool", False, None)}


def check_number(value: Any, field: str, bound) -> float:
    """A JSON number (not a boolean), finite, with |value| ≤ ``bound`` or in ``bound`` = (lo, hi)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise PlaygroundError(field, f"must be a number, got {json.dumps(value)[:40]}")
    try:
        v = float(value)
    except OverflowError:   # an integer beyond the floats
        v = math.inf
    if not math.isfinite(v):
        raise PlaygroundError(field, "must be finite")
    if isinstance(bound, tuple):
        if not bound[0] <= v <= bound[1]:
            raise PlaygroundError(field, f"must be in [{bound[0]:g}, {bound[1]:g}], got {v:g}")
    elif bound is not None and abs(v) > bound:
        raise PlaygroundError(field, f"must be at most {bound:g} in magnitude, got {v:g}")
    return v


def _numbers(value: Any, field: str, n: int, bounds) -> list[float]:
    if not isinstance(value, list) or len(value) != n:
        raise PlaygroundError(field, f"must be a list of {n} numbers")
    return [check_number(v, f"{field}[{i}]", bounds[i]) for i, v in enumerate(value)]


def _value(kind: str, value: Any, field: str, rng) -> Any:
    if kind == "num":
        return check_number(value, field, rng)
    if kind == "str":
        if not isinstance(value, str) or value not in rng:
            raise PlaygroundError(field, f"must be one of {', '.join(rng)}, got {json.dumps(value)[:40]}")
        return value
    if kind == "bool":
        if not isinstance(value, bool):
            raise PlaygroundError(field, "must be true or false")
        return value
    if kind == "state":   # x, y, θ, α, α̇, v, θ̇ (|α| < π/2: the model is singular there)
        s = _numbers(value, field, 7, (POS_BOUND, POS_BOUND, 100.0, (-1.5, 1.5), 50.0, 10.0, 50.0))
        return s
    if kind == "state3":
        return _numbers(value, field, 3, (POS_BOUND, POS_BOUND, 100.0))
    if kind == "gains":
        if not isinstance(value, dict) or not value or len(value) > 32:
            raise PlaygroundError(field, "must be an object of 1 to 32 gains {name: number}")
        for k in value:
            if not isinstance(k, str) or not k.isidentifier() or len(k) > 32:
                raise PlaygroundError(f"{field}", f"{json.dumps(k)[:40]} is not a gain name")
        return {k: check_number(v, f"{field}.{k}", 1e6) for k, v in value.items()}
    if kind == "obj":
        if not isinstance(value, dict):
            raise PlaygroundError(field, "must be an object")
        return _fields(value, CONFIG, field + ".")
    raise AssertionError(kind)


def _fields(msg: dict, spec: dict, prefix: str) -> dict:
    for key in msg:
        if key not in spec and not (prefix == "" and key == "type"):
            known = ", ".join(spec) or "none"
            raise PlaygroundError(f"{prefix}{key}", f"unknown field (fields: {known})")
    out = {}
    for key, (kind, required, rng) in spec.items():
        if key not in msg:
            if required:
                raise PlaygroundError(f"{prefix}{key}", "missing")
            continue
        out[key] = _value(kind, msg[key], f"{prefix}{key}", rng)
    return out


def parse(text: Any) -> tuple[str, dict]:
    """The message ``text`` (a str) as (type, its checked fields); raises
    :class:`~mipctl.errors.PlaygroundError` naming the field and the rule."""
    if not isinstance(text, str):
        raise PlaygroundError("message", "must be a JSON text message (not binary)")
    if len(text.encode("utf-8", "surrogatepass")) > MAX_BYTES:
        raise PlaygroundError("message", f"must be at most {MAX_BYTES} bytes")
    try:
        msg = json.loads(text, parse_constant=_no_constant)
    except ValueError as exc:
        if isinstance(exc, PlaygroundError):
            raise
        raise PlaygroundError("message", f"not JSON ({str(exc)[:60]})") from None
    except RecursionError:
        raise PlaygroundError("message", "nested too deep") from None
    if not isinstance(msg, dict):
        raise PlaygroundError("message", "must be a JSON object with a \"type\"")
    kind = msg.get("type")
    if not isinstance(kind, str) or kind not in MESSAGES:
        raise PlaygroundError("type", f"must be one of {', '.join(MESSAGES)}, got {json.dumps(kind)[:40]}")
    return kind, _fields(msg, MESSAGES[kind], "")


def _no_constant(name: str):
    raise PlaygroundError("message", f"{name} is not a JSON number")
