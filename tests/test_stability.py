"""Floquet multipliers by Hill's method against shooting, Liouville's formula and the
monodromy matrix."""

import numpy as np
import pytest

import anm
from anm.stability import branch_stability, check_stability, floquet

from conftest import SYSTEMS


@pytest.fixture(scope="module")
def duffing():
    s = anm.load_system(SYSTEMS / "duffing.yaml")
    return s, anm.continuation(s, harmonics=15)


def test_liouville_product_and_stability_pattern(duffing):
    s, b = duffing
    upper, lower = (f["s"] for f in b.folds())
    for U, fl, sk in zip(b.points, branch_stability(b), b.s):
        T = 2 * np.pi / U[-1]
        # det(monodromy) = exp(trace integral) = exp(-2 zeta T) for the Duffing oscillator
        assert np.prod(fl.multipliers).real == pytest.approx(np.exp(-0.1 * T), rel=1e-8)
        assert fl.stable == (not (upper < sk < lower)), (U[-1], fl.multipliers)


def test_multipliers_match_shooting_at_the_three_coexisting_solutions(duffing):
    s, b = duffing
    # independent shooting (tests/reference), omega = 1.102: low, middle (unstable), high
    ref = [(0.8898542849, 0.6354229419), (1.033556247, 0.5470760100),
           (0.9389926880, 0.6021706396)]
    pts = b.at(1.102)
    amps = b.amplitude("x", U=np.array(pts))
    for (m1, m2), k in zip(ref, np.argsort(amps)):
        mult = np.sort(floquet(b, pts[k]).multipliers.real)
        np.testing.assert_allclose(mult, sorted((m1, m2)), rtol=1e-6)


def test_published_fold_multipliers():
    s = anm.System(name="peer", parameters={"zeta": 0.05, "gamma": 1.0, "F": 0.1, "omega": 0.5},
                   equations={"x": "x'' = -2*zeta*x' - x - gamma*x**3 + F*cos(omega*t)"},
                   harmonics=25, continuation={"parameter": "omega", "start": 0.5, "end": 3.0})
    b = anm.continuation(s)
    expected = [(1.2287, 0.5997), (1.1580, 0.5812)]       # PEERS.md
    for f, (w, m) in zip(b.folds(), expected):
        mult = np.sort(np.abs(floquet(b, f["U"]).multipliers))
        assert f["param"] == pytest.approx(w, abs=1e-4)
        np.testing.assert_allclose(mult, [m, 1.0], atol=1e-4)


def test_hill_agrees_with_monodromy_duffing():
    b = anm.continuation(anm.load_system(SYSTEMS / "duffing.yaml"), harmonics=15)
    for i in (3, 12, 15, 19):
        r = check_stability(b, i)
        assert r["orbit_closure"] < 1e-6 and r["difference"] < 1e-6, r


@pytest.mark.parametrize("name", ["gear_pair.yaml", "gear_pair_natural.yaml"])
def test_hill_agrees_with_monodromy_gear_converging_in_H(name):
    # contact loss makes the orbit rich in harmonics: Hill's error shrinks with H
    s = anm.load_system(SYSTEMS / name)
    diffs = []
    for H in (30, 60):
        b = anm.continuation(s, harmonics=H, end=0.47)
        diffs.append(check_stability(b, len(b) - 1)["difference"])
    assert diffs[1] < diffs[0] / 10 and diffs[1] < 1e-5, diffs


def test_recast_constants_are_not_taken_for_exponents():
    # the pendulum's sin/cos auxiliaries add neutral directions that are not Floquet exponents
    s = anm.System(name="pend", parameters={"zeta": 0.05, "F": 0.1, "omega": 0.5},
                   equations={"x": "x'' = -2*zeta*x' - sin(x) + F*cos(omega*t)"}, harmonics=15,
                   continuation={"parameter": "omega", "start": 0.5, "end": 1.5})
    b = anm.continuation(s, max_steps=8)
    for U, fl in zip(b.points, branch_stability(b)):
        assert len(fl.multipliers) == 2
        assert np.prod(fl.multipliers).real == pytest.approx(np.exp(-0.1 * 2 * np.pi / U[-1]),
                                                             rel=1e-8)
    r = check_stability(b, 5)
    assert r["difference"] < 1e-6


def test_period_doubling_of_the_mathieu_tongue_against_monodromy():
    from scipy.integrate import solve_ivp
    from scipy.optimize import brentq

    from anm.stability import special_points

    zeta, eps = 0.02, 0.3
    m = anm.System(name="mathieu", parameters={"zeta": zeta, "eps": eps, "omega": 1.5},
                   equations={"x": "x'' = -2*zeta*x' - (1 + eps*cos(omega*t))*x"},
                   harmonics=10, continuation={"parameter": "omega", "start": 1.5, "end": 2.5})
    b = anm.continuation(m)
    sp = special_points(b)
    pd = [r for r in sp if r["kind"] == "period_doubling"]
    assert [r["kind"] for r in sp] == ["period_doubling"] * 2

    def det_M_plus_I(w):       # independent: the monodromy matrix of the linear Mathieu ODE
        def f(t, z):
            x, v, a, b_, c, d = z
            k = 1 + eps * np.cos(w * t)
            return [v, -2 * zeta * v - k * x, b_, -2 * zeta * b_ - k * a, d, -2 * zeta * d - k * c]
        z = solve_ivp(f, (0, 2 * np.pi / w), [0, 0, 1, 0, 0, 1], method="DOP853", rtol=1e-12,
                      atol=1e-13).y[:, -1]
        M = np.array([[z[2], z[4]], [z[3], z[5]]])
        return np.linalg.det(M + np.eye(2))

    refs = [brentq(det_M_plus_I, 1.6, 2.0, xtol=1e-13), brentq(det_M_plus_I, 2.0, 2.4, xtol=1e-13)]
    np.testing.assert_allclose([r["param"] for r in pd], refs, rtol=1e-7)
    for r in pd:
        assert np.min(np.abs(r["multipliers"] + 1)) < 1e-7
    # between them the trivial solution is unstable
    inside = b.at(2.0)[0]
    assert not floquet(b, inside).stable


def test_duffing_special_points_are_its_two_folds(duffing):
    from anm.stability import special_points

    s, b = duffing
    sp = special_points(b)
    assert [r["kind"] for r in sp] == ["fold", "fold"]
    for r in sp:
        assert np.min(np.abs(r["multipliers"] - 1)) < 1e-6


def test_switch_onto_the_period_two_branch_of_mathieu_duffing():
    from reference import shooting as S

    from anm.switching import switch

    s = anm.System(name="md", parameters={"zeta": 0.02, "eps": 0.3, "gamma": 0.5, "omega": 1.5},
                   equations={"x": "x'' = -2*zeta*x' - (1 + eps*cos(omega*t))*x - gamma*x**3"},
                   harmonics=8, continuation={"parameter": "omega", "start": 1.5, "end": 2.5})
    b = anm.continuation(s)
    pd = [r for r in b.special_points() if r["kind"] == "period_doubling"]
    b2 = switch(b, pd[0])
    assert b2.period == 2 and b2.harmonics == 16 and b2.H == 48 and b2.status == "end"
    for w in (1.9, 2.1, 2.3):
        U = b2.at(w)[0]
        X, V = b2.coefficients("x", U), b2.coefficients("x_dot", U)
        assert np.max(np.abs(X[1::4])) > 1e-2          # odd harmonics of omega/2: period 2T

        def rhs(t, y, w=w):
            return [y[1], -0.04 * y[1] - (1 + 0.3 * np.cos(w * t)) * y[0] - 0.5 * y[0] ** 3]

        y0 = np.array([X[0] + X[1::2].sum(), V[0] + V[1::2].sum()])
        yy, info = S.periodic_orbit(rhs, y0, 2 * 2 * np.pi / w)
        np.testing.assert_allclose(y0, yy, atol=1e-6)
        # its stability agrees with the period-2T monodromy
        np.testing.assert_allclose(np.sort(np.abs(floquet(b2, U).multipliers)),
                                   np.sort(np.abs(info["multipliers"])), atol=1e-5)


def test_cannot_switch_at_a_fold(duffing):
    from anm.switching import switch

    s, b = duffing
    with pytest.raises(anm.InputError, match="cannot switch"):
        switch(b, b.special_points()[0])


def test_branch_points_of_the_period_two_representation():
    # the same Mathieu-Duffing written with period 2: its period doublings are pitchfork branch
    # points of this harmonic balance, detected by det [J; tangent] and switched onto
    from anm.switching import switch

    s = anm.System(name="md2", parameters={"zeta": 0.02, "eps": 0.3, "gamma": 0.5, "omega": 1.5},
                   equations={"x": "x'' = -2*zeta*x' - (1 + eps*cos(omega*t))*x - gamma*x**3"},
                   harmonics=16, period=2,
                   continuation={"parameter": "omega", "start": 1.5, "end": 2.5})
    b = anm.continuation(s)
    sp = b.special_points()
    assert [r["kind"] for r in sp] == ["branch_point", "branch_point"]
    p1 = anm.continuation(s.replace(period=1), harmonics=8)
    pd = [r["param"] for r in p1.special_points() if r["kind"] == "period_doubling"]
    np.testing.assert_allclose([r["param"] for r in sp], pd, rtol=1e-8)
    new = switch(b, sp[0])
    old = switch(p1, [r for r in p1.special_points() if r["kind"] == "period_doubling"][0])
    for w in (1.95, 2.2):
        np.testing.assert_allclose(new.amplitude("x", U=np.array(new.at(w))),
                                   old.amplitude("x", U=np.array(old.at(w))), rtol=1e-7)


def test_neimark_sacker_of_the_forced_van_der_pol_against_shooting():
    from scipy.optimize import brentq

    from reference import shooting as S

    s = anm.System(name="fvdp", parameters={"mu": 0.2, "F": 0.3, "omega": 0.7},
                   equations={"x": "x'' = mu*(1 - x**2)*x' - x + F*cos(omega*t)"}, harmonics=15,
                   initial_guess={"x": {"c1": 2.0}},
                   continuation={"parameter": "omega", "start": 0.7, "end": 1.3})
    b = anm.continuation(s)
    ns = [p for p in b.special_points() if p["kind"] == "neimark_sacker"]
    assert len(ns) == 2
    for p in ns:
        m = p["multipliers"]
        assert np.all(np.abs(m.imag) > 0.1) and np.allclose(np.abs(m), 1, atol=1e-7)

        def modulus_minus_one(w):      # independent: shooting on the natural equation
            U = b.at(w)[0]
            X, V = b.coefficients("x", U), b.coefficients("x_dot", U)
            rhs = lambda t, y: [y[1], 0.2 * (1 - y[0] ** 2) * y[1] - y[0] + 0.3 * np.cos(w * t)]  # noqa: E731
            _, info = S.periodic_orbit(rhs, np.array([X[0] + X[1::2].sum(), V[0] + V[1::2].sum()]),
                                       2 * np.pi / w)
            return np.max(np.abs(info["multipliers"])) - 1

        ref = brentq(modulus_minus_one, p["param"] - 0.01, p["param"] + 0.01, xtol=1e-10)
        assert p["param"] == pytest.approx(ref, abs=1e-6)


def test_algebraic_auxiliaries_give_the_same_exponents_as_the_ode_form(duffing):
    s, b = duffing                                   # duffing.yaml: r = x*x is algebraic
    ode = s.replace(equations={"x": "x'' = -2*zeta*x' - x - gamma*x**3 + F*cos(omega*t)"})
    b2 = anm.continuation(ode, harmonics=15)
    for w in (0.8, 1.102, 1.4):
        for U1, U2 in zip(b.at(w), b2.at(w)):
            m1 = np.sort_complex(floquet(b, U1).multipliers)
            m2 = np.sort_complex(floquet(b2, U2).multipliers)
            np.testing.assert_allclose(m1, m2, atol=1e-10)


def test_duffing_folds_are_reported_at_the_shooting_frequencies(duffing):
    from reference import shooting as S

    s, b = duffing
    ref = sorted(S.duffing_folds(0.05, 0.1, 0.18)[0], reverse=True)
    np.testing.assert_allclose([p["param"] for p in b.special_points()], ref, rtol=1e-6)


@pytest.mark.slow
def test_nlvib_two_dof_folds_neimark_sacker_and_hill_vs_monodromy():
    from scipy.optimize import brentq

    from reference import shooting as S

    b = anm.continuation(anm.load_system(SYSTEMS / "nlvib_2dof.yaml"))
    sp = b.special_points()
    kinds = [p["kind"] for p in sp]
    assert sorted(kinds) == ["fold", "fold", "neimark_sacker", "neimark_sacker"]
    # Hill and monodromy agree on the stable points
    for i in np.flatnonzero(b.stable)[::3]:
        assert check_stability(b, int(i))["difference"] < 1e-6
    # the Neimark-Sacker points where shooting's multipliers cross the unit circle
    p = b.system.parameters

    def modulus_minus_one(w):
        U = b.at(w)[0]
        y0 = np.array([float(anm.branch.synthesize(b.coefficients(n, U), 0.0))
                       for n in ("x1", "x2", "x1_dot", "x2_dot")])

        def rhs(t, y):
            x1, x2, v1, v2 = y
            c = p["knl2"] * (x1 - x2) ** 3
            a1 = (p["F"] * np.cos(w * t) - p["d1"] * v1 - p["d2"] * (v1 - v2) - p["k1"] * x1
                  - p["k2"] * (x1 - x2) - p["knl1"] * x1**3 - c)
            a2 = (-p["d2"] * (v2 - v1) - p["k2"] * (x2 - x1) + c) / p["m2"]
            return [v1, v2, a1, a2]

        _, info = S.periodic_orbit(rhs, y0, 2 * np.pi / w)
        return np.max(np.abs(info["multipliers"])) - 1

    for r in (r for r in sp if r["kind"] == "neimark_sacker"):
        ref = brentq(modulus_minus_one, r["param"] - 0.005, r["param"] + 0.005, xtol=1e-10)
        assert r["param"] == pytest.approx(ref, abs=1e-6)


def test_hill_eigenproblem_reduced_to_the_differential_unknowns():
    # the elimination of the algebraic unknowns against the QZ of the whole pencil
    import jax.numpy as jnp
    import scipy.linalg

    from anm.problem import harmonic_balance
    from anm.hbm import hill_matrices
    from anm.stability import hill_eig

    sy = anm.load_system("systems/gear_pair_natural.yaml")
    hb = harmonic_balance(anm.build(sy, "omega"), 10)
    U = np.random.default_rng(5).normal(size=hb.size) * 0.1
    U[-1] = 0.8
    J, B = (np.asarray(m) for m in hill_matrices(hb.ops, jnp.asarray(U)))
    size = 2 * hb.H + 1
    assert not np.all(np.any(B != 0, axis=1))              # it has algebraic unknowns
    w, V = hill_eig(J, -B, size)
    ref = scipy.linalg.eig(J, -B, right=False)
    ref = ref[np.isfinite(ref) & (np.abs(ref) < 1e10)]
    assert w.size == ref.size == np.sum(np.any(B != 0, axis=1))
    gap = np.abs(w[:, None] - ref[None, :]) / (1 + np.abs(ref[None, :]))
    assert gap.min(axis=1).max() < 1e-10 and gap.min(axis=0).max() < 1e-10
    res = np.linalg.norm(J @ V - (-B @ V) * w, axis=0) / np.linalg.norm(V, axis=0)
    assert res.max() < 1e-9 * np.linalg.norm(J, 1)


def test_hill_problems_below_a_thousand_unknowns_run_on_one_blas_thread():
    from threadpoolctl import threadpool_info

    from anm.stability import ONE_BLAS_THREAD_BELOW, blas_threads

    def blas():
        return [i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"]

    before = blas()
    assert before                                 # numpy's (and scipy's) OpenBLAS are seen
    with blas_threads(ONE_BLAS_THREAD_BELOW - 1):
        assert blas() == [1] * len(before)
    assert blas() == before
    with blas_threads(ONE_BLAS_THREAD_BELOW):
        assert blas() == before
