"""The Duffing branch against independent periodic shooting (solve_ivp DOP853, rtol 1e-12) and
published reference values (agreed by AUTO-07p, bice and a shooting continuation)."""

import numpy as np
import pytest

import anm
from reference import shooting as S

from conftest import SYSTEMS

ZETA, GAMMA, F = 0.05, 0.1, 0.18


@pytest.fixture(scope="module")
def duffing():
    return anm.load_system(SYSTEMS / "duffing.yaml")


@pytest.fixture(scope="module")
def branch15(duffing):
    return anm.continuation(duffing, harmonics=15)


@pytest.fixture(scope="module")
def folds_ref():
    omegas, _, _ = S.duffing_folds(ZETA, GAMMA, F)
    return sorted(omegas, reverse=True)


@pytest.mark.parametrize("H", [7, 15])
def test_folds_match_shooting(duffing, folds_ref, H):
    b = anm.continuation(duffing, harmonics=H)
    folds = [f["param"] for f in b.folds()]
    assert len(folds) == 2
    np.testing.assert_allclose(folds, folds_ref, rtol=1e-5)
    if H == 15:
        np.testing.assert_allclose(folds, folds_ref, rtol=1e-7)


def test_peak_amplitude_matches_shooting(branch15):
    ref = S.duffing_peak(ZETA, GAMMA, F)
    peak = branch15.peak("x")
    assert peak["value"] == pytest.approx(ref["A_max"], rel=1e-5)
    assert peak["param"] == pytest.approx(ref["omega_A"], rel=1e-5)
    h1 = branch15.peak("x", harmonic=1)
    assert h1["value"] == pytest.approx(ref["H1_max"], rel=1e-5)


def _shooting_solutions(omega):
    sols = S.duffing_periodic_solutions(ZETA, GAMMA, F, omega)
    rhs = S.duffing_rhs(ZETA, GAMMA, F, omega)
    T = 2 * np.pi / omega
    return [S.orbit_samples(rhs, s["y0"], T, 64)[1][:, 0] for s in sols], sols


@pytest.mark.parametrize("omega, count", [(0.7, 1), (1.102, 3), (1.25, 1)])
def test_orbits_match_shooting_with_convergence_in_H(duffing, omega, count):
    ref, sols = _shooting_solutions(omega)
    assert len(ref) == count
    tau = 2 * np.pi * np.arange(64) / 64        # t_j = j T / 64  <->  tau_j = omega t_j
    branch_err, hbm_err = {}, {}

    def error(b, pts):
        amps = b.amplitude("x", U=np.array(pts))
        order = np.argsort(amps)                    # shooting solutions are sorted by max x
        return max(np.max(np.abs(anm.branch.synthesize(b.coefficients("x", pts[k]), tau)
                                 - ref[i])) for i, k in enumerate(order))

    for H in (3, 5, 7, 11, 15):
        b = anm.continuation(duffing, harmonics=H)
        pts = b.at(omega)
        assert len(pts) == count
        branch_err[H] = error(b, pts)
        # the HBM solution itself (branch point polished by Newton at fixed omega)
        hbm_err[H] = error(b, [anm.periodic_solution(duffing, U, harmonics=H) for U in pts])
    # spectral convergence of the HBM solution in H, down to the shooting accuracy
    Hs = sorted(hbm_err)
    for h0, h1 in zip(Hs, Hs[1:]):
        assert hbm_err[h1] < hbm_err[h0] or hbm_err[h1] < 1e-10, hbm_err
    assert hbm_err[15] < 1e-9, hbm_err
    # the continued branch (series points, default tolerance) matches to 1e-6 from H = 11 on
    assert branch_err[11] < 1e-6 and branch_err[15] < 1e-6, branch_err

    if count == 3:
        # the middle solution is the unstable one
        assert [s["stable"] for s in sols] == [True, False, True]


# -- published reference values (PEERS.md), x'' + 0.1 x' + x + x^3 = F cos(omega t) -----------

PEER_SYSTEM = """\
name: duffing_peers
parameters: {zeta: 0.05, gamma: 1.0, F: 0.1, omega: 0.5}
equations:
  x: "x' = v"
  v: "v' = -2*zeta*v - x - gamma*x*r + F*cos(omega*t)"
  r: "0 = r - x*x"
harmonics: 25
continuation: {parameter: omega, start: 0.5, end: 3.0, max_steps: 1000}
"""


@pytest.mark.parametrize("force, end, folds, h1_peak", [
    (0.1, 3.0, [1.2287354913, 1.1579517117], 0.8143602130),   # h1 peak: our shooting (see below)
    (1.0, 4.0, [3.0390547204, 1.6462496114], 3.24435),
])
def test_published_duffing_values(force, end, folds, h1_peak):
    s = anm.System.from_yaml_text(PEER_SYSTEM)
    s = s.replace(parameters={**s.parameters, "F": force})
    b = anm.continuation(s, end=end)
    assert b.status == "end"
    np.testing.assert_allclose([f["param"] for f in b.folds()], folds, rtol=1e-7)
    # PEERS.md lists 0.814357 for F = 0.1; independent shooting gives 0.8143602130 (the
    # published figure is low by 3e-6, likely a discrete-point maximum), so we test against it.
    assert b.peak("x", harmonic=1)["value"] == pytest.approx(h1_peak, rel=2e-6)
    if force == 0.1:
        assert b.peak("x")["value"] == pytest.approx(0.82626, abs=1e-5)


# -- the cusp of the fold curve (tests/reference/shooting.duffing_cusp) ---------------------------

@pytest.fixture(scope="module")
def cusp():
    return S.duffing_cusp(ZETA, GAMMA)


def _fold_at_x0(zeta, gamma, x0, guess):
    """The fold point with x(0) = x0: (v0 / omega, omega, F) from periodicity and det(M - I) = 0,
    first-order flow only and a finite-difference Jacobian (none of duffing_cusp's pieces)."""
    def fun(X):
        w0, om, F_ = X
        fl = S.duffing_tau_flow(zeta, gamma, F_, om, (x0, w0))
        res = np.array([fl["yT"][0] - x0, fl["yT"][1] - w0, np.linalg.det(fl["Phi"] - np.eye(2))])
        return res, np.empty((0, 3))

    return S.newton_system(fun, guess, 0, 1e-13, name="fold at x0")[0]


def test_hb1_cusp_closed_form_is_where_the_hb1_folds_appear():
    w, Fc, _ = S.duffing_hb1_cusp(ZETA, GAMMA)
    near = (0.98 * w, 1.02 * w)                 # grid step 1e-5 (the folds are 1e-4 apart)
    assert len(S.duffing_hb1_folds(ZETA, GAMMA, Fc * (1 - 1e-2), near)[0]) == 0
    folds = S.duffing_hb1_folds(ZETA, GAMMA, Fc * (1 + 1e-2), near)[0]
    assert len(folds) == 2
    np.testing.assert_allclose(folds, w, rtol=2e-2)


def test_cusp_is_where_the_two_folds_merge(cusp):
    wc, Fc, y, r = cusp["omega"], cusp["F"], cusp["y0"], cusp["null"]
    assert np.abs(cusp["multipliers"][0] - 1) < 1e-9
    # the HB1 cusp is within 0.5 % (weak nonlinearity)
    w1, F1, _ = S.duffing_hb1_cusp(ZETA, GAMMA)
    assert abs(wc / w1 - 1) < 5e-3 and abs(Fc / F1 - 1) < 5e-3
    # just above F_c: two distinct folds (one on each side of the cusp orbit along the null
    # vector), close to omega_c; their distance in omega grows as (F - F_c)^(3/2)
    h = 0.05 * np.linalg.norm(y)
    gaps = []
    for eps in (1e-5, 1e-4):
        om, ys, mu = S.duffing_folds(ZETA, GAMMA, Fc * (1 + eps), [wc, wc], [y + h * r, y - h * r])
        assert np.linalg.norm(ys[0] - ys[1]) > np.sqrt(eps)     # two folds, not one twice
        assert np.all(np.abs(om / wc - 1) < 2 * eps) and np.all(np.abs(mu[:, 0] - 1) < 1e-9)
        gaps.append(abs(om[0] - om[1]))
    assert np.log(gaps[1] / gaps[0]) / np.log(10) == pytest.approx(1.5, abs=1e-3)
    # below F_c there is no fold near the cusp: along the fold curve (parametrised by x(0), found
    # without duffing_cusp's second-order equations) F is minimal at the cusp
    guess = [y[1] / wc, wc, Fc]
    at = {d: _fold_at_x0(ZETA, GAMMA, y[0] + d, guess) for d in (-1e-3, 0.0, 1e-3)}
    assert at[0.0][2] == pytest.approx(Fc, rel=1e-11) and at[0.0][1] == pytest.approx(wc, rel=1e-11)
    rise = {d: at[d][2] - Fc for d in (-1e-3, 1e-3)}
    assert min(rise.values()) > 0
    assert abs(rise[1e-3] - rise[-1e-3]) < 1e-2 * (rise[1e-3] + rise[-1e-3])   # dF/dx0 = 0 there


def test_cusp_scales_with_gamma(cusp):
    # x = y / 2: x'' + ... + gamma x^3 = F cos  <=>  y'' + ... + (gamma / 4) y^3 = 2 F cos
    c4 = S.duffing_cusp(ZETA, 4 * GAMMA)
    assert c4["omega"] == pytest.approx(cusp["omega"], rel=1e-11)
    assert 2 * c4["F"] == pytest.approx(cusp["F"], rel=1e-11)
    np.testing.assert_allclose(2 * c4["y0"], cusp["y0"], rtol=1e-9)
