"""C99 from the kernel source: a translator for the kernel subset of :mod:`mipctl._kernels`.

The subset (defined in the docstring of :mod:`mipctl._kernels`) is small enough to map
statement by statement onto C: scalars become ``T`` (``float`` or ``double``), parameter
vectors ``const T *``, list locals ``T name[N]`` on the stack, ``for i in range(...)`` a C
``for``, ``np.where`` a conditional expression, tuple results output pointers.  The output
keeps the kernel's names, statements and the exact grouping of every operation (Python and C
evaluate ``a + b + c`` alike, and every literal is a floating literal, so there is no integer
division); module constants are inlined.  Anything outside the subset is refused with the
module, function and line.

The stages, one module each: :mod:`.source` reads the kernel modules, :mod:`.branches` prunes
the branches on fixed configuration scalars, :mod:`.analysis` checks the subset and infers the
kinds of :mod:`.kinds`, :mod:`.cexpr` and :mod:`.cfunc` write C expressions and functions with
the vocabulary of :mod:`.csyntax`.  :class:`Translator` ties them together and orders the
functions of one translation unit.

>>> tr = Translator("double")
>>> print(tr.function(tr.info("motors", "clip_duty")))
/* motors.clip_duty */
static double mip_motors_clip_duty(double d) {
    return mip_min(mip_max(d, -1.0), 1.0);
}
"""

from __future__ import annotations

from pathlib import Path

from .analysis import Analyser
from .branches import Branches
from .cexpr import CExpressions
from .cfunc import CFunctions
from .kinds import FunctionInfo
from .source import KERNEL_DIR, load_modules
from ...errors import ExportError

__all__ = ["Translator", "translate"]


class Translator:
    """Translates kernel functions and everything they call into one C99 translation unit."""

    def __init__(self, precision: str = "float", prefix: str = "mip_", kernel_dir: Path = KERNEL_DIR,
                 fixed: dict[str, float] | None = None, constants: dict[str, dict[str, float]] | None = None) -> None:
        if precision not in ("float", "double"):
            raise ExportError(f"precision {precision!r}: must be 'float' or 'double'")
        #: configuration scalars known at translation time: a parameter of this name in any
        #: function is that constant, and an ``if`` comparing it with a constant keeps only the
        #: branch it selects (e.g. ``{"law": 1.0}``: only the chosen control law is translated)
        self.fixed = dict(fixed or {})
        self.precision = precision
        self.prefix = prefix
        #: module constants replaced in this translation (module -> name -> value; :func:`.source.load_modules`)
        self.mods = load_modules(kernel_dir, constants)
        self.analyser = Analyser(self.mods, prefix, Branches(self.fixed, self.mods))
        self.infos = self.analyser.infos
        self.ex = CExpressions(self.analyser, precision)
        self.T, self.sfx = self.ex.T, self.ex.sfx
        self.emit = CFunctions(self.analyser, self.ex)

    def resolve(self, module: str, name: str) -> tuple[str, str] | None:
        """(module, function) that the name ``name`` means inside ``module``, if a kernel function."""
        return self.analyser.resolve(module, name)

    def info(self, module: str, name: str) -> FunctionInfo:
        """The analysis of kernel function ``module.name`` (done on the first request)."""
        return self.analyser.info(module, name)

    def lit(self, v: float) -> str:
        """The C floating literal of ``v`` in the translator's precision."""
        return self.ex.lit(v)

    def signature(self, info: FunctionInfo) -> str:
        """The C prototype of an analysed function."""
        return self.emit.signature(info)

    def function(self, info: FunctionInfo) -> str:
        """The C definition of an analysed function, headed by a comment naming the kernel."""
        return self.emit.function(info)

    def helpers(self) -> str:
        """The ``mip_min``/``mip_max``/``mip_sign`` helpers (NumPy's NaN semantics)."""
        return self.emit.helpers()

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


def translate(entries: list[str], precision: str = "float", prefix: str = "mip_") -> str:
    """C99 source of the kernel functions ``entries`` (``"module.function"``) and all they call."""
    return Translator(precision, prefix).translate(entries)
