"""What the analysis learns about a kernel function, and the kinds of its values.

A kind is what a C declaration needs to know of a value: ``T`` (a floating scalar, ``float`` or
``double``), ``INT`` (an index: loop variables and integer constants), ``BOOL`` (a comparison),
``VEC`` (a parameter vector, ``const T *``) or ``("array", n)`` (a list local of ``n``
scalars on the stack).  :class:`FunctionInfo` is written by :mod:`.analysis` and read by the
emitters, which never infer anything themselves.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass, field
from typing import Any

__all__ = ["BOOL", "INT", "VEC", "FunctionInfo", "T"]

T, INT, BOOL, VEC = "T", "int", "bool", "vec"


@dataclass
class FunctionInfo:
    """Signature and locals of one kernel function, as translated."""

    module: str
    name: str
    node: ast.FunctionDef
    cname: str
    params: list[str]
    param_kinds: dict[str, str]
    outputs: list[Any] = field(default_factory=list)   # T, or ("array", n)
    scalar_return: bool = False
    local_kinds: dict[str, Any] = field(default_factory=dict)
    callees: list[tuple[str, str]] = field(default_factory=list)
    outp: str = "o"   # name stem of the output pointers (o0, o1, ...), unique in the function
