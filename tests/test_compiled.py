"""The compiled builds (mipctl.engine.compiled) against the plain kernels, the polynomial
functions against the C library, and the closed loop's compiled path against the NumPy path
(every built-in law: tests/test_engine.py)."""

import inspect
import math

import numpy as np
import pytest

from mipctl import PaperController, Params, Realism, simulate
from mipctl._kernels import dynamics as K
from mipctl._kernels import metrics as KM
from mipctl._kernels import realism as KR
from mipctl.engine import compiled as C
from mipctl.engine import fastmath as FM


def test_compiled_equals_numpy_path_goal_limit_stage():
    x0 = [0.5, 1.0, -2.0, 0.4, -0.5, 0.3, 0.2]
    ctrl = PaperController(stage="toward", gains={"k5": 0.05}, goal=(1.0, -2.0, 0.7))
    kw = dict(model="full", duration=1.0, controller=ctrl, record_every=7,
              realism=Realism.ideal().replace(saturation=0.45))
    a = simulate(x0, compiled=True, **kw)
    b = simulate(x0, compiled=False, **kw)
    assert np.nanmax(np.abs(a.torques)) == pytest.approx(0.45)  # the limit is active
    assert a.status == b.status
    np.testing.assert_allclose(a.states, b.states, rtol=0, atol=1e-12)
    np.testing.assert_allclose(a.torques, b.torques, rtol=0, atol=1e-12)


@pytest.mark.parametrize("x0", [[0, 0, 0, 1.45, 6.0, 0, 0], [0, 0, 0, -1.4, -8.0, 1.0, 2.0]])
def test_compiled_stops_like_numpy_path(x0):
    a = simulate(x0, duration=2.0, compiled=True, record_every=3)
    b = simulate(x0, duration=2.0, compiled=False, record_every=3)
    assert a.status == b.status == "fell"
    assert a.t_end == b.t_end
    np.testing.assert_allclose(a.final_state, b.final_state, rtol=0, atol=1e-12)
    assert len(a.t) == len(b.t)


# ---------------------------------------------------------------- jitted kernels == plain kernels
def _random_args(fn, rng):
    names = list(inspect.signature(fn).parameters)
    P = Params.paper().as_array() * rng.uniform(0.8, 1.2, 10)
    args = []
    for nm in names:
        if nm == "P":
            args.append(P)
        elif nm == "K":
            args.append(rng.uniform(0.1, 2.0, 6))
        elif nm == "extra":
            args.append(float(rng.integers(0, 2)))
        elif nm == "stage":
            args.append(int(rng.integers(0, 3)))
        elif nm in ("al",):
            args.append(rng.uniform(-1.5, 1.5))
        else:
            args.append(rng.uniform(-4, 4))
    return args


_KERNELS = [n for n, f in vars(K).items() if inspect.isfunction(f) and f.__module__ == K.__name__]


@pytest.mark.parametrize("variant", ["exact", "poly", "fast"])
@pytest.mark.parametrize("name", _KERNELS)
def test_jitted_kernel_equals_plain(variant, name, rng):
    plain = getattr(K, name)
    jitted = C.variant(variant).compiled[name]
    assert jitted is not plain and hasattr(jitted, "py_func")
    for _ in range(60):
        args = _random_args(plain, rng)
        want = np.atleast_1d(np.asarray(plain(*args), dtype=float))
        got = np.atleast_1d(np.asarray(jitted(*args), dtype=float))
        np.testing.assert_allclose(got, want, rtol=1e-13, atol=1e-13, err_msg=f"{name}{tuple(args)}")


@pytest.mark.parametrize("variant", ["exact", "fast"])
def test_jitted_realism_and_metrics_kernels_equal_plain(variant, rng):
    v = C.variant(variant).compiled
    keys = np.array([0, 1, 2**63 + 7, 12345678901234567], dtype=np.uint64)
    for k in keys:
        for c in (0, 1, 999):
            want = KR.state_noise(np.array([k]), np.array([c], dtype=np.uint64))
            got = v["state_noise"](np.uint64(k), np.uint64(c))
            np.testing.assert_allclose(np.ravel(want), got, rtol=1e-13, atol=1e-13)
    P = Params.paper().as_array()
    for _ in range(30):
        s = tuple(rng.uniform(-2, 2, 7))
        tr, tl = rng.uniform(-1, 1, 2)
        want = KR.derivative_friction(*s, tr, tl, P, 1.0, 0.01, 0.03, 0.02)
        got = v["derivative_friction"](*s, tr, tl, tuple(P), 1.0, 0.01, 0.03, 0.02)
        np.testing.assert_allclose(got, want, rtol=1e-13, atol=1e-13)
        m = tuple(rng.uniform(0, 1, 12))
        cfg = (True, 0.01, 1e-3, 0.01, 0.0175, 1e-3, 4.0, 1.5)   # some states beyond the run-away bounds
        want = KM.status_step(s, tr, tl, (0.1, 0.2, 0.3), True, False, False, cfg, 5.0, m)
        got = v["status_step"](s, tr, tl, (0.1, 0.2, 0.3), True, False, False, cfg, 5.0, m)
        assert bool(want[0]) == got[0]
        np.testing.assert_allclose(np.array(got[2]), np.array(want[2], dtype=float), rtol=1e-13, atol=1e-13)


def test_noise_is_standard_normal():
    """The counter-based normals: mean 0, variance 1, uncorrelated channels, independent keys."""
    keys = np.repeat(np.arange(50, dtype=np.uint64), 400)
    samples = np.tile(np.arange(400, dtype=np.uint64), 50)
    z = np.stack(KR.state_noise(keys * np.uint64(0x1234567), samples))
    assert abs(z.mean()) < 0.01 and abs(z.var() - 1.0) < 0.02
    c = np.corrcoef(z)
    assert np.max(np.abs(c - np.eye(7))) < 0.03
    # Kolmogorov-Smirnov against N(0, 1)
    from scipy import stats
    assert stats.kstest(z.ravel(), "norm").pvalue > 1e-3


def test_compiled_names_carry_source_hash():
    # numba caches by name + line and re-validates against the function's own file only;
    # the hash of every kernel and loop source in the name keeps stale machine code out
    v = C.variant("poly")
    assert C.SOURCE_TAG in v.compiled["accelerations"].py_func.__qualname__
    loop = C.law_loop("paper", "poly")
    assert C.SOURCE_TAG in loop.rows.py_func.__qualname__
    assert (v.compiled["accelerations"].py_func.__qualname__
            != C.variant("exact").compiled["accelerations"].py_func.__qualname__)


# ---------------------------------------------------------------- polynomial trig
def test_poly_trig_accuracy(rng):
    from numba import njit

    @njit(error_model="numpy")
    def ev(x, y):
        a = np.empty_like(x)
        b = np.empty_like(x)
        c = np.empty_like(x)
        for i in range(x.size):
            a[i] = FM.poly_sin(x[i])
            b[i] = FM.poly_cos(x[i])
            c[i] = FM.poly_arctan2(y[i], x[i])
        return a, b, c

    for scale in (1.6, 50.0, 1e4):
        x = rng.uniform(-scale, scale, 20000)
        y = rng.normal(size=x.size) * scale
        s, c, a = ev(x, y)
        for got, want in ((s, np.sin(x)), (c, np.cos(x)), (a, np.arctan2(y, x))):
            assert np.max(np.abs(got - want)) <= 4 * np.spacing(max(1.0, scale * 1e-3)) + 5e-16
    special = np.array([0.0, np.inf, -np.inf, np.nan, 1.0, -1.0, 0.0])
    ys = np.array([0.0, 1.0, 1.0, 1.0, np.nan, 0.0, -2.0])
    s, c, a = ev(special, ys)
    assert s[0] == 0.0 and c[0] == 1.0 and a[0] == 0.0
    assert np.all(np.isnan(s[1:4])) and np.all(np.isnan(c[1:4]))
    assert np.isnan(a[3]) and np.isnan(a[4])
    assert a[5] == pytest.approx(math.pi) and a[6] == pytest.approx(-math.pi / 2)


def _elementwise(fn):
    """A compiled loop applying the compiled one-argument function ``fn`` to each element
    (the loop vectorises, as the engine's passes do)."""
    from numba import njit

    @njit(error_model="numpy")
    def ev(x):
        out = np.empty_like(x)
        for i in range(x.size):
            out[i] = fn(x[i])
        return out

    return ev


def test_exp2_int_is_exact_over_the_exponent_range():
    """2^k from the bits of k + 1.5·2⁵² equals the power of two for every whole k the double
    format has (it scales tanh's expm1), in a vectorised loop and called on one number."""
    from numba import njit

    k = np.arange(-1022.0, 1024.0)
    np.testing.assert_array_equal(_elementwise(FM._exp2_int)(k), np.ldexp(1.0, k.astype(int)))
    one = njit(lambda v: FM._exp2_int(v))
    assert (one(-3.0), one(0.0), one(1023.0), one(-1022.0)) == (0.125, 1.0, 2.0 ** 1023, 2.0 ** -1022)


def test_poly_tanh_accuracy():
    ev = _elementwise(FM.poly_tanh)
    x = np.concatenate([np.linspace(-30, 30, 100001), np.geomspace(1e-300, 3, 20001), -np.geomspace(1e-12, 3, 2001)])
    got, want = ev(x), np.tanh(x)
    assert np.max(np.abs(got - want)) <= 4e-16
    nz = want != 0
    assert np.max(np.abs(got[nz] - want[nz]) / np.abs(want[nz])) <= 3 * np.finfo(float).eps
    special = ev(np.array([np.nan, np.inf, -np.inf, 0.0]))
    assert np.isnan(special[0]) and special[1] == 1.0 and special[2] == -1.0 and special[3] == 0.0


def test_task_passes_equal_the_numpy_task_kernels():
    """The vector environment's compiled observation and reward passes (one row after the
    other through the compiled task kernels) against the task kernels on NumPy arrays: the
    observation to float32 rounding, the reward to 1e-12, the end flag exactly; rows that are
    not finite, fallen or outside the arena included."""
    from mipctl._kernels import task as KT

    rng = np.random.default_rng(11)
    n = 200
    S = np.column_stack([rng.uniform(-6, 6, n), rng.uniform(-6, 6, n), rng.uniform(-9, 9, n),
                         rng.uniform(-1.6, 1.6, n), rng.uniform(-60, 60, n), rng.uniform(-12, 12, n),
                         rng.uniform(-60, 60, n)])
    S[0, 3] = np.nan
    S[1, 5] = np.inf
    G = np.column_stack([rng.uniform(-2, 2, n), rng.uniform(-2, 2, n), rng.uniform(-4, 4, n)])
    tau = rng.uniform(-2, 2, (n, 2))
    W = np.array([1.0, 0.5, 2.0, 0.1, 1.5, 0.6, 4.0])
    obs = np.empty((n, 8), dtype=np.float32)
    C.shared_pass("observation_pass")(S, G, 4.0, obs)
    want = np.stack(KT.observation(*S.T, *G.T, 4.0), axis=-1)
    np.testing.assert_allclose(obs, want.astype(np.float32), rtol=2e-7, atol=1e-7)
    out = (np.empty(n), np.empty(n, dtype=bool), np.empty(n), np.empty(n))
    C.shared_pass("reward_pass")(S, G, tau, W, *out)
    with np.errstate(invalid="ignore"):
        r, term, dist, eth = KT.reward_end(*S.T, *G.T, tau[:, 0], tau[:, 1], W)
    np.testing.assert_array_equal(out[1], term)
    assert term[:2].all() and 0 < term.sum() < n          # both kinds of rows are there
    np.testing.assert_allclose(out[0], r, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(out[2], dist, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(out[3], eth, rtol=0, atol=1e-12)
    with pytest.raises(ValueError, match="must be one of"):
        C.shared_pass("run_block")
