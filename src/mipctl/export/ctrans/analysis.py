"""Analysis of a kernel function: the subset's checks and the kind of every value.

Before anything is emitted, each reachable function is checked against the subset (plain
positional parameters, one final ``return``, calls only of ``np.*`` functions with a C form and
of kernel functions, ``for i in range(...)`` loops, ...) and every parameter, local and result
is given a kind (:mod:`.kinds`).  Callees are analysed first, on demand, so the kinds of their
results are known at the call.  The naming rule of the subset decides the parameters: a name
with an upper-case initial is a vector.  A violation raises :class:`KernelSyntaxError` naming
the module, function and line.
"""

from __future__ import annotations

import ast
import re
from typing import Any

from .branches import Branches
from .csyntax import CMP, HELPERS, MATH, PREC
from .kinds import BOOL, INT, VEC, FunctionInfo, T
from .source import (
    KernelModule,
    KernelSyntaxError,
    const_eval,
    is_docstring,
    is_int_literal,
)

__all__ = ["Analyser"]


class Analyser:
    """Checks and analyses kernel functions (and, on demand, their callees); one
    :class:`FunctionInfo` per function, kept in :attr:`infos`."""

    def __init__(self, mods: dict[str, KernelModule], prefix: str, branches: Branches) -> None:
        self.mods = mods
        self.prefix = prefix
        self.branches = branches
        self.infos: dict[tuple[str, str], FunctionInfo] = {}
        self._analysing: set[tuple[str, str]] = set()

    def _err(self, info_or_where, node: ast.AST | None, msg: str):
        where = info_or_where if isinstance(info_or_where, str) else f"{info_or_where.module}.{info_or_where.name}"
        line = f" line {node.lineno}" if node is not None and hasattr(node, "lineno") else ""
        raise KernelSyntaxError(f"{where}{line}: {msg}")

    def resolve(self, module: str, name: str) -> tuple[str, str] | None:
        """(module, function) that the name ``name`` means inside ``module``, if a kernel function."""
        m = self.mods[module]
        if name in m.functions:
            return module, name
        if name in m.imports:
            src, nm = m.imports[name]
            if nm in self.mods[src].functions:
                return src, nm
        return None

    def info(self, module: str, name: str) -> FunctionInfo:
        """The analysis of kernel function ``module.name`` (done on the first request)."""
        key = (module, name)
        if key in self.infos:
            return self.infos[key]
        if key in self._analysing:
            raise KernelSyntaxError(f"{module}.{name}: recursion is not supported")
        if module not in self.mods or name not in self.mods[module].functions:
            raise KernelSyntaxError(f"{module}.{name}: no such kernel function")
        self._analysing.add(key)
        try:
            info = self._analyse(module, name)
        finally:
            self._analysing.discard(key)
        self.infos[key] = info
        return info

    def callee(self, info: FunctionInfo, name: str) -> FunctionInfo:
        """The analysis of the kernel function that ``name`` calls inside ``info``'s module."""
        return self.info(*self.resolve(info.module, name))

    def _analyse(self, module: str, name: str) -> FunctionInfo:
        node = self.mods[module].functions[name]
        a = node.args
        if a.vararg or a.kwarg or a.kwonlyargs or a.defaults or a.posonlyargs:
            self._err(f"{module}.{name}", node, "only plain positional parameters are allowed")
        params = [x.arg for x in a.args]
        # the naming rule of the subset: a parameter is a vector iff its name starts upper-case
        info = FunctionInfo(module, name, node, f"{self.prefix}{module}_{name.lstrip('_')}", params,
                            {p: VEC if p[:1].isupper() else T for p in params})
        body = [s for s in node.body if not is_docstring(s)]
        if not body or not isinstance(body[-1], ast.Return) or body[-1].value is None:
            self._err(info, node, "must end with one return statement returning a value")
        for sub in self.branches.walk(info, body):
            if isinstance(sub, ast.Return) and sub is not body[-1]:
                self._err(info, sub, "only one return, as the last statement")
            if isinstance(sub, ast.Subscript) and isinstance(sub.value, ast.Name) and sub.value.id in params \
                    and info.param_kinds[sub.value.id] != VEC:
                self._err(info, sub, f"parameter {sub.value.id!r} is subscripted: vector parameters are named "
                          "with an upper-case initial")
            if isinstance(sub, ast.Call) and isinstance(sub.func, ast.Name):
                tgt = self.resolve(module, sub.func.id)
                if tgt is None:
                    if sub.func.id != "range":
                        self._err(info, sub, f"call of {sub.func.id!r}: not a kernel function")
                    continue
                if tgt not in info.callees:
                    info.callees.append(tgt)
                callee = self.info(*tgt)
                if len(sub.args) != len(callee.params) or sub.keywords:
                    self._err(info, sub, f"{sub.func.id}() takes {len(callee.params)} positional arguments")
                for arg, p in zip(sub.args, callee.params):
                    is_vec_param = isinstance(arg, ast.Name) and info.param_kinds.get(arg.id) == VEC
                    if callee.param_kinds[p] == VEC:
                        if not isinstance(arg, ast.Name):
                            self._err(info, arg, f"argument {p!r} of {sub.func.id}() must be a vector name")
                    elif is_vec_param:
                        self._err(info, arg, f"vector {arg.id!r} passed as the scalar {p!r} of {sub.func.id}()")
        self._locals(info, body, set())
        self._outputs(info, body[-1].value)
        names = {n.id for n in ast.walk(node) if isinstance(n, ast.Name)} | set(params)
        while any(re.fullmatch(re.escape(info.outp) + r"\d+", n) for n in names):
            info.outp += "_"
        # loop counters of the copies (k_) and the temporaries of a call (t0_, t1_, ...) must not clash either
        for n in sorted(names):
            if n == "k_" or re.fullmatch(r"t\d+_", n):
                self._err(info, node, f"the name {n!r} is reserved by the translator")
        return info

    def _kind(self, info: FunctionInfo, node: ast.AST, loops: set[str]):
        """Kind of an expression: T, INT, BOOL, VEC, ("array", n) or ("tuple", [kinds])."""
        if isinstance(node, ast.Constant):
            if isinstance(node.value, bool) or not isinstance(node.value, (int, float)):
                self._err(info, node, f"literal {node.value!r}: only numbers")
            return "cint" if isinstance(node.value, int) else "lit"
        if isinstance(node, ast.Name):
            return self._kind_name(info, node, loops)
        if isinstance(node, ast.Attribute):
            if isinstance(node.value, ast.Name) and node.value.id == "np" and node.attr == "pi":
                return "lit"
            self._err(info, node, "attribute access other than np.pi")
        if isinstance(node, ast.BinOp):
            return self._kind_binop(info, node, loops)
        if isinstance(node, ast.UnaryOp):
            k = self._kind(info, node.operand, loops)
            if isinstance(node.op, ast.Invert):
                if k != BOOL:
                    self._err(info, node, "~ negates comparisons only")
                return BOOL
            if isinstance(node.op, ast.Not):
                self._err(info, node, "'not' is not in the subset (use ~ on a comparison)")
            return k
        if isinstance(node, ast.Compare):
            if len(node.ops) != 1 or type(node.ops[0]) not in CMP:
                self._err(info, node, "one comparison (<, <=, >, >=, ==, !=) at a time")
            self._kind(info, node.left, loops)
            self._kind(info, node.comparators[0], loops)
            return BOOL
        if isinstance(node, ast.Call):
            return self._kind_call(info, node, loops)
        if isinstance(node, ast.Subscript):
            return self._kind_subscript(info, node, loops)
        if isinstance(node, (ast.List, ast.Tuple)):
            for x in node.elts:
                if self._kind(info, x, loops) not in (T, INT, "lit", "cint"):
                    self._err(info, x, "list elements must be scalars")
            return ("array", len(node.elts))
        self._err(info, node, f"{type(node).__name__} is not in the subset")

    def _kind_name(self, info: FunctionInfo, node: ast.Name, loops: set[str]):
        """Kind of a name: a loop counter, a local, a parameter or a module constant."""
        if node.id in loops:
            return INT
        if node.id in info.local_kinds:
            return info.local_kinds[node.id]
        if node.id in info.param_kinds:
            return info.param_kinds[node.id]
        consts = self.mods[info.module].constants
        if node.id in consts:
            return "cint" if isinstance(consts[node.id], int) else "lit"
        self._err(info, node, f"name {node.id!r} is not defined before use")

    def _kind_binop(self, info: FunctionInfo, node: ast.BinOp, loops: set[str]):
        """Kind of a binary operation: & and | of comparisons, ``[x] * n``, or arithmetic on scalars."""
        a = self._kind(info, node.left, loops)
        b = self._kind(info, node.right, loops)
        if isinstance(node.op, (ast.BitAnd, ast.BitOr)):
            if a != BOOL or b != BOOL:
                self._err(info, node, "& and | combine comparisons only")
            return BOOL
        if isinstance(node.op, ast.Mult) and isinstance(node.left, ast.List):
            return ("array", self.const_int(info, node.right))
        if type(node.op) not in (ast.Add, ast.Sub, ast.Mult, ast.Div, ast.Pow):
            self._err(info, node, f"operator {type(node.op).__name__} is not in the subset")
        for k in (a, b):
            if k not in (T, INT, "lit", "cint"):
                self._err(info, node, "arithmetic on a vector or a comparison")
        if isinstance(node.op, ast.Div) and a == INT and b == INT:
            self._err(info, node, "division of two integers (write a float literal)")
        if isinstance(node.op, (ast.Add, ast.Sub, ast.Mult)) and INT in (a, b) and {a, b} <= {INT, "cint"}:
            return INT
        if {a, b} <= {"cint"}:
            return "cint"
        return T

    def _kind_call(self, info: FunctionInfo, node: ast.Call, loops: set[str]):
        """Kind of a call: of an ``np.<function>`` of the subset or of a kernel function."""
        f = node.func
        if isinstance(f, ast.Attribute) and isinstance(f.value, ast.Name) and f.value.id == "np":
            n_args = {"where": 3, "minimum": 2, "maximum": 2, "arctan2": 2}.get(f.attr, 1)
            if f.attr not in MATH and f.attr not in HELPERS and f.attr not in ("where", "isfinite"):
                self._err(info, node, f"np.{f.attr} is not in the subset")
            if len(node.args) != n_args or node.keywords:
                self._err(info, node, f"np.{f.attr} takes {n_args} positional arguments")
            kinds = [self._kind(info, x, loops) for x in node.args]
            if f.attr == "where" and kinds[0] != BOOL:
                self._err(info, node, "np.where needs a comparison as its condition")
            if f.attr == "where" and kinds[1] == BOOL and kinds[2] == BOOL:
                return BOOL
            return BOOL if f.attr == "isfinite" else T
        if isinstance(f, ast.Name):
            tgt = self.resolve(info.module, f.id)
            if tgt is None:
                self._err(info, node, f"call of {f.id!r}: not a kernel function")
            callee = self.info(*tgt)
            for x in node.args:
                self._kind(info, x, loops)
            if callee.scalar_return:
                return T
            return ("tuple", list(callee.outputs))
        self._err(info, node, "only np.<function> and kernel functions may be called")

    def _kind_subscript(self, info: FunctionInfo, node: ast.Subscript, loops: set[str]):
        """Kind of ``name[index]``: a scalar of a vector, array or tuple, at an integer index."""
        if not isinstance(node.value, ast.Name):
            self._err(info, node, "subscript of a name only")
        k = self._kind(info, node.value, loops)
        if k != VEC and not (isinstance(k, tuple) and k[0] in ("array", "tuple")):
            self._err(info, node, "subscript of something that is not a vector")
        ik = self._kind(info, node.slice, loops)
        if ik not in (INT, "cint") and not is_int_literal(node.slice):
            self._err(info, node, "index must be an integer expression (constants, loop variables)")
        return T

    def const_int(self, info: FunctionInfo, node: ast.AST) -> int:
        """The value of a constant non-negative integer expression (the size of a list)."""
        try:
            v = const_eval(node, self.mods[info.module].constants, f"{info.module}.{info.name}")
        except KernelSyntaxError:
            v = None
        if not isinstance(v, int) or v < 0:
            self._err(info, node, "size must be a constant non-negative integer")
        return v

    def _set_local(self, info: FunctionInfo, name: str, kind, node: ast.AST) -> None:
        if name in info.param_kinds:
            self._err(info, node, f"assignment to parameter {name!r}")
        if kind == "lit":
            kind = T
        if kind == "cint":  # an integer constant: usable as an index (C promotes it in arithmetic)
            kind = INT
        if isinstance(kind, tuple) and kind[0] == "tuple":
            outs = kind[1]
            if len(outs) == 1 and isinstance(outs[0], tuple):
                kind = outs[0]
            elif any(o != T for o in outs):
                self._err(info, node, f"{name!r}: a call with vector results must be unpacked")
            else:
                kind = ("array", len(outs))
        old = info.local_kinds.get(name)
        if old is not None and old != kind and not ({old, kind} <= {T, INT}):
            self._err(info, node, f"{name!r} changes kind ({old} -> {kind})")
        if old is None or (old == INT and kind == T):
            info.local_kinds[name] = kind

    def _locals(self, info: FunctionInfo, body: list[ast.stmt], loops: set[str]) -> None:
        for st in self.branches.live(info, body):
            if is_docstring(st) or isinstance(st, (ast.Pass, ast.Return)):
                if isinstance(st, ast.Return):
                    self._kind(info, st.value, loops) if not isinstance(st.value, ast.Tuple) else [
                        self._kind(info, e, loops) for e in st.value.elts]
                continue
            if isinstance(st, ast.Assign):
                if len(st.targets) != 1:
                    self._err(info, st, "one assignment target at a time")
                tgt = st.targets[0]
                if isinstance(tgt, ast.Tuple):
                    k = self._kind(info, st.value, loops)
                    if not (isinstance(k, tuple) and k[0] == "tuple"):
                        self._err(info, st, "tuple unpacking of a kernel call only")
                    if len(k[1]) != len(tgt.elts):
                        self._err(info, st, f"unpacks {len(tgt.elts)} of {len(k[1])} results")
                    for e, ok in zip(tgt.elts, k[1]):
                        if not isinstance(e, ast.Name):
                            self._err(info, e, "unpack into names")
                        self._set_local(info, e.id, ok, e)
                elif isinstance(tgt, ast.Name):
                    self._set_local(info, tgt.id, self._kind(info, st.value, loops), st)
                elif isinstance(tgt, ast.Subscript):
                    self._kind(info, tgt, loops)
                    if not (isinstance(tgt.value, ast.Name) and isinstance(info.local_kinds.get(tgt.value.id), tuple)):
                        self._err(info, st, "only list locals may be assigned by element")
                    self._scalar(info, st.value, loops)
                else:
                    self._err(info, st, "assignment target must be a name, names or an element")
            elif isinstance(st, ast.AugAssign):
                if type(st.op) not in PREC:
                    self._err(info, st, "augmented assignment with + - * / only")
                self._kind(info, st.target, loops)
                self._scalar(info, st.value, loops)
            elif isinstance(st, ast.For):
                if not (isinstance(st.target, ast.Name) and isinstance(st.iter, ast.Call)
                        and isinstance(st.iter.func, ast.Name) and st.iter.func.id == "range"
                        and 1 <= len(st.iter.args) <= 2 and not st.orelse):
                    self._err(info, st, "loops must be 'for i in range(n)' or range(a, n), no else")
                for x in st.iter.args:
                    if self._kind(info, x, loops) not in (INT, "cint") and not is_int_literal(x):
                        self._err(info, x, "range bounds must be integer expressions")
                self._locals(info, st.body, loops | {st.target.id})
            elif isinstance(st, ast.If):
                if self._kind(info, st.test, loops) != BOOL:
                    self._err(info, st, "if needs a comparison of configuration values")
                self._locals(info, st.body, loops)
                self._locals(info, st.orelse, loops)
            else:
                self._err(info, st, f"{type(st).__name__} statement is not in the subset")

    def _scalar(self, info, node, loops):
        k = self._kind(info, node, loops)
        if k not in (T, INT, "lit", "cint", BOOL):
            self._err(info, node, "a scalar value is needed here")
        return k

    def _outputs(self, info: FunctionInfo, value: ast.AST) -> None:
        elts = value.elts if isinstance(value, ast.Tuple) else [value]
        outs: list[Any] = []
        for e in elts:
            k = self._kind(info, e, set())
            if isinstance(k, tuple) and k[0] == "tuple":
                if len(elts) != 1:
                    self._err(info, e, "a call with several results must be returned alone")
                outs.extend(k[1])
            elif isinstance(k, tuple) and k[0] == "array":
                outs.append(k)
            elif k == VEC:
                self._err(info, e, "returning a parameter vector")
            else:
                outs.append(T)
        info.outputs = outs
        info.scalar_return = len(elts) == 1 and outs == [T]
