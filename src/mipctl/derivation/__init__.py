"""Equations of motion of the MIP derived from first principles (Kane's method).

This package is the single source of truth for the physics of :mod:`mipctl`: the numeric
kernel :func:`mipctl._kernels.accelerations` (``extra=1``, the "complete" model) is tested
against :func:`derive`, and the paper's model, eq. (1)-(3) as printed in the paper (its
section 2), is available symbolically from :func:`paper_symbolic`.

Model (see ``docs/model.md`` for the full write-up)
--------------------------------------------------
Frames
    ``N`` inertial (X, Y, Z up); ``A`` vehicle frame, ``N`` rotated by the heading θ about
    Z (A.x forward, A.y along the axle to the left, A.z up); ``B`` pendulum body, ``A``
    rotated by the pitch α about A.y (so B.z = sinα A.x + cosα A.z: α > 0 puts the body's
    centre of mass ahead of the axle); ``W_r``, ``W_l`` wheels, ``A`` rotated by φ_r, φ_l
    about A.y.
Generalised coordinates
    q = (x, y, θ, α, φ_r, φ_l).  The wheel angles are *absolute*, i.e. measured in the
    vehicle frame A (from the vertical), not relative to the body; the motor shaft angle is
    φ − α.
Generalised speeds
    u = (α̇, v, θ̇ | w, ω_r, ω_l): α̇ = u_α, the axle-midpoint velocity in A,
    v = ẋ cosθ + ẏ sinθ (forward) and w = −ẋ sinθ + ẏ cosθ (lateral), θ̇ = u_θ,
    φ̇_r = ω_r, φ̇_l = ω_l.  Independent: (α̇, v, θ̇); dependent: (w, ω_r, ω_l).
Constraints (nonholonomic)
    The contact point of each wheel (a point of the wheel, R below its centre) has zero
    velocity in N: the forward components give ω_r = (v + bθ̇)/R, ω_l = (v − bθ̇)/R (no
    slip), the lateral components give w = 0 (no side-slip, the same equation for both
    wheels), the vertical components vanish identically.
Bodies
    pendulum body (mass M_b at c_z B.z from the axle midpoint, central inertia
    diag(I_x, I_y, I_z) in B); two wheels (mass M_w at ±b A.y, inertia I_wa about the axle,
    I_wd about any diameter).
Loads
    gravity −m g Z on every body; motor torques τ_r A.y on the right wheel and −τ_r A.y on
    the body, τ_l A.y on the left wheel and −τ_l A.y on the body.  The right wheel sits at
    −b A.y, so τ_r − τ_l > 0 turns the robot counter-clockwise.

The result, in the ``(α̈, v̇, θ̈)`` form ``M(α) u̇ = F``, is (c = cosα, s = sinα,
τ = τ_r + τ_l, b1..b5 of eq. (3))::

    b2 α̈ + b5 c v̇           = b5 g s + b1 s c θ̇²               − τ
    b5 c α̈ + b3 v̇           = b5 s α̇² + b5 s θ̇²               + τ / R
    (b4 + b1 s²) θ̈         = −2 b1 s c α̇ θ̇ − b5 s v θ̇        + b (τ_r − τ_l) / R

The paper's model (1)-(3) lacks the two terms containing ``b5 s θ̇²`` (forward equation)
and ``b5 s v θ̇`` (yaw equation); :func:`difference_terms` gives the resulting difference
of the explicit accelerations.
"""

from .algebra import PARAM_NAMES, b_constants, simp, symbols
from .impulse import impulse_jump
from .kane import Derivation, derive
from .numeric import lambdify_accelerations, lambdify_energy
from .paper import PaperModelSymbolic, difference_terms, paper_symbolic

__all__ = [
    "Derivation",
    "PaperModelSymbolic",
    "PARAM_NAMES",
    "derive",
    "paper_symbolic",
    "b_constants",
    "impulse_jump",
    "lambdify_accelerations",
    "lambdify_energy",
    "difference_terms",
    "symbols",
]

#: the canonical simplification under its former name (used by the tests)
_simp = simp
