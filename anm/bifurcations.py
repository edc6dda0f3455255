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

from .events import Kind, SpecialPoint
from .floquet import blas_threads, floquet, floquets
from .linsolve import det_sign


def _multiplier_tests(m) -> dict:
    """fold prod(mu - 1), period doubling prod(mu + 1), Neimark-Sacker prod_{i<j}(mu_i mu_j - 1)
    of the multipliers `m`."""
    pairs = [m[i] * m[j] - 1 for i in range(len(m)) for j in range(i + 1, len(m))]
    return dict(fold=float(np.real(np.prod(m - 1))), pd=float(np.real(np.prod(m + 1))),
                ns=float(np.real(np.prod(pairs))) if pairs else 1.0)


def _tests(branch, U, tangent=None, need=("fold", "pd", "ns", "det")):
    """Test functions at U: fold prod(mu - 1), period doubling prod(mu + 1), Neimark-Sacker
    prod_{i<j}(mu_i mu_j - 1) (real: the multipliers are closed under conjugation), and the
    sign of det [J; tangent] (a simple branch point changes it, a fold does not).  Only those in
    `need` are computed: the multipliers for the first three, the determinant's sign (by the
    problem's linear solver) for the last (with a tangent)."""
    out, fl = {}, None
    if {"fold", "pd", "ns"} & set(need):
        fl = floquet(branch, U)
        out.update(_multiplier_tests(fl.multipliers))
    if "det" in need:
        out["det"] = np.nan
        if tangent is not None:
            hb = branch.problem.hb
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


def _distance(a, b) -> float:
    """The largest distance from a multiplier of one set to the nearest of the other."""
    d = np.abs(np.asarray(a)[:, None] - np.asarray(b)[None, :])
    return float(max(d.min(axis=1).max(), d.min(axis=0).max()))


def _multipliers_at(branch, samples) -> None:
    """Fill in the multipliers of the samples that have none (one batched computation)."""
    todo = [smp for smp in samples if smp[4] is None]
    if todo:
        for smp, f in zip(todo, floquets(branch, np.array([smp[2] for smp in todo]))):
            smp[4] = f.multipliers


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
    Each record: an :class:`anm.events.SpecialPoint` (kind, param, omega, s, step,
    multipliers, U, label: the test, test: its value there, interval).
    """
    out = []
    for f in branch.folds():
        fl = floquet(branch, f.U)
        out.append(dataclasses.replace(f, omega=_omega(branch, f.U),
                                       multipliers=fl.multipliers,
                                       label="d(parameter)/ds = 0"))
    steps = branch.steps
    if not steps:
        return out
    # samples: [step, arclength, U, unit tangent, multipliers or None, det sign or NaN]
    fl_points = branch.stability()
    inner = max(int(samples_per_step), 1)

    def sample(k, a, asked=False):
        st = steps[k]
        smp = _Sample([k, st.s0 + a, st.evaluate(a), _unit(st.derivative(a)), None, np.nan])
        smp.asked = asked
        return smp

    samples = []
    for k, st in enumerate(steps):
        first = sample(k, 0.0)
        first[2], first[4], first[5] = branch.points[k], fl_points[k].multipliers, st.det_sign
        samples.append(first)
        samples += [sample(k, a, True) for a in np.linspace(0.0, st.length, inner,
                                                            endpoint=False)[1:]]
    end = sample(len(steps) - 1, steps[-1].length)
    end[2], end[4] = branch.points[len(steps)], fl_points[len(steps)].multipliers
    samples.append(end)
    _multipliers_at(branch, samples)
    # refine where the multipliers move by more than RESOLUTION between two samples of a
    # step (a test that changes sign twice there would cancel at its ends)
    for _ in range(MAX_REFINE):
        new = []
        for j in range(len(samples) - 1):
            lo, hi = samples[j], samples[j + 1]       # inside step lo[0]
            if _distance(lo[4], hi[4]) > RESOLUTION:
                k = lo[0]
                new.append((j, sample(k, 0.5 * (lo[1] + hi[1]) - steps[k].s0)))
        if not new:
            break
        _multipliers_at(branch, [smp for _, smp in new])
        for j, smp in reversed(new):
            samples.insert(j + 1, smp)
    vals = []
    for j, (k, s, U, t, mult, sign) in enumerate(samples):
        v = _multiplier_tests(mult)
        # the determinant's sign at the step ends (their own LUs; the last end's computed) and
        # at the samples asked for (not at the refinements, which follow the multipliers)
        if not np.isfinite(sign) and (j == len(samples) - 1 or getattr(samples[j], "asked",
                                                                        False)):
            sign = _tests(branch, U, t, need=("det",))[0]["det"]
        v["det"] = sign
        vals.append(v)

    def g(key, s):
        kk = min(np.searchsorted([st.s0 for st in steps], s, side="right") - 1, len(steps) - 1)
        a = s - steps[kk].s0
        U = steps[kk].evaluate(a)
        return _tests(branch, U, _unit(steps[kk].derivative(a)), need=(key,))[0][key]

    labels = {"pd": (Kind.PERIOD_DOUBLING, "prod(mu + 1) = 0"),
              "ns": (Kind.NEIMARK_SACKER, "prod(mu_i mu_j - 1) = 0"),
              "det": (Kind.BRANCH_POINT, "det [J; tangent] changes sign")}
    autonomous = branch.problem.qs.phase is not None

    def det_at(j):
        if not np.isfinite(vals[j]["det"]):
            vals[j]["det"] = _tests(branch, samples[j][2], samples[j][3], need=("det",))[0]["det"]
        return vals[j]["det"]

    # where the sign differs between two samples that know it, ask the ones between
    known = [j for j, v in enumerate(vals) if np.isfinite(v["det"])]
    for j0, j1 in zip(known, known[1:]):
        if j1 > j0 + 1 and vals[j0]["det"] * vals[j1]["det"] < 0:
            for j in range(j0 + 1, j1):
                det_at(j)
    for j in range(len(samples) - 1):
        # a simple branch point also takes a multiplier through +1 (prod(mu - 1) changes sign
        # where no fold is): there the determinant's sign is asked at the interval's ends
        # too, where the refinement left it unknown
        lo, hi = samples[j][1], samples[j + 1][1]
        fa, fb = vals[j]["fold"], vals[j + 1]["fold"]
        if (not autonomous and fa * fb < 0
                and not any(lo <= f.s <= hi for f in out if f.kind is Kind.FOLD)):
            det_at(j), det_at(j + 1)
        for key, (kind, test) in labels.items():
            a, b = vals[j][key], vals[j + 1][key]
            if not (np.isfinite(a) and np.isfinite(b)) or a * b >= 0:
                continue
            lo, hi = samples[j][1], samples[j + 1][1]
            if key == "det" and any(lo <= f.s <= hi for f in out if f.kind is Kind.FOLD):
                continue   # a fold inside: the tangent flips with the determinant's factor
            # the bracket on the series itself (a point is the corrected step end)
            ga, gb = g(key, lo), g(key, hi)
            if not ga * gb < 0:
                continue
            s = brentq(lambda x: g(key, x), lo, hi, xtol=1e-12 * max(1.0, branch.length))
            U = branch.evaluate(s)
            fl = floquet(branch, U)
            if key == "ns":
                m = fl.multipliers
                if not np.any(np.abs(m.imag) > 1e-9 * np.abs(m)):
                    continue   # a neutral saddle: real multipliers with product 1
            out.append(SpecialPoint(kind=kind, step=samples[j][0], s=float(s),
                                    param=float(U[-1]), U=U, omega=_omega(branch, U),
                                    multipliers=fl.multipliers, label=test,
                                    test=_multiplier_tests(fl.multipliers)[key]
                                    if key != "det" else 0.0,
                                    interval=(lo, hi)))
    out.sort(key=lambda r: r.s)
    return out


def _omega(branch, U):
    return float(U[-1]) if branch.parameter == "omega" else float(
        branch.system.parameters.get("omega", np.nan))
