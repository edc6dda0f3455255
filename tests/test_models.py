"""Bundled examples and time-varying coefficients against independent periodic shooting."""

import numpy as np
import pytest

import anm
from reference import shooting as S

from conftest import SYSTEMS


def _max_x_shooting(rhs, y0, omega, period=1):
    T = period * 2 * np.pi / omega
    y, info = S.periodic_orbit(rhs, y0, T)
    return S.orbit_max(rhs, y, T)[0], info


@pytest.fixture(scope="module")
def gear():
    system = anm.load_system(SYSTEMS / "gear_pair.yaml")
    return system, anm.continuation(system)


def _gear_coefficients(p):
    j = np.arange(1, 9)
    return p["dk"] * np.sin(j * np.pi * p["d"]) / (j * np.pi)


def test_gear_pair_branch_has_the_contact_loss_jump(gear):
    system, b = gear
    assert b.status == "end"
    folds = b.folds()
    assert len(folds) == 2           # softening: the branch bends left past the resonance
    f_hi, f_lo = folds[0]["param"], folds[1]["param"]
    assert f_hi > f_lo               # first the fold at the higher frequency, then back
    # contact loss: on the resonant part x(t) drops below 1 (teeth separate) ...
    peak = b.peak("x")
    X = b.coefficients("x", peak["U"])
    xt = anm.branch.synthesize(X, np.linspace(0, 2 * np.pi, 400))
    assert xt.min() < 1.0
    # ... while far from resonance the teeth stay in contact
    x_low = anm.branch.synthesize(b.coefficients("x")[-1], np.linspace(0, 2 * np.pi, 400))
    assert x_low.min() > 1.0


@pytest.mark.parametrize("omega", [0.35, 0.6, 1.2])
def test_gear_pair_matches_shooting(gear, omega):
    system, b = gear
    p = system.parameters
    kc = _gear_coefficients(p)
    rhs = S.smoothed_gear_rhs(p["zeta"], p["F"], p["eta"], omega, kc, np.zeros(8))
    pts = b.at(omega)
    assert len(pts) == 1
    U = anm.periodic_solution(system, pts[0])          # HBM solution at this omega
    X = b.coefficients("x", U)
    Y = b.coefficients("y", U)
    y0 = np.array([X[0] + X[1::2].sum(), (Y[0] + Y[1::2].sum())])
    ref, info = _max_x_shooting(rhs, y0, omega)
    assert info["stable"]
    assert float(b.amplitude("x", U=U[None])[0]) == pytest.approx(ref, rel=1e-6)
    # and the branch point itself, without polishing
    assert float(b.amplitude("x", U=pts[0][None])[0]) == pytest.approx(ref, rel=1e-6)


def test_time_varying_coefficient_mathieu_duffing():
    # x'' + 2 zeta x' + (1 + eps cos 2 omega t) x + gamma x^3 = F cos(omega t)
    s = anm.System(
        name="mathieu_duffing",
        parameters={"zeta": 0.05, "eps": 0.3, "gamma": 0.2, "F": 0.1, "omega": 0.4},
        equations={"x": "x' = v",
                   "v": "v' = -2*zeta*v - (1 + eps*cos(2*omega*t))*x - gamma*x*r + F*cos(omega*t)",
                   "r": "0 = r - x*x"},
        harmonics=15, continuation={"parameter": "omega", "start": 0.4, "end": 0.8})
    b = anm.continuation(s)
    assert b.status == "end"
    for omega in (0.5, 0.7):
        pts = b.at(omega)
        U = anm.periodic_solution(s, pts[0])
        X = b.coefficients("x", U)
        Y = b.coefficients("v", U)

        def rhs(t, y, w=omega):
            x, v = y
            return [v, -0.1 * v - (1 + 0.3 * np.cos(2 * w * t)) * x - 0.2 * x**3 + 0.1 * np.cos(w * t)]

        y0 = np.array([X[0] + X[1::2].sum(), omega * (Y[0] + Y[1::2].sum()) / omega])
        ref, _ = _max_x_shooting(rhs, y0, omega)
        assert float(b.amplitude("x", U=U[None])[0]) == pytest.approx(ref, rel=1e-8)


def test_period_n_represents_the_same_orbit():
    s = anm.load_system(SYSTEMS / "duffing.yaml")
    b1 = anm.continuation(s, harmonics=9, end=0.9)
    b3 = anm.continuation(s.replace(period=3), harmonics=27, end=0.9)
    np.testing.assert_allclose(b3.amplitude("x", U=b3.at(0.8)[0][None]),
                               b1.amplitude("x", U=b1.at(0.8)[0][None]), rtol=1e-8)
    # only multiples of 3 of the base frequency omega/3 are excited
    X = b3.coefficients("x", b3.at(0.8)[0])
    off = [X[2 * k - 1:2 * k + 1] for k in range(1, 28) if k % 3]
    assert np.max(np.abs(off)) < 1e-8 * np.max(np.abs(X))   # the series accuracy
    t, x = b3.time_series(0, "x")
    assert t[-1] == pytest.approx(3 * 2 * np.pi / 0.5 * (1 - 1 / 256))
