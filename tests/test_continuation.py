"""ANM continuation: order independence, closed forms, consistency, compile-once, stops."""

import importlib

import numpy as np
import pytest
from scipy.optimize import brentq

import anm
from anm.series import TRACES

from conftest import SYSTEMS

LINEAR = anm.System(
    name="linear", parameters={"zeta": 0.05, "F": 0.3, "omega": 0.2},
    equations={"x": "x' = v", "v": "v' = -2*zeta*v - x + F*cos(omega*t)"}, harmonics=3,
    continuation={"parameter": "omega", "start": 0.2, "end": 3.0})


@pytest.fixture(scope="module")
def duffing():
    return anm.load_system(SYSTEMS / "duffing.yaml")


@pytest.fixture(scope="module")
def duffing_branch(duffing):
    return anm.continuation(duffing)


@pytest.mark.parametrize("tol, rtol", [(1e-8, 1e-6), (1e-12, 1e-10)])
def test_linear_oscillator_closed_form(tol, rtol):
    # the accuracy of the points follows the range-of-validity tolerance
    b = anm.continuation(LINEAR, tolerance=tol, residual_tol=tol * 10)
    w = b.param
    exact = 0.3 / np.sqrt((1 - w**2) ** 2 + (2 * 0.05 * w) ** 2)
    np.testing.assert_allclose(b.amplitude("x", 1), exact, rtol=rtol)
    np.testing.assert_allclose(b.amplitude("x"), exact, rtol=rtol)
    # phase: x = a cos + b sin with b/a = 2 zeta w / (1 - w^2)
    X = b.coefficients("x")
    np.testing.assert_allclose(X[:, 2] * (1 - w**2), X[:, 1] * 2 * 0.05 * w, atol=rtol)
    assert b.status == "end" and b.param[-1] == pytest.approx(3.0, abs=1e-12)


def test_branch_reaches_end_exactly_and_passes_both_folds(duffing_branch):
    b = duffing_branch
    assert b.status == "end"
    assert b.param[0] == 0.5 and b.param[-1] == pytest.approx(1.6, abs=1e-12)
    folds = b.folds()
    assert len(folds) == 2
    assert folds[0]["param"] > folds[1]["param"]      # upper fold first, then the lower one
    assert not np.any(b.param < 0.5 - 1e-12)


def test_series_is_a_continuous_solution(duffing, duffing_branch):
    b = duffing_branch
    hb = anm.HarmonicBalance.build(anm.build(duffing), duffing.harmonics)
    rng = np.random.default_rng(0)
    for s in rng.uniform(0, b.length, 25):
        assert np.linalg.norm(hb.residual(b.evaluate(s))) < 1e-7
    # the series of each step ends at the next step's start
    for k, st in enumerate(b.steps):
        np.testing.assert_allclose(b.evaluate(st.s0 + st.length), b.points[k + 1], atol=1e-7)


@pytest.mark.parametrize("order", [5, 10, 30])
def test_orders_agree(duffing, duffing_branch, order):
    ref = duffing_branch  # order 20
    b = anm.continuation(duffing, order=order, max_steps=2000)
    assert b.status == "end"
    f_ref = [f["param"] for f in ref.folds()]
    f = [f["param"] for f in b.folds()]
    np.testing.assert_allclose(f, f_ref, rtol=1e-7)
    # outside the fold region the branch is a graph over omega: compare max|x| there
    for w in (0.7, 0.95, 1.05, 1.3, 1.55):
        amp = [_amp_at(br, w) for br in (b, ref)]
        assert amp[0] == pytest.approx(amp[1], rel=1e-7)
    # most steps need no Newton correction
    assert b.stats["newton_corrections"] <= 0.1 * len(b.steps)
    if order >= 10:
        assert len(b.steps) < 60


def _amp_at(branch, w):
    s, U = branch.dense(8)
    lam = U[:, -1] - w
    j = int(np.flatnonzero(np.sign(lam[:-1]) != np.sign(lam[1:]))[0])
    sj = brentq(lambda x: branch.evaluate(x)[-1] - w, s[j], s[j + 1], xtol=1e-14)
    return float(branch.amplitude("x", U=branch.evaluate(sj)[None])[0])


def test_any_parameter_can_be_continued(duffing):
    # continue F at fixed omega = 1.3 up to 0.18: must land on the omega-branch point at 1.3
    tight = {"tolerance": 1e-12, "residual_tol": 1e-11}
    s = duffing.replace(parameters={**duffing.parameters, "omega": 1.3, "F": 0.01})
    b = anm.continuation(s, parameter="F", start=0.01, end=0.18, **tight)
    assert b.status == "end" and b.param[-1] == pytest.approx(0.18, abs=1e-12)
    ref = anm.continuation(duffing, start=1.6, end=1.3, **tight)
    assert b.amplitude("x")[-1] == pytest.approx(ref.amplitude("x")[-1], rel=1e-9)
    np.testing.assert_allclose(b.omega, 1.3)


def test_continuation_downwards(duffing, duffing_branch):
    b = anm.continuation(duffing, start=1.6, end=0.5)
    assert b.status == "end" and b.param[-1] == pytest.approx(0.5, abs=1e-12)
    f = sorted(x["param"] for x in b.folds())
    np.testing.assert_allclose(f, sorted(x["param"] for x in duffing_branch.folds()), rtol=1e-8)


def test_compiled_once_per_shape(duffing, duffing_branch):
    before = dict(TRACES)
    s2 = duffing.replace(parameters={**duffing.parameters, "F": 0.1, "zeta": 0.07})
    b = anm.continuation(s2, max_steps=5)
    assert len(b.steps) == 5
    assert dict(TRACES) == before, "a new parameter set of the same shape must not retrace"


def test_chained_steps_equal_single_steps(duffing, duffing_branch, monkeypatch):
    # several steps per kernel call (the default when steps are cheap), and the next call
    # launched before the host has looked at a batch, must trace the same branch as one step
    # per call, the driver looking at every step before it starts the next
    cont = importlib.import_module("anm.iterate")
    monkeypatch.setattr(cont, "BATCH_TIME", 0.0)           # one step per call
    monkeypatch.setattr(cont, "SPECULATE", False)
    single = anm.continuation(duffing)
    assert len(single.steps) == len(duffing_branch.steps)
    for a, b in zip(single.steps, duffing_branch.steps):
        assert a.length == pytest.approx(b.length, rel=1e-12)
        np.testing.assert_allclose(a.series, b.series, rtol=1e-9, atol=1e-12)
    # one step per call, launched ahead: the launches ahead are kept (about one call a step,
    # not two), and the steps are the same
    monkeypatch.setattr(cont, "SPECULATE", True)
    launches = []
    kernel = cont.anm_steps
    monkeypatch.setattr(cont, "anm_steps", lambda *a, **k: launches.append(1) or kernel(*a, **k))
    ahead = anm.continuation(duffing)
    assert len(ahead.steps) == len(single.steps) and len(launches) <= len(ahead.steps) + 2
    for a, b in zip(ahead.steps, single.steps):
        np.testing.assert_allclose(a.series, b.series, rtol=1e-13, atol=1e-15)
    monkeypatch.setattr(cont, "anm_steps", kernel)
    monkeypatch.setattr(cont, "BATCH_TIME", 1e9)           # as many as the kernel holds
    capped = anm.continuation(duffing, max_steps=7)
    assert len(capped.steps) == 7 and capped.status == "max_steps"
    np.testing.assert_allclose(capped.points[-1], duffing_branch.steps[6].U_end, rtol=1e-9,
                               atol=1e-12)


def test_interrupt_keeps_the_steps_done(duffing):
    calls = []

    def stop_after_three(step):
        calls.append(step)
        if len(calls) == 3:
            raise KeyboardInterrupt

    b = anm.continuation(duffing, callback=stop_after_three)
    assert b.status == "interrupted" and len(b.steps) == 3 and len(b) == 4


def test_max_steps_stop(duffing):
    b = anm.continuation(duffing, max_steps=4)
    assert b.status == "max_steps" and len(b.steps) == 4


def test_time_series_and_rms(duffing_branch):
    b = duffing_branch
    t, x = b.time_series(5, "x", n=512)
    assert t[-1] < 2 * np.pi / b.omega[5]
    assert np.sqrt(np.mean(x**2)) == pytest.approx(b.rms("x")[5], rel=1e-12)
    assert np.max(np.abs(x)) == pytest.approx(b.amplitude("x")[5], rel=1e-4)
    assert np.max(np.abs(x)) <= b.amplitude("x")[5] * (1 + 1e-14)
    with pytest.raises(KeyError, match="not an unknown"):
        b.amplitude("y")


def test_step_collapse_stops_cleanly(duffing):
    b = anm.continuation(duffing, min_step=1.0)
    assert b.status == "step_collapsed" and len(b.steps) == 1
    assert "collapsed" in b.message


def test_error_mid_branch_keeps_the_steps(duffing):
    seen = []

    def fail_on_third(step):
        seen.append(step)
        if len(seen) == 3:
            raise RuntimeError("disk full")

    b = anm.continuation(duffing, callback=fail_on_third)
    assert b.status == "error" and len(b.steps) == 3 and "disk full" in b.message


def test_a_branch_through_a_branch_point_carries_on_to_the_end():
    # a 2-DOF oscillator with a cubic coupling: at omega = 0.9594 a loop of other solutions
    # crosses the branch, and its steps' series turn geometric towards the crossing.  The
    # continuation used to slide onto the loop there and run around it, reporting its two
    # crossings as "folds" and closing; it now steps across (anm.iterate._across_branch_point)
    # and carries on to the end of the range, with both crossings as branch points and the
    # branch's own two folds
    s = anm.System(name="loop", parameters={"m2": 0.05, "k1": 1.0, "k2": 0.0453, "d1": 0.002,
                                            "d2": 0.013, "knl": 0.0042, "F": 0.11, "omega": 0.7},
                   equations={"x1": "x1'' = F*cos(omega*t) - d1*x1' - d2*(x1' - x2') - k1*x1"
                                    " - k2*(x1 - x2) - knl*(x1 - x2)**3",
                              "x2": "x2'' = (-d2*(x2' - x1') - k2*(x2 - x1) + knl*(x1 - x2)**3)/m2"},
                   harmonics=7,
                   continuation={"parameter": "omega", "start": 0.7, "end": 1.3, "max_steps": 3000})

    def points(b):
        return {k: sorted(round(p.param, 4) for p in b.special if p.kind == k)
                for k in ("branch_point", "fold")}

    b = anm.continuation(s, stability=True)
    assert b.status == "end" and len(b.steps) < 200
    assert b.stats["branch_points_crossed"] >= 1
    found = points(b)
    assert len(found["branch_point"]) == 2 and len(found["fold"]) == 2
    # the same points as a converged balance (15 harmonics: branch points 0.959411 and
    # 0.965855, folds 0.966178 and 0.971597), to the accuracy of 7 harmonics
    b15 = anm.continuation(s, harmonics=15, stability=True)
    converged = points(b15)
    for k in found:
        np.testing.assert_allclose(found[k], converged[k], atol=1e-3)
    # the loop through the second crossing, switched onto there, closes on itself: it is
    # continued over the whole range from its first point, and stops after one turn
    from anm.switching import switch

    bp = [p for p in b.special if p.kind == "branch_point"]
    loop = switch(b, bp[1])
    assert loop.status == "closed" and len(loop.steps) < 200 and "closed loop" in loop.message
    # the loop through the first crossing meets another branch at omega = 0.96890, its series
    # geometric only to 4e-4 there: it crosses too (it slid onto the main branch and ran
    # down to 0.7 with a tolerance of 1e-5 on the geometric tail) and closes
    other = switch(b, bp[0], stability=True)
    assert other.status == "closed" and len(other.steps) < 200
    crossing = [p.param for p in other.special if p.kind == "branch_point"]
    # the converged balance's loop crosses there too (measured 0.968905 at H = 7 and 15); it
    # also crosses at 0.97092 and then runs to the range's end instead of closing: at 15
    # harmonics the loops connect otherwise (not examined further)
    bp15 = [p for p in b15.special if p.kind == "branch_point"]
    loop15 = switch(b15, bp15[0], stability=True)
    crossing15 = [p.param for p in loop15.special if p.kind == "branch_point"]
    assert len(crossing) == 1
    assert min(abs(c - crossing[0]) for c in crossing15) < 1e-3
