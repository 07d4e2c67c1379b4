"""Branch-free polynomial ``sin``, ``cos``, ``arctan2`` and ``tanh`` for the compiled builds.

Having no calls, they are inlined: no spilling of every live register around a libm call
(all xmm registers are caller-saved), and no branches, so that LLVM can vectorise a loop
over trajectories.  Accuracy against the C library: ``sin``/``cos`` within 1 ulp for
``|x| < 1e3`` (2 ulp up to 1e5), ``arctan2`` within 2 ulp, ``tanh`` within 4e-16 absolute
and 2 ulp relative (``tests/test_fastmath.py``).

:data:`SCALAR_NP` and :data:`POLY_NP` are what ``np`` means inside the compiled copies of
the kernels: NumPy, with ``where`` a scalar select (the kernels are called on scalars
there), ``sqrt`` the LLVM instruction and, in :data:`POLY_NP`, the trigonometric functions
and ``tanh`` replaced.
"""

from __future__ import annotations

import types

import numpy as np
from llvmlite import ir
from numba.core import cgutils
from numba.core import types as nbtypes
from numba.extending import intrinsic

from .jit import jit

__all__ = ["poly_sin", "poly_cos", "poly_arctan2", "poly_tanh", "sqrt", "select", "SCALAR_NP", "POLY_NP"]

_MATH_OPTS = dict(inline="always", error_model="numpy")


def _math(fn):
    """``fn`` compiled as one of mipctl's functions (:func:`mipctl.engine.jit.jit`: its own LLVM
    options), inlined into its callers, under a name of mipctl's own."""
    fn.__qualname__ = f"{fn.__qualname__}__mipctl_fastmath"
    return jit(fn, cache=False, **_MATH_OPTS)

# Cody-Waite reduction by pi/2 (three parts of 33, 33 and 53 bits: q * part is exact for
# |q| < 2**20), then the Taylor series of sin and cos on [-pi/4, pi/4] (truncation < 1e-19).
_TWO_OVER_PI = 0.6366197723675814
_PIO2_1 = 1.5707963267341256
_PIO2_2 = 6.077100506303966e-11
_PIO2_3 = 2.0222662487959506e-21
_S1, _S2, _S3, _S4 = -1.0 / 6.0, 1.0 / 120.0, -1.0 / 5040.0, 1.0 / 362880.0
_S5, _S6, _S7, _S8 = -1.0 / 39916800.0, 1.0 / 6227020800.0, -1.0 / 1307674368000.0, 1.0 / 355687428096000.0
_C1, _C2, _C3, _C4 = -0.5, 1.0 / 24.0, -1.0 / 720.0, 1.0 / 40320.0
_C5, _C6, _C7, _C8 = -1.0 / 3628800.0, 1.0 / 479001600.0, -1.0 / 87178291200.0, 1.0 / 20922789888000.0
_C9 = -1.0 / 6402373705728000.0
# atan(t) = t + t s A(s), s = t**2, |t| <= tan(pi/8): Chebyshev fit of degree 10 in s
# (mpmath.chebyfit, 200-bit; fit error 5e-18 relative; regenerate with
# ``python benchmarks/gen_poly_coefficients.py``)
_A = (-0.01917688711906226, 0.03923165829558719, -0.0508544973794026, 0.0585814891280221,
      -0.06664511447381948, 0.07692183190826087, -0.09090904578123903, 0.11111111015256361,
      -0.14285714284666542, 0.1999999999999552, -0.3333333333333333)
_A0, _A1, _A2, _A3, _A4, _A5, _A6, _A7, _A8, _A9, _A10 = _A
_TAN_PI_8 = 0.41421356237309503
_PI_4 = 0.7853981633974483
_PI_2 = 1.5707963267948966
_PI = 3.141592653589793


@_math
def _reduce(x):
    q = np.floor(x * _TWO_OVER_PI + 0.5)
    r = ((x - q * _PIO2_1) - q * _PIO2_2) - q * _PIO2_3
    m = q - 4.0 * np.floor(q * 0.25)  # quadrant 0..3 (NaN for non-finite x)
    return r, m


@_math
def _sin_poly(r):
    # r + r z (S1 + S2 z + ... + S8 z^7), Estrin's scheme (short dependency chain)
    z = r * r
    z2 = z * z
    z4 = z2 * z2
    p = ((_S1 + _S2 * z) + (_S3 + _S4 * z) * z2) + ((_S5 + _S6 * z) + (_S7 + _S8 * z) * z2) * z4
    return r + (r * z) * p


@_math
def _cos_poly(r):
    # 1 + z (C1 + C2 z + ... + C9 z^8), Estrin's scheme
    z = r * r
    z2 = z * z
    z4 = z2 * z2
    z8 = z4 * z4
    p = (((_C1 + _C2 * z) + (_C3 + _C4 * z) * z2) + ((_C5 + _C6 * z) + (_C7 + _C8 * z) * z2) * z4
         + _C9 * z8)
    return 1.0 + z * p


@_math
def poly_sin(x):
    """sin(x) without calls or branches (selects only); NaN for non-finite x."""
    r, m = _reduce(x)
    sp = _sin_poly(r)
    cp = _cos_poly(r)
    v = cp if (m == 1.0 or m == 3.0) else sp
    return -v if m >= 2.0 else v


@_math
def poly_cos(x):
    """cos(x) without calls or branches; shares the reduction with :func:`poly_sin` (CSE)."""
    r, m = _reduce(x)
    sp = _sin_poly(r)
    cp = _cos_poly(r)
    v = sp if (m == 1.0 or m == 3.0) else cp
    return -v if (m == 1.0 or m == 2.0) else v


@_math
def poly_arctan2(y, x):
    """atan2(y, x) without calls or branches; (0, 0) -> 0, signs as the C library except
    ``x = -0.0`` (treated as +0: (±0, -0) -> ±0).  Non-finite input -> NaN.

    With a = min(|x|, |y|) / max(|x|, |y|): atan(a) = atan(t) (+ pi/4 when a > tan(pi/8),
    with t = (a - 1)/(a + 1), computed as one division), then the octant's offset and sign
    are applied in one multiply-add at the end (they do not wait for the polynomial).
    """
    ax = abs(x)
    ay = abs(y)
    mx = max(ax, ay)
    mn = min(ax, ay)
    big = mn > _TAN_PI_8 * mx
    num = mn - mx if big else mn
    den = mn + mx if big else mx
    t = num / den
    t = 0.0 if ax + ay == 0.0 else t
    s = t * t
    s2 = s * s
    s4 = s2 * s2
    s8 = s4 * s4
    # p = A10 + A9 s + ... + A0 s^10
    p = (((_A10 + _A9 * s) + (_A8 + _A7 * s) * s2) + ((_A6 + _A5 * s) + (_A4 + _A3 * s) * s2) * s4
         + ((_A2 + _A1 * s) + _A0 * s2) * s8)
    # result = off + sg * atan(t), atan(t) = t + t s p
    off = _PI_4 if big else 0.0
    sg = 1.0
    swap = ay > ax
    off = _PI_2 - off if swap else off
    sg = -sg if swap else sg
    neg = x < 0.0
    off = _PI - off if neg else off
    sg = -sg if neg else sg
    neg_y = y < 0.0
    off = -off if neg_y else off
    sg = -sg if neg_y else sg
    st = sg * t
    nan_in = (x - x) + (y - y)  # 0, or NaN for non-finite input (max/min would drop a NaN)
    return ((off + st) + (st * s) * p) + nan_in


# tanh(x) = sign(x) · (−m)/(2 + m), m = expm1(−2|x|), with expm1 from the Cody-Waite reduction
# u = k ln2 + r (|r| ≤ ln2/2), expm1(u) = 2^k expm1(r) + (2^k − 1) and the Taylor series of
# expm1(r) to r^14 (truncation < 3e-18 relative); |x| is clamped at 20 (tanh = ±1 to rounding).
_LN2_HI = 0.6931471803691238
_LN2_LO = 1.9082149292705877e-10
_INV_LN2 = 1.4426950408889634
_E2, _E3, _E4, _E5, _E6, _E7 = 1.0 / 2, 1.0 / 6, 1.0 / 24, 1.0 / 120, 1.0 / 720, 1.0 / 5040
_E8, _E9, _E10, _E11 = 1.0 / 40320, 1.0 / 362880, 1.0 / 3628800, 1.0 / 39916800
_E12, _E13, _E14 = 1.0 / 479001600, 1.0 / 6227020800, 1.0 / 87178291200


#: 1.5·2⁵²: a whole number k with |k| < 2⁵¹ added to it lands in [2⁵², 2⁵³), where the ulp is 1,
#: so the sum is exact and its bit pattern is that of 1.5·2⁵² plus k
_ROUND_MAGIC = 6755399441055744.0
_ROUND_MAGIC_BITS = 0x4338000000000000


@intrinsic
def _exp2_int(typingctx, k):
    """2^k for a whole number k in [−1022, 1023] given as a float: the exponent field set
    directly, with k read off the bits of k + 1.5·2⁵² (add, bitcast, integer add, shift,
    bitcast: all of it vectorises with AVX2, which has no packed double → int64 conversion:
    ``fptosi`` on a vector became four scalar conversions and the shuffles to gather them)."""
    if not isinstance(k, nbtypes.Float):
        return None

    def codegen(context, builder, signature, args):
        i64 = ir.IntType(64)
        f64 = ir.DoubleType()
        shifted = builder.bitcast(builder.fadd(args[0], ir.Constant(f64, _ROUND_MAGIC)), i64)
        biased = builder.add(shifted, ir.Constant(i64, 1023 - _ROUND_MAGIC_BITS))   # k + 1023
        return builder.bitcast(builder.shl(biased, ir.Constant(i64, 52)), f64)

    return nbtypes.float64(k), codegen


@_math
def _expm1_neg(u):
    """expm1(u) for −40 ≤ u ≤ 0, relative error a few ulp."""
    k = np.floor(u * _INV_LN2 + 0.5)
    r = (u - k * _LN2_HI) - k * _LN2_LO
    r2 = r * r
    r4 = r2 * r2
    r8 = r4 * r4
    p = (((_E2 + _E3 * r) + (_E4 + _E5 * r) * r2) + ((_E6 + _E7 * r) + (_E8 + _E9 * r) * r2) * r4
         + (((_E10 + _E11 * r) + (_E12 + _E13 * r) * r2) + _E14 * r4) * r8)
    em = r + r2 * p                      # expm1(r)
    s = _exp2_int(k if k == k else 0.0)  # 2^k, k in [-58, 0] (no NaN reaches the conversion)
    return s * em + (s - 1.0)


@_math
def poly_tanh(x):
    """tanh(x) without calls or branches; NaN for NaN."""
    a = min(abs(x), 20.0)
    a = a if x == x else x               # keep a NaN
    m = _expm1_neg(-2.0 * a)
    t = (0.0 - m) / (2.0 + m)
    return -t if x < 0.0 else t


@intrinsic
def _llvm_sqrt(typingctx, x):
    """``llvm.sqrt.f64``: IEEE square root (correctly rounded, as the C library's) as an
    instruction; numba's ``np.sqrt`` calls the C library, which stops vectorisation."""
    if not isinstance(x, nbtypes.Float):
        return None

    def codegen(context, builder, signature, args):
        fnty = ir.FunctionType(ir.DoubleType(), [ir.DoubleType()])
        fn = cgutils.get_or_insert_function(builder.module, fnty, "llvm.sqrt.f64")
        return builder.call(fn, [builder.fpext(args[0], ir.DoubleType()) if x != nbtypes.float64 else args[0]])

    return nbtypes.float64(x), codegen


@_math
def sqrt(x):
    """``np.sqrt`` on a scalar, as an instruction (NaN for x < 0)."""
    return _llvm_sqrt(x)


@_math
def select(cond, a, b):
    """``np.where`` on scalars."""
    return a if cond else b


class _NumpyLike(types.ModuleType):
    """``numpy`` as seen by the compiled kernels: some functions replaced, the rest NumPy's."""

    def __getattr__(self, name):
        return getattr(np, name)


SCALAR_NP = _NumpyLike("mipctl._scalar_numpy")
SCALAR_NP.where = select
SCALAR_NP.sqrt = sqrt

POLY_NP = _NumpyLike("mipctl._poly_numpy")
POLY_NP.where = select
POLY_NP.sqrt = sqrt
POLY_NP.sin = poly_sin
POLY_NP.cos = poly_cos
POLY_NP.arctan2 = poly_arctan2
POLY_NP.tanh = poly_tanh
