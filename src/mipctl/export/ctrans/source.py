"""Reading the kernel modules: their functions, their numeric constants and what they import.

The translator works on the source text (parsed with :mod:`ast`), never on the imported
modules, so this is the only place that knows where the kernels live.  A module-level value
counts as a constant only if it is a numeric constant expression (it is then inlined into the
C); constants imported from a sibling kernel module are resolved in dependency order.  Also
home of :class:`KernelSyntaxError` and of the small AST predicates every later stage needs.
"""

from __future__ import annotations

import ast
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from ...errors import KernelSyntaxError

__all__ = [
    "KERNEL_DIR",
    "KernelModule",
    "KernelSyntaxError",
    "const_eval",
    "is_docstring",
    "is_int_literal",
    "kernel_functions",
    "load_modules",
]

KERNEL_DIR = Path(__file__).resolve().parents[2] / "_kernels"


@dataclass
class KernelModule:
    """One kernel module as read from its source."""

    name: str
    constants: dict[str, Any] = field(default_factory=dict)
    functions: dict[str, ast.FunctionDef] = field(default_factory=dict)
    imports: dict[str, tuple[str, str]] = field(default_factory=dict)


def const_eval(node: ast.AST, env: dict[str, Any], where: str):
    """Value of a module-level constant expression (literals, arithmetic, ``np.pi``)."""
    if isinstance(node, ast.Constant) and isinstance(node.value, (int, float)) and not isinstance(node.value, bool):
        return node.value
    if isinstance(node, ast.Name) and node.id in env:
        return env[node.id]
    if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id == "np" \
            and node.attr == "pi":
        return math.pi
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        v = const_eval(node.operand, env, where)
        return -v if isinstance(node.op, ast.USub) else v
    if isinstance(node, ast.BinOp) and type(node.op) in (ast.Add, ast.Sub, ast.Mult, ast.Div, ast.Pow):
        a = const_eval(node.left, env, where)
        b = const_eval(node.right, env, where)
        return {ast.Add: a + b, ast.Sub: a - b, ast.Mult: a * b,
                ast.Div: a / b if b else math.nan, ast.Pow: a ** b}[type(node.op)]
    raise KernelSyntaxError(f"{where}: module-level value must be a numeric constant expression")


def _module_constants(m: KernelModule, node: ast.Assign, where: str, given: dict[str, Any]) -> None:
    """Record ``NAME = expr`` and ``(A, B, ...) = (expr, expr, ...)`` numeric constants (a name in
    ``given`` takes that value instead, and the constants after it follow).  Other module-level
    values (tables for the Python side) are no constants: a kernel that reads one is refused
    when it is translated."""
    tgt, val = node.targets[0], node.value
    pairs = []
    if isinstance(tgt, ast.Name):
        pairs = [(tgt.id, val)]
    elif isinstance(tgt, ast.Tuple) and isinstance(val, ast.Tuple) and len(tgt.elts) == len(val.elts):
        pairs = [(t.id, v) for t, v in zip(tgt.elts, val.elts) if isinstance(t, ast.Name)]
    for nm, v in pairs:
        if nm in given:
            m.constants[nm] = given[nm]
            continue
        try:
            m.constants[nm] = const_eval(v, m.constants, where)
        except KernelSyntaxError:
            m.constants.pop(nm, None)


def load_modules(kernel_dir: Path = KERNEL_DIR,
                 constants: dict[str, dict[str, float]] | None = None) -> dict[str, KernelModule]:
    """Every kernel module of ``kernel_dir`` (name -> :class:`KernelModule`); ``constants``
    (module -> name -> value) replaces module constants for this translation (e.g.
    ``{"fix": {"NR": 16}}``: the pose filter's ring of 16 samples, and ``NFZ`` with it)."""
    given = constants or {}
    mods: dict[str, KernelModule] = {}
    trees = {p.stem: ast.parse(p.read_text(), str(p)) for p in sorted(kernel_dir.glob("*.py"))
             if p.stem != "__init__"}
    pending = list(trees)
    # constants may be imported from sibling modules: resolve in dependency order
    for _ in range(len(pending) + 1):
        for name in list(pending):
            tree = trees[name]
            m = KernelModule(name)
            ready = True
            for node in tree.body:
                if isinstance(node, ast.ImportFrom) and node.level == 1:
                    for alias in node.names:
                        m.imports[alias.asname or alias.name] = (node.module, alias.name)
            for local, (src, nm) in m.imports.items():
                if src not in trees:
                    raise KernelSyntaxError(f"{name}: imports from {src!r}, not a kernel module")
                if src in pending and src != name:
                    ready = False
            if not ready:
                continue
            for local, (src, nm) in m.imports.items():
                if nm in mods[src].constants:
                    m.constants[local] = mods[src].constants[nm]
            for node in tree.body:
                if isinstance(node, ast.FunctionDef):
                    m.functions[node.name] = node
                elif isinstance(node, ast.Assign) and len(node.targets) == 1:
                    _module_constants(m, node, f"{name} line {node.lineno}", given.get(name, {}))
            mods[name] = m
            pending.remove(name)
    if pending:
        raise KernelSyntaxError(f"kernel modules {pending}: circular imports")
    for mod, names in given.items():
        for nm in names:
            if mod not in mods or nm not in mods[mod].constants:
                raise KernelSyntaxError(f"constants: {mod}.{nm} is not a constant of the kernel modules")
    return mods


def kernel_functions(kernel_dir: Path = KERNEL_DIR) -> dict[str, list[str]]:
    """Names of the functions of every kernel module (module -> names)."""
    return {k: list(m.functions) for k, m in load_modules(kernel_dir).items()}


def is_docstring(st: ast.stmt) -> bool:
    """Whether ``st`` is a docstring (a bare string statement), which is not translated."""
    return isinstance(st, ast.Expr) and isinstance(st.value, ast.Constant) and isinstance(st.value.value, str)


def is_int_literal(node: ast.AST) -> bool:
    """Whether ``node`` is an integer literal (``True``/``False`` are not)."""
    return isinstance(node, ast.Constant) and isinstance(node.value, int) and not isinstance(node.value, bool)
