"""C functions from kernel functions: statements, declarations, signatures and helpers.

Each kernel function becomes one ``static`` C function with the kernel's names and
statements: a scalar result is returned, several results (or a list) are written through
output pointers ``o0, o1, ...``; list locals are stack arrays, except a list the function returns,
which is its output array itself (``T *V = o0;``: the result is written where the caller wants it,
not built on the stack and copied; a call whose result goes into a list it also reads goes through
temporaries ``t0_, t1_, ...``, so no output ever aliases an input); a local first assigned inside a
loop or a branch is declared (zeroed) at the top, any other where it is first assigned;
parameters and results that are not used are cast to ``void`` so the C compiles with
``-Wall -Wextra -Werror``.  Branches on fixed configuration scalars are already pruned.
"""

from __future__ import annotations

import ast
from typing import Any

from .analysis import Analyser
from .cexpr import CExpressions
from .csyntax import ARITH, PREC, cname
from .kinds import BOOL, INT, VEC, FunctionInfo, T
from .source import is_docstring

__all__ = ["CFunctions"]


class CFunctions:
    """Writes the C functions of analysed kernel functions (expressions by ``ex``)."""

    def __init__(self, analyser: Analyser, ex: CExpressions) -> None:
        self.analyser = analyser
        self.branches = analyser.branches
        self.ex = ex
        self._used: set[str] = set()
        self._alias: dict[str, str] = {}

    def _call_into(self, info: FunctionInfo, call: ast.Call, targets: list[str], kinds: list[Any] | None) -> str:
        """A statement calling a multi-result kernel with its results written to ``targets``
        (names of locals, whose address is taken for scalars; ``kinds=None``: pointers already)."""
        callee = self.analyser.callee(info, call.func.id)
        if kinds is None:
            outs = list(targets)
        else:
            outs = [t if isinstance(k, tuple) else f"&{t}" for t, k in zip(targets, kinds)]
        return f"{callee.cname}({', '.join(self.ex.args(info, callee, call) + outs)});"

    def _call_stmt(self, info: FunctionInfo, call: ast.Call, targets: list[str], kinds: list[Any],
                   lists: set[str], ind: str) -> list[str]:
        """:meth:`_call_into`, through temporaries when a result goes into one of the list locals
        ``lists`` that the call also reads: the callee writes its outputs as it goes, so an
        output must not be one of its inputs."""
        callee = self.analyser.callee(info, call.func.id)
        read = {cname(a.id) for a, p in zip(call.args, callee.params) if callee.param_kinds[p] == VEC}
        if not read & {cname(n) for n in lists}:
            return [ind + self._call_into(info, call, targets, kinds)]
        tmp = [f"t{i}_" for i in range(len(targets))]
        lines = [f"{ind}{{"] + [f"{ind}    {self.ex.T} {t}{f'[{k[1]}]' if isinstance(k, tuple) else ''};"
                                for t, k in zip(tmp, kinds)]
        lines.append(f"{ind}    {self._call_into(info, call, tmp, kinds)}")
        for t, k, tgt in zip(tmp, kinds, targets):
            lines.append(f"{ind}    for (int k_ = 0; k_ < {k[1]}; ++k_) {tgt}[k_] = {t}[k_];" if isinstance(k, tuple)
                         else f"{ind}    {tgt} = {t};")
        return lines + [f"{ind}}}"]

    def _decl(self, info: FunctionInfo, name: str, init: str | None = None) -> str:
        """Declaration of local ``name`` (with initialiser ``init``; zero without); a returned
        list is a pointer to its output (filled by the statements that assign it)."""
        kind = info.local_kinds[name]
        c = cname(name)
        if name in self._alias:
            return f"{self.ex.T} *{c} = {self._alias[name]};"
        if isinstance(kind, tuple):
            return f"{self.ex.T} {c}[{kind[1]}] = {init or '{0}'};"
        ty = "int" if kind in (INT, BOOL) else self.ex.T
        return f"{ty} {c} = {init or '0'};"

    def _assign(self, info: FunctionInfo, tgt: ast.Name, val: ast.AST, first: bool, ind: str) -> list[str]:
        """C statements of ``name = value`` (``first``: its declaration goes here)."""
        lines: list[str] = []
        name = cname(tgt.id)
        kind = info.local_kinds[tgt.id]
        if isinstance(val, (ast.List, ast.Tuple)):
            elts = [self.ex.expr(info, e)[0] for e in val.elts]
            if first and tgt.id not in self._alias:
                lines.append(ind + self._decl(info, tgt.id, "{" + ", ".join(elts) + "}"))
            else:
                if first:
                    lines.append(ind + self._decl(info, tgt.id))
                lines += [f"{ind}{name}[{i}] = {e};" for i, e in enumerate(elts)]
        elif isinstance(val, ast.BinOp) and isinstance(val.left, ast.List):
            n = self.analyser.const_int(info, val.right)
            fill = self.ex.expr(info, val.left.elts[0])[0]
            zero = fill in ("0", "0.0", "0.0f")
            if first:
                lines.append(ind + self._decl(info, tgt.id))
            if not (first and zero and tgt.id not in self._alias):
                lines.append(f"{ind}for (int k_ = 0; k_ < {n}; ++k_) {name}[k_] = {fill};")
        elif isinstance(kind, tuple):
            if first:
                lines.append(ind + self._decl(info, tgt.id))
            callee = self.analyser.callee(info, val.func.id)
            if len(callee.outputs) == 1 and isinstance(callee.outputs[0], tuple):
                lines += self._call_stmt(info, val, [name], callee.outputs, {tgt.id}, ind)
            else:
                lines += self._call_stmt(info, val, [f"{name}[{i}]" for i in range(kind[1])],
                                         [T] * kind[1], {tgt.id}, ind)
        else:
            code = self.ex.expr(info, val, index=kind == INT)[0]
            lines.append(ind + (self._decl(info, tgt.id, code) if first else f"{name} = {code};"))
        return lines

    def _stmts(self, info: FunctionInfo, body: list[ast.stmt], ind: str, declared: set[str]) -> list[str]:
        """C statements of ``body``.  Locals not in ``declared`` are declared where first
        assigned when that is at the top level of the function (else they were hoisted)."""
        top = ind == "    "
        lines: list[str] = []

        def new(name: str) -> bool:
            if top and name not in declared:
                declared.add(name)
                return True
            return False

        for st in self.branches.live(info, body):
            if is_docstring(st) or isinstance(st, ast.Pass):
                continue
            if isinstance(st, ast.Return):
                lines += self._return(info, st.value, ind)
            elif isinstance(st, ast.Assign):
                tgt, val = st.targets[0], st.value
                if isinstance(tgt, ast.Tuple):
                    names = [e.id for e in tgt.elts]
                    lines += [ind + self._decl(info, n) for n in names if new(n)]
                    kinds = [info.local_kinds[n] for n in names]
                    lists = {n for n, k in zip(names, kinds) if isinstance(k, tuple)}
                    lines += self._call_stmt(info, val, [cname(n) for n in names], kinds, lists, ind)
                    idle = [n for n in names if n not in self._used]
                    if idle:  # results of the call that are not needed
                        lines.append(ind + " ".join(f"(void){cname(n)};" for n in idle))
                elif isinstance(tgt, ast.Subscript):
                    lines.append(f"{ind}{self.ex.expr(info, tgt)[0]} = {self.ex.expr(info, val)[0]};")
                else:
                    lines += self._assign(info, tgt, val, new(tgt.id), ind)
            elif isinstance(st, ast.AugAssign):
                op = ARITH[type(st.op)]
                tgt = self.ex.expr(info, st.target)[0]
                lines.append(f"{ind}{tgt} = {tgt} {op} {self.ex.wrap(info, st.value, PREC[type(st.op)] + 1)};")
            elif isinstance(st, ast.For):
                args = st.iter.args
                lo = "0" if len(args) == 1 else self.ex.expr(info, args[0], index=True)[0]
                hi = self.ex.expr(info, args[-1], index=True)[0]
                i = cname(st.target.id)
                lines.append(f"{ind}for (int {i} = {lo}; {i} < {hi}; ++{i}) {{")
                lines += self._stmts(info, st.body, ind + "    ", declared)
                lines.append(ind + "}")
            elif isinstance(st, ast.If):
                lines.append(f"{ind}if ({self.ex.expr(info, st.test)[0]}) {{")
                lines += self._stmts(info, st.body, ind + "    ", declared)
                if st.orelse:
                    lines.append(ind + "} else {")
                    lines += self._stmts(info, st.orelse, ind + "    ", declared)
                lines.append(ind + "}")
        return lines

    def _return(self, info: FunctionInfo, value: ast.AST, ind: str) -> list[str]:
        if info.scalar_return:
            return [f"{ind}return {self.ex.expr(info, value)[0]};"]
        elts = value.elts if isinstance(value, ast.Tuple) else [value]
        if len(elts) == 1 and isinstance(elts[0], ast.Call) and not isinstance(elts[0].func, ast.Attribute):
            return [ind + self._call_into(info, elts[0], [f"{info.outp}{i}" for i in range(len(info.outputs))], None)]
        lines = []
        for i, (e, k) in enumerate(zip(elts, info.outputs)):
            if isinstance(k, tuple):
                if isinstance(e, ast.List):
                    lines += [f"{ind}{info.outp}{i}[{j}] = {self.ex.expr(info, x)[0]};" for j, x in enumerate(e.elts)]
                elif self._alias.get(e.id) != f"{info.outp}{i}":   # (a returned list is its output already)
                    lines.append(f"{ind}for (int k_ = 0; k_ < {k[1]}; ++k_) {info.outp}{i}[k_] = {cname(e.id)}[k_];")
            else:
                lines.append(f"{ind}*{info.outp}{i} = {self.ex.expr(info, e)[0]};")
        return lines

    @staticmethod
    def _returned_lists(info: FunctionInfo, value: ast.AST) -> dict[str, str]:
        """The list locals the function returns, each with the output pointer it is written
        through (the first, if one is returned twice)."""
        elts = value.elts if isinstance(value, ast.Tuple) else [value]
        alias: dict[str, str] = {}
        if info.scalar_return or (len(elts) == 1 and isinstance(elts[0], ast.Call)):
            return alias
        for i, (e, k) in enumerate(zip(elts, info.outputs)):
            if isinstance(k, tuple) and isinstance(e, ast.Name) and e.id in info.local_kinds and e.id not in alias:
                alias[e.id] = f"{info.outp}{i}"
        return alias

    def signature(self, info: FunctionInfo) -> str:
        T_ = self.ex.T
        ps = [f"const {T_} *{cname(p)}" if info.param_kinds[p] == VEC else f"{T_} {cname(p)}" for p in info.params]
        if info.scalar_return:
            return f"static {T_} {info.cname}({', '.join(ps) or 'void'})"
        for i, k in enumerate(info.outputs):
            ps.append(f"{T_} {info.outp}{i}[{k[1]}]" if isinstance(k, tuple) else f"{T_} *{info.outp}{i}")
        return f"static void {info.cname}({', '.join(ps)})"

    def function(self, info: FunctionInfo) -> str:
        body = [s for s in info.node.body if not is_docstring(s)]
        used = {n.id for n in self.branches.walk(info, body) if isinstance(n, ast.Name) and isinstance(n.ctx, ast.Load)}
        loop_vars = {n.target.id for n in self.branches.walk(info, body) if isinstance(n, ast.For)}
        # locals first assigned inside a loop or a branch are declared at the top
        top_level: set[str] = set()
        for st in self.branches.live(info, body):
            if isinstance(st, ast.Assign):
                for t in (st.targets[0].elts if isinstance(st.targets[0], ast.Tuple) else [st.targets[0]]):
                    if isinstance(t, ast.Name):
                        top_level.add(t.id)
        self._alias = self._returned_lists(info, body[-1].value)
        lines = [self.signature(info) + " {"]
        lines += [f"    (void){cname(p)};" for p in info.params if p not in used]
        declared: set[str] = set()
        self._used = used
        for name in info.local_kinds:
            if name not in loop_vars and name not in top_level:
                lines.append("    " + self._decl(info, name))
                if name in self._alias:   # zeroed, as a list declared on the stack is
                    lines.append(f"    for (int k_ = 0; k_ < {info.local_kinds[name][1]}; ++k_) {cname(name)}[k_] = "
                                 f"{self.ex.lit(0.0)};")
                declared.add(name)
        lines += self._stmts(info, body, "    ", declared)
        lines.append("}")
        return f"/* {info.module}.{info.name} */\n" + "\n".join(lines)

    def helpers(self) -> str:
        T_ = self.ex.T
        z, o = self.ex.lit(0.0), self.ex.lit(1.0)
        return "\n".join([
            f"static inline {T_} mip_min({T_} a, {T_} b) {{ return (a < b || a != a) ? a : b; }}",
            f"static inline {T_} mip_max({T_} a, {T_} b) {{ return (a > b || a != a) ? a : b; }}",
            f"static inline {T_} mip_sign({T_} a) {{ return a > {z} ? {o} : (a < {z} ? -{o} : a); }}",
        ])
