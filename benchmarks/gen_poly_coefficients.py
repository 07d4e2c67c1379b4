"""Regenerate the constants of the polynomial sin/cos/atan2 in ``mipctl.engine.fastmath``.

    python benchmarks/gen_poly_coefficients.py

* pi/2 split in three parts of 33, 33 and 53 bits (Cody-Waite reduction: q * part exact
  for |q| < 2**20);
* atan(t) = t + t s A(s), s = t², |t| <= tan(pi/8): Chebyshev fit (mpmath.chebyfit, 200-bit
  arithmetic) of A(s) = (atan(√s)/√s − 1)/s, degree 10.

sin/cos use their Taylor coefficients 1/n! (truncation < 1e-19 on [-pi/4, pi/4]).
"""

import mpmath as mp

mp.mp.prec = 200


def split(v, bits):
    e = mp.floor(mp.log(abs(v), 2))
    scale = mp.mpf(2) ** (bits - 1 - e)
    return mp.nint(v * scale) / scale


pio2 = mp.pi / 2
p1 = split(pio2, 33)
p2 = split(pio2 - p1, 33)
p3 = mp.mpf(float(pio2 - p1 - p2))
print("_TWO_OVER_PI =", repr(float(2 / mp.pi)))
for name, v in (("_PIO2_1", p1), ("_PIO2_2", p2), ("_PIO2_3", p3)):
    assert mp.mpf(float(v)) == v
    print(f"{name} = {float(v)!r}")

smax = mp.tan(mp.pi / 8) ** 2


def g(s):
    if s == 0:
        return mp.mpf(-1) / 3
    t = mp.sqrt(s)
    return (mp.atan(t) / t - 1) / s


poly, err = mp.chebyfit(g, [0, smax], 11, error=True)
print("_A =", tuple(float(c) for c in poly), f"# fit error {mp.nstr(err * smax, 3)} relative to t")
print("_TAN_PI_8 =", repr(float(mp.tan(mp.pi / 8))))
