"""Harmonic balance residual, operators and Jacobian against independent numpy computations."""

import numpy as np
import pytest

import anm
from anm.hbm import HarmonicBalance, derivative_matrix

from conftest import SYSTEMS


def fourier_project(y, H):
    """[c0, c1, s1, ..., cH, sH] of equally spaced samples of one period (numpy FFT)."""
    m = y.shape[-1]
    Y = np.fft.rfft(y) / m
    out = np.zeros(y.shape[:-1] + (2 * H + 1,))
    out[..., 0] = Y[..., 0].real
    out[..., 1::2] = 2 * Y[..., 1:H + 1].real
    out[..., 2::2] = -2 * Y[..., 1:H + 1].imag
    return out


def signal(X, tau, deriv=False):
    H = (len(X) - 1) // 2
    k = np.arange(1, H + 1)
    c, s = X[1::2], X[2::2]
    if deriv:
        return (-c * k) @ np.sin(np.outer(k, tau)) + (s * k) @ np.cos(np.outer(k, tau))
    return X[0] + c @ np.cos(np.outer(k, tau)) + s @ np.sin(np.outer(k, tau))


@pytest.fixture(scope="module")
def duffing():
    system = anm.load_system(SYSTEMS / "duffing.yaml")
    H = 6
    return system, HarmonicBalance.build(anm.build(system), H), H


def natural_residual(system, U, H, m=1024):
    """Duffing residuals in time (tau = omega t), projected on harmonics 0..H, with numpy."""
    p = system.parameters
    X = U[:-1].reshape(3, 2 * H + 1)
    w = U[-1]
    tau = 2 * np.pi * np.arange(m) / m
    x, v, r = (signal(Xi, tau) for Xi in X)
    xd, vd = signal(X[0], tau, True), signal(X[1], tau, True)
    res = np.array([w * xd - v,
                    w * vd - (-2 * p["zeta"] * v - x - p["gamma"] * x * r + p["F"] * np.cos(tau)),
                    r - x * x])
    return fourier_project(res, H).reshape(-1)


def test_residual_matches_numpy_fft(duffing):
    system, hb, H = duffing
    rng = np.random.default_rng(0)
    for _ in range(5):
        U = rng.normal(size=hb.size) / np.arange(1, hb.size + 1) ** 0.3
        U[-1] = rng.uniform(0.5, 2.0)
        np.testing.assert_allclose(np.asarray(hb.residual(U)), natural_residual(system, U, H),
                                   atol=1e-12, rtol=0)


def test_quadratic_decomposition_and_bilinearity(duffing):
    _, hb, _ = duffing
    rng = np.random.default_rng(1)
    U, V, W = rng.normal(size=(3, hb.size))
    c, L, Q = hb.constant(), hb.linear, hb.quadratic
    np.testing.assert_allclose(hb.residual(U), c + L(U) + Q(U, U), atol=1e-12)
    np.testing.assert_allclose(Q(2 * U - 3 * V, W), 2 * Q(U, W) - 3 * Q(V, W), atol=1e-12)
    np.testing.assert_allclose(L(2 * U - 3 * V), 2 * L(U) - 3 * L(V), atol=1e-12)
    # forcing F cos(tau) lives in c: harmonic c1 of the v equation
    assert abs(c[hb.index("v", "c1")] + 0.18) < 1e-14


def test_jacobian_matches_finite_differences(duffing):
    _, hb, _ = duffing
    rng = np.random.default_rng(2)
    U = rng.normal(size=hb.size)
    J = np.asarray(hb.jacobian(U))
    h = 1e-6
    for j in rng.choice(hb.size, 8, replace=False):
        e = np.zeros(hb.size)
        e[j] = h
        fd = (np.asarray(hb.residual(U + e)) - np.asarray(hb.residual(U - e))) / (2 * h)
        np.testing.assert_allclose(J[:, j], fd, atol=1e-8)


@pytest.mark.parametrize("name, H, overrides", [
    ("duffing.yaml", 6, {}),
    ("duffing.yaml", 5, {"parameter": "F", "start": 0.1, "end": 0.2}),   # lambda = F
    ("duffing.yaml", 4, {"period": 2}),
    ("gear_pair.yaml", 9, {}),                                           # known multipliers
])
def test_analytic_jacobian_equals_automatic_differentiation(name, H, overrides):
    from anm.hbm import jacobian, jacobian_ad

    system = anm.load_system(SYSTEMS / name)
    if "period" in overrides:
        system = system.replace(period=overrides["period"])
    elif overrides:
        system = system.replace(continuation=overrides)
    hb = HarmonicBalance.build(anm.build(system), H)
    U = np.random.default_rng(4).normal(size=hb.size)
    J, J_ad = np.asarray(jacobian(hb.ops, U)), np.asarray(jacobian_ad(hb.ops, U))
    np.testing.assert_allclose(J, J_ad, atol=1e-12 * np.abs(J_ad).max())


def test_products_exact_up_to_H_and_truncated_above():
    # r = x*x with x = cos(H tau): x^2 = 1/2 + cos(2H tau)/2 -> only the mean survives truncation
    s = anm.System(name="sq", equations={"x": "0 = x - cos(3*omega*t)", "r": "0 = r - x*x"},
                   parameters={"omega": 1.0},
                   continuation={"parameter": "omega", "start": 1.0, "end": 2.0})
    hb = HarmonicBalance.build(anm.build(s), 3)
    U = np.zeros(hb.size)
    U[hb.index("x", "c3")] = 1.0
    U[-1] = 1.0
    R = np.asarray(hb.residual(U))
    r_part = R[7:14]
    # R[r] = r - P_H(x^2) with r = 0: -(1/2) in c0, nothing else (aliasing would leak into c3)
    np.testing.assert_allclose(r_part, np.r_[-0.5, np.zeros(6)], atol=1e-14)


def test_derivative_matrix():
    H = 4
    D = derivative_matrix(H)
    X = np.random.default_rng(3).normal(size=2 * H + 1)
    tau = np.linspace(0, 2 * np.pi, 9)
    np.testing.assert_allclose(signal(D @ X, tau), signal(X, tau, deriv=True), atol=1e-12)


def test_layout_index():
    s = anm.load_system(SYSTEMS / "duffing.yaml")
    hb = HarmonicBalance.build(anm.build(s), 4)
    assert hb.size == 3 * 9 + 1
    assert hb.index("x", "c0") == 0 and hb.index("x", "c1") == 1 and hb.index("x", "s1") == 2
    assert hb.index("v", "s4") == 9 + 8


@pytest.mark.parametrize("H, m, tau0", [(3, 64, 0.0), (40, 257, 0.7), (122, 1000, 16 * np.pi)])
def test_synthesize_on_a_period_grid_equals_term_by_term(H, m, tau0):
    """anm.branch.synthesize on phases that sample one period uniformly (one inverse FFT)
    against the series summed term by term with numpy's cos and sin, derivatives too."""
    from anm.branch import synthesize

    X = np.random.default_rng(H).normal(size=(2, 2 * H + 1))
    tau = tau0 + 2 * np.pi * np.arange(m) / m
    k = np.arange(1, H + 1)
    for d in (0, 1, 2):
        ang = np.multiply.outer(tau, k) + d * np.pi / 2
        ref = X[:, 1::2] @ (np.cos(ang) * k ** d).T + X[:, 2::2] @ (np.sin(ang) * k ** d).T
        ref = ref + (X[:, :1] if d == 0 else 0.0)
        np.testing.assert_allclose(synthesize(X, tau, d), ref, rtol=0, atol=1e-12 * abs(ref).max())
    # a grid that is not one period uniformly is summed term by term
    part = tau[:-1]
    ref = (X[:, 1::2] @ np.cos(np.multiply.outer(part, k)).T
           + X[:, 2::2] @ np.sin(np.multiply.outer(part, k)).T + X[:, :1])
    np.testing.assert_allclose(synthesize(X, part, 0), ref, rtol=0, atol=1e-12 * abs(ref).max())


def test_residual_matches_numpy_fft_at_many_harmonics():
    # from hbm.FFT_MIN_HARMONICS on, samples and coefficients go through FFTs
    from anm import hbm

    system = anm.load_system(SYSTEMS / "duffing.yaml")
    H = 120
    hb = HarmonicBalance.build(anm.build(system), H)
    assert hbm._fft(hb.ops)
    rng = np.random.default_rng(0)
    U = rng.normal(size=hb.size) / np.arange(1, hb.size + 1) ** 0.5
    U[-1] = 1.3
    np.testing.assert_allclose(np.asarray(hb.residual(U)), natural_residual(system, U, H),
                               atol=1e-12, rtol=0)


def test_fft_transforms_equal_the_matrix_products(monkeypatch):
    # to_samples (values, derivatives), to_coefficients and the multipliers' coefficients
    # gamma (harmonics 0..2H, above M / 2 where M < 4H + 1) by FFT against E, Ed, A and Ag, on a
    # harmonic lattice (stride 50: the derivative carries the stride)
    import jax
    from anm import gears, hbm

    tr = gears.load_train("systems/trains/table1_pair.yaml")
    system = gears.model(tr, level="torsional", harmonics=400, fundamental="shaft").system
    hb = HarmonicBalance.build(anm.build(system), 400, stride=50)
    ops = hb.ops
    rng = np.random.default_rng(2)
    X = jax.numpy.asarray(rng.normal(size=(3, 2 * hb.H + 1)))
    r = jax.numpy.asarray(rng.normal(size=(3, hb.M)))
    monkeypatch.setattr(hbm, "FFT_MIN_HARMONICS", 1)
    assert hbm._fft(ops)
    for got, ref in ((hbm.to_samples(ops, X), X @ ops.E.T),
                     (hbm.to_samples(ops, X, derivative=True), X @ ops.Ed.T),
                     (hbm.to_coefficients(ops, r), r @ ops.A.T),
                     (hbm._gamma(ops, r), r @ ops.Ag.T)):
        np.testing.assert_allclose(np.asarray(got), np.asarray(ref), rtol=0,
                                   atol=1e-13 * float(np.abs(ref).max()))
    # and where gamma's harmonics reach above M / 2 (Duffing, H = 120: 362 samples)
    duffing = HarmonicBalance.build(anm.build(anm.load_system(SYSTEMS / "duffing.yaml")), 120)
    assert duffing.M < 4 * duffing.H + 1
    g = jax.numpy.asarray(rng.normal(size=(3, duffing.M)))
    ref = g @ duffing.ops.Ag.T
    np.testing.assert_allclose(np.asarray(hbm._gamma(duffing.ops, g)), np.asarray(ref), rtol=0,
                               atol=1e-13 * float(np.abs(ref).max()))


def test_layout_helpers():
    # the [c0, c1, s1, ...] layout's helpers (anm.fourier) against the series written out
    from anm.fourier import harmonic_amplitudes, stretch, synthesis_matrices

    rng = np.random.default_rng(3)
    X = rng.normal(size=(2, 9))                         # H = 4
    tau = rng.uniform(0, 2 * np.pi, 7)
    E, Ed = synthesis_matrices(4, tau, scale=3.0)
    k = np.arange(1, 5)
    for r in range(2):
        ref = X[r, 0] + sum(X[r, 2 * j - 1] * np.cos(j * tau) + X[r, 2 * j] * np.sin(j * tau)
                            for j in k)
        dref = sum(3 * j * (-X[r, 2 * j - 1] * np.sin(j * tau) + X[r, 2 * j] * np.cos(j * tau))
                   for j in k)
        np.testing.assert_allclose(E @ X[r], ref, atol=1e-13)
        np.testing.assert_allclose(Ed @ X[r], dref, atol=1e-12)
    # stretched: the same function of a base frequency twice lower
    E2, _ = synthesis_matrices(8, tau / 2)
    np.testing.assert_allclose(E2 @ stretch(X, 2).T, E @ X.T, atol=1e-13)
    np.testing.assert_array_equal(harmonic_amplitudes(X),
                                  np.maximum(np.abs(X[:, 1::2]), np.abs(X[:, 2::2])))
