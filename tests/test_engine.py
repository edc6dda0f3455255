"""The engine's shape: problem / algorithm / options, the step iterator, the linear solvers'
protocol, the status enum, events located on the series, and the typed special points.

References: the one-call branch (bitwise), a bisection on ``branch.evaluate`` (events), the
dense solver's branch (the sparse LU on a lattice), files written by the previous version."""

from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import bisect

import anm
from anm.events import Kind
from anm.floquet import floquets
from anm.hbm import relative_residual
from anm.linsolve import DenseLU, linear_solver

from conftest import SYSTEMS

DATA = Path(__file__).resolve().parent / "data"


@pytest.fixture(scope="module")
def duffing():
    return anm.load_system(SYSTEMS / "duffing.yaml")


@pytest.fixture(scope="module")
def duffing_branch(duffing):
    return anm.continuation(duffing)


def test_stepping_by_hand_is_the_one_call_branch(duffing, duffing_branch):
    s = duffing.continuation
    problem = anm.PeriodicProblem.from_system(duffing)
    run = anm.steps(problem, s.algorithm, s.options)
    taken, statuses = [], []
    while True:                      # one step at a time, the caller looking at each
        try:
            taken.append(next(run))
        except StopIteration:
            break
        statuses.append(run.status)
    b = run.branch()
    assert statuses[:-1] == [None] * (len(taken) - 1)   # it runs until the last step ends it
    assert run.status is duffing_branch.status is anm.Status.END
    assert len(taken) == len(b.steps) == len(duffing_branch.steps)
    for x, y in zip(b.steps, duffing_branch.steps):
        assert x.length == y.length and x.corrected == y.corrected
        assert np.array_equal(x.series, y.series) and np.array_equal(x.U_end, y.U_end)
    assert np.array_equal(b.points, duffing_branch.points)
    assert [f.param for f in b.folds()] == [f.param for f in duffing_branch.folds()]
    # the branch keeps what computed it: its problem is the one solved, not a rebuilt one
    assert b.problem is problem and b.algorithm == s.algorithm and b.options == s.options


def test_a_restart_from_the_middle_of_a_branch_continues_it(duffing, duffing_branch):
    # a point and tangent of a computed branch start a new run there: no driver re-entry from
    # the range's start, the same remainder of the branch (folds and end point)
    b = duffing_branch
    k = len(b.steps) // 3
    st = b.steps[k]
    problem = b.problem
    s = duffing.continuation
    run = anm.steps(problem, s.algorithm, s.options, U_start=problem.compress(st.U0),
                    tangent=problem.compress(st.derivative(0.0)))
    for _ in run:
        pass
    rest = run.branch()
    # the start is polished by Newton orthogonally to the tangent (the step end had a residual
    # up to residual_tol = 1e-7): it moves by about that much along the branch at most
    assert rest.status == "end" and rest.param[0] == pytest.approx(st.U0[-1], abs=1e-8)
    assert rest.param[-1] == pytest.approx(s.end, abs=1e-12)
    # two paths to the same end point, each accurate to the step ends' residual_tol (1e-7)
    np.testing.assert_allclose(rest.points[-1], b.points[-1], rtol=0,
                               atol=1e-7 * np.abs(b.points[-1]).max())
    later = [f.param for f in b.folds() if f.s > st.s0]
    np.testing.assert_allclose([f.param for f in rest.folds()], later, rtol=1e-9)


def test_a_user_event_is_located_on_the_series():
    # contact loss of the gear pair (x: transmission error / half backlash): the teeth
    # separate where min over a period of x falls below 1.  Located on the step series, it
    # must match a bisection on branch.evaluate of the same test function
    system = anm.load_system(SYSTEMS / "gear_pair.yaml")
    contact = anm.Event("contact loss", lambda p: p.min("x") - 1.0)
    b = anm.continuation(system, harmonics=12, events=[contact])
    found = [p for p in b.events if p.kind is Kind.USER]
    assert found and all(p.name == "contact loss" for p in found)
    assert {p.kind for p in b.events} == {Kind.USER, Kind.FOLD}

    def g(s):
        U = b.evaluate(s)
        X = b.coefficients("x", U)
        return -anm.branch.max_value(-X)[0] - 1.0

    for p in found:
        lo, hi = p.interval
        assert lo <= p.s <= hi and abs(p.test) < 1e-9
        s_ref = bisect(g, lo, hi, xtol=1e-14, rtol=4 * np.finfo(float).eps) if lo < hi else lo
        assert abs(p.s - s_ref) < 1e-10 * max(1.0, b.length)
        assert p.param == pytest.approx(b.evaluate(s_ref)[-1], abs=1e-10)
    # the minimum of a Fourier series is its true minimum (against dense sampling)
    X = b.coefficients("x", found[0].U)
    tau = np.linspace(0, 2 * np.pi, 20001)
    dense = anm.branch.synthesize(X, tau).min()
    assert dense >= anm.Point(found[0].U, b.variables, b.H).min("x") - 1e-12
    assert dense - anm.Point(found[0].U, b.variables, b.H).min("x") < 1e-6


def test_lattice_and_linear_solver_are_independent_choices():
    # the gear pair's mesh lattice solved by the sparse LU (not expressible with `solver`)
    # traces the branch of the lattice with the dense LU
    from anm import gears

    tr = gears.load_train(SYSTEMS / "trains/table1_pair.yaml")
    system = gears.model(tr, level="torsional", harmonics=400, fundamental="shaft").system
    dense = anm.continuation(system, lattice="auto", linear_solver="dense", max_steps=12)
    sparse = anm.continuation(system, lattice="auto", linear_solver="sparse", max_steps=12)
    assert dense.stride == sparse.stride > 1
    assert "harmonic lattice" in sparse.stats["solver"] and "sparse LU" in sparse.stats["solver"]
    assert len(sparse.steps) == len(dense.steps)
    for a, b in zip(sparse.steps, dense.steps):
        assert a.length == pytest.approx(b.length, rel=1e-9)
    np.testing.assert_allclose(sparse.points, dense.points, rtol=1e-9,
                               atol=1e-10 * np.abs(dense.points).max())
    # the legacy setting stands for the pair
    s = system.continuation
    assert (s.lattice, s.linear_solver) == ("auto", "auto")
    legacy = {k: v for k, v in s.to_dict().items() if k not in ("lattice", "linear_solver")}
    full = anm.System.from_dict({**system.to_dict(), "continuation": {**legacy,
                                                                      "solver": "sparse"}})
    assert (full.continuation.lattice, full.continuation.linear_solver) == ("full", "sparse")
    with pytest.raises(anm.InputError, match="`solver: full` means `linear_solver: dense`"):
        anm.ContinuationSettings(parameter="omega", start=1, end=2, solver="full",
                                 linear_solver="sparse")


def test_a_size_limit_is_the_solvers_own(duffing, monkeypatch):
    # the dense LU refuses a balance above its limit, naming it; the problem itself and the
    # sparse LU take the same balance
    monkeypatch.setattr(DenseLU, "MAX_SIZE", 40)
    problem = anm.PeriodicProblem.from_system(duffing)          # 3 x 15 + 1 = 46 unknowns
    assert problem.size == 46
    with pytest.raises(anm.InputError, match="more than the dense LU's limit of 40"):
        linear_solver(problem.hb, "dense")
    with pytest.raises(anm.InputError, match="dense LU's limit"):
        anm.continuation(duffing, linear_solver="dense", max_steps=2)
    b = anm.continuation(duffing, linear_solver="sparse", max_steps=3)
    assert len(b.steps) == 3 and b.stats["solver"].startswith("sparse LU")


def test_algorithm_and_options_quote_bad_values():
    with pytest.raises(anm.InputError, match="`order` must be an integer between 2 and 60, got 1"):
        anm.ANM(order=1)
    with pytest.raises(anm.InputError, match="`linear_solver` must be one of auto, dense, "
                                             "sparse .*got 'lu'"):
        anm.ANM(linear_solver="lu")
    with pytest.raises(anm.InputError, match="`max_steps` must be a positive integer, got 0"):
        anm.Options(start=0.5, end=1.0, max_steps=0)
    with pytest.raises(anm.InputError, match="`start` and `end` are equal"):
        anm.Options(start=1.0, end=1.0)
    with pytest.raises(anm.InputError, match="`lattice` must be one of auto, full, got 'some'"):
        anm.ContinuationSettings(parameter="omega", start=1, end=2, lattice="some")
    s = anm.ContinuationSettings(parameter="omega", start=1, end=2, order=12, max_steps=7.0)
    assert s.algorithm == anm.ANM(order=12) and s.options == anm.Options(1.0, 2.0, max_steps=7)
    assert isinstance(s.options.max_steps, int)


def test_status_is_an_enum_of_actionable_messages(duffing, tmp_path):
    b = anm.continuation(duffing, max_steps=3)
    assert b.status is anm.Status.MAX_STEPS and b.status == "max_steps" and b.status.success
    assert b.message == "stopped after max_steps = 3 steps"
    c = anm.continuation(duffing, min_step=1.0)
    assert c.status is anm.Status.STEP_COLLAPSED and not c.status.success
    assert c.message == anm.Status.STEP_COLLAPSED.message(
        parameter="omega", value=c.points[-1][-1], length=c.steps[-1].length)
    b.save(tmp_path / "b.h5")
    assert anm.load(tmp_path / "b.h5").status is anm.Status.MAX_STEPS
    with pytest.raises(ValueError, match="unknown branch status 'done'; one of end, start"):
        anm.Status.parse("done")


def test_special_points_are_typed_records_and_round_trip(duffing_branch, tmp_path):
    b = duffing_branch
    sp = b.special_points()
    assert [p.kind for p in sp] == [Kind.FOLD, Kind.FOLD]
    for p in sp:
        assert isinstance(p, anm.SpecialPoint) and p["kind"] == "fold" and p["param"] == p.param
        assert p.label == "d(parameter)/ds = 0" and p.multipliers is not None
        assert p.interval[0] <= p.s <= p.interval[1] and 0 <= p.step < len(b.steps)
        assert abs(p.test) < 1e-12          # d lambda / da at the fold
    b.stability()
    b.save(tmp_path / "b.h5")
    c = anm.load(tmp_path / "b.h5")
    assert c.special is not None and c.floquet is not None      # read, not recomputed
    for p, q in zip(sp, c.special):
        assert (q.kind, q.step, q.s, q.param, q.label) == (p.kind, p.step, p.s, p.param, p.label)
        np.testing.assert_array_equal(q.U, p.U)
        np.testing.assert_array_equal(q.multipliers, p.multipliers)
        assert q.interval == pytest.approx(p.interval)
    np.testing.assert_array_equal(c.stable, b.stable)
    # each step's branch-point test from its own LU: the same through both folds (a fold
    # does not change sign det [J; t]), equal to a separate LAPACK determinant, kept in files
    signs = [st.det_sign for st in b.steps]
    assert set(signs) == {1.0} or set(signs) == {-1.0}
    hb = b.problem.hb
    for st in (b.steps[0], b.steps[len(b.steps) // 2]):
        K = np.vstack([np.asarray(hb.jacobian(st.series[0])), st.series[1]])
        assert np.linalg.slogdet(K)[0] == st.det_sign
    assert [st.det_sign for st in c.steps] == signs
    assert {f.method for f in c.floquet} == {"monodromy"}
    for f, g in zip(c.floquet, b.floquet):
        np.testing.assert_array_equal(f.exponents, g.exponents)
        assert f.clean == g.clean and f.period == g.period


@pytest.mark.parametrize("name", ["duffing_format1_plain.h5", "duffing_format1_stability.h5"])
def test_files_of_the_previous_format_load(name, duffing_branch):
    # written by the version before the engine redesign (`anm continue` format 1): no status
    # enum, special points as columns without step or interval, stability as two arrays
    b = anm.load(DATA / name)
    ref = duffing_branch
    assert b.status is anm.Status.END and b.message == ref.message
    # the points are those of the file (where the steps fall depends on round-off in the
    # series' last orders, so a recomputation by another build of the libraries may place
    # them elsewhere): each a solution of the balance to the algorithm's residual tolerance,
    # on the branch whose folds the recomputation locates at the same parameters
    hb = b.problem.hb
    res = [float(relative_residual(hb.ops, hb.compress(U))) for U in b.points]
    assert max(res) <= ref.algorithm.residual_tol         # format 1 kept no algorithm
    assert b.points[0, -1] == ref.points[0, -1] and b.points[-1, -1] == pytest.approx(1.6)
    np.testing.assert_allclose([f.param for f in b.folds()], [f.param for f in ref.folds()],
                               rtol=1e-9)
    if "stability" in name:
        assert b.special is not None and [p.kind for p in b.special] == [Kind.FOLD] * 2
        np.testing.assert_allclose([p.param for p in b.special],
                                   [p.param for p in ref.special_points()], rtol=1e-9)
        again = floquets(b, b.points, method="hill")        # the file's multipliers, recomputed
        np.testing.assert_array_equal(b.stable, [f.stable for f in again])
        np.testing.assert_allclose(b.multipliers, [f.multipliers for f in again], rtol=1e-9,
                                   atol=1e-12)
        assert all(f.clean is None for f in b.floquet)      # not stored by that version
        # the exponents follow from the multipliers and the period
        np.testing.assert_allclose(np.exp(b.floquet[3].exponents * b.floquet[3].period),
                                   b.multipliers[3], rtol=1e-9)
    else:
        assert b.special is None and b.floquet is None
        assert [p.kind for p in b.special_points()] == [Kind.FOLD] * 2


def test_the_predictor_corrector_is_a_second_algorithm_of_the_same_iterator(duffing,
                                                                             duffing_branch):
    # Newton pseudo-arclength continuation through the same iterator, events and stops: its
    # folds (located on the Hermite cubics between its points) are the ANM's, and every point
    # is a solution of the balance
    b = anm.continuation(duffing, algorithm=anm.PALC(ds=0.02, ds_max=0.1))
    assert b.status is anm.Status.END and b.param[-1] == pytest.approx(1.6, abs=1e-12)
    assert len(b.steps) > len(duffing_branch.steps)       # many more, shorter steps
    np.testing.assert_allclose(sorted(f.param for f in b.folds()),
                               sorted(f.param for f in duffing_branch.folds()), rtol=1e-6)
    hb = b.problem.hb
    res = [float(anm.hbm.relative_residual(hb.ops, hb.compress(U))) for U in b.points]
    assert max(res) < 1e-7
    with pytest.raises(anm.InputError, match="`ds_max` must be a number >= ds = 0.2, got 0.1"):
        anm.PALC(ds=0.2, ds_max=0.1)


@pytest.mark.parametrize("method", ["bordered", "condensed", "auto"])
def test_the_sparse_lu_methods_solve_the_bordered_system(method):
    # the gear pair at the mesh fundamental (dense blocks: the backlash's auxiliaries): each
    # method of the sparse LU against the dense LU on [J(U); b^T] x = r
    from anm import gears
    from anm.linsolve import SparseLU
    from anm.sparse import jacobian_pattern

    tr = gears.load_train(SYSTEMS / "trains/table1_pair.yaml")
    system = gears.model(tr, level="torsional", harmonics=16).system
    problem = anm.PeriodicProblem.from_system(system, lattice="full")
    hb = problem.hb
    rng = np.random.default_rng(7)
    U = problem.initial_vector(system.continuation.start) + 0.01 * rng.normal(size=hb.size)
    border, rhs = rng.normal(size=hb.size), rng.normal(size=hb.size)
    x_ref = DenseLU().factor(hb, U, border).solve(rhs)
    x = SparseLU(method).factor(hb, U, border).solve(rhs)
    np.testing.assert_allclose(x, x_ref, rtol=0, atol=1e-9 * np.abs(x_ref).max())
    done = jacobian_pattern(hb).factorisations
    if method != "auto":
        assert done[method] == 1 and sum(done.values()) == 1
    with pytest.raises(anm.InputError, match="method must be one of auto, bordered, condensed"):
        SparseLU("superlu")


def test_a_restart_needs_a_point_and_tangent_of_the_problems_size(duffing_branch):
    problem = duffing_branch.problem
    s = duffing_branch.system.continuation
    with pytest.raises(anm.InputError, match="need 46 entries each .*got 3 and 46"):
        anm.steps(problem, s.algorithm, s.options, U_start=np.ones(3),
                  tangent=np.ones(problem.size))


@pytest.mark.parametrize("lattice", ["auto", "full"])
def test_stability_in_the_loop_is_the_post_run_analysis(lattice):
    # Mathieu-Duffing pumped at 2 omega: on the lattice the rest state loses stability by
    # period doubling, on the full balance at branch points; found while continuing
    # (stability=True, one step late) they are the post-run analysis' points
    s = anm.System(name="md", parameters={"zeta": 0.02, "eps": 0.3, "gamma": 0.5, "omega": 0.75},
                   equations={"x": "x'' = -2*zeta*x' - (1 + eps*cos(2*omega*t))*x - gamma*x**3"},
                   harmonics=8, continuation={"parameter": "omega", "start": 0.75, "end": 1.25})
    live = anm.continuation(s, lattice=lattice, stability=True)
    assert live.floquet is not None and len(live.floquet) == len(live)
    assert live.special is not None
    post = anm.continuation(s, lattice=lattice)
    ref = post.special_points()
    kind = Kind.PERIOD_DOUBLING if lattice == "auto" else Kind.BRANCH_POINT
    assert [p.kind for p in live.special] == [p.kind for p in ref] == [kind, kind]
    for p, q in zip(live.special, ref):
        assert p.param == pytest.approx(q.param, abs=1e-12) and p.step == q.step
    np.testing.assert_allclose(live.multipliers, post.multipliers, atol=1e-12)


def test_stability_in_the_loop_survives_a_stop(duffing):
    # stopped by the caller mid-branch: every point so far has its multipliers, and the
    # folds found so far have theirs
    problem = anm.PeriodicProblem.from_system(duffing)
    s = duffing.continuation
    run = anm.steps(problem, s.algorithm, s.options, stability=True)
    for _ in range(12):
        next(run)
    run.terminate(anm.Status.INTERRUPTED)
    b = run.branch()
    assert len(b.floquet) == len(b) == 13
    assert all(p.multipliers is not None for p in b.special)
    full = anm.continuation(duffing)
    np.testing.assert_allclose(b.multipliers, full.multipliers[:13], atol=1e-12)
