"""The recast's auxiliaries with more harmonics than the primaries (``auxiliary_harmonics``):
the masked balance is the uniform one restricted to the solved coefficients, and it makes the
primaries at H as accurate as the natural nonlinearity evaluated exactly (shooting folds)."""

import sys

import numpy as np
import pytest

import anm
from anm.fourier import synthesize
from anm.hbm import jacobian, jacobian_ad, residual
from anm.problem import PeriodicProblem
from conftest import ROOT

SYSTEMS = ROOT / "systems"


@pytest.fixture(scope="module")
def gear_pair():
    return anm.load_system(SYSTEMS / "gear_pair_natural.yaml")


def _shooting_fold(fold):
    """The fold refined by shooting of the natural equation (benchmarks/peers/gear_reference.py:
    DOP853, Newton on periodicity and det(Phi - I) = 0; numpy/scipy only), from the ANM fold."""
    sys.path.insert(0, str(ROOT / "benchmarks" / "peers"))
    try:
        import gear_reference as G
    finally:
        sys.path.pop(0)
    b, rec = fold
    omega = rec["param"]
    x0 = synthesize(b.coefficients("x", rec["U"][None])[0], 0.0)
    v0 = synthesize(b.coefficients("x_dot", rec["U"][None])[0], 0.0)
    p = G.PARAMS
    gs = G.GearShooting(p["zeta"], p["F"], p["eta"], p["d"], p["dk"], p["n_mesh"], rtol=1e-12)
    X, _, _ = G.solve_fold(gs, [float(x0), float(v0) / omega, omega])
    return float(X[2])


def test_the_masked_balance_is_the_uniform_one_on_the_solved_coefficients(gear_pair):
    pb = PeriodicProblem.from_system(gear_pair, harmonics=6, auxiliary_harmonics=18)
    hb, uni = pb.hb, pb.hb.unmasked
    assert (pb.harmonics, pb.H, hb.H_full) == (6, 18, 18)
    # the primaries x, x_dot keep 13 coefficients, the two square roots 37; lambda last
    assert hb.size == 2 * 13 + 2 * 37 + 1 and uni.size == 4 * 37 + 1
    U = pb.initial_vector(0.7) + 0.01 * np.random.default_rng(1).normal(size=hb.size)
    Uu = hb.to_uniform(U)
    assert np.all(Uu[:-1].reshape(4, 37)[:2, 13:] == 0)
    rows = np.asarray(hb.keep)
    np.testing.assert_allclose(residual(hb.ops, U), np.asarray(residual(uni.ops, Uu))[rows],
                               atol=1e-14)
    J = np.asarray(jacobian(hb.ops, U))
    np.testing.assert_allclose(J, np.asarray(jacobian_ad(hb.ops, U)), atol=1e-12)
    np.testing.assert_allclose(J, np.asarray(jacobian(uni.ops, Uu))[np.ix_(rows, np.r_[rows, uni.size - 1])],
                               atol=1e-13)
    # full vectors: the primaries' coefficients above H are zero; compress inverts expand
    np.testing.assert_array_equal(hb.compress(hb.expand(U)), U)
    assert hb.index("x", "c6") < hb.size and hb.index("aux_sqrt_x", "s18") < hb.size
    with pytest.raises(ValueError, match="above the 6 harmonics"):
        hb.index("x", "c7")


@pytest.mark.slow
def test_the_gear_pair_folds_at_30_harmonics_are_those_of_shooting(gear_pair):
    """thesis eq. 26 at H = 30: the auxiliaries at 90 put both folds within 1e-8 of the
    shooting folds (the issue asks for 5e-6); at 30, like the primaries, the lower fold is
    2e-5 off."""
    b = anm.continuation(gear_pair)
    assert (b.harmonics, b.H) == (30, 90)
    folds = sorted(b.folds(), key=lambda f: -f["param"])
    assert len(folds) == 2
    for f in folds:
        assert abs(f["param"] - _shooting_fold((b, f))) < 1e-8
    uniform = anm.continuation(gear_pair, auxiliary_harmonics=30)
    lower = min(f["param"] for f in uniform.folds())
    assert abs(lower - _shooting_fold((b, folds[1]))) > 1e-5


@pytest.mark.slow
def test_the_table1_pair_at_8_mesh_harmonics_has_no_spurious_loop():
    """The thesis' setting (8 mesh harmonics): with its auxiliaries at 8 the branch has a loop
    (two more fold pairs near omega 0.33 and 0.60) that 16 harmonics do not have; at 24 it is
    gone, and the folds are those of the converged balance."""
    s = anm.load_system(SYSTEMS / "trains" / "table1_pair.yaml")
    folds = lambda b: sorted(f["param"] for f in b.folds())  # noqa: E731
    uniform = anm.continuation(s, harmonics=8, auxiliary_harmonics=8)
    auto = anm.continuation(s, harmonics=8)
    converged = anm.continuation(s, harmonics=24)
    assert auto.status == converged.status == "end"
    assert len(folds(uniform)) > len(folds(converged)) == 6
    assert len(folds(auto)) == 6
    np.testing.assert_allclose(folds(auto), folds(converged), rtol=2e-3)


def test_a_masked_branch_is_written_and_read_back(gear_pair, tmp_path):
    b = anm.continuation(gear_pair, harmonics=8, end=0.6)
    assert (b.harmonics, b.H) == (8, 24)
    b.save(tmp_path / "b.h5")
    back = anm.load(tmp_path / "b.h5")
    assert (back.harmonics, back.H) == (8, 24)
    np.testing.assert_array_equal(back.points, b.points)
    assert back.problem.hb.size == b.problem.hb.size
    for w in (0.35, 0.5):
        np.testing.assert_allclose(back.at(w)[0], b.at(w)[0], atol=1e-12)
    # the uniform balance (every unknown with H) on request
    u = anm.continuation(gear_pair, harmonics=8, end=0.6, auxiliary_harmonics=8)
    assert u.H == u.harmonics == 8
    with pytest.raises(anm.InputError, match="auxiliary_harmonics"):
        anm.continuation(gear_pair, harmonics=8, auxiliary_harmonics=5)
