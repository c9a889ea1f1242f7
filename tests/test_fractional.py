"""Tests of analysis.fractional (fractional oscillator, paper eqs. 1-7) and its figure.

Reference values used here (all measured with this code, see the module docstring):
* the fast solver agrees with the literal dense assembly of eqs. (5)-(7) to ~1e-13;
* α = 1: order 2.00 against the sinh solution; λ = 0: max-norm order ≈ α
  (α ≤ 0.75) against h_bed (1 - t/T)^α, pointwise order → 1 at t = T/2;
* float64 vs 40-digit mpmath solution of the same discrete system: ≤ 3e-14 at n = 60.
"""
import csv
import math
import os

import mpmath
import numpy as np
import pytest
import scipy.linalg

from analysis import fractional as F
from analysis.figures import fractional as FF


def rel_err(a, b):
    return np.max(np.abs(a - b)) / np.max(np.abs(b))


# --------------------------------------------------------------------------------------
# solver against the literal dense reference
# --------------------------------------------------------------------------------------
CASES = [(1.0, 0.0), (1.0, 2.1), (0.58, 2.1), (0.75, 0.5), (0.3, 100.0), (0.05, 1e4),
         (0.99, 1e-8), (0.58, 0.0)]


@pytest.mark.parametrize("alpha,lam", CASES)
def test_fast_and_lu_match_dense_reference(alpha, lam):
    for n in (2, 3, 7, 50, 200):
        T, h_bed = 2.5, 0.21
        t_ref, h_ref = F._dense_system(alpha, lam, n, T, h_bed)
        for method in ("fft", "lu", "auto"):
            t, h = F.solve_oscillator(alpha, lam, n, T, h_bed, method=method)
            np.testing.assert_array_equal(t, np.linspace(0, T, n + 1))
            assert h[0] == h_bed and h[-1] == 0.0
            assert rel_err(h, h_ref) <= 1e-10, (alpha, lam, n, method, rel_err(h, h_ref))


def test_dense_reference_satisfies_its_equations():
    # the reference itself: residual of the literal system tiny, boundary values kept
    t, h = F._dense_system(0.58, 2.1, 30, 1.0, 1.0)
    assert F.discrete_residual(0.58, 2.1, t, h) < 1e-14
    # a perturbed grid function is detected
    h2 = h.copy()
    h2[10] += 1e-6
    assert F.discrete_residual(0.58, 2.1, t, h2) > 1e-8


def test_n2_closed_form():
    # n = 2: one unknown; eq. (5) for k = 1 by hand:
    # Γ² Δt^{-2α}[ v10 (w00 h0 + w01 h1) + v11 (w11 h1) ] + λ^α h1 = 0 (h2 = 0)
    alpha, lam = 0.7, 1.3
    q = 1 - alpha
    G = math.gamma(2 - alpha)
    dt = 0.5
    v10 = -1.0  # -1^q + 0^q
    w00, w01, w11 = 1.0, (2 ** q - 2) + 0.0, 1.0
    a11 = (v10 * w01 + 1.0 * w11) / G ** 2 / dt ** (2 * alpha) + lam ** alpha
    rhs = -(v10 * w00) / G ** 2 / dt ** (2 * alpha) * 1.0
    _, h = F.solve_oscillator(alpha, lam, 2)
    assert h[1] == pytest.approx(rhs / a11, rel=1e-14)


# --------------------------------------------------------------------------------------
# analytic limits and convergence orders
# --------------------------------------------------------------------------------------
def _order(ns, errs):
    return -np.polyfit(np.log(ns), np.log(errs), 1)[0]


@pytest.mark.parametrize("lam", [0.5, 2.1, 100.0])
def test_alpha1_converges_to_sinh_with_order_2(lam):
    T, h_bed = 3.0, 0.4
    ns = [50, 100, 200, 400, 800, 1600]
    errs = []
    for n in ns:
        t, h = F.solve_oscillator(1.0, lam, n, T, h_bed)
        exact = h_bed * np.sinh(math.sqrt(lam) * (T - t)) / np.sinh(math.sqrt(lam) * T)
        errs.append(np.max(np.abs(h - exact)) / h_bed)
    order = _order(ns, errs)
    assert 1.95 <= order <= 2.05, order           # measured 2.000
    assert errs[-1] < 1e-5                         # measured 5.4e-6 at λ = 100


def test_lambda0_alpha1_is_linear_exactly():
    t, h = F.solve_oscillator(1.0, 0.0, 1000, 2.0, 0.3)
    np.testing.assert_allclose(h, 0.3 * (1 - t / 2.0), rtol=0, atol=1e-13)


# measured max-norm orders on n = 200..6400 (module docstring): ≈ α for α ≤ 0.75,
# 0.84 for α = 0.9 (pre-asymptotic, local order rising towards 0.9)
@pytest.mark.parametrize("alpha,lo,hi", [(0.9, 0.78, 0.93), (0.75, 0.70, 0.78),
                                         (0.58, 0.54, 0.61), (0.3, 0.26, 0.33)])
def test_lambda0_converges_to_power_law(alpha, lo, hi):
    # λ = 0: D_{T-}^α (T-t)^α = Γ(1+α) is constant and its Caputo derivative is 0, so
    # h = h_bed (1 - t/T)^α; the scheme converges to it, slowly in the max norm
    # (singularity at t = T), with order ≈ 1 in the interior.
    ns = [200, 400, 800, 1600, 3200, 6400]
    e_max, e_mid = [], []
    for n in ns:
        t, h = F.solve_oscillator(alpha, 0.0, n)
        exact = (1 - t) ** alpha
        e_max.append(np.max(np.abs(h - exact)))
        e_mid.append(abs(h[n // 2] - exact[n // 2]))
        # the largest error sits next to t = T (not a different limit function)
        if alpha <= 0.75:
            assert t[np.argmax(np.abs(h - exact))] >= 0.98
    assert np.all(np.diff(e_max) < 0)
    order = _order(ns, e_max)
    assert lo <= order <= hi, order
    order_mid = _order(ns, e_mid)
    assert 0.85 <= order_mid <= 1.05, order_mid
    assert e_mid[-1] < 5e-5                        # measured 3.0e-5 (α = 0.58)


# --------------------------------------------------------------------------------------
# α = 1 and 0**0
# --------------------------------------------------------------------------------------
def test_pow0_reads_zero_to_the_zero_as_zero():
    assert 0.0 ** 0.0 == 1.0                       # the numpy/Python trap
    np.testing.assert_array_equal(F._pow0([0.0, 1.0, 4.0], 0.0), [0.0, 1.0, 1.0])
    np.testing.assert_array_equal(F._pow0([0.0, 4.0], 0.5), [0.0, 2.0])
    b, c = F._weights(1.0, 6)
    np.testing.assert_array_equal(c, [1, -1, 0, 0, 0, 0, 0])
    np.testing.assert_array_equal(b, [1, 0, 0, 0, 0, 0, 0])


@pytest.mark.parametrize("n", [7, 200, 5000])
def test_alpha1_equals_second_difference_scheme_and_limit(n):
    lam, T, h_bed = 2.1, 1.5, 0.23
    t, h1 = F.solve_oscillator(1.0, lam, n, T, h_bed)
    # second-difference scheme: -(h_{k+1} - 2 h_k + h_{k-1})/Δt² + λ h_k = 0
    dt = T / n
    M = n - 1
    ab = np.vstack([-np.ones(M), np.full(M, 2.0 + lam * dt * dt), -np.ones(M)])
    rhs = np.zeros(M)
    rhs[0] = h_bed
    x = scipy.linalg.solve_banded((1, 1), ab, rhs)
    assert rel_err(h1[1:-1], x) < 1e-10
    _, h_near = F.solve_oscillator(1.0 - 1e-12, lam, n, T, h_bed)
    assert rel_err(h1, h_near) < 1e-9
    # and the literal reference agrees at small n
    if n <= 200:
        _, h_ref = F._dense_system(1.0, lam, n, T, h_bed)
        assert rel_err(h1, h_ref) < 1e-10


def test_weights_without_cancellation_agree_with_literal_formula():
    # measured relative errors against 40-digit values: ≤ 5.5e-15 for m < 4
    # (b_m - b_{m-1}), ≤ 5e-16 for m ≥ 4 (series); the literal formula loses ~log10(m²)
    for alpha in (0.05, 0.58, 0.99):
        b, c = F._weights(alpha, 2000)
        q = 1 - alpha
        m = np.arange(1, 2001, dtype=float)
        lit = F._pow0(m + 1, q) - 2 * F._pow0(m, q) + F._pow0(m - 1, q)
        worst_small = worst_large = worst_lit = 0.0
        with mpmath.workdps(40):
            for mi in (1, 2, 3, 4, 5, 16, 17, 100, 400, 2000):
                ex = float(mpmath.mpf(mi + 1) ** q - 2 * mpmath.mpf(mi) ** q
                           + mpmath.mpf(mi - 1) ** q)
                e = abs(c[mi] - ex) / abs(ex)
                if mi < 4:
                    worst_small = max(worst_small, e)
                else:
                    worst_large = max(worst_large, e)
                worst_lit = max(worst_lit, abs(lit[mi - 1] - ex) / abs(ex))
        assert worst_small < 2e-14 and worst_large < 2e-15, (alpha, worst_small, worst_large)
        assert worst_lit > 1e3 * worst_large          # the cancellation being avoided
        np.testing.assert_allclose(c[1:], lit, rtol=1e-6, atol=1e-15)


# --------------------------------------------------------------------------------------
# hard cases
# --------------------------------------------------------------------------------------
HARD_ALPHAS = (0.05, 0.3, 0.58, 0.99, 1.0)
HARD_LAMBDAS = (0.0, 1e-8, 2.1, 100.0, 1e4)


def _check_solution(alpha, lam, n):
    t, h = F.solve_oscillator(alpha, lam, n)
    assert np.all(np.isfinite(h))
    # every computed solution of the grid is non-increasing (λ ≥ 0): allow rounding at
    # the 1e-12 h_bed level where h has decayed to ~0 (α = 1, λ = 1e4: h ~ e^-100)
    assert np.max(np.diff(h)) <= 1e-12, np.max(np.diff(h))
    assert np.min(h) >= -1e-12
    res = F.discrete_residual(alpha, lam, t, h)
    assert res <= F.RESIDUAL_TOL
    assert res <= 1e-12                            # measured ≤ 3e-14
    return h


@pytest.mark.parametrize("alpha", HARD_ALPHAS)
def test_hard_cases_n1000(alpha):
    for lam in HARD_LAMBDAS:
        _check_solution(alpha, lam, 1000)


@pytest.mark.parametrize("alpha,lam", [(0.05, 1e4), (0.3, 100.0), (0.58, 2.1),
                                       (0.99, 1e4), (1.0, 1e-8)])
def test_hard_cases_n1e5(alpha, lam):
    _check_solution(alpha, lam, 100_000)


def test_residual_check_raises(monkeypatch):
    monkeypatch.setattr(F, "RESIDUAL_TOL", -1.0)
    for n in (50, 1000):
        with pytest.raises(RuntimeError, match="relative residual"):
            F.solve_oscillator(0.58, 2.1, n)


def test_iterative_refinement_path(monkeypatch):
    # refinement is not needed in practice (residual ~1e-15); force it and check that
    # it keeps the solution and the residual
    t, h0 = F.solve_oscillator(0.58, 2.1, 1000)
    monkeypatch.setattr(F, "_REFINE_TOL", 0.0)
    b, c = F._weights(0.58, 1000)
    x, res, info = F._solve_fast(0.58, 2.1, 1000, 1e-3, 1.0, c, b)
    assert info["refinements"] == 2
    assert res < 1e-14
    assert rel_err(np.r_[1.0, x, 0.0], h0) < 1e-12


# --------------------------------------------------------------------------------------
# extended precision
# --------------------------------------------------------------------------------------
@pytest.mark.parametrize("alpha,lam,n", [(0.58, 2.1, 60), (1.0, 2.1, 60), (0.3, 100.0, 40)])
def test_float64_against_mpmath(alpha, lam, n):
    h_mp = F.mp_dense_reference(alpha, lam, n)
    _, h_fft = F.solve_oscillator(alpha, lam, n, method="fft")
    _, h_lu = F.solve_oscillator(alpha, lam, n, method="lu")
    _, h_ref = F._dense_system(alpha, lam, n)
    dev = [np.max(np.abs(h - h_mp)) for h in (h_fft, h_lu, h_ref)]
    print(f"mpmath deviation alpha={alpha} lam={lam} n={n}: fft {dev[0]:.1e} "
          f"lu {dev[1]:.1e} dense {dev[2]:.1e}")
    assert max(dev) < 1e-12                        # measured ≤ 3e-14 (α = 1)


# --------------------------------------------------------------------------------------
# validation
# --------------------------------------------------------------------------------------
@pytest.mark.parametrize("kwargs,name", [
    (dict(alpha=float("nan")), "alpha"), (dict(alpha=0.0), "alpha"),
    (dict(alpha=1.0 + 1e-12), "alpha"), (dict(alpha=-0.5), "alpha"),
    (dict(alpha=True), "alpha"), (dict(alpha="0.5"), "alpha"),
    (dict(lam=-1e-300), "lam"), (dict(lam=float("inf")), "lam"),
    (dict(lam=float("nan")), "lam"),
    (dict(n=1), "n"), (dict(n=2.5), "n"), (dict(n=2.0), "n"), (dict(n=True), "n"),
    (dict(n=-3), "n"),
    (dict(T=0.0), "T"), (dict(T=-1.0), "T"), (dict(T=float("inf")), "T"),
    (dict(T=float("nan")), "T"),
    (dict(h_bed=float("nan")), "h_bed"), (dict(h_bed=float("inf")), "h_bed"),
])
def test_solve_oscillator_rejects_bad_input(kwargs, name):
    args = dict(alpha=0.7, lam=1.0, n=10, T=1.0, h_bed=1.0)
    args.update(kwargs)
    with pytest.raises(ValueError, match=rf"^{name}:"):
        F.solve_oscillator(**args)


def test_solve_oscillator_accepts_numpy_scalars():
    """NumPy scalars give the solution of the same Python numbers (all four are exact
    in every type used), to rounding."""
    t, h = F.solve_oscillator(np.float32(0.5), np.int64(2), np.int32(20), np.float64(2.0))
    t_ref, h_ref = F.solve_oscillator(0.5, 2.0, 20, 2.0)
    assert t.shape == h.shape == (21,)
    np.testing.assert_allclose(t, t_ref, rtol=1e-14, atol=0)
    np.testing.assert_allclose(h, h_ref, rtol=1e-12, atol=1e-15)
    assert h[0] == 1.0 and h[-1] == 0.0 and np.all(np.isfinite(h))


def test_discrete_residual_validation():
    t, h = F.solve_oscillator(0.5, 1.0, 10)
    with pytest.raises(ValueError, match="^h:"):
        F.discrete_residual(0.5, 1.0, t, h[:-1])
    with pytest.raises(ValueError, match="^t:"):
        F.discrete_residual(0.5, 1.0, t ** 2, h)


# --------------------------------------------------------------------------------------
# fitting
# --------------------------------------------------------------------------------------
ALPHA_TRUE, LAM_TRUE, T_TRUE, HBED_TRUE = 0.75, 1.5, 20.0, 0.21
NOISE = 0.002   # [m]


def _synthetic(n_samples=500, seed=1, t_max=T_TRUE, n_model=F.DEFAULT_FIT_N):
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, t_max, n_samples)
    ts, hs = F.solve_oscillator(ALPHA_TRUE, LAM_TRUE, n_model, 1.0, HBED_TRUE)
    h = np.interp(t / T_TRUE, ts, hs, right=0.0)
    return t, h + rng.normal(0.0, NOISE, t.size)


def test_fit_recovers_parameters():
    t, h = _synthetic()
    fit = F.fit_oscillator(t, h, T=T_TRUE, fit_h_bed=True)
    assert fit.success, fit.message
    assert abs(fit.alpha - ALPHA_TRUE) <= 3 * fit.alpha_se
    assert abs(fit.lam - LAM_TRUE) <= 3 * fit.lam_se
    assert abs(fit.h_bed - HBED_TRUE) <= 3 * fit.h_bed_se
    assert 0 < fit.alpha_se < 0.02 and 0 < fit.lam_se < 0.2
    assert -1 < fit.corr_alpha_lam < 1
    assert fit.residual_rms == pytest.approx(NOISE, rel=0.1)
    assert fit.T == T_TRUE and math.isnan(fit.T_se)
    assert fit.n == F.DEFAULT_FIT_N and fit.record == "complete"


def test_fit_standard_errors_match_scatter():
    alphas, lams, ses_a, ses_l = [], [], [], []
    for seed in range(24):
        # a coarser model (n = 150, dense LU path) keeps the 24 fits cheap
        t, h = _synthetic(n_samples=200, seed=100 + seed, n_model=150)
        fit = F.fit_oscillator(t, h, T=T_TRUE, h_bed=HBED_TRUE, n=150)
        alphas.append(fit.alpha)
        lams.append(fit.lam)
        ses_a.append(fit.alpha_se)
        ses_l.append(fit.lam_se)
    ratio_a = np.std(alphas, ddof=1) / np.mean(ses_a)
    ratio_l = np.std(lams, ddof=1) / np.mean(ses_l)
    print(f"scatter/SE: alpha {ratio_a:.2f}, lam {ratio_l:.2f}")
    # 24 fits: the sample std has ~15 % relative error; these seeds give 0.77 and
    # 0.66, 60 fits with seeds 1000.. gave 0.94 and 1.03.  SE off by a factor 2 fails.
    assert 0.5 < ratio_a < 1.6, ratio_a
    assert 0.5 < ratio_l < 1.6, ratio_l


def test_fit_discretisation_bias_small():
    # noise-free data from a much finer solution: bias of the n = 300 model
    t = np.linspace(0.0, 1.0, 400)
    ts, hs = F.solve_oscillator(ALPHA_TRUE, LAM_TRUE, 20000)
    fit = F.fit_oscillator(t, np.interp(t, ts, hs))
    assert abs(fit.alpha - ALPHA_TRUE) < 0.01      # measured 0.0027
    assert abs(fit.lam - LAM_TRUE) < 0.02          # measured 0.0026


def test_fit_independent_of_starting_point():
    t, h = _synthetic(seed=3)
    fits = [F.fit_oscillator(t, h, T=T_TRUE, h_bed=HBED_TRUE, alpha0=a0, lam0=l0)
            for a0, l0 in [(0.99, 20.0), (0.35, 0.0), (0.6, 5.0)]]
    for f in fits[1:]:
        assert f.alpha == pytest.approx(fits[0].alpha, abs=1e-5)
        assert f.lam == pytest.approx(fits[0].lam, abs=1e-4)


def test_fit_truncated_record_recovers_T():
    t, h = _synthetic(seed=4)
    m = t <= 0.6 * T_TRUE
    fit = F.fit_oscillator(t[m], h[m], h_bed=HBED_TRUE, record="truncated")
    assert fit.success, fit.message
    assert fit.T > t[m][-1]
    assert abs(fit.T - T_TRUE) <= 0.05 * T_TRUE
    assert abs(fit.T - T_TRUE) <= 3 * fit.T_se
    assert abs(fit.alpha - ALPHA_TRUE) <= 3 * fit.alpha_se
    assert abs(fit.lam - LAM_TRUE) <= 3 * fit.lam_se
    with pytest.raises(ValueError, match="^fit_T:"):
        F.fit_oscillator(t[m], h[m], record="truncated", fit_T=False)
    with pytest.raises(ValueError, match="^T:"):
        F.fit_oscillator(t[m], h[m], record="truncated", T=0.5 * T_TRUE)


def test_fit_blocked_record():
    rng = np.random.default_rng(5)
    h_p, T_block = 0.05, 18.0
    t = np.linspace(0.0, 30.0, 400)
    ts, hs = F.solve_oscillator(ALPHA_TRUE, LAM_TRUE, F.DEFAULT_FIT_N, 1.0, HBED_TRUE - h_p)
    h = h_p + np.interp(t / T_block, ts, hs, right=0.0) + rng.normal(0, 0.001, t.size)
    fit = F.fit_oscillator(t, h, h_bed=HBED_TRUE, record="blocked")
    assert fit.success, fit.message
    assert fit.record == "blocked"
    assert fit.h_plateau == pytest.approx(h_p, abs=0.001)
    assert abs(fit.T - T_block) <= 0.01 * T_block
    assert abs(fit.alpha - ALPHA_TRUE) <= 3 * fit.alpha_se + 0.005
    assert abs(fit.lam - LAM_TRUE) <= 3 * fit.lam_se + 0.02
    assert fit.residual_rms == pytest.approx(0.001, rel=0.15)


@pytest.mark.parametrize("args,kwargs,name", [
    (([0, 1, 2, 3], [1, 0.5, 0.2]), {}, "h"),
    (([0, 1, 2], [1, float("nan"), 0]), {}, "h"),
    (([0, 1], [1, 0]), {}, "t"),
    (([0, 2, 1, 3], [1, 0.6, 0.3, 0]), {}, "t"),
    (([0, 1, 2, 3], [1, 0.6, 0.3, 0]), dict(record="foo"), "record"),
    (([0, 1, 2, 3], [1, 0.6, 0.3, 0]), dict(n=2.5), "n"),
    (([0, 1, 2, 3], [1, 0.6, 0.3, 0]), dict(n=1), "n"),
    (([0, 1, 2, 3], [1, 0.6, 0.3, 0]), dict(T=0.0), "T"),
    (([0, 1, 2, 3], [1, 0.6, 0.3, 0]), dict(T=-2.0), "T"),
    (([0, 1, 2, 3], [1, 0.6, 0.3, 0]), dict(alpha0=0.0, lam0=1.0), "alpha"),
    (([0, 1, 2, 3], [1, 0.6, 0.3, 0]), dict(alpha0=float("nan"), lam0=1.0), "alpha"),
    (([0, 1, 2, 3], [1, 0.6, 0.3, 0]), dict(alpha0=1.5, lam0=1.0), "alpha"),
    (([0, 1, 2, 3], [1, 0.6, 0.3, 0]), dict(alpha0=0.5, lam0=-1.0), "lam"),
    (([0, 1, 2, 3], [1, 0.6, 0.3, 0]), dict(h_bed=float("inf")), "h_bed"),
])
def test_fit_rejects_bad_input(args, kwargs, name):
    with pytest.raises(ValueError, match=rf"^{name}"):
        F.fit_oscillator(*args, **kwargs)


# --------------------------------------------------------------------------------------
# blockade proximity
# --------------------------------------------------------------------------------------
def test_blockade_proximity_end_points_and_labels():
    p0 = F.blockade_proximity(1.0, 0.0)
    p1 = F.blockade_proximity(F.BLOCKADE_ALPHA, F.BLOCKADE_LAMBDA)
    assert p0.value == 0.0 and p0.regime == "mass flow" and p0.se == 0.0
    assert p1.value == pytest.approx(1.0, abs=1e-15) and p1.regime == "blockade"
    assert F.blockade_proximity(0.8, 1.0).regime == "irregular"
    assert F.blockade_proximity(0.3, 5.0).value > 1.0
    # thresholds
    assert F.blockade_proximity(1.0, 0.2 * 2 * 2.1 * 0.999).regime == "mass flow"
    assert F.blockade_proximity(1.0, 0.2 * 2 * 2.1 * 1.001).regime == "irregular"
    assert F.blockade_proximity(1.0, 0.8 * 2 * 2.1 * 1.001).regime == "blockade"


def test_blockade_proximity_monotone():
    alphas = np.linspace(1.0, 0.1, 30)
    lams = np.linspace(0.0, 10.0, 30)
    pa = [F.blockade_proximity(a, 1.0).value for a in alphas]
    pl = [F.blockade_proximity(0.8, lam).value for lam in lams]
    assert np.all(np.diff(pa) > 0) and np.all(np.diff(pl) > 0)


def test_blockade_proximity_error_propagation():
    a, lam, sa, sl, rho = 0.8, 1.0, 0.02, 0.1, -0.6
    res = F.blockade_proximity(a, lam, sa, sl, rho)
    # finite-difference gradient
    d = 1e-6
    ga = (F.blockade_proximity(a + d / 2, lam).value
          - F.blockade_proximity(a - d / 2, lam).value) / d
    gl = (F.blockade_proximity(a, lam + d).value - F.blockade_proximity(a, lam - d).value) / (2 * d)
    cov = np.array([[sa * sa, rho * sa * sl], [rho * sa * sl, sl * sl]])
    g = np.array([ga, gl])
    assert res.se == pytest.approx(math.sqrt(g @ cov @ g), rel=1e-6)
    # Monte Carlo with correlated samples
    rng = np.random.default_rng(7)
    s = rng.multivariate_normal([a, lam], cov, size=20000)
    vals = [F.blockade_proximity(x, y).value for x, y in s]
    assert np.std(vals) == pytest.approx(res.se, rel=0.03)
    # correlation matters: ρ = +0.6 (same sign of both slopes' product) differs
    assert F.blockade_proximity(a, lam, sa, sl, 0.6).se != pytest.approx(res.se, rel=0.05)


@pytest.mark.parametrize("args,name", [((0.0, 1.0), "alpha"), ((0.5, -1.0), "lam"),
                                       ((0.5, 1.0, -0.1), "alpha_se"),
                                       ((0.5, 1.0, 0.1, float("nan")), "lam_se"),
                                       ((0.5, 1.0, 0.1, 0.1, 1.5), "corr")])
def test_blockade_proximity_validation(args, name):
    with pytest.raises(ValueError, match=rf"^{name}:"):
        F.blockade_proximity(*args)


# --------------------------------------------------------------------------------------
# figure
# --------------------------------------------------------------------------------------
def test_draw_solution_family(tmp_path):
    paths = FF.draw_solution_family(tmp_path)
    assert [os.path.basename(p) for p in paths] == [FF.CSV_NAME, FF.PNG_NAME]
    assert all(os.path.getsize(p) > 0 for p in paths)
    assert sorted(os.listdir(tmp_path)) == sorted([FF.CSV_NAME, FF.PNG_NAME])  # no tmp files
    with open(paths[1], "rb") as fh:
        assert fh.read(8) == b"\x89PNG\r\n\x1a\n"
    with open(paths[0], newline="") as fh:
        header = next(csv.reader(fh))
    assert tuple(header) == ("alpha", "lam", "t_star", "h_over_h_bed")
    d = FF.read_solution_family_csv(paths[0])
    curves = set(zip(d["alpha"], d["lam"]))
    assert curves == {(a, lam) for a in FF.FAMILY_ALPHAS for lam in FF.FAMILY_LAMBDAS}
    assert d["t_star"].size == len(curves) * (FF.FAMILY_N + 1)
    m = (d["alpha"] == 0.58) & (d["lam"] == 2.1)
    _, h = F.solve_oscillator(0.58, 2.1, FF.FAMILY_N)
    np.testing.assert_allclose(d["h_over_h_bed"][m], h, rtol=0, atol=1e-15)
