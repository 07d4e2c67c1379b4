"""The one check of a frozen dataclass's numeric fields (parameters, gains, tunings, parts).

:func:`check_fields` validates every field of ``obj`` by one rule — finite, and > 0 unless
it is listed as free or as allowed to be 0, an integer where listed, a vector of k finite
numbers where listed — normalises it (float, int, tuple of floats) and raises the caller's
error type with one line naming ``prefix.field``, its value and the rule.

>>> from dataclasses import dataclass
>>> from mipctl.errors import ParamsError
>>> @dataclass(frozen=True)
... class Gains:
...     k: float = 1.0
...     d: float = 0.0
...     n: int = 3
...     def __post_init__(self):
...         check_fields(self, "demo", ParamsError, zero_ok=("d",), integers=("n",))
>>> Gains(k=2).k, Gains(n=4.0).n
(2.0, 4)
>>> Gains(k=0.0)
Traceback (most recent call last):
...
mipctl.errors.ParamsError: demo.k = 0.0: must be finite and > 0
"""

from __future__ import annotations

import math
from dataclasses import fields
from typing import Any, Iterable, Mapping

import numpy as np

from .errors import MipctlError

__all__ = ["check_fields", "number"]


def _shown(val: Any) -> str:
    text = repr(val)
    return text if len(text) <= 40 else text[:37] + "..."


def number(where: str, val: Any, error: type[MipctlError], rule: str = "> 0") -> float:
    """``val`` as a float that is finite and obeys ``rule`` ("> 0", ">= 0" or "any"), else
    ``error`` naming ``where``."""
    if isinstance(val, (bool, np.bool_)):
        raise error(f"{where} = {_shown(val)}: must be a number, not a boolean")
    try:
        fval = float(val)
    except (TypeError, ValueError):
        raise error(f"{where} = {_shown(val)}: must be a number") from None
    except OverflowError:
        fval = math.inf
    if rule == "any":
        if not math.isfinite(fval):
            raise error(f"{where} = {_shown(val)}: must be finite")
    elif not math.isfinite(fval) or fval < 0.0 or (fval == 0.0 and rule == "> 0"):
        raise error(f"{where} = {_shown(val)}: must be finite and {rule}")
    return fval


def check_fields(obj: Any, prefix: str, error: type[MipctlError], *, zero_ok: Iterable[str] = (),
                 free: Iterable[str] = (), integers: Iterable[str] = (), vectors: Mapping[str, int] | None = None,
                 skip: Iterable[str] = (), ranges: Mapping[str, tuple[float, float]] | None = None) -> None:
    """Validate and normalise the fields of the frozen dataclass ``obj`` (in place).

    Parameters
    ----------
    obj : a frozen dataclass instance (its fields are set with ``object.__setattr__``)
    prefix : how messages name it (``"motor"`` gives ``motor.resistance = ...``; "" none)
    error : the error type to raise (a :class:`~mipctl.MipctlError`)
    zero_ok : fields that must be >= 0 (the others > 0)
    free : fields that may take any finite value
    integers : fields that must be whole numbers (>= 0, or > 0 unless in ``zero_ok``)
    vectors : field -> length: fields that are that many finite numbers (a tuple)
    skip : fields left to the caller (strings, choices); a field whose default is None may
        stay None
    ranges : field -> (low, high): fields that must lie in [low, high] as well
    """
    zero_ok, free, integers, skip = set(zero_ok), set(free), set(integers), set(skip)
    vectors = dict(vectors or {})
    ranges = dict(ranges or {})
    for f in fields(obj):
        name = f.name
        val = getattr(obj, name)
        if name in skip or (val is None and f.default is None):   # (an optional field left unset)
            continue
        where = f"{prefix}.{name}" if prefix else name
        if name in vectors:
            k = vectors[name]
            try:
                vec = tuple(float(v) for v in val)
            except (TypeError, ValueError):
                raise error(f"{where} = {_shown(val)}: must be {k} numbers") from None
            if len(vec) != k or not all(math.isfinite(v) for v in vec):
                raise error(f"{where} = {_shown(val)}: must be {k} finite numbers")
            object.__setattr__(obj, name, vec)
            continue
        rule = "any" if name in free else (">= 0" if name in zero_ok else "> 0")
        fval = number(where, val, error, rule)
        if name in integers:
            if fval != int(fval):
                raise error(f"{where} = {_shown(val)}: must be an integer")
            object.__setattr__(obj, name, int(fval))
        else:
            object.__setattr__(obj, name, fval)
        if name in ranges and not ranges[name][0] <= fval <= ranges[name][1]:
            raise error(f"{where} = {_shown(val)}: must be within [{ranges[name][0]}, {ranges[name][1]}]")
