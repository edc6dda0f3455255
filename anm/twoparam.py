"""Two-parameter continuation: a fold of a branch continued in a second parameter.

At a fold (limit point) of a branch continued in lambda, the Jacobian of the harmonic-balance
residual with respect to the unknowns X (lambda fixed) is singular: R_X phi = 0 for a null vector
phi.  The folds of all the branches at neighbouring values of a second parameter mu form a curve,
the solutions of the augmented system

    R(X, lambda, mu) = 0,    R_X(X, lambda, mu) phi = 0,    mean over tau of sum_a phi_a^2 = 1

(the sum over the natural unknowns).  When R is quadratic, R_X phi is bilinear in (X, phi): the
augmented system is quadratic again, and the same ANM continues it with one factorisation per
step (the Jacobian of size about 2 n (2H+1)).  It is built term by term from the quadratic system
(:func:`fold_system`): every term ``c k(tau) s_a s_b`` of equation e gives the terms
``c k(tau) (phi_a s_b + s_a phi_b)`` of e's linearised equation ``null_e``, where phi of a
derivative signal is the derivative of phi and the constant signal, lambda and mu have none.
The normalisation is a quadratic auxiliary ``null_norm = sum_a null_a^2`` whose mean is fixed
to 1 (replacing the mean row of mu's relation mu' = 0, mu being a constant unknown).

The second parameter mu is made the augmented system's continuation parameter (its range is the
curve's), lambda a constant unknown: so ``fold_curve(branch, fold, "F", end=1.0)`` follows the
fold from the branch's value of F towards 1.0.  A fold curve whose mu turns back is reported as
a limit point of the curve; where lambda turns back at the same point too the two folds of the
one-parameter branches meet and vanish: a cusp (:attr:`Curve.cusps`).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .errors import InputError
from .events import Event, scan
from .fourier import synthesis_matrices
from .hbm import HarmonicBalance
from .iterate import Continuation
from .options import ANM, Options
from .problem import PeriodicProblem
from .quadratic import ONE, QuadraticSystem, Term, build
from .status import Status
from .switching import embed_period

#: prefix of the null vector's unknowns (null_x for x) and the normalisation's auxiliary
NULL = "null_"
NORM = "null_norm"
#: a limit point of the fold curve (mu turning back) is a cusp where lambda's rate along the
#: curve there is below this fraction of its largest rate over the curve's steps
CUSP_RATE = 1e-3


def fold_system(qs: QuadraticSystem, constant: str) -> QuadraticSystem:
    """The augmented quadratic system of the folds of `qs` (built with `constant` a constant
    unknown: ``build(system, mu, constant=lambda)``): R = 0, R_X phi = 0 (phi: the unknowns
    ``null_<x>`` of every unknown but `constant`), mean(sum of phi^2 over the natural
    unknowns) = 1 (the unknown ``null_norm``, whose mean replaces the mean row of the constant's
    relation)."""
    if qs.anchors:
        raise InputError("the fold continuation does not handle the anchored auxiliaries of "
                         "transcendental functions of the unknowns (exp, sin, ... of an "
                         "unknown) yet: write the system with polynomials, square roots or "
                         "the smoothed functions", source=qs.source)
    if qs.phase is not None:
        raise InputError("the fold continuation of an autonomous system (or one with a `free` "
                         "parameter) is not supported yet", source=qs.source)
    taken = set(qs.variables) | set(qs.parameters)
    if any(v.startswith(NULL) for v in taken):
        raise InputError(f"names starting with {NULL!r} are reserved for the null vector of "
                         "the fold continuation: rename the unknown or parameter",
                         source=qs.source)
    n, ic = qs.n, qs.variables.index(constant)
    null_of = {i: k for k, i in enumerate(i for i in range(n) if i != ic)}   # -> null index
    nulls = [NULL + qs.variables[i] for i in null_of]
    variables = (*qs.variables, *nulls, NORM)
    n_aug = len(variables)
    iq = n_aug - 1
    derivatives = (*qs.derivatives, *(n + null_of[i] for i in qs.derivatives if i in null_of))
    signals = ("1", *variables, *(variables[i] + "'" for i in derivatives), qs.parameter)
    d_pos = {i: k for k, i in enumerate(derivatives)}

    def signal_of_variable(i):
        return 1 + i

    def signal_of_derivative(i):
        return 1 + n_aug + d_pos[i]

    def old_signal(s):
        """(new signal, its null signal or None) of a signal of `qs`."""
        if s == ONE:
            return ONE, None
        if s == qs.lam_index:
            return len(signals) - 1, None
        if s <= n:
            i = s - 1
            return signal_of_variable(i), (signal_of_variable(n + null_of[i])
                                           if i in null_of else None)
        i = qs.derivatives[s - n - 1]
        return signal_of_derivative(i), (signal_of_derivative(n + null_of[i])
                                         if i in null_of else None)

    terms = []
    for t in qs.terms:
        (a, da), (b, db) = old_signal(t.factors[0]), old_signal(t.factors[1])
        terms.append(Term(t.equation, tuple(sorted((a, b))), t.trig, t.coefficient))
        if t.equation not in null_of:
            continue
        e = n + null_of[t.equation]
        if da is not None:
            terms.append(Term(e, tuple(sorted((da, b))), t.trig, t.coefficient))
        if db is not None:
            terms.append(Term(e, tuple(sorted((a, db))), t.trig, t.coefficient))
    natural = [i for i in range(qs.n_natural) if i != ic] if qs.natural else list(null_of)
    terms.append(Term(iq, (ONE, signal_of_variable(iq)), (), 1))
    for i in natural:
        s = signal_of_variable(n + null_of[i])
        terms.append(Term(iq, (s, s), (), -1))
    forms = (*qs.forms, *(qs.forms[i] for i in null_of), "algebraic")
    differential = (*qs.differential, *(qs.differential[i] for i in null_of), False)
    cyclic = (*qs.cyclic, *((n + null_of[y], n + null_of[x], N) for y, x, N in qs.cyclic))
    natural_names = (*qs.natural, *(NULL + qs.variables[i] for i in null_of
                                    if qs.variables[i] in qs.natural), NORM)
    lines = dict(qs.lines)
    lines.update({NULL + v: lines[v] for v in qs.variables if v in lines})
    return dataclasses.replace(qs, variables=variables, differential=differential,
                               signals=signals, terms=tuple(terms), derivatives=derivatives,
                               forms=forms, natural=natural_names, cyclic=cyclic,
                               normalisation=(ic, iq, 1.0), lines=lines)


@dataclasses.dataclass
class Curve:
    """A curve of special points: the folds (``kind = "fold"``) or period doublings
    (``"period_doubling"``) of the one-parameter branches in `parameter` (lambda) as the second
    parameter `free` (mu) varies.

    Attributes: ``branch`` (the :class:`anm.Branch` of the augmented system, continued in
    `free`; its unknowns are the system's, `parameter` as a constant unknown, the null vector
    ``null_*`` and ``null_norm``; a period doubling's in the balance of twice the period),
    ``parameter``, ``free``, ``system`` (the original system), ``kind``, ``source`` (the record
    the curve started from, None when read from a file).
    """

    branch: object
    parameter: str
    free: str
    system: object
    kind: str = "fold"
    source: object = None

    @property
    def label(self) -> str:
        """The kind in words, plural ("folds", "period doublings")."""
        return {"fold": "folds", "period_doubling": "period doublings"}[self.kind]

    @property
    def status(self):
        return self.branch.status

    @property
    def message(self):
        return self.branch.message

    @property
    def mu(self) -> np.ndarray:
        """The second parameter at the curve's points."""
        return self.branch.param

    @property
    def lam(self) -> np.ndarray:
        """The first parameter (the fold's value of `parameter`) at the curve's points."""
        return self.branch.coefficients(self.parameter)[:, 0].copy()

    def values(self, s) -> tuple[np.ndarray, np.ndarray]:
        """(lambda, mu) at arclengths `s` along the curve (on its series)."""
        U = np.atleast_2d(self.branch.evaluate(np.atleast_1d(s)))
        i = self.branch.variables.index(self.parameter) * (2 * self.branch.H + 1)
        return U[:, i].copy(), U[:, -1].copy()

    def dense(self, per_step: int = 12) -> tuple[np.ndarray, np.ndarray]:
        """(lambda, mu) on `per_step` points per step (for plots)."""
        s = np.concatenate([st.s0 + np.linspace(0.0, st.length, per_step, endpoint=False)
                            for st in self.branch.steps] + [[self.branch.s[-1]]])
        return self.values(s)

    def at(self, mu: float) -> list[float]:
        """The fold values of lambda where the curve passes `mu` (every crossing, located on
        the series)."""
        crossings = scan([Event("crossing", lambda p: p.param - mu)], self.branch.steps,
                         self.branch.variables, self.branch.H)
        return [float(self.values(p.s)[0][0]) for p in crossings]

    def limit_points(self) -> list["LimitPoint"]:
        """Where mu turns back along the curve (the limit points of the augmented branch),
        each with ``cusp`` True on a fold curve where lambda turns back there too (its rate
        along the curve below CUSP_RATE times its largest at the steps' starts)."""
        i = self.branch.variables.index(self.parameter) * (2 * self.branch.H + 1)
        scale = max([abs(st.derivative(0.0)[i]) for st in self.branch.steps], default=0.0)
        out = []
        for p in self.branch.folds():
            k = self.branch.steps[p.step]
            rate = abs(float(k.derivative(p.s - k.s0)[i])) / max(scale, 1e-300)
            out.append(LimitPoint(s=p.s, step=p.step, lam=float(p.U[i]), mu=float(p.U[-1]),
                                  cusp=self.kind == "fold" and rate <= CUSP_RATE,
                                  lambda_rate=rate, U=p.U))
        return out

    @property
    def cusps(self) -> list["LimitPoint"]:
        """The cusps on the curve (limit points of mu where lambda turns back too)."""
        return [p for p in self.limit_points() if p.cusp]


@dataclasses.dataclass(frozen=True)
class LimitPoint:
    """A limit point of a fold curve: mu turns back at arclength `s` (on step `step`), at
    (lam, mu); `cusp` where lambda's rate (`lambda_rate`, relative to its largest) vanishes
    there too; `U` the augmented vector there."""

    s: float
    step: int
    lam: float
    mu: float
    cusp: bool
    lambda_rate: float
    U: np.ndarray = dataclasses.field(repr=False)


def fold_curve(branch, point, free: str, end: float, *, range_=None, max_steps: int = 300,
               order: int | None = None, tolerance: float | None = None,
               linear_solver=None, progress: bool = False) -> "Curve":
    """Continue the fold or period doubling `point` of `branch` (a record of
    ``branch.folds()`` or ``branch.special_points()``) in the second parameter `free`, from its
    value in the system towards `end`.

    A period doubling is continued as the branch point it is in the balance of twice the period
    and twice the harmonics (its null vector: the critical Floquet mode, on the odd harmonics of
    the half base frequency), with the same augmented system as a fold.  The curve stops where
    `free` leaves [its start, end] (either side: a curve that turns back past the start stops
    there), where the first parameter leaves `range_` (default: the branch's continuation
    range), or after `max_steps` steps.  Returns a :class:`Curve`.
    """
    system = branch.system
    lam_name = branch.parameter
    kind = str(getattr(point, "kind", None) or point.get("kind"))
    kind = {"Kind.FOLD": "fold", "Kind.PERIOD_DOUBLING": "period_doubling"}.get(kind, kind)
    if kind not in KINDS:
        raise InputError(f"a curve of special points starts at a fold or a period doubling "
                         f"(records of branch.folds() or branch.special_points()), got a "
                         f"{kind.replace('_', ' ')!r} point")
    if free not in system.parameters:
        raise InputError(f"the second parameter {free!r} is not a parameter of the system "
                         f"(its parameters: {', '.join(system.parameters)})",
                         source=system.source)
    if free == lam_name:
        raise InputError(f"the second parameter must differ from the branch's continuation "
                         f"parameter {lam_name!r}", source=system.source)
    mu0 = float(system.parameters[free])
    settings = system.continuation
    alg = ANM(order=order or settings.order, tolerance=tolerance or settings.tolerance,
              linear_solver=linear_solver or settings.linear_solver)
    options = Options(start=mu0, end=float(end), max_steps=max_steps,
                      newton_tol=settings.newton_tol, max_newton=settings.max_newton,
                      bound_factor=0.0)
    if range_ is None:
        range_ = (settings.start, settings.end)
    lam_lo, lam_hi = min(range_), max(range_)
    base = branch.problem
    H, Ha, stride = base.harmonics, base.auxiliary_harmonics, base.stride
    U = np.asarray(point["U"], dtype=float)
    if kind == "fold":
        k = branch.steps[min(point["step"], len(branch.steps) - 1)]
        null = np.asarray(k.derivative(point["s"] - k.s0), dtype=float)[:-1]
    else:
        system = system.replace(period=2 * system.period)
        H, Ha = 2 * H, (2 * Ha if Ha else None)
        U = embed_period(branch, U)
        null = _critical_mode(system, U, H, Ha, stride, lam_name)
    qs = fold_system(build(system, free, constant=lam_name), lam_name)
    hb = HarmonicBalance.build(qs, H, system.parameters, stride=stride, auxiliary_harmonics=Ha)
    problem = PeriodicProblem(system, hb, free)
    U0 = start_vector(branch.variables, U, null, problem, lam_name, mu0)
    run = Continuation(problem, alg, options, U_start=problem.compress(U0))
    bar = _bar(progress, kind)
    what = "fold's" if kind == "fold" else "period doubling's"
    try:
        for step in run:
            lam = float(step.U_end[qs.variables.index(lam_name) * (2 * problem.H + 1)])
            if bar is not None:
                bar.update(1)
                bar.set_postfix({lam_name: f"{lam:.6g}", free: f"{step.U_end[-1]:.6g}"})
            if not lam_lo <= lam <= lam_hi:
                run.terminate(Status.LEFT_RANGE, {
                    "unknown": f"the {what} {lam_name}", "reached": lam, "lo": lam_lo,
                    "hi": lam_hi, "value": float(step.U_end[-1])})
    except KeyboardInterrupt:
        run.terminate(Status.INTERRUPTED, {"cause": "by the user"})
    finally:
        if bar is not None:
            bar.close()
    return Curve(run.branch(), lam_name, free, branch.system, kind, point)


#: the special points a curve is continued from
KINDS = ("fold", "period_doubling")


def _critical_mode(system, U, H, Ha, stride, lam_name) -> np.ndarray:
    """The null vector of J_X (lambda fixed) of the balance of `system` at U (full layout):
    at a period doubling, in the balance of twice the period, the critical Floquet mode.  The
    right singular vector of the smallest singular value; InputError where J_X is not
    singular there (not a period doubling)."""
    import jax.numpy as jnp

    from .hbm import jacobian

    hb = HarmonicBalance.build(build(system, lam_name), H, system.parameters, stride=stride,
                               auxiliary_harmonics=Ha)
    J = np.asarray(jacobian(hb.ops, jnp.asarray(hb.compress(U))))[:, :-1]
    _, sv, Vt = np.linalg.svd(J)
    if not sv[-1] <= SINGULAR * sv[-2]:
        raise InputError(f"the point at {lam_name} = {U[-1]:.10g} is not a period doubling of "
                         f"the doubled balance (its smallest singular values {sv[-1]:.3g}, "
                         f"{sv[-2]:.3g}): give a period_doubling record of "
                         "branch.special_points()")
    return hb.expand(np.r_[Vt[-1], 0.0])[:-1]


#: a period doubling's J_X (doubled balance): its smallest singular value below this times the
#: next one
SINGULAR = 1e-5


def _bar(enabled, kind):
    if not enabled:
        return None
    from tqdm.auto import tqdm

    return tqdm(desc=f"anm {kind.replace('_', ' ')} curve", unit="step", leave=False)


def start_vector(variables, U, null, problem: PeriodicProblem, lam_name: str,
                 mu0: float) -> np.ndarray:
    """The augmented system's start (its full layout): the point U's coefficients (full
    layout of the unknowns `variables`), lambda as the constant unknown, the null vector
    `null` (the unknowns' part, full layout) normalised, and `mu0`."""
    qs = problem.qs
    H = problem.H
    w = 2 * H + 1
    if U.size != len(variables) * w + 1:
        raise InputError(f"the point has {U.size} entries where the curve's balance has "
                         f"{len(variables) * w + 1} ({len(variables)} unknowns, {H} harmonics)")
    Xb, Tb = U[:-1].reshape(-1, w), np.asarray(null).reshape(-1, w)
    out = np.zeros((qs.n, w))
    for i, v in enumerate(variables):
        out[qs.variables.index(v)] = Xb[i]
        out[qs.variables.index(NULL + v)] = Tb[i]
    out[qs.variables.index(lam_name), 0] = float(U[-1])
    natural = [qs.variables.index(NULL + v) for v in variables if v in qs.natural] \
        or [qs.variables.index(NULL + v) for v in variables]
    tau = 2 * math.pi * np.arange(4 * H + 2) / (4 * H + 2)
    E, _ = synthesis_matrices(H, tau)
    norm = np.mean(sum((E @ out[i]) ** 2 for i in natural))
    if not norm > 0:
        raise InputError("the null vector has no component in the natural unknowns: not a "
                         "fold or period doubling of them")
    for v in variables:
        out[qs.variables.index(NULL + v)] /= math.sqrt(norm)
    q = sum((E @ out[i]) ** 2 for i in natural)
    # its harmonics 0..H on the uniform grid (the projection: exact, q has 2H < 4H + 2)
    out[qs.variables.index(NORM)] = (2.0 / tau.size) * (E.T @ q) * np.r_[0.5, np.ones(2 * H)]
    return np.r_[out.reshape(-1), mu0]


#: the root attribute that marks a branch file as a fold curve's
KIND_ATTR = "two_parameter"


def save_curve(curve: Curve, path, settings: dict | None = None) -> None:
    """Write `curve` to `path`: the augmented branch in the layout of an anm branch file
    (:func:`anm.writer.write_branch`; ``points/omega`` is then the fold frequency), the root
    attributes ``two_parameter = "fold"``, ``fold_parameter``, ``free``, and the group
    ``fold_curve``: ``lam``, ``mu`` at the points, ``dense_lam``, ``dense_mu`` on the series,
    the limit points (``limit_lam``, ``limit_mu``, ``limit_cusp``)."""
    import h5py

    from .writer import replacing, write_branch

    b = curve.branch
    run = {"harmonics": b.harmonics, "period": curve.system.period, "fold_curve": {
        "parameter": curve.parameter, "free": curve.free,
        "start": float(b.param[0]), "from_fold": float(curve.lam[0])}}
    run.update(settings or {})
    with replacing(path) as tmp, h5py.File(tmp, "w") as f:
        write_branch(f, b, run)
        f.attrs[KIND_ATTR] = curve.kind
        f.attrs["fold_parameter"] = curve.parameter
        f.attrs["free"] = curve.free
        g = f.create_group("fold_curve")
        g.attrs["meaning"] = (f"the {curve.label} (in {curve.parameter}) of the "
                              f"one-parameter branches, continued in {curve.free}")
        g.create_dataset("lam", data=curve.lam).attrs["meaning"] = \
            f"{curve.parameter} at the {curve.kind.replace('_', ' ')}, at the points"
        g.create_dataset("mu", data=curve.mu).attrs["meaning"] = f"{curve.free} at the points"
        if b.steps:
            lam, mu = curve.dense()
            g.create_dataset("dense_lam", data=lam)
            g.create_dataset("dense_mu", data=mu)
        lp = curve.limit_points()
        g.create_dataset("limit_lam", data=np.array([p.lam for p in lp], dtype=float))
        g.create_dataset("limit_mu", data=np.array([p.mu for p in lp], dtype=float))
        g.create_dataset("limit_cusp", data=np.array([p.cusp for p in lp], dtype=bool))


def curve_of_branch(branch, attrs) -> Curve:
    """The :class:`Curve` of an augmented branch read from a file with the root
    attributes `attrs` (:func:`save_curve`)."""
    return Curve(branch, str(attrs["fold_parameter"]), str(attrs["free"]), branch.system,
                 str(attrs[KIND_ATTR]))
