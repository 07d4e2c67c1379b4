"""Pruning the branches decided at translation time (configuration scalars known in advance).

A parameter named in ``fixed`` (e.g. the law selector ``law``) is a constant of the
translation: an ``if`` that compares it with a constant keeps only the branch it selects, so
the C holds only the chosen law.  Analysis and emission both walk the function through
:class:`Branches`, so a pruned branch is neither checked nor emitted, and its callees are not
translated at all.
"""

from __future__ import annotations

import ast
from collections.abc import Iterator

from .kinds import FunctionInfo
from .source import KernelModule

__all__ = ["Branches"]


class Branches:
    """The live statements of kernel functions under the fixed configuration ``fixed``."""

    def __init__(self, fixed: dict[str, float], mods: dict[str, KernelModule]) -> None:
        self.fixed = fixed
        self.mods = mods

    def _static(self, info: FunctionInfo, test: ast.AST) -> bool | None:
        """The value of an ``if`` test on a fixed configuration scalar, or None."""
        if not (isinstance(test, ast.Compare) and len(test.ops) == 1 and isinstance(test.ops[0], (ast.Eq, ast.NotEq))
                and isinstance(test.left, ast.Name) and test.left.id in self.fixed and test.left.id in info.params):
            return None
        rhs = test.comparators[0]
        if isinstance(rhs, ast.Constant) and isinstance(rhs.value, (int, float)):
            val = rhs.value
        elif isinstance(rhs, ast.Name) and rhs.id in self.mods[info.module].constants:
            val = self.mods[info.module].constants[rhs.id]
        else:
            return None
        eq = float(self.fixed[test.left.id]) == float(val)
        return eq if isinstance(test.ops[0], ast.Eq) else not eq

    def live(self, info: FunctionInfo, body: list[ast.stmt]) -> list[ast.stmt]:
        """``body`` with every ``if`` on a fixed scalar replaced by the branch it takes."""
        out: list[ast.stmt] = []
        for st in body:
            v = self._static(info, st.test) if isinstance(st, ast.If) else None
            if v is None:
                out.append(st)
            else:
                out += self.live(info, st.body if v else st.orelse)
        return out

    def walk(self, info: FunctionInfo, body: list[ast.stmt]) -> Iterator[ast.AST]:
        """Every node of ``body`` that is translated (``ast.walk`` without pruned branches)."""
        for st in self.live(info, body):
            if isinstance(st, (ast.If, ast.For)):
                yield st
                for part in ((st.test,) if isinstance(st, ast.If) else (st.target, st.iter)):
                    yield from ast.walk(part)
                yield from self.walk(info, st.body)
                yield from self.walk(info, st.orelse)
            else:
                yield from ast.walk(st)
