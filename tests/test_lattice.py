"""The harmonic lattice (anm.hbm.lattice, solver: auto): a system whose time functions are all
harmonics of g omega is solved on the harmonics 0, g, 2g, ... only.  Checked against the same
system solved on every harmonic (solver: full, the plain dense path), against the monodromy
matrix of the time integration, and across a symmetry-breaking bifurcation."""

import numpy as np
import pytest

import anm
from anm.hbm import lattice
from anm.stability import check_stability, floquet

# a Duffing oscillator forced at twice the base frequency: every solution that starts on the
# even harmonics keeps them (lattice 2)
SUPER = anm.System.from_yaml_text("""
name: duffing2
parameters: {zeta: 0.05, F: 0.18, omega: 0.25}
equations: {x: "x'' = -2*zeta*x' - x - 0.1*x**3 + F*cos(2*omega*t)"}
harmonics: 10
continuation: {parameter: omega, start: 0.25, end: 0.8}
""")


@pytest.fixture(scope="module")
def branches():
    return anm.continuation(SUPER), anm.continuation(SUPER, solver="full")


def test_lattice_of_systems():
    assert lattice(anm.build(SUPER)) == 2
    # the subharmonic a system asks for is kept: period 2 of the excitation (2 omega) here,
    # period 2 of omega when the forcing is at omega
    assert lattice(anm.build(SUPER.replace(period=2))) == 2
    forced_at_omega = SUPER.replace(equations={"x": "x'' = -x - 0.1*x**3 + F*cos(omega*t)"})
    assert lattice(anm.build(forced_at_omega)) == 1
    assert lattice(anm.build(forced_at_omega.replace(period=2))) == 1
    duffing = anm.load_system("systems/duffing.yaml")
    assert lattice(anm.build(duffing)) == 1


def test_lattice_branch_is_the_full_branch(branches, tmp_path):
    lat, full = branches
    assert lat.stride == 2 and full.stride == 1
    assert "harmonic lattice of 2" in lat.stats["solver"]
    assert "full Jacobian" in full.stats["solver"]
    assert lat.points.shape[1] == full.points.shape[1]          # the full layout either way
    # the full solve keeps the odd harmonics at round-off (carried along its steps): the
    # lattice is invariant
    w = 2 * full.H + 1                  # the layout (the auxiliaries' harmonics)
    X = full.points[:, :-1].reshape(len(full.points), -1, w)
    odd = np.r_[1:w:4, 2:w:4]
    assert np.max(np.abs(X[:, :, odd])) < 1e-8 * np.max(np.abs(X))
    # the same solutions and folds, to the series' accuracy (tolerance 1e-8; the two take
    # different steps)
    fl, ff = lat.folds(), full.folds()
    assert len(fl) == len(ff) == 2
    np.testing.assert_allclose([f["param"] for f in fl], [f["param"] for f in ff], rtol=1e-8)
    for w in (0.3, 0.5, 0.7):
        a, b = lat.at(w), full.at(w)
        assert len(a) == len(b)
        for u, v in zip(sorted(a, key=lambda u: u[1]), sorted(b, key=lambda u: u[1])):
            # step ends are accepted at a relative residual of 1e-7 (residual_tol)
            np.testing.assert_allclose(u, v, atol=1e-7 * np.max(np.abs(v)))
        # Newton-converged, the two agree to round-off
        u = anm.periodic_solution(SUPER, start=w)
        v = anm.periodic_solution(SUPER, start=w, solver="full")
        np.testing.assert_allclose(u, v, atol=1e-11 * np.max(np.abs(v)))
    # every lattice point solves the full harmonic balance
    hb = anm.HarmonicBalance.build(anm.build(SUPER), SUPER.harmonics,
                                   auxiliary_harmonics=lat.H)
    from anm.hbm import relative_residual
    for U in lat.points:
        assert float(relative_residual(hb.ops, hb.compress(U))) < SUPER.continuation.residual_tol
    # the file keeps the lattice and gives back the same continuous branch
    lat.save(tmp_path / "lat.h5")
    back = anm.load(tmp_path / "lat.h5")
    assert back.stride == 2
    s = np.linspace(0, lat.length, 7)
    np.testing.assert_allclose(back.evaluate(s), lat.evaluate(s), rtol=0, atol=1e-14)


def test_lattice_multipliers_against_the_monodromy(branches):
    # Hill on the lattice gives the multipliers of the solution's own period T/2: checked by
    # integrating the variational equations over T/2
    lat, _ = branches
    for i in (2, len(lat.points) // 2, len(lat.points) - 3):
        chk = check_stability(lat, i)
        assert chk["orbit_closure"] < 1e-6
        assert chk["difference"] < 1e-6
        assert floquet(lat, lat.points[i]).period == pytest.approx(
            2 * np.pi / lat.points[i][-1] / 2, rel=1e-12)


def test_symmetry_breaking_on_the_lattice_is_a_period_doubling():
    # Mathieu-Duffing pumped at 2 omega: on the lattice (even harmonics) the rest state loses
    # stability by period doubling where the full harmonic balance has branch points, and the
    # branch switched onto from either is the same
    from anm.switching import switch

    s = anm.System(name="md", parameters={"zeta": 0.02, "eps": 0.3, "gamma": 0.5, "omega": 0.75},
                   equations={"x": "x'' = -2*zeta*x' - (1 + eps*cos(2*omega*t))*x - gamma*x**3"},
                   harmonics=8, continuation={"parameter": "omega", "start": 0.75, "end": 1.25})
    lat, full = anm.continuation(s), anm.continuation(s, solver="full")
    assert lat.stride == 2 and full.stride == 1
    pd = [r for r in lat.special_points() if r["kind"] == "period_doubling"]
    bp = [r for r in full.special_points() if r["kind"] == "branch_point"]
    assert len(pd) == len(bp) == 2
    np.testing.assert_allclose([r["param"] for r in pd], [r["param"] for r in bp], rtol=1e-8)
    for r in pd:
        assert np.min(np.abs(r["multipliers"] + 1)) < 1e-6
    new, old = switch(lat, pd[0]), switch(full, bp[0])
    for w in (0.97, 1.1):
        np.testing.assert_allclose(new.amplitude("x", U=np.array(new.at(w))),
                                   old.amplitude("x", U=np.array(old.at(w))), rtol=1e-7)
