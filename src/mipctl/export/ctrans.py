"""C99 from the kernel source: a translator for the kernel subset of :mod:`mipctl._kernels`.

The subset (defined in the docstring of :mod:`mipctl._kernels`) is small enough to map
statement by statement onto C: scalars become ``T`` (``float`` or ``double``), parameter
vectors ``const T *``, list locals ``T name[N]`` on the stack, ``for i in range(...)`` a C
``for``, ``np.where`` a conditional expression, tuple results output pointers.  The output
keeps the kernel's names, statements and the exact grouping of every operation (Python and C
evaluate ``a + b + c`` alike, and every literal is a floating literal, so there is no integer
division); module constants are inlined.  Anything outside the subset is refused with the
module, function and line.

>>> tr = Translator("double")
>>> print(tr.function(tr.info("sensors", "wheel_angle_rates")))
/* sensors.wheel_angle_rates */
static void mip_sensors_wheel_angle_rates(double v, double thd, const double *P, double *o0, double *o1) {
    *o0 = (v + P[6] * thd) / P[5];
    *o1 = (v - P[6] * thd) / P[5];
}
"""

from __future__ import annotations

import ast
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

__all__ = ["KernelSyntaxError", "translate", "kernel_functions", "FunctionInfo", "Translator"]

KERNEL_DIR = Path(__file__).resolve().parent.parent / "_kernels"

#: numpy name -> C99 <math.h> function (double); float mode appends "f"
MATH = {"sin": "sin", "cos": "cos", "tan": "tan", "arctan2": "atan2", "arctan": "atan", "sqrt": "sqrt",
        "exp": "exp", "log": "log", "tanh": "tanh", "floor": "floor", "abs": "fabs"}
#: numpy name -> helper emitted at the top of the file (NumPy's NaN semantics)
HELPERS = {"sign": "mip_sign", "minimum": "mip_min", "maximum": "mip_max"}
_C_RESERVED = {
    "auto", "break", "case", "char", "const", "continue", "default", "do", "double", "else", "enum",
    "extern", "float", "for", "goto", "if", "inline", "int", "long", "register", "restrict", "return",
    "short", "signed", "sizeof", "static", "struct", "switch", "typedef", "union", "unsigned", "void",
    "volatile", "while", "main", "errno", "isfinite", "isnan", "signbit", "fmin", "fmax",
} | set(MATH.values())
# C operator precedence (higher binds tighter)
_PREC = {ast.Add: 12, ast.Sub: 12, ast.Mult: 13, ast.Div: 13}
_CMP = {ast.Lt: ("<", 10), ast.LtE: ("<=", 10), ast.Gt: (">", 10), ast.GtE: (">=", 10), ast.Eq: ("==", 9),
        ast.NotEq: ("!=", 9)}
_PRIMARY = 16


class KernelSyntaxError(ValueError):
    """Kernel source outside the subset that :mod:`mipctl.export` translates."""


# ===================================================================== reading the kernels
@dataclass
class _Module:
    name: str
    constants: dict[str, Any] = field(default_factory=dict)
    functions: dict[str, ast.FunctionDef] = field(default_factory=dict)
    imports: dict[str, tuple[str, str]] = field(default_factory=dict)


def _const_eval(node: ast.AST, env: dict[str, Any], where: str):
    """Value of a module-level constant expression (literals, arithmetic, ``np.pi``)."""
    if isinstance(node, ast.Constant) and isinstance(node.value, (int, float)) and not isinstance(node.value, bool):
        return node.value
    if isinstance(node, ast.Name) and node.id in env:
        return env[node.id]
    if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id == "np" \
            and node.attr == "pi":
        return math.pi
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        v = _const_eval(node.operand, env, where)
        return -v if isinstance(node.op, ast.USub) else v
    if isinstance(node, ast.BinOp) and type(node.op) in (ast.Add, ast.Sub, ast.Mult, ast.Div, ast.Pow):
        a = _const_eval(node.left, env, where)
        b = _const_eval(node.right, env, where)
        return {ast.Add: a + b, ast.Sub: a - b, ast.Mult: a * b,
                ast.Div: a / b if b else math.nan, ast.Pow: a ** b}[type(node.op)]
    raise KernelSyntaxError(f"{where}: module-level value must be a numeric constant expression")


def _module_constants(m: _Module, node: ast.Assign, where: str) -> None:
    """Record ``NAME = expr`` and ``(A, B, ...) = (expr, expr, ...)`` numeric constants.  Other
    module-level values (tables for the Python side) are no constants: a kernel that reads one
    is refused when it is translated."""
    tgt, val = node.targets[0], node.value
    pairs = []
    if isinstance(tgt, ast.Name):
        pairs = [(tgt.id, val)]
    elif isinstance(tgt, ast.Tuple) and isinstance(val, ast.Tuple) and len(tgt.elts) == len(val.elts):
        pairs = [(t.id, v) for t, v in zip(tgt.elts, val.elts) if isinstance(t, ast.Name)]
    for nm, v in pairs:
        try:
            m.constants[nm] = _const_eval(v, m.constants, where)
        except KernelSyntaxError:
            m.constants.pop(nm, None)


def _load_modules(kernel_dir: Path = KERNEL_DIR) -> dict[str, _Module]:
    mods: dict[str, _Module] = {}
    trees = {p.stem: ast.parse(p.read_text(), str(p)) for p in sorted(kernel_dir.glob("*.py"))
             if p.stem != "__init__"}
    pending = list(trees)
    # constants may be imported from sibling modules: resolve in dependency order
    for _ in range(len(pending) + 1):
        for name in list(pending):
            tree = trees[name]
            m = _Module(name)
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
                    _module_constants(m, node, f"{name} line {node.lineno}")
            mods[name] = m
            pending.remove(name)
    if pending:
        raise KernelSyntaxError(f"kernel modules {pending}: circular imports")
    return mods


def kernel_functions(kernel_dir: Path = KERNEL_DIR) -> dict[str, list[str]]:
    """Names of the functions of every kernel module (module -> names)."""
    return {k: list(m.functions) for k, m in _load_modules(kernel_dir).items()}


# ===================================================================== analysis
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


class Translator:
    """Translates kernel functions and everything they call into one C99 translation unit."""

    def __init__(self, precision: str = "float", prefix: str = "mip_", kernel_dir: Path = KERNEL_DIR,
                 fixed: dict[str, float] | None = None) -> None:
        if precision not in ("float", "double"):
            raise ValueError(f"precision {precision!r}: must be 'float' or 'double'")
        #: configuration scalars known at translation time: a parameter of this name in any
        #: function is that constant, and an ``if`` comparing it with a constant keeps only the
        #: branch it selects (e.g. ``{"law": 1.0}``: only the chosen control law is translated)
        self.fixed = dict(fixed or {})
        self.precision = precision
        self.T = precision
        self.sfx = "f" if precision == "float" else ""
        self.prefix = prefix
        self.mods = _load_modules(kernel_dir)
        self.infos: dict[tuple[str, str], FunctionInfo] = {}
        self._analysing: set[tuple[str, str]] = set()

    # ------------------------------------------------------------------ errors
    def _err(self, info_or_where, node: ast.AST | None, msg: str):
        where = info_or_where if isinstance(info_or_where, str) else f"{info_or_where.module}.{info_or_where.name}"
        line = f" line {node.lineno}" if node is not None and hasattr(node, "lineno") else ""
        raise KernelSyntaxError(f"{where}{line}: {msg}")

    # ------------------------------------------------------------------ lookup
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

    def _live(self, info: FunctionInfo, body: list[ast.stmt]) -> list[ast.stmt]:
        """``body`` with every ``if`` on a fixed scalar replaced by the branch it takes."""
        out: list[ast.stmt] = []
        for st in body:
            v = self._static(info, st.test) if isinstance(st, ast.If) else None
            if v is None:
                out.append(st)
            else:
                out += self._live(info, st.body if v else st.orelse)
        return out

    def _walk_live(self, info: FunctionInfo, body: list[ast.stmt]):
        """Every node of ``body`` that is translated (``ast.walk`` without pruned branches)."""
        for st in self._live(info, body):
            if isinstance(st, (ast.If, ast.For)):
                yield st
                for part in ((st.test,) if isinstance(st, ast.If) else (st.target, st.iter)):
                    yield from ast.walk(part)
                yield from self._walk_live(info, st.body)
                yield from self._walk_live(info, st.orelse)
            else:
                yield from ast.walk(st)

    def _analyse(self, module: str, name: str) -> FunctionInfo:
        node = self.mods[module].functions[name]
        a = node.args
        if a.vararg or a.kwarg or a.kwonlyargs or a.defaults or a.posonlyargs:
            self._err(f"{module}.{name}", node, "only plain positional parameters are allowed")
        params = [x.arg for x in a.args]
        # the naming rule of the subset: a parameter is a vector iff its name starts upper-case
        info = FunctionInfo(module, name, node, f"{self.prefix}{module}_{name.lstrip('_')}", params,
                            {p: VEC if p[:1].isupper() else T for p in params})
        body = [s for s in node.body if not _is_docstring(s)]
        if not body or not isinstance(body[-1], ast.Return) or body[-1].value is None:
            self._err(info, node, "must end with one return statement returning a value")
        for sub in self._walk_live(info, body):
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
        # loop counters of the copies (k_) must not clash either
        if "k_" in names:
            self._err(info, node, "the name 'k_' is reserved by the translator")
        return info

    def _kind(self, info: FunctionInfo, node: ast.AST, loops: set[str]):
        """Kind of an expression: T, INT, BOOL, VEC, ("array", n) or ("tuple", [kinds])."""
        if isinstance(node, ast.Constant):
            if isinstance(node.value, bool) or not isinstance(node.value, (int, float)):
                self._err(info, node, f"literal {node.value!r}: only numbers")
            return "cint" if isinstance(node.value, int) else "lit"
        if isinstance(node, ast.Name):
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
        if isinstance(node, ast.Attribute):
            if isinstance(node.value, ast.Name) and node.value.id == "np" and node.attr == "pi":
                return "lit"
            self._err(info, node, "attribute access other than np.pi")
        if isinstance(node, ast.BinOp):
            a = self._kind(info, node.left, loops)
            b = self._kind(info, node.right, loops)
            if isinstance(node.op, (ast.BitAnd, ast.BitOr)):
                if a != BOOL or b != BOOL:
                    self._err(info, node, "& and | combine comparisons only")
                return BOOL
            if isinstance(node.op, ast.Mult) and isinstance(node.left, ast.List):
                return ("array", self._const_int(info, node.right))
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
            if len(node.ops) != 1 or type(node.ops[0]) not in _CMP:
                self._err(info, node, "one comparison (<, <=, >, >=, ==, !=) at a time")
            self._kind(info, node.left, loops)
            self._kind(info, node.comparators[0], loops)
            return BOOL
        if isinstance(node, ast.Call):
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
        if isinstance(node, ast.Subscript):
            if not isinstance(node.value, ast.Name):
                self._err(info, node, "subscript of a name only")
            k = self._kind(info, node.value, loops)
            if k != VEC and not (isinstance(k, tuple) and k[0] in ("array", "tuple")):
                self._err(info, node, "subscript of something that is not a vector")
            ik = self._kind(info, node.slice, loops)
            if ik not in (INT, "cint") and not _is_int_literal(node.slice):
                self._err(info, node, "index must be an integer expression (constants, loop variables)")
            return T
        if isinstance(node, (ast.List, ast.Tuple)):
            for x in node.elts:
                if self._kind(info, x, loops) not in (T, INT, "lit", "cint"):
                    self._err(info, x, "list elements must be scalars")
            return ("array", len(node.elts))
        self._err(info, node, f"{type(node).__name__} is not in the subset")

    def _const_int(self, info: FunctionInfo, node: ast.AST) -> int:
        try:
            v = _const_eval(node, self.mods[info.module].constants, f"{info.module}.{info.name}")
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
        for st in self._live(info, body):
            if _is_docstring(st) or isinstance(st, (ast.Pass, ast.Return)):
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
                if type(st.op) not in _PREC:
                    self._err(info, st, "augmented assignment with + - * / only")
                self._kind(info, st.target, loops)
                self._scalar(info, st.value, loops)
            elif isinstance(st, ast.For):
                if not (isinstance(st.target, ast.Name) and isinstance(st.iter, ast.Call)
                        and isinstance(st.iter.func, ast.Name) and st.iter.func.id == "range"
                        and 1 <= len(st.iter.args) <= 2 and not st.orelse):
                    self._err(info, st, "loops must be 'for i in range(n)' or range(a, n), no else")
                for x in st.iter.args:
                    if self._kind(info, x, loops) not in (INT, "cint") and not _is_int_literal(x):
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

    # ===================================================================== emission
    def lit(self, v: float) -> str:
        if not math.isfinite(v):
            raise KernelSyntaxError(f"constant {v!r}: must be finite")
        s = repr(float(v))
        return s + self.sfx

    def _expr(self, info: FunctionInfo, node: ast.AST, index: bool = False) -> tuple[str, int]:
        """C code of an expression and its precedence."""
        if isinstance(node, ast.Constant):
            if index:
                return str(int(node.value)), _PRIMARY
            return self.lit(node.value), _PRIMARY
        if isinstance(node, ast.Name):
            consts = self.mods[info.module].constants
            if node.id not in info.local_kinds and node.id not in info.param_kinds and node.id in consts:
                v = consts[node.id]
                if index:
                    return str(int(v)), _PRIMARY
                return self.lit(v), _PRIMARY
            return _cname(node.id), _PRIMARY
        if isinstance(node, ast.Attribute):
            return self.lit(math.pi), _PRIMARY
        if isinstance(node, ast.BinOp):
            if isinstance(node.op, (ast.BitAnd, ast.BitOr)):
                op, p = ("&&", 5) if isinstance(node.op, ast.BitAnd) else ("||", 4)
                return f"{self._wrap(info, node.left, p, index)} {op} {self._wrap(info, node.right, p + 1, index)}", p
            if isinstance(node.op, ast.Pow):
                return self._pow(info, node, index)
            p = _PREC[type(node.op)]
            op = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/"}[type(node.op)]
            return f"{self._wrap(info, node.left, p, index)} {op} {self._wrap(info, node.right, p + 1, index)}", p
        if isinstance(node, ast.UnaryOp):
            if isinstance(node.op, ast.Invert):
                return "!" + self._wrap(info, node.operand, 14, index), 14
            inner = self._wrap(info, node.operand, 14, index)
            if isinstance(node.op, ast.UAdd):
                return inner, 14
            if inner.startswith("-"):
                inner = f"({inner})"
            return "-" + inner, 14
        if isinstance(node, ast.Compare):
            op, p = _CMP[type(node.ops[0])]
            return f"{self._wrap(info, node.left, p + 1)} {op} {self._wrap(info, node.comparators[0], p + 1)}", p
        if isinstance(node, ast.Call):
            f = node.func
            if isinstance(f, ast.Attribute):
                args = [self._expr(info, x)[0] for x in node.args]
                if f.attr == "where":
                    c = self._wrap(info, node.args[0], 4)
                    a = self._wrap(info, node.args[1], 4)
                    b = self._wrap(info, node.args[2], 3)
                    return f"{c} ? {a} : {b}", 3
                if f.attr == "isfinite":
                    return f"isfinite({args[0]})", _PRIMARY
                if f.attr in HELPERS:
                    return f"{HELPERS[f.attr]}({', '.join(args)})", _PRIMARY
                return f"{MATH[f.attr]}{self.sfx}({', '.join(args)})", _PRIMARY
            callee = self.info(*self.resolve(info.module, f.id))
            return f"{callee.cname}({', '.join(self._args(info, callee, node))})", _PRIMARY
        if isinstance(node, ast.Subscript):
            return f"{_cname(node.value.id)}[{self._expr(info, node.slice, index=True)[0]}]", _PRIMARY
        raise KernelSyntaxError(f"{info.module}.{info.name}: cannot translate {type(node).__name__}")

    def _wrap(self, info, node, need: int, index: bool = False) -> str:
        code, p = self._expr(info, node, index)
        return code if p >= need else f"({code})"

    def _pow(self, info, node, index):
        exp = node.right
        base = self._wrap(info, node.left, 13)
        if isinstance(exp, ast.Constant) and exp.value == 2:
            return f"{base} * {base}", 13
        return f"pow{self.sfx}({self._expr(info, node.left)[0]}, {self._expr(info, exp)[0]})", _PRIMARY

    def _args(self, info: FunctionInfo, callee: FunctionInfo, call: ast.Call) -> list[str]:
        out = []
        for arg, p in zip(call.args, callee.params):
            if callee.param_kinds[p] == VEC:
                out.append(_cname(arg.id))
            else:
                out.append(self._expr(info, arg)[0])
        return out

    def _call_into(self, info: FunctionInfo, call: ast.Call, targets: list[str], kinds: list[Any] | None) -> str:
        """A statement calling a multi-result kernel with its results written to ``targets``
        (names of locals, whose address is taken for scalars; ``kinds=None``: pointers already)."""
        callee = self.info(*self.resolve(info.module, call.func.id))
        if kinds is None:
            outs = list(targets)
        else:
            outs = [t if isinstance(k, tuple) else f"&{t}" for t, k in zip(targets, kinds)]
        return f"{callee.cname}({', '.join(self._args(info, callee, call) + outs)});"

    def _decl(self, info: FunctionInfo, name: str, init: str | None = None) -> str:
        """Declaration of local ``name`` (with initialiser ``init``; zero without)."""
        kind = info.local_kinds[name]
        c = _cname(name)
        if isinstance(kind, tuple):
            return f"{self.T} {c}[{kind[1]}] = {init or '{0}'};"
        ty = "int" if kind in (INT, BOOL) else self.T
        return f"{ty} {c} = {init or '0'};"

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

        for st in self._live(info, body):
            if _is_docstring(st) or isinstance(st, ast.Pass):
                continue
            if isinstance(st, ast.Return):
                lines += self._return(info, st.value, ind)
            elif isinstance(st, ast.Assign):
                tgt, val = st.targets[0], st.value
                if isinstance(tgt, ast.Tuple):
                    names = [e.id for e in tgt.elts]
                    lines += [ind + self._decl(info, n) for n in names if new(n)]
                    kinds = [info.local_kinds[n] for n in names]
                    lines.append(ind + self._call_into(info, val, [_cname(n) for n in names], kinds))
                    idle = [n for n in names if n not in self._used]
                    if idle:  # results of the call that are not needed
                        lines.append(ind + " ".join(f"(void){_cname(n)};" for n in idle))
                elif isinstance(tgt, ast.Subscript):
                    lines.append(f"{ind}{self._expr(info, tgt)[0]} = {self._expr(info, val)[0]};")
                else:
                    name = _cname(tgt.id)
                    kind = info.local_kinds[tgt.id]
                    first = new(tgt.id)
                    if isinstance(val, (ast.List, ast.Tuple)):
                        elts = [self._expr(info, e)[0] for e in val.elts]
                        if first:
                            lines.append(ind + self._decl(info, tgt.id, "{" + ", ".join(elts) + "}"))
                        else:
                            lines += [f"{ind}{name}[{i}] = {e};" for i, e in enumerate(elts)]
                    elif isinstance(val, ast.BinOp) and isinstance(val.left, ast.List):
                        n = self._const_int(info, val.right)
                        fill = self._expr(info, val.left.elts[0])[0]
                        zero = fill in ("0", "0.0", "0.0f")
                        if first:
                            lines.append(ind + self._decl(info, tgt.id))
                        if not (first and zero):
                            lines.append(f"{ind}for (int k_ = 0; k_ < {n}; ++k_) {name}[k_] = {fill};")
                    elif isinstance(kind, tuple):
                        if first:
                            lines.append(ind + self._decl(info, tgt.id))
                        callee = self.info(*self.resolve(info.module, val.func.id))
                        if len(callee.outputs) == 1 and isinstance(callee.outputs[0], tuple):
                            lines.append(ind + self._call_into(info, val, [name], callee.outputs))
                        else:
                            lines.append(ind + self._call_into(info, val, [f"{name}[{i}]" for i in range(kind[1])],
                                                               [T] * kind[1]))
                    else:
                        code = self._expr(info, val, index=kind == INT)[0]
                        lines.append(ind + (self._decl(info, tgt.id, code) if first else f"{name} = {code};"))
            elif isinstance(st, ast.AugAssign):
                op = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/"}[type(st.op)]
                tgt = self._expr(info, st.target)[0]
                lines.append(f"{ind}{tgt} = {tgt} {op} {self._wrap(info, st.value, _PREC[type(st.op)] + 1)};")
            elif isinstance(st, ast.For):
                args = st.iter.args
                lo = "0" if len(args) == 1 else self._expr(info, args[0], index=True)[0]
                hi = self._expr(info, args[-1], index=True)[0]
                i = _cname(st.target.id)
                lines.append(f"{ind}for (int {i} = {lo}; {i} < {hi}; ++{i}) {{")
                lines += self._stmts(info, st.body, ind + "    ", declared)
                lines.append(ind + "}")
            elif isinstance(st, ast.If):
                lines.append(f"{ind}if ({self._expr(info, st.test)[0]}) {{")
                lines += self._stmts(info, st.body, ind + "    ", declared)
                if st.orelse:
                    lines.append(ind + "} else {")
                    lines += self._stmts(info, st.orelse, ind + "    ", declared)
                lines.append(ind + "}")
        return lines

    def _return(self, info: FunctionInfo, value: ast.AST, ind: str) -> list[str]:
        if info.scalar_return:
            return [f"{ind}return {self._expr(info, value)[0]};"]
        elts = value.elts if isinstance(value, ast.Tuple) else [value]
        if len(elts) == 1 and isinstance(elts[0], ast.Call) and not isinstance(elts[0].func, ast.Attribute):
            return [ind + self._call_into(info, elts[0], [f"{info.outp}{i}" for i in range(len(info.outputs))], None)]
        lines = []
        for i, (e, k) in enumerate(zip(elts, info.outputs)):
            if isinstance(k, tuple):
                if isinstance(e, ast.List):
                    lines += [f"{ind}{info.outp}{i}[{j}] = {self._expr(info, x)[0]};" for j, x in enumerate(e.elts)]
                else:
                    lines.append(f"{ind}for (int k_ = 0; k_ < {k[1]}; ++k_) {info.outp}{i}[k_] = {_cname(e.id)}[k_];")
            else:
                lines.append(f"{ind}*{info.outp}{i} = {self._expr(info, e)[0]};")
        return lines

    def signature(self, info: FunctionInfo) -> str:
        T_ = self.T
        ps = [f"const {T_} *{_cname(p)}" if info.param_kinds[p] == VEC else f"{T_} {_cname(p)}" for p in info.params]
        if info.scalar_return:
            return f"static {T_} {info.cname}({', '.join(ps) or 'void'})"
        for i, k in enumerate(info.outputs):
            ps.append(f"{T_} {info.outp}{i}[{k[1]}]" if isinstance(k, tuple) else f"{T_} *{info.outp}{i}")
        return f"static void {info.cname}({', '.join(ps)})"

    def function(self, info: FunctionInfo) -> str:
        body = [s for s in info.node.body if not _is_docstring(s)]
        used = {n.id for n in self._walk_live(info, body) if isinstance(n, ast.Name) and isinstance(n.ctx, ast.Load)}
        loop_vars = {n.target.id for n in self._walk_live(info, body) if isinstance(n, ast.For)}
        # locals first assigned inside a loop or a branch are declared at the top
        top_level: set[str] = set()
        for st in self._live(info, body):
            if isinstance(st, ast.Assign):
                for t in (st.targets[0].elts if isinstance(st.targets[0], ast.Tuple) else [st.targets[0]]):
                    if isinstance(t, ast.Name):
                        top_level.add(t.id)
        lines = [self.signature(info) + " {"]
        lines += [f"    (void){_cname(p)};" for p in info.params if p not in used]
        declared: set[str] = set()
        self._used = used
        for name in info.local_kinds:
            if name not in loop_vars and name not in top_level:
                lines.append("    " + self._decl(info, name))
                declared.add(name)
        lines += self._stmts(info, body, "    ", declared)
        lines.append("}")
        return f"/* {info.module}.{info.name} */\n" + "\n".join(lines)

    def helpers(self) -> str:
        T_ = self.T
        z, o = self.lit(0.0), self.lit(1.0)
        return "\n".join([
            f"static inline {T_} mip_min({T_} a, {T_} b) {{ return (a < b || a != a) ? a : b; }}",
            f"static inline {T_} mip_max({T_} a, {T_} b) {{ return (a > b || a != a) ? a : b; }}",
            f"static inline {T_} mip_sign({T_} a) {{ return a > {z} ? {o} : (a < {z} ? -{o} : a); }}",
        ])

    def order(self, entries: list[tuple[str, str]]) -> list[FunctionInfo]:
        """Every function reachable from ``entries``, callees first."""
        seen: list[FunctionInfo] = []
        done: set[tuple[str, str]] = set()

        def visit(key):
            if key in done:
                return
            done.add(key)
            info = self.info(*key)
            for c in info.callees:
                visit(c)
            seen.append(info)

        for e in entries:
            visit(e)
        return seen

    def translate(self, entries: list[str]) -> str:
        """C source (helpers + functions, callees first) for ``"module.function"`` entries."""
        keys = []
        for e in entries:
            mod, _, fn = e.partition(".")
            keys.append((mod, fn))
        funcs = self.order(keys)
        return self.helpers() + "\n\n" + "\n\n".join(self.function(f) for f in funcs) + "\n"


def _is_docstring(st: ast.stmt) -> bool:
    return isinstance(st, ast.Expr) and isinstance(st.value, ast.Constant) and isinstance(st.value.value, str)


def _is_int_literal(node: ast.AST) -> bool:
    return isinstance(node, ast.Constant) and isinstance(node.value, int) and not isinstance(node.value, bool)


def _cname(name: str) -> str:
    return name + "_" if name in _C_RESERVED else name


def translate(entries: list[str], precision: str = "float", prefix: str = "mip_") -> str:
    """C99 source of the kernel functions ``entries`` (``"module.function"``) and all they call."""
    return Translator(precision, prefix).translate(entries)
