"""The sparse solver (anm.sparse): its bordered LU against a dense solve, its branch against the
dense path's, and the automatic choice."""

import jax.numpy as jnp
import numpy as np
import pytest
import scipy.sparse

import anm
from anm import gears
from anm.hbm import HarmonicBalance, jacobian_ad
from anm.linsolve import DenseLU, SparseLU, linear_solver
from anm.newton import solve_start
from anm.problem import PeriodicProblem
from anm.series import TRACES
from anm.sparse import BorderedLU, CondensedLU, Pattern, jacobian_pattern

from conftest import SYSTEMS


def start(system, solver, harmonics=None):
    """(the problem of all harmonics of `system`, its start point by Newton with `solver`)."""
    problem = PeriodicProblem.from_system(system, harmonics=harmonics, lattice="full")
    o = system.continuation.options
    return problem, solve_start(problem, solver, o.start, o.newton_tol, o.max_newton)[0]


def chain(n, harmonics=4):
    """A chain of n identical gears (torsional): a block-sparse Jacobian."""
    g = {"mass": 0.12, "inertia": 8.49e-5, "teeth": 25, "module": 3e-3, "pressure_angle": 20}
    d = {"name": f"chain{n}", "model": "torsional", "fundamental": "mesh",
         "harmonics": harmonics, "speed": {"gear": "g1", "rpm": [1000, 1500]},
         "gears": {f"g{i}": dict(g) for i in range(1, n + 1)},
         "meshes": [{"gears": [f"g{i}", f"g{i + 1}"], "backlash": 20e-6, "damping": 300,
                     "stiffness": {"iso6336": {"face_width": 0.015}, "terms": 4}}
                    for i in range(1, n)],
         "links": [{"gears": ["g1", "motor"], "stiffness": 1e4, "damping": 1.0}],
         "torques": {f"g{n}": {"mean": 50 if n % 2 == 0 else -50}}}
    return gears.model(gears.train_from_dict(d)).system


def _sparse_cases():
    """Systems with every kind of Jacobian row and column: blocks of known multipliers (the
    gear mesh), the parameter's column (lambda = F), the phase condition (autonomous), anchors
    of transcendental auxiliaries, cyclic sums; and a balance of FFT size (the multipliers'
    coefficients by FFT, hbm.FFT_MIN_HARMONICS)."""
    tanh_log = anm.System(
        name="tanh-log", parameters={"zeta": 0.05, "F": 0.1, "omega": 0.5},
        equations={"x": "x'' = -2*zeta*x' - tanh(x) - 0.2*log(1 + x**2) + exp(x)*F*cos(omega*t)"},
        continuation={"parameter": "omega", "start": 0.5, "end": 1.5})
    cyclic = anm.System(
        name="cyclic", parameters={"omega": 0.7, "a": 1.0, "b": -0.3, "c": 0.5},
        equations={"x": "x' = -x - x**3 + a*cos(omega*t) + b*z", "z": "z' = -c*z + cyclic_sum(x, 3)"},
        continuation={"parameter": "omega", "start": 0.7, "end": 2.0})
    duffing_F = anm.load_system(SYSTEMS / "duffing.yaml").replace(
        continuation={"parameter": "F", "start": 0.1, "end": 0.2})
    return [("chain", chain(4), 4), ("duffing, lambda = F", duffing_F, 5),
            ("vanderpol", anm.load_system(SYSTEMS / "vanderpol.yaml"), 6),
            ("anchors", tanh_log, 7), ("cyclic", cyclic, 6),
            ("vanderpol, H = 100", anm.load_system(SYSTEMS / "vanderpol.yaml"), 100)]


@pytest.mark.parametrize("name, system, H", _sparse_cases(), ids=[c[0] for c in _sparse_cases()])
def test_sparse_jacobian_is_the_automatic_derivative(name, system, H):
    # the nonzeros gathered from the blocks (never a dense matrix) against forward-mode AD of
    # the residual, at a point other than the two that found the pattern
    hb = HarmonicBalance.build(anm.build(system, system.continuation.parameter), H)
    pattern = Pattern(hb)
    U = np.random.default_rng(11).normal(size=hb.size)
    J = pattern.matrix(hb.ops, U)
    J_ad = np.asarray(jacobian_ad(hb.ops, U))
    assert J.shape == J_ad.shape
    np.testing.assert_allclose(J.toarray(), J_ad, rtol=0, atol=1e-12 * np.abs(J_ad).max())
    # the pattern is the structure: the entries nonzero at a random point, no more (AD's own
    # round-off, where the samples cancel, is not structure)
    assert J.nnz == np.count_nonzero(np.abs(J_ad) > 1e-12 * np.abs(J_ad).max())


def test_sparse_pattern_keeps_entries_small_or_undefined_at_its_random_points():
    # the pattern is found at random points of size 1: a term with a tiny coefficient (1e-14
    # x^3, large where x is 1e5) and a real power of a negative random base (NaN there) must
    # not lose their entries
    cubic = anm.System(name="scaled", parameters={"zeta": 0.05, "F": 1e5, "omega": 1.0},
                       equations={"x": "x'' = -2*zeta*x' - x - 1e-14*x**3 + F*cos(omega*t)"},
                       continuation={"parameter": "omega", "start": 1.0, "end": 1.5})
    powers = anm.System(
        name="pow", parameters={"F": 0.1, "omega": 0.5},
        equations={"x": "x'' = -0.1*x' - x - 0.01*(2 + x)**1.3 + F*cos(omega*t)",
                   "y": "y'' = -0.1*y' - y + 0.01*(3 + y)**0.3 + 0.01*(3 + y)**1.7"},
        continuation={"parameter": "omega", "start": 0.5, "end": 1.5})
    problem, U = start(cubic, DenseLU(), harmonics=7)           # |x| about 1e5 here
    hb = problem.hb
    hb_p = HarmonicBalance.build(anm.build(powers, "omega"), 4)
    U_p = np.abs(np.random.default_rng(11).normal(size=hb_p.size)) + 3   # the bases > 0
    for hb, U in ((hb, U), (hb_p, U_p)):
        J = Pattern(hb).matrix(hb.ops, U).toarray()
        J_ad = np.asarray(jacobian_ad(hb.ops, U))
        np.testing.assert_allclose(J, J_ad, rtol=0, atol=1e-12 * np.abs(J_ad).max())


def test_bordered_lu_solves_the_bordered_system():
    rng = np.random.default_rng(3)
    n = 60
    J = scipy.sparse.random(n - 1, n, density=0.1, random_state=4, format="csc")
    J = (J + scipy.sparse.eye(n - 1, n) * 5).tocsc()
    t = rng.normal(size=n)
    K = np.vstack([J.toarray(), t[None]])
    b = rng.normal(size=n)
    x_ref = np.linalg.solve(K, b)
    for order in (None, rng.permutation(n)):          # the columns in any order, reordered
        for spec in ("NATURAL", "COLAMD"):            # by SuperLU or not
            x = BorderedLU(J, t, order, spec).solve(b)
            np.testing.assert_allclose(x, x_ref, rtol=1e-10, atol=1e-12)
    # a singular J without the tangent's largest column: NaN, which the driver reports
    Js = J.tolil()
    Js[:, :] = 0
    assert np.all(np.isnan(BorderedLU(Js.tocsc(), t).solve(b)))


def test_sparse_branch_is_the_dense_branch():
    system = chain(6)
    dense = anm.continuation(system, solver="full")
    sparse = anm.continuation(system, solver="sparse")
    assert sparse.stats["solver"].startswith("sparse LU of ")
    assert dense.stats["solver"].startswith("dense LU")
    assert sparse.status == dense.status == "end"
    assert len(sparse.steps) == len(dense.steps)
    for a, b in zip(sparse.steps, dense.steps):
        assert a.length == pytest.approx(b.length, rel=1e-9)
        np.testing.assert_allclose(a.series, b.series, rtol=1e-8,
                                   atol=1e-10 * np.max(np.abs(b.series)))
    np.testing.assert_allclose(sparse.points[-1], dense.points[-1], rtol=1e-10, atol=1e-12)
    # compiled once per system: another branch of it (other end) traces nothing new
    before = dict(TRACES)
    s = system.continuation
    again = anm.continuation(system, solver="sparse", end=s.start + 0.8 * (s.end - s.start))
    assert again.status == "end" and dict(TRACES) == before


def test_auto_takes_the_sparse_lu_for_large_block_sparse_systems():
    def choice(system, aux=None):
        # every unknown with H harmonics (the sizes below) unless `aux` is given
        hb = PeriodicProblem.from_system(system, auxiliary_harmonics=aux or system.harmonics).hb
        return linear_solver(hb, "auto").name

    assert choice(chain(9, harmonics=8)) == "sparse"       # 715 unknowns, 3 % nonzero
    assert choice(chain(9, harmonics=4)) == "dense"        # 379 unknowns: below 500
    # the auxiliaries with 12 harmonics (the default): 635 solved unknowns, block sparse
    assert choice(chain(9, harmonics=4), "auto") == "sparse"
    tr = gears.load_train("systems/trains/table1_pair.yaml")
    pair = gears.model(tr, level="torsional", harmonics=25).system
    assert choice(pair) == "dense"                         # 358 unknowns: below 500
    pair = gears.model(tr, level="torsional", harmonics=50).system
    assert choice(pair) == "sparse"                        # 708, 10 %, condensed onto 305
    pair = gears.model(tr, level="torsional", harmonics=100).system
    assert choice(pair) == "sparse"                        # 1408 unknowns, 9 % nonzero


def test_sparse_newton_is_the_dense_newton():
    # the start point (direction e_lambda), and a correction along a random direction from a
    # perturbed point: the same iterations and the same solution as the compiled dense Newton
    from anm.newton import host_newton, newton

    system = chain(6)
    problem, U0 = start(system, SparseLU())
    _, U_dense = start(system, DenseLU())
    hb = problem.hb
    np.testing.assert_allclose(U0, U_dense, rtol=1e-10, atol=1e-12 * np.abs(U0).max())
    assert np.abs(np.asarray(hb.residual(U0))).max() < 1e-9 * np.abs(U0).max()
    direction = np.random.default_rng(5).normal(size=hb.size)
    direction /= np.linalg.norm(direction)
    guess = U0 + 1e-3 * np.abs(U0).max() * direction
    Us, its, rs = host_newton(hb, SparseLU(), guess, direction, 1e-12, 20)
    Ud, itd, rd = newton(hb.ops, guess, direction, 1e-12, 20)
    assert its == int(itd) and rs <= 1e-11 and float(rd) <= 1e-11
    np.testing.assert_allclose(Us, np.asarray(Ud), rtol=1e-9, atol=1e-11 * np.abs(U0).max())
    assert abs(direction @ (Us - guess)) < 1e-12 * np.abs(U0).max()


def _pair_start(level="torsional", harmonics=16):
    """The Table 1 pair at the mesh fundamental: dense blocks (the backlash's auxiliaries),
    and a rigid-body rotation (gear 2 is held only through the mesh)."""
    tr = gears.load_train("systems/trains/table1_pair.yaml")
    system = gears.model(tr, level=level, harmonics=harmonics).system
    problem, U0 = start(system, SparseLU())
    return system, problem.hb, U0


@pytest.mark.parametrize("level, harmonics", [("torsional", 16), ("lateral", 8)])
def test_condensed_lu_solves_the_step_matrix(level, harmonics):
    # CondensedLU (Schur complement onto the dense blocks' unknowns, the rest inverted block
    # by block) against a dense solve of [J; t], for a tangent-like border and for the start
    # Newton's e_lambda
    _, hb, U0 = _pair_start(level, harmonics)
    pattern = jacobian_pattern(hb)
    p = pattern.partition()
    assert p is not None and p.largest <= 16
    widths = np.bincount(pattern.var, minlength=hb.n + 1)[:hb.n]    # coefficients solved
    # 3 dense variables (two auxiliaries, carrying 3 H harmonics, and the transmission error),
    # lambda, and the rigid-body mean
    assert p.Dc.size > np.sort(widths)[-3:].sum() + 1
    J = pattern.matrix(hb.ops, U0)
    rng = np.random.default_rng(7)
    e = np.zeros(hb.size)
    e[-1] = 1.0
    for t in (rng.normal(size=hb.size), e):
        K = np.vstack([J.toarray(), t[None]])
        b = rng.normal(size=hb.size)
        lu = CondensedLU(J, t, p)
        assert lu.backward_error < 1e-15
        x = np.linalg.solve(K, b)
        np.testing.assert_allclose(lu.solve(b), x, rtol=0, atol=1e-10 * np.abs(x).max())


def test_condensed_lu_detects_a_singular_part_and_factor_falls_back():
    # one entry of one of A's blocks set so that the block is singular (its determinant is
    # affine in the entry) while [J; t] stays regular: the condensed solve is wrong there,
    # its backward error says so, and Pattern.factor takes the bordered LU instead
    _, hb, U0 = _pair_start()
    pattern = jacobian_pattern(hb)
    p = pattern.partition()
    J = pattern.matrix(hb.ops, U0).copy()
    src = p.groups[-1][0]
    block = np.where(src >= 0, J.data[src], 0.0)
    d0 = np.linalg.det(block)

    def cofactor(ij):                   # d det / d entry ij
        shifted = block.copy()
        shifted[tuple(ij)] += 1.0
        return np.linalg.det(shifted) - d0

    i, j = max(np.argwhere(src >= 0), key=lambda ij: abs(cofactor(ij)))
    J.data[src[i, j]] = block[i, j] - d0 / cofactor((i, j))
    t = np.random.default_rng(8).normal(size=hb.size)
    K = np.vstack([J.toarray(), t[None]])
    assert np.linalg.cond(K) < 1e8
    b = np.random.default_rng(9).normal(size=hb.size)
    x = np.linalg.solve(K, b)
    lu = CondensedLU(J, t, p)
    assert lu.backward_error > 1e-8
    pattern.condense = True
    pattern.factorisations.update(condensed=5, bordered=0)      # as if 5 condensed so far
    solved = pattern.factor(J, t)
    assert isinstance(solved, BorderedLU)
    assert pattern.factorisations == {"condensed": 5, "bordered": 1}
    np.testing.assert_allclose(solved.solve(b), x, rtol=0, atol=1e-9 * np.abs(x).max())
    assert pattern.describe().startswith("condensed onto the ")
    assert "SuperLU, bordered, columns in" in pattern.describe() and "1 of 6" in pattern.describe()


@pytest.mark.parametrize("condense", [True, False])
def test_sparse_step_is_the_dense_step(condense):
    # one ANM step of the pair by the host's sparse step (condensed or bordered) and by the
    # compiled dense kernel, from the same point and direction
    from anm.series import anm_series, host_series

    system, hb, U0 = _pair_start()
    s = system.continuation
    jacobian_pattern(hb).condense = condense
    jacobian_pattern(hb).factorisations.update(condensed=0, bordered=0)
    t = np.zeros(hb.size)
    t[-1] = 1.0
    series, a, ok, res, _, _, sign = host_series(hb, SparseLU(), U0, t, s.tolerance,
                                                 s.max_step, s.order)
    ref, a_ref, *_, ref_sign = anm_series(hb.ops, jnp.asarray(U0), jnp.asarray(t), s.tolerance,
                                          s.max_step, order=s.order)
    # the branch-point test's sign det [J; t]: SuperLU's factors (bordered) give LAPACK's;
    # the condensed LU does not know it
    if condense:
        assert np.isnan(sign)
    else:
        assert sign == float(ref_sign) and abs(sign) == 1.0
    assert jacobian_pattern(hb).factorisations["condensed" if condense else "bordered"] == 1
    ref = np.asarray(ref)
    assert ok and float(a) == pytest.approx(float(a_ref), rel=1e-8)
    err = np.abs(series - ref).max(axis=1) / np.abs(ref).max(axis=1)
    assert err.max() < 1e-10, err


def test_permutation_parity_against_inversion_counting():
    # the sign of SuperLU's permutations (anm.sparse._parity, by cycles) against the
    # parity of the number of inversions
    from anm.sparse import _parity

    rng = np.random.default_rng(1)
    for n in (1, 2, 3, 5, 8, 17, 64):
        for _ in range(10):
            p = rng.permutation(n)
            inversions = sum(int(p[i] > p[j]) for i in range(n) for j in range(i + 1, n))
            assert _parity(p) == (-1.0) ** inversions
