"""C expressions from kernel expressions, with the exact grouping of the Python source.

Every operation keeps its operands: ``a + b + c`` stays ``a + b + c`` (C and Python evaluate it
alike) and parentheses are added only where C's precedence would regroup.  Literals are
floating literals of the precision (``0.5f`` in float mode), so C never divides integers;
module constants are inlined; ``np.where`` becomes ``?:``, ``&``/``|``/``~`` of comparisons
``&&``/``||``/``!``, ``x ** 2`` ``x * x``.  Indices (``index=True``) are integer expressions.
"""

from __future__ import annotations

import ast
import math

from .analysis import Analyser
from .csyntax import ARITH, CMP, HELPERS, MATH, PREC, PRIMARY, cname
from .kinds import VEC, FunctionInfo
from .source import KernelSyntaxError

__all__ = ["CExpressions"]


class CExpressions:
    """Writes the C of kernel expressions in ``precision`` (``float`` or ``double``)."""

    def __init__(self, analyser: Analyser, precision: str) -> None:
        self.analyser = analyser
        self.T = precision
        self.sfx = "f" if precision == "float" else ""

    def lit(self, v: float) -> str:
        """The C floating literal of ``v`` (finite values only)."""
        if not math.isfinite(v):
            raise KernelSyntaxError(f"constant {v!r}: must be finite")
        s = repr(float(v))
        return s + self.sfx

    def expr(self, info: FunctionInfo, node: ast.AST, index: bool = False) -> tuple[str, int]:
        """C code of an expression and its precedence."""
        if isinstance(node, ast.Constant):
            if index:
                return str(int(node.value)), PRIMARY
            return self.lit(node.value), PRIMARY
        if isinstance(node, ast.Name):
            consts = self.analyser.mods[info.module].constants
            if node.id not in info.local_kinds and node.id not in info.param_kinds and node.id in consts:
                v = consts[node.id]
                if index:
                    return str(int(v)), PRIMARY
                return self.lit(v), PRIMARY
            return cname(node.id), PRIMARY
        if isinstance(node, ast.Attribute):
            return self.lit(math.pi), PRIMARY
        if isinstance(node, ast.BinOp):
            if isinstance(node.op, (ast.BitAnd, ast.BitOr)):
                op, p = ("&&", 5) if isinstance(node.op, ast.BitAnd) else ("||", 4)
                return f"{self.wrap(info, node.left, p, index)} {op} {self.wrap(info, node.right, p + 1, index)}", p
            if isinstance(node.op, ast.Pow):
                return self._pow(info, node, index)
            p = PREC[type(node.op)]
            op = ARITH[type(node.op)]
            return f"{self.wrap(info, node.left, p, index)} {op} {self.wrap(info, node.right, p + 1, index)}", p
        if isinstance(node, ast.UnaryOp):
            if isinstance(node.op, ast.Invert):
                return "!" + self.wrap(info, node.operand, 14, index), 14
            inner = self.wrap(info, node.operand, 14, index)
            if isinstance(node.op, ast.UAdd):
                return inner, 14
            if inner.startswith("-"):
                inner = f"({inner})"
            return "-" + inner, 14
        if isinstance(node, ast.Compare):
            op, p = CMP[type(node.ops[0])]
            return f"{self.wrap(info, node.left, p + 1)} {op} {self.wrap(info, node.comparators[0], p + 1)}", p
        if isinstance(node, ast.Call):
            f = node.func
            if isinstance(f, ast.Attribute):
                args = [self.expr(info, x)[0] for x in node.args]
                if f.attr == "where":
                    c = self.wrap(info, node.args[0], 4)
                    a = self.wrap(info, node.args[1], 4)
                    b = self.wrap(info, node.args[2], 3)
                    return f"{c} ? {a} : {b}", 3
                if f.attr == "isfinite":
                    return f"isfinite({args[0]})", PRIMARY
                if f.attr in HELPERS:
                    return f"{HELPERS[f.attr]}({', '.join(args)})", PRIMARY
                return f"{MATH[f.attr]}{self.sfx}({', '.join(args)})", PRIMARY
            callee = self.analyser.callee(info, f.id)
            return f"{callee.cname}({', '.join(self.args(info, callee, node))})", PRIMARY
        if isinstance(node, ast.Subscript):
            return f"{cname(node.value.id)}[{self.expr(info, node.slice, index=True)[0]}]", PRIMARY
        raise KernelSyntaxError(f"{info.module}.{info.name}: cannot translate {type(node).__name__}")

    def wrap(self, info, node, need: int, index: bool = False) -> str:
        """C code of ``node``, parenthesised if it binds less tightly than precedence ``need``."""
        code, p = self.expr(info, node, index)
        return code if p >= need else f"({code})"

    def _pow(self, info, node, index):
        exp = node.right
        base = self.wrap(info, node.left, 13)
        if isinstance(exp, ast.Constant) and exp.value == 2:
            return f"{base} * {base}", 13
        return f"pow{self.sfx}({self.expr(info, node.left)[0]}, {self.expr(info, exp)[0]})", PRIMARY

    def args(self, info: FunctionInfo, callee: FunctionInfo, call: ast.Call) -> list[str]:
        """C arguments of a call of ``callee``: vectors by name, scalars as expressions."""
        out = []
        for arg, p in zip(call.args, callee.params):
            if callee.param_kinds[p] == VEC:
                out.append(cname(arg.id))
            else:
                out.append(self.expr(info, arg)[0])
        return out
