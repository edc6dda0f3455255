"""Simple branch points met along a branch, and a branch taken across one.

Two identical Duffing oscillators, coupled, forced in antiphase: the antisymmetric solutions
x2 = -x1 form a branch, and the in-phase perturbation y = x1 + x2 of them obeys its own Hill
equation y'' + c y' + (1 + 3 g x1^2) y = 0, so the symmetric branch has a branch point (a
pitchfork) wherever that equation has a multiplier +1.  The references are independent of
anm: shooting (scipy's DOP853) of the reduced oscillator x'' + c x' + (1 + 2k) x + g x^3 =
F cos(omega t), and the monodromy of the Hill equation along it.

The branch switched onto at the first point is the loop of asymmetric solutions: it meets the
symmetric branch again at the second point, where d omega/ds = 0 as well (the pitchfork seen
from its bifurcated branch).  There the steps' series turn geometric (the bordered Jacobian
nearly singular ahead) and, without its geometric part, the series crosses the point onto the
mirror image of the loop (anm.iterate's _across_branch_point); the crossing is a branch point,
not a fold (anm.bifurcations.without_coincident_folds).  The mirror loop brings it back to the
first point, across it, and the loop closes on itself.
"""

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq, fsolve

import anm
from anm.switching import switch

C, K, G, F = 0.02, 0.2, 1.0, 0.05
TEXT = f"""
name: antiphase_duffing
description: two coupled Duffing oscillators forced in antiphase
parameters: {{c: {C}, k: {K}, g: {G}, F: {F}, omega: 0.6}}
equations:
  x1: "x1'' = F*cos(omega*t) - c*x1' - x1 - k*(x1 - x2) - g*x1**3"
  x2: "x2'' = -F*cos(omega*t) - c*x2' - x2 - k*(x2 - x1) - g*x2**3"
harmonics: 9
continuation: {{parameter: omega, start: 0.6, end: 2.0, tolerance: 1.0e-10}}
"""


def _symmetric_bp_reference(omega0, y0):
    """The omega near omega0 where the in-phase Hill equation along the reduced oscillator's
    periodic orbit has a multiplier +1 (shooting from the state y0 = (x, x') at t = 0)."""
    def rhs(t, z, w):
        x, v, y, yd, u, ud = z
        a = -C * v - (1 + 2 * K) * x - G * x**3 + F * np.cos(w * t)
        return [v, a, yd, -C * yd - (1 + 3 * G * x * x) * y, ud, -C * ud - (1 + 3 * G * x * x) * u]

    def flow(z0, w):
        return solve_ivp(rhs, (0, 2 * np.pi / w), z0, args=(w,), method="DOP853", rtol=1e-12,
                         atol=1e-13).y[:, -1]

    state = {"y0": np.asarray(y0, dtype=float)}

    def test(w):
        orbit, _, ok, msg = fsolve(lambda s: flow([*s, 0, 0, 0, 0], w)[:2] - s, state["y0"],
                                   xtol=1e-12, full_output=True)
        assert ok == 1, msg
        state["y0"] = orbit
        end = flow([*orbit, 1, 0, 0, 1], w)
        M = np.array([[end[2], end[4]], [end[3], end[5]]])
        return np.linalg.det(M - np.eye(2))

    return brentq(test, omega0 - 2e-3, omega0 + 2e-3, xtol=1e-13)


@pytest.fixture(scope="module")
def branches():
    system = anm.System.from_yaml_text(TEXT)
    sym = anm.continuation(system, progress=False, stability=True)
    bps = [p for p in sym.special if p.kind == "branch_point"]
    loop = switch(sym, bps[0], progress=False, stability=True)
    return sym, bps, loop


def test_the_symmetric_branch_has_both_branch_points(branches):
    sym, bps, _ = branches
    assert len(bps) == 2
    for p in bps:
        # the start of the shooting: the branch's own point (x1 and its rate at t = 0)
        x = anm.branch.synthesize(sym.coefficients("x1", p.U), np.zeros(1))[0]
        v = anm.branch.synthesize(sym.coefficients("x1_dot", p.U), np.zeros(1))[0] \
            if "x1_dot" in sym.variables else None
        ref = _symmetric_bp_reference(p.param, [x, v if v is not None else 0.0])
        # the harmonic balance at 9 harmonics against the exact orbit: measured 4e-12, 2e-11
        assert p.param == pytest.approx(ref, abs=1e-9), (p.param, ref)


def test_the_switched_branch_crosses_the_other_branch_point(branches):
    sym, bps, loop = branches
    assert loop.stats.get("branch_points_crossed", 0) >= 2
    found = sorted(p.param for p in loop.special if p.kind == "branch_point")
    # both crossings, at the symmetric branch's omegas: measured 4e-11 and 9e-12 (1.2e-8 at
    # the default series tolerance 1e-8, the series' accuracy there)
    assert len(found) == 2
    np.testing.assert_allclose(found, sorted(p.param for p in bps), rtol=0, atol=1e-8)
    # no fold listed where the branches cross
    assert not [p for p in loop.special if p.kind == "fold"
                and min(abs(p.param - q.param) for q in bps) < 1e-6]
    # across the second the asymmetry x1 + x2 changes sign (the mirror image of the loop),
    # across the first back again, and the loop closes on itself after one turn
    asym = []
    for U in loop.points:
        a = loop.coefficients("x1", U) + loop.coefficients("x2", U)
        if np.max(np.abs(a)) > 1e-6:
            asym.append(np.sign(a[np.argmax(np.abs(a))]))
    assert np.count_nonzero(np.diff(asym)) >= 2 and asym[0] == asym[-1]
    assert loop.status == "closed"
