"""The first-principles derivation (Kane's method) against the numeric kernels and the paper.

(a) derived accelerations == ``_kernels.accelerations(..., extra=1)`` (the complete model);
(b) the paper's eq. (1)-(3) as printed == ``_kernels.accelerations(..., extra=0)``;
(c) derived − paper == exactly the two terms the kernel's docstring claims;
(d) the derived energy is conserved at zero torque (and dE/dt = motor power otherwise);
(e) the derived mass matrix is symmetric positive definite.
"""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from mipctl import _kernels as K
from mipctl import derivation as D
from mipctl.params import Params, ParamsError

N_STATES = 64
RTOL = 1e-10


# ---------------------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def deriv() -> D.Derivation:
    return D.derive()


@pytest.fixture(scope="module")
def paper() -> D.PaperModelSymbolic:
    return D.paper_symbolic()


def _param_sets(n: int = 4, seed: int = 1) -> list[Params]:
    """Table 2 plus ``n - 1`` valid random perturbations (each field scaled by 0.6..1.5)."""
    rng = np.random.default_rng(seed)
    base = Params.paper()
    out = [base]
    while len(out) < n:
        changes = {k: v * rng.uniform(0.6, 1.5) for k, v in base.to_dict().items()}
        try:
            out.append(base.replace(**changes))
        except ParamsError:
            continue
    return out


PARAM_SETS = _param_sets()


@pytest.fixture(scope="module")
def samples() -> tuple[np.ndarray, np.ndarray]:
    """Random states (x, y, θ, α, α̇, v, θ̇) with |α| < 1.4 and random torques."""
    rng = np.random.default_rng(20240607)
    st = np.empty((N_STATES, 7))
    st[:, 0:2] = rng.uniform(-5, 5, (N_STATES, 2))
    st[:, 2] = rng.uniform(-np.pi, np.pi, N_STATES)
    st[:, 3] = rng.uniform(-1.4, 1.4, N_STATES)
    st[:, 4:7] = rng.uniform(-4, 4, (N_STATES, 3))
    tq = rng.uniform(-3, 3, (N_STATES, 2))
    return st, tq


def _kernel(state, torque, params, extra):
    s, u = state, torque
    return np.array(K.accelerations(s[:, 3], s[:, 4], s[:, 5], s[:, 6], u[:, 0], u[:, 1],
                                    params.as_array(), extra))


def _close(got, want):
    got, want = np.asarray(got), np.asarray(want)
    scale = np.max(np.abs(want), axis=-1, keepdims=True) + 1.0
    np.testing.assert_allclose(got, want, rtol=RTOL, atol=RTOL * scale.min())


def _b_form():
    """b1..b5, T1, T2, c, s and the plain symbols, for the kernel-docstring equations."""
    S = D.symbols()
    B = D.b_constants()
    c, s = sp.cos(S["alpha"]), sp.sin(S["alpha"])
    T1 = B["b2"] * B["b3"] - B["b5"] ** 2 * c**2
    T2 = B["b4"] + B["b1"] * s**2
    return S, B, c, s, T1, T2


# ---------------------------------------------------------------------------- (a), (b)
@pytest.mark.parametrize("params", PARAM_SETS, ids=lambda p: f"M_b={p.M_b:.3g}")
def test_derived_equals_kernel_complete_model(deriv, samples, params):
    """(a) The derivation reproduces the kernel's complete model (extra = 1)."""
    st, tq = samples
    f = D.lambdify_accelerations(deriv)
    _close(np.array(f(st, tq, params)), _kernel(st, tq, params, 1.0))


@pytest.mark.parametrize("params", PARAM_SETS, ids=lambda p: f"M_b={p.M_b:.3g}")
def test_paper_symbolic_equals_kernel_paper_model(paper, samples, params):
    """(b) Eq. (1)-(3) as printed reproduce the kernel's paper model (extra = 0)."""
    st, tq = samples
    f = D.lambdify_accelerations(paper)
    _close(np.array(f(st, tq, params)), _kernel(st, tq, params, 0.0))


def test_paper_model_really_differs(deriv, paper, samples):
    """Guard against (a) and (b) comparing the same thing: the two models do differ."""
    st, tq = samples
    full = np.array(D.lambdify_accelerations(deriv)(st, tq))
    pap = np.array(D.lambdify_accelerations(paper)(st, tq))
    assert np.max(np.abs(full - pap)) > 1e-2


def test_full_model_class_uses_the_derived_dynamics(deriv, samples):
    """FullModel.derivative carries the derived accelerations in slots (α̈, v̇, θ̈) = (4, 5, 6)."""
    from mipctl.models import FullModel

    st, tq = samples
    p = PARAM_SETS[1]
    thdd, vd, aldd = D.lambdify_accelerations(deriv)(st, tq, p)
    xdot = FullModel(p).derivative(st, tq)
    _close(np.stack([xdot[:, 6], xdot[:, 5], xdot[:, 4]]), np.stack([thdd, vd, aldd]))


# ---------------------------------------------------------------------------- (c)
def test_mass_matrix_and_forcing_in_b_form(deriv):
    """The derived equations are exactly those written in the kernel's docstring (extra = 1)."""
    S, B, c, s, T1, T2 = _b_form()
    b1, b2, b3, b4, b5 = (B[f"b{i}"] for i in range(1, 6))
    R, b, g = S["R"], S["b"], S["g"]
    ald, v, thd = S["alpha_dot"], S["v"], S["theta_dot"]
    tr, tl = S["tau_r"], S["tau_l"]
    M_expected = sp.Matrix([[b2, b5 * c, 0], [b5 * c, b3, 0], [0, 0, T2]])
    F_expected = sp.Matrix([
        b1 * s * c * thd**2 + b5 * g * s - (tr + tl),
        b5 * s * (ald**2 + thd**2) + (tr + tl) / R,
        b * (tr - tl) / R - 2 * b1 * s * c * ald * thd - b5 * s * v * thd,
    ])
    assert (deriv.mass_matrix - M_expected).applyfunc(D._simp) == sp.zeros(3, 3)
    assert (deriv.forcing - F_expected).applyfunc(D._simp) == sp.zeros(3, 1)


def test_difference_is_exactly_the_terms_the_kernel_claims():
    """(c) full − paper = the response to ``b5 sinα θ̇²`` (forward equation) and
    ``−b5 sinα v θ̇`` (yaw equation), and nothing else."""
    S, B, c, s, T1, T2 = _b_form()
    b2, b3, b5 = B["b2"], B["b3"], B["b5"]
    v, thd = S["v"], S["theta_dot"]
    # the kernel's linear system  [b3, b5 c; b5 c, b2] (v̇, α̈) = rhs  with the extra rhs term
    Mva = sp.Matrix([[b3, b5 * c], [b5 * c, b2]])
    d_vd, d_aldd = Mva.LUsolve(sp.Matrix([b5 * s * thd**2, 0]))
    expected = {
        "theta_ddot": -b5 * s * v * thd / T2,
        "v_dot": d_vd,
        "alpha_ddot": d_aldd,
    }
    # ... which is, explicitly,
    explicit = {
        "theta_ddot": -b5 * s * v * thd / T2,
        "v_dot": b2 * b5 * s * thd**2 / T1,
        "alpha_ddot": -b5**2 * s * c * thd**2 / T1,
    }
    diff = D.difference_terms()
    assert set(diff) == set(expected)
    for name in expected:
        assert D._simp(diff[name] - expected[name]) == 0, name
        assert sp.simplify(diff[name] - explicit[name]) == 0, name


def test_difference_terms_vanish_without_turning():
    """Both missing terms need θ̇ ≠ 0: without yaw rate the paper's model is exact."""
    S = D.symbols()
    for name, expr in D.difference_terms().items():
        assert expr.subs(S["theta_dot"], 0) == 0, name


# ---------------------------------------------------------------------------- (d)
def _energy_rate(deriv: D.Derivation) -> sp.Expr:
    E = deriv.energy
    return (sp.diff(E, deriv.alpha) * deriv.alpha_dot
            + sp.diff(E, deriv.alpha_dot) * deriv.alpha_ddot
            + sp.diff(E, deriv.v) * deriv.v_dot
            + sp.diff(E, deriv.theta_dot) * deriv.theta_ddot)


def test_energy_conserved_at_zero_torque(deriv):
    """(d) dE/dt along the derived dynamics is identically zero when τ_r = τ_l = 0."""
    rate = _energy_rate(deriv).subs({deriv.tau_r: 0, deriv.tau_l: 0})
    assert D._simp(rate) == 0


def test_energy_rate_is_motor_power(deriv):
    """dE/dt = τ_r (φ̇_r − α̇) + τ_l (φ̇_l − α̇): the motors do work on wheel and body."""
    assert D._simp(_energy_rate(deriv) - deriv.input_power) == 0


def test_energy_numeric_zero_torque(deriv, samples):
    """(d) numerically too, and the derived energy equals the kernel's energy."""
    st, _ = samples
    S = D.symbols()
    rate = sp.lambdify([S[n] for n in ("alpha", "alpha_dot", "v", "theta_dot")]
                       + [S[n] for n in D.PARAM_NAMES],
                       _energy_rate(deriv).subs({deriv.tau_r: 0, deriv.tau_l: 0}))
    Efun = D.lambdify_energy(deriv)
    for p in PARAM_SETS:
        vals = [getattr(p, n) for n in D.PARAM_NAMES]
        r = rate(st[:, 3], st[:, 4], st[:, 5], st[:, 6], *vals)
        assert np.max(np.abs(r)) < 1e-9
        E_kernel = K.energy(st[:, 3], st[:, 4], st[:, 5], st[:, 6], p.as_array())
        _close(Efun(st, p), E_kernel)


# ---------------------------------------------------------------------------- (e)
def test_mass_matrix_symmetric_positive_definite(deriv, samples):
    """(e) M is symbolically symmetric and numerically positive definite."""
    M = deriv.mass_matrix
    assert (M - M.T).applyfunc(D._simp) == sp.zeros(3, 3)
    S = D.symbols()
    Mf = sp.lambdify([S["alpha"]] + [S[n] for n in D.PARAM_NAMES], M)
    st, _ = samples
    alphas = np.concatenate([st[:, 3], [0.0, np.pi / 2, -np.pi / 2, np.pi]])
    for p in PARAM_SETS:
        vals = [getattr(p, n) for n in D.PARAM_NAMES]
        for a in alphas:
            m = np.array(Mf(a, *vals), dtype=float)
            np.testing.assert_allclose(m, m.T, atol=0)
            assert np.linalg.eigvalsh(m).min() > 0


# ---------------------------------------------------------------------------- details
def test_constraints(deriv):
    """No side-slip (w = 0) and rolling without slip of both wheels."""
    S = D.symbols()
    R, b, v, thd = S["R"], S["b"], S["v"], S["theta_dot"]
    assert deriv.constraints["w"] == 0
    assert sp.simplify(deriv.constraints["phi_r_dot"] - (v + b * thd) / R) == 0
    assert sp.simplify(deriv.constraints["phi_l_dot"] - (v - b * thd) / R) == 0


def test_upright_rest_is_equilibrium(deriv):
    S = D.symbols()
    zero = {S[n]: 0 for n in ("alpha", "alpha_dot", "v", "theta_dot", "tau_r", "tau_l")}
    assert [sp.simplify(a.subs(zero)) for a in deriv.accelerations] == [0, 0, 0]


def test_lambdify_broadcasts(deriv):
    f = D.lambdify_accelerations(deriv)
    st = np.zeros((2, 3, 7))
    st[..., 3] = 0.1
    out = f(st, np.zeros(2))
    assert all(o.shape == (2, 3) for o in out)


def test_paper_model_conserves_the_same_energy(deriv, paper):
    """The two missing terms are gyroscopic (v·b5 sinα θ̇² − θ̇·b5 sinα v θ̇ = 0): the paper's
    model conserves the same energy, so energy conservation alone cannot detect them."""
    E = deriv.energy
    rate = (sp.diff(E, deriv.alpha) * deriv.alpha_dot
            + sp.diff(E, deriv.alpha_dot) * paper.alpha_ddot
            + sp.diff(E, deriv.v) * paper.v_dot
            + sp.diff(E, deriv.theta_dot) * paper.theta_ddot)
    assert D._simp(rate.subs({deriv.tau_r: 0, deriv.tau_l: 0})) == 0


@pytest.mark.parametrize("extra", [0.0, 1.0])
def test_pfl_torques_invert_the_symbolic_models(deriv, paper, samples, extra):
    """``_kernels.pfl_torques`` gives θ̈ = u1, α̈ = u2 exactly on the symbolic model it targets."""
    st, u = samples
    p = PARAM_SETS[2]
    tr, tl = K.pfl_torques(st[:, 3], st[:, 4], st[:, 5], st[:, 6], u[:, 0], u[:, 1],
                           p.as_array(), extra)
    f = D.lambdify_accelerations(deriv if extra else paper)
    thdd, _, aldd = f(st, np.stack([tr, tl], axis=-1), p)
    _close(np.stack([thdd, aldd]), np.stack([u[:, 0], u[:, 1]]))


def test_push_jump_kernel_equals_the_symbolic_jump(deriv):
    """The velocity jump of a push (Δq̇ = M⁻¹ Jᵀ P̂ from the derived kinetic energy)."""
    from mipctl._kernels import dynamics as KD

    jump = D.impulse_jump(deriv)
    S = D.symbols()
    F, h, Y = sp.symbols("F h Y", real=True)
    fn = sp.lambdify([S["alpha"], F, h, Y, *(S[n] for n in D.PARAM_NAMES)], list(jump))
    P0 = Params.paper()
    PV = P0.as_array()
    vals = [float(getattr(P0, n)) for n in D.PARAM_NAMES]
    for al, imp, height, yaw in [(0.0, 1.0, 0.3, 0.0), (0.4, -2.0, 0.05, 0.7), (-1.2, 0.5, 0.0, -0.2)]:
        want = fn(al, imp, height, yaw, *vals)
        got = KD.push_jump(al, imp, height, yaw, PV)
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-15)
