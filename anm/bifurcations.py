"""Special points found by Floquet test functions, located on a branch's series.

Folds are the events located while continuing (:class:`anm.events.Fold`); here they get their
multipliers, and the period doublings, Neimark-Sacker points and simple branch points are
found by their test functions (:func:`special_points`) at the step ends (the branch's own
Floquet results and each step's determinant sign), a sign change located by root finding in
the arclength on the series of that step only.
The branch is read through its public fields (steps, evaluate, folds, problem), so this module
sits below :mod:`anm.branch`, whose :meth:`~anm.Branch.special_points` calls it.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.optimize import brentq

from .errors import InputError
from .events import Kind, SpecialPoint
from .floquet import blas_threads, floquet, floquets
from .linsolve import det_sign


def _multiplier_tests(m) -> dict:
    """fold prod(mu - 1), period doubling prod(mu + 1), Neimark-Sacker prod_{i<j}(mu_i mu_j - 1)
    of the multipliers `m`, each factor f taken as f / (1 + |f|)."""
    m = np.asarray(m)
    pairs = np.array([m[i] * m[j] - 1 for i in range(len(m)) for j in range(i + 1, len(m))])

    def product(f):
        # each factor scaled by 1 + |f|: the same zeros and sign, conjugates kept conjugate,
        # and no overflow where multipliers are huge (an unresolved or very unstable orbit)
        return float(np.real(np.prod(f / (1.0 + np.abs(f))))) if len(f) else 1.0
    return dict(fold=product(m - 1), pd=product(m + 1), ns=product(pairs))


def _tests(branch, U, tangent=None, need=("fold", "pd", "ns", "det"), method="auto"):
    """Test functions at U: fold prod(mu - 1), period doubling prod(mu + 1), Neimark-Sacker
    prod_{i<j}(mu_i mu_j - 1) (real: the multipliers are closed under conjugation), and the
    sign of det [J; tangent] (a simple branch point changes it, a fold does not).  Only those in
    `need` are computed: the multipliers for the first three, the determinant's sign (by the
    problem's linear solver) for the last (with a tangent)."""
    out, fl = {}, None
    if {"fold", "pd", "ns"} & set(need):
        fl = floquet(branch, U, method=method)
        out.update(_multiplier_tests(fl.multipliers))
    if "det" in need:
        out["det"] = np.nan
        if tangent is not None:
            hb = getattr(branch, "problem", branch).hb
            with blas_threads(hb.size):
                out["det"] = det_sign(hb, hb.compress(U), hb.compress(tangent))
    return out, fl


def _unit(t):
    return t / np.linalg.norm(t)


#: the largest move of the multipliers (in the complex plane) between two samples of the test
#: functions; a step's samples are halved where they move more, at most MAX_REFINE times
RESOLUTION = 0.25
MAX_REFINE = 6


class _Sample(list):
    """[step, arclength, U, unit tangent, multipliers, det sign] (asked: a sample the caller
    asked for, not a refinement)."""

    asked = False
    method = "auto"


def _distance(a, b) -> float:
    """The largest distance from a multiplier of one set to the nearest of the other."""
    d = np.abs(np.asarray(a)[:, None] - np.asarray(b)[None, :])
    return float(max(d.min(axis=1).max(), d.min(axis=0).max()))


def _multipliers_at(of, samples) -> None:
    """Fill in the multipliers of the samples that have none (one batched computation)."""
    todo = [smp for smp in samples if smp[4] is None]
    if todo:
        for smp, f in zip(todo, floquets(of, np.array([smp[2] for smp in todo]))):
            smp[4], smp.method = f.multipliers, f.method


_LABELS = {"pd": (Kind.PERIOD_DOUBLING, "prod(mu + 1) = 0"),
           "ns": (Kind.NEIMARK_SACKER, "prod(mu_i mu_j - 1) = 0"),
           "det": (Kind.BRANCH_POINT, "det [J; tangent] changes sign")}


class Monitor:
    """The Floquet test functions of period doubling, Neimark-Sacker and branch points, step
    by step: the iterator runs one while it continues (``stability=True``), and
    :func:`special_points` runs one over a finished branch's steps, so both find the same
    points.

    :meth:`push` takes a finished step with the multipliers at both its ends; the step is
    examined when the next one arrives (whose LU says the sign of det [J; t] at this one's
    end), or at :meth:`finish`.  Each returns the special points it located.
    """

    def __init__(self, of, samples_per_step: int = 1):
        self.of = of
        self.problem = getattr(of, "problem", of)
        self.inner = max(int(samples_per_step), 1)
        self.autonomous = self.problem.qs.phase is not None
        self._pending = None

    def push(self, k: int, step, U0, m0, U1, m1, folds=()) -> list[SpecialPoint]:
        """Step k from U0 (Floquet result m0) to U1 (m1, at the corrected end); `folds`: the
        folds located on it."""
        out = self._flush(step.det_sign)
        self._pending = (k, step, U0, m0, U1, m1, list(folds))
        return out

    def finish(self) -> list[SpecialPoint]:
        return self._flush(np.nan)

    def _flush(self, det_end) -> list[SpecialPoint]:
        if self._pending is None:
            return []
        pending, self._pending = self._pending, None
        return self._examine(*pending, det_end)

    def _examine(self, k, step, U0, m0, U1, m1, folds, det_end) -> list[SpecialPoint]:
        of = self.of

        def sample(a, asked=False):
            smp = _Sample([k, a, step.evaluate(a), _unit(step.derivative(a)), None, np.nan])
            smp.asked = asked
            return smp

        first, last = sample(0.0), sample(step.length)
        first[2], first[4], first[5] = U0, m0.multipliers, step.det_sign
        last[2], last[4], last[5] = U1, m1.multipliers, det_end
        first.method, last.method = m0.method, m1.method
        samples = [first] + [sample(a, True) for a in np.linspace(
            0.0, step.length, self.inner, endpoint=False)[1:]] + [last]
        _multipliers_at(of, samples)
        # refine where the multipliers move by more than RESOLUTION between two samples (a
        # test that changes sign twice there would cancel at its ends)
        for _ in range(MAX_REFINE):
            new = [(j, sample(0.5 * (samples[j][1] + samples[j + 1][1])))
                   for j in range(len(samples) - 1)
                   if _distance(samples[j][4], samples[j + 1][4]) > RESOLUTION]
            if not new:
                break
            _multipliers_at(of, [smp for _, smp in new])
            for j, smp in reversed(new):
                samples.insert(j + 1, smp)
        vals = [{**_multiplier_tests(smp[4]), "det": smp[5]} for smp in samples]

        def det_at(j):
            if not np.isfinite(vals[j]["det"]):
                vals[j]["det"] = _tests(of, samples[j][2], samples[j][3],
                                        need=("det",))[0]["det"]

        # the determinant's sign at the step's ends (the LUs') and at the samples asked for,
        # not at the refinements (which follow the multipliers)
        for j, smp in enumerate(samples):
            if j == len(samples) - 1 or smp.asked:
                det_at(j)

        # where the sign differs between two samples that know it, ask the ones between
        known = [j for j, v in enumerate(vals) if np.isfinite(v["det"])]
        for j0, j1 in zip(known, known[1:]):
            if j1 > j0 + 1 and vals[j0]["det"] * vals[j1]["det"] < 0:
                for j in range(j0 + 1, j1):
                    det_at(j)

        def g(key, a, method="auto"):
            return _tests(of, step.evaluate(a), _unit(step.derivative(a)), need=(key,),
                          method=method)[0][key]

        def hill_tests(j):
            return _multiplier_tests(floquet(of, samples[j][2], method="hill").multipliers)

        fold_a = [f.s - step.s0 for f in folds]
        out = []
        for j in range(len(samples) - 1):
            lo, hi = samples[j][1], samples[j + 1][1]
            fold_inside = any(lo <= a <= hi for a in fold_a)
            # a simple branch point also takes a multiplier through +1 (prod(mu - 1) changes
            # sign where no fold is): the determinant's sign is asked at the interval's ends
            if (not self.autonomous and vals[j]["fold"] * vals[j + 1]["fold"] < 0
                    and not fold_inside):
                det_at(j), det_at(j + 1)
            # the multipliers' tests of an interval compare one method's values: where the
            # two ends' methods differ (the monodromy not trusted at one), Hill's at both
            method = "monodromy" if samples[j].method == samples[j + 1].method == \
                "monodromy" else "hill"
            ends = (vals[j], vals[j + 1])
            if method == "hill" and "monodromy" in (samples[j].method, samples[j + 1].method):
                ends = tuple({**v, **hill_tests(i)} if samples[i].method != "hill" else v
                             for i, v in ((j, vals[j]), (j + 1, vals[j + 1])))
            for key, (kind, test) in _LABELS.items():
                va, vb = ends[0][key], ends[1][key]
                if not (np.isfinite(va) and np.isfinite(vb)) or va * vb >= 0:
                    continue
                # (with a fold inside too: det [J; tangent] is regular at a fold, so the sign
                # changes only where the branch crosses another, e.g. a pitchfork met from its
                # bifurcated branch, where d(parameter)/ds = 0 as well: a branch point, and
                # the fold record at it is dropped, :func:`without_coincident_folds`)
                how = "auto" if key == "det" else method

                def h(x):
                    try:
                        v = g(key, x, how)
                    except InputError:        # the monodromy not trusted inside: Hill's
                        v = np.nan
                    if not np.isfinite(v) and how != "hill":
                        v = g(key, x, "hill")
                    if not np.isfinite(v):
                        raise _Undefined
                    return v
                try:
                    if not h(lo) * h(hi) < 0:     # the bracket on the series itself
                        continue
                    a = brentq(h, lo, hi, xtol=1e-12 * max(1.0, step.s0 + step.length))
                except _Undefined:    # a test undefined inside the bracket: its middle, the
                    a = 0.5 * (lo + hi)   # bracket kept as the record's interval
                U = step.evaluate(a)
                fl = floquet(of, U, method=how)
                if key == "ns" and not np.any(np.abs(fl.multipliers.imag)
                                              > 1e-9 * np.abs(fl.multipliers)):
                    continue   # a neutral saddle: real multipliers with product 1
                out.append(SpecialPoint(
                    kind=kind, step=k, s=float(step.s0 + a), param=float(U[-1]), U=U,
                    omega=_omega(self.problem, U), multipliers=fl.multipliers, label=test,
                    test=_multiplier_tests(fl.multipliers)[key] if key != "det" else 0.0,
                    interval=(step.s0 + lo, step.s0 + hi)))
        return out


class _Undefined(ArithmeticError):
    """A test function is not a number (NaN) at a point of a bracket."""


def with_multipliers(of, fold: SpecialPoint) -> SpecialPoint:
    """A fold record with its multipliers and omega."""
    problem = getattr(of, "problem", of)
    return dataclasses.replace(fold, omega=_omega(problem, fold.U),
                               multipliers=floquet(of, fold.U).multipliers,
                               label="d(parameter)/ds = 0")


def without_coincident_folds(folds, points) -> list:
    """`folds` less those at a branch point of `points` (to 1e-7 of the arclength): a limit
    point where two branches cross is a branch point (a pitchfork met from its bifurcated
    branch has d(parameter)/ds = 0 there)."""
    at = [p.s for p in points if p.kind is Kind.BRANCH_POINT]
    return [f for f in folds if not any(abs(f.s - s) <= 1e-7 * max(1.0, abs(s)) for s in at)]


def special_points(branch, samples_per_step: int = 1) -> list[SpecialPoint]:
    """Folds, period doublings, Neimark-Sacker points and simple branch points of a branch.

    Folds are located on the series where d lambda/ds = 0 (:meth:`Branch.folds`). The other
    kinds by their test functions (:func:`_tests`) at the branch's points (the step ends): the
    multipliers there are the branch's own Floquet results (:meth:`Branch.stability`, one
    batched monodromy computation) and the sign of det [J; tangent] at a step's start is the
    one its own LU had (``Step.det_sign``); only inside a step where one of them changed sign
    is it evaluated again, by root finding on the series (brentq in the arclength).  Two
    changes of the same test inside one step cancel at its ends: `samples_per_step` > 1 adds
    that many - 1 samples inside every step, and a step's samples are halved (up to
    :data:`MAX_REFINE` times) where the multipliers move by more than :data:`RESOLUTION`
    between two of them.  A period doubling (a real multiplier through -1)
    changes the sign of prod(mu + 1); a Neimark-Sacker point (a complex pair through the unit
    circle) that of prod(mu_i mu_j - 1) while no real multiplier is at +-1 (a neutral saddle,
    mu_i mu_j = 1 with real mu, is skipped); a simple branch point that of det [J; tangent].
    The step-by-step work is :class:`Monitor`'s (the iterator's, with ``stability=True``).
    Each record: an :class:`anm.events.SpecialPoint` (kind, param, omega, s, step,
    multipliers, U, label: the test, test: its value there, interval).
    """
    folds = branch.folds()
    if not branch.steps:
        return [with_multipliers(branch, f) for f in folds]
    fl = branch.stability()
    monitor = Monitor(branch, samples_per_step)
    out = []
    for k, st in enumerate(branch.steps):
        out += monitor.push(k, st, branch.points[k], fl[k], branch.points[k + 1], fl[k + 1],
                            [f for f in folds if f.step == k])
    out += monitor.finish()
    out += [with_multipliers(branch, f) for f in without_coincident_folds(folds, out)]
    out.sort(key=lambda r: r.s)
    return out


def _omega(problem, U):
    return float(U[-1]) if problem.parameter == "omega" else float(
        problem.system.parameters.get("omega", np.nan))
