"""Special points found by Floquet test functions, located on a branch's series.

Folds are the events located while continuing (:class:`anm.events.Fold`); here they get their
multipliers, and the period doublings, Neimark-Sacker points and simple branch points are
found by their test functions (:func:`special_points`): Hill's eigenproblem at samples of each
step (anm.floquet), a sign change located by root finding in the arclength on the series.
The branch is read through its public fields (steps, evaluate, folds, problem), so this module
sits below :mod:`anm.branch`, whose :meth:`~anm.Branch.special_points` calls it.
"""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp
import numpy as np
from scipy.optimize import brentq

from .events import Kind, SpecialPoint
from .floquet import blas_threads, floquet
from .hbm import jacobian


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
    `need` are computed: the multipliers (Hill's eigenproblem) for the first three, the
    determinant for the last (with a tangent)."""
    out, fl = {}, None
    if {"fold", "pd", "ns"} & set(need):
        fl = floquet(branch, U)
        out.update(_multiplier_tests(fl.multipliers))
    if "det" in need:
        out["det"] = np.nan
        if tangent is not None:
            hb = branch.problem.hb
            K = np.vstack([np.asarray(jacobian(hb.ops, jnp.asarray(hb.compress(U)))),
                           hb.compress(tangent)[None]])
            with blas_threads(K.shape[0]):
                out["det"] = float(np.linalg.slogdet(K)[0])
    return out, fl


def special_points(branch, samples_per_step: int = 4) -> list[SpecialPoint]:
    """Folds, period doublings, Neimark-Sacker points and simple branch points of a branch.

    Folds are located on the series where d lambda/ds = 0 (:meth:`Branch.folds`). The other
    kinds: the test functions of :func:`_tests` are sampled `samples_per_step` times per step
    (so several changes inside one step are seen), and each sign change is located by root
    finding on the series (brentq in the arclength). A period doubling (a real multiplier
    through -1) changes the sign of prod(mu + 1); a Neimark-Sacker point (a complex pair through
    the unit circle) that of prod(mu_i mu_j - 1) while no real multiplier is at +-1 ... (a
    neutral saddle, mu_i mu_j = 1 with real mu, is reported as such and skipped); a simple branch
    point that of det [J; tangent]. Each record: an :class:`anm.events.SpecialPoint` (kind,
    param, omega, s, step, multipliers, U, label: the test, test: its value there, interval).
    """
    out = []
    for f in branch.folds():
        fl = floquet(branch, f.U)
        out.append(dataclasses.replace(f, omega=_omega(branch, f.U),
                                       multipliers=fl.multipliers,
                                       label="d(parameter)/ds = 0"))
    samples = []
    for k, st in enumerate(branch.steps):
        for a in np.linspace(0.0, st.length, samples_per_step, endpoint=False):
            samples.append((k, st.s0 + a))
    if branch.steps:
        samples.append((len(branch.steps) - 1, branch.length))
    vals = []
    for k, s in samples:
        U = branch.evaluate(s)
        t = branch.steps[k].derivative(s - branch.steps[k].s0)
        vals.append(_tests(branch, U, t / np.linalg.norm(t))[0])

    def g(key, s):
        kk = min(np.searchsorted([st.s0 for st in branch.steps], s, side="right") - 1,
                 len(branch.steps) - 1)
        U = branch.evaluate(s)
        t = branch.steps[kk].derivative(s - branch.steps[kk].s0)
        return _tests(branch, U, t / np.linalg.norm(t), need=(key,))[0][key]

    def locate(key, j):
        return brentq(lambda s: g(key, s), samples[j][1], samples[j + 1][1],
                      xtol=1e-12 * max(1.0, branch.length))

    labels = {"pd": (Kind.PERIOD_DOUBLING, "prod(mu + 1) = 0"),
              "ns": (Kind.NEIMARK_SACKER, "prod(mu_i mu_j - 1) = 0"),
              "det": (Kind.BRANCH_POINT, "det [J; tangent] changes sign")}
    for j in range(len(samples) - 1):
        for key, (kind, test) in labels.items():
            a, b = vals[j][key], vals[j + 1][key]
            if not (np.isfinite(a) and np.isfinite(b)) or a * b >= 0:
                continue
            if key == "det" and any(samples[j][1] <= f.s <= samples[j + 1][1]
                                    for f in out if f.kind is Kind.FOLD):
                continue   # a fold inside: the tangent flips with the determinant's factor
            s = locate(key, j)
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
                                    interval=(samples[j][1], samples[j + 1][1])))
    out.sort(key=lambda r: r.s)
    return out


def _omega(branch, U):
    return float(U[-1]) if branch.parameter == "omega" else float(
        branch.system.parameters.get("omega", np.nan))
