"""Floquet multipliers from the monodromy matrix of the harmonic-balance orbit (anm.monodromy),
against two independent references: the full Hill eigenproblem of the same orbit, and the RK4
monodromy of the natural equations (anm.stability.check_stability)."""

import numpy as np
import pytest

import anm
from anm import gears
from anm import monodromy as mono
from anm.errors import InputError
from anm.floquet import floquets
from anm.stability import check_stability

from conftest import SYSTEMS


def distance(a, b):
    """The largest distance from a multiplier of one set to the nearest of the other."""
    a, b = np.asarray(a), np.asarray(b)
    return max(max(np.min(np.abs(x - b)) for x in a), max(np.min(np.abs(x - a)) for x in b))


@pytest.fixture(scope="module")
def duffing25():
    # the forced Duffing of the benchmark (zeta 0.05, gamma 1, F 0.1, omega 0.5 -> 3)
    s = anm.System(name="duffing", equations={"x": "x'' = -2*zeta*x' - x - gamma*x**3 + "
                                                     "F*cos(omega*t)"},
                   parameters={"zeta": 0.05, "gamma": 1.0, "F": 0.1, "omega": 0.5},
                   harmonics=25, initial_guess={"x": {"c1": 0.13}},
                   continuation={"parameter": "omega", "start": 0.5, "end": 3.0})
    return anm.continuation(s)


def test_duffing_multipliers_equal_hill_and_rk4(duffing25):
    b = duffing25
    m = floquets(b, b.points)
    h = floquets(b, b.points, method="hill")
    assert {f.method for f in m} == {"monodromy"} and all(f.clean for f in m)
    assert max(distance(f.multipliers, g.multipliers) for f, g in zip(m, h)) < 1e-8
    assert [f.stable for f in m] == [g.stable for g in h]
    assert not all(f.stable for f in m)             # the unstable middle branch is there
    for i in (0, len(b) // 3, len(b) // 2, len(b) - 1):
        c = check_stability(b, i, steps_per_period=4096)
        assert distance(m[i].multipliers, c["monodromy"]) < 1e-6
    # the exponents are the multipliers' logarithms over the period, in the fundamental strip
    f = m[len(b) // 2]
    np.testing.assert_allclose(np.exp(f.exponents * f.period), f.multipliers, rtol=1e-12)
    assert np.all(np.abs(f.exponents.imag) <= np.pi / f.period * (1 + 1e-12))


def test_the_step_check_holds_its_estimate(duffing25):
    # the accepted matrix (N steps) against one of 4N steps: within its error estimate
    b = duffing25
    hb = b.problem.hb.unmasked              # the uniform layout (all coefficients)
    lin = mono.linearisation(hb)
    U = hb.compress(b.points)
    Phi, N, err = mono.monodromy(hb, U)
    for i in (1, len(b) // 2):
        fine = mono.monodromy_matrix(lin, U[i:i + 1], 4 * int(N[i]))[0]
        size = max(1.0, np.abs(fine).max())
        assert np.abs(Phi[i] - fine).max() / size <= max(10 * err[i], 1e-13)


@pytest.mark.parametrize("system, H", [("gear_pair.yaml", 30), ("gear_pair_natural.yaml", 30),
                                       ("nlvib_2dof.yaml", None), ("vanderpol.yaml", None)])
def test_bundled_systems_against_rk4(system, H):
    # the hand-made quadratic form with its algebraic auxiliaries (eq. 29), the natural gear
    # pair (deadzone smoothing: recast auxiliaries), two degrees of freedom, a limit cycle
    # (omega an unknown, held fixed: one multiplier is 1); both methods agree with RK4 to
    # the orbit's own closure
    s = anm.load_system(SYSTEMS / system)
    b = anm.continuation(s, max_steps=8, **({"harmonics": H} if H else {}))
    m = floquets(b, b.points)
    h = floquets(b, b.points, method="hill")
    assert {f.method for f in m} == {"monodromy"}
    for i in (0, len(b) // 2):
        c = check_stability(b, i, steps_per_period=4096)
        tol = 1e-6 + 10 * c["orbit_closure"]
        assert distance(m[i].multipliers, c["monodromy"]) < tol
        assert distance(m[i].multipliers, h[i].multipliers) < tol
    if s.autonomous:
        assert all(np.min(np.abs(f.multipliers - 1)) < 1e-6 for f in m)


@pytest.mark.parametrize("eq", ["x'' = -2*zeta*x' - sin(x) + F*cos(omega*t)",
                                "x'' = -2*zeta*x' - (exp(x) - 1) + F*cos(omega*t)",
                                "x'' = -2*zeta*x' - tanh(x) - 0.2*log(1 + x**2) + F*cos(omega*t)"])
def test_anchored_auxiliaries(eq):
    # transcendental auxiliaries z = f(B) enter as dz = f'(B(theta)) dB, as in Hill's method:
    # no spurious multiplier from their relations' constants
    s = anm.System(name="t", equations={"x": eq}, parameters={"zeta": 0.05, "F": 0.3,
                                                              "omega": 0.6},
                   harmonics=20, continuation={"parameter": "omega", "start": 0.6, "end": 1.4})
    b = anm.continuation(s, max_steps=6)
    m = floquets(b, b.points)
    h = floquets(b, b.points, method="hill")
    assert {f.method for f in m} == {"monodromy"} and all(len(f.multipliers) == 2 for f in m)
    assert max(distance(f.multipliers, g.multipliers) for f, g in zip(m, h)) < 1e-8
    c = check_stability(b, len(b) // 2, steps_per_period=4096)
    assert distance(m[len(b) // 2].multipliers, c["monodromy"]) < 1e-6


@pytest.mark.parametrize("system", ["superharmonic", "table1 on the shaft"])
def test_a_lattice_branch_has_the_multipliers_of_its_period(system):
    # a Duffing forced at 2 omega (lattice of 2), and the 4-DOF pair of Table 1 on its mesh
    # lattice: multipliers over T/g, as Hill's method gives them
    if system == "superharmonic":
        s = anm.System(name="duffing2", parameters={"zeta": 0.05, "F": 0.18, "omega": 0.25},
                       equations={"x": "x'' = -2*zeta*x' - x - 0.1*x**3 + F*cos(2*omega*t)"},
                       harmonics=10, continuation={"parameter": "omega", "start": 0.25,
                                                   "end": 0.8})
    else:       # the thesis' setting: 400 shaft harmonics, solved on the mesh lattice of 50
        tr = gears.load_train(SYSTEMS / "trains/table1_pair.yaml")
        s = gears.model(tr, level="lateral", harmonics=400, fundamental="shaft").system
    b = anm.continuation(s, max_steps=4)
    assert b.problem.stride > 1
    m = floquets(b, b.points)
    assert {f.method for f in m} == {"monodromy"}
    # RK4 integrates the natural equations from the balance's state: their orbit leaves the
    # balance's by its truncation (8 mesh harmonics of a backlash: closure 1.4e-2 over one
    # period), which bounds the agreement (1e-5 on the lateral pair, unchanged with 4x the
    # RK4 steps)
    c = check_stability(b, 1, steps_per_period=4096)
    tol = 2e-6 if system == "superharmonic" else 2e-5
    assert distance(m[1].multipliers, c["monodromy"]) < tol
    if system == "superharmonic":
        h = floquets(b, b.points, method="hill")
        assert max(distance(f.multipliers, g.multipliers) for f, g in zip(m, h)) < 1e-8
        assert m[0].period == pytest.approx(h[0].period, rel=1e-14)
    else:
        # here Hill's selection takes a second copy of the pair at 0.855 for the strongly
        # damped pair at 0.0092 that RK4 and the monodromy find (and calls itself clean)
        assert min(abs(m[1].multipliers)) == pytest.approx(min(abs(c["monodromy"])), rel=1e-6)
        assert min(abs(m[1].multipliers)) < 0.02


def test_method_choice_and_the_fallback(duffing25):
    b = duffing25
    with pytest.raises(InputError, match="one of auto, monodromy, hill"):
        floquets(b, b.points[:1], method="qz")
    # a point whose monodromy cannot be trusted (here: a step check that cannot hold with
    # MAX_STEPS = 16) falls back to Hill's method under "auto", and is refused by "monodromy"
    keep = mono.MAX_STEPS
    mono.MAX_STEPS = 16
    try:
        f = floquets(b, b.points[:1])[0]
        assert f.method == "hill"
        with pytest.raises(InputError, match="method='hill'"):
            floquets(b, b.points[:1], method="monodromy")
    finally:
        mono.MAX_STEPS = keep
