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
to 1 (replacing the mean row of lambda's relation lambda' = 0, lambda being made a constant
unknown).

The second parameter mu is made the augmented system's continuation parameter (its range is the
curve's), lambda a constant unknown: so ``fold_curve(branch, fold, "F", end=1.0)`` follows the
fold from the branch's value of F towards 1.0.  A fold curve whose mu turns back is reported as
a limit point of the curve; where lambda turns back at the same point too the two folds of the
one-parameter branches meet and vanish: a cusp (:attr:`Curve.cusps`).
"""

from __future__ import annotations

import dataclasses
import math

import jax.numpy as jnp
import numpy as np
from scipy.optimize import brentq

from .errors import InputError
from .events import Event, Kind, scan
from .fourier import slot_harmonics, synthesis_matrices
from .hbm import HarmonicBalance
from .iterate import Continuation
from .options import ANM, Options
from .problem import PeriodicProblem
from .quadratic import ONE, QuadraticSystem, Term, build
from .status import Status
from .switching import embed_period
from .timeint import fourier_coefficients

#: prefixes of the null vector's unknowns (null_x for x; the imaginary part nulli_x of a
#: Neimark-Sacker mode), its normalisation's and phase condition's auxiliaries, and the
#: Neimark-Sacker exponent's frequency
NULL = "null_"
NULL_IM = "nulli_"
NORM = "null_norm"
PHASE = "null_phase"
NU = "null_nu"
#: a limit point of the fold curve (mu turning back) is a cusp where lambda's rate along the
#: curve there is below this fraction of its largest rate over the curve's steps
CUSP_RATE = 1e-3


class _Augmented:
    """The unknowns and signals of an augmented system: those of `qs`, then for each prefix a
    copy of every unknown but `constant` (the null vector's parts), then `extra` unknowns
    (constants and auxiliaries; `extra_rates` of them with a tau-derivative signal); the terms
    are built by the callers."""

    def __init__(self, qs: QuadraticSystem, constant: str, prefixes, extra, extra_rates=()):
        if qs.anchors:
            raise InputError("the continuation of special points does not handle the anchored "
                             "auxiliaries of transcendental functions of the unknowns (exp, "
                             "sin, ... of an unknown) yet: write the system with polynomials, "
                             "square roots or the smoothed functions", source=qs.source)
        if qs.phase is not None:
            raise InputError("the continuation of special points of an autonomous system (or "
                             "one with a `free` parameter) is not supported yet",
                             source=qs.source)
        taken = set(qs.variables) | set(qs.parameters)
        if any(v.startswith((NULL, NULL_IM)) for v in taken):
            raise InputError(f"names starting with {NULL!r} or {NULL_IM!r} are reserved for the "
                             "null vector of the continuation of special points: rename the "
                             "unknown or parameter", source=qs.source)
        self.qs, self.n, self.ic = qs, qs.n, qs.variables.index(constant)
        self.nullable = [i for i in range(qs.n) if i != self.ic]
        self.prefixes = tuple(prefixes)
        copies = [p + qs.variables[i] for p in self.prefixes for i in self.nullable]
        self.variables = (*qs.variables, *copies, *extra)
        if len(set(self.variables)) != len(self.variables):       # (not by the prefixes)
            raise InputError("the augmented system's unknowns would repeat a name: rename the "
                             f"unknowns that clash with {', '.join(extra)}", source=qs.source)
        self.index = {v: k for k, v in enumerate(self.variables)}
        copy_d = [self.index[p + qs.variables[i]] for p in self.prefixes for i in qs.derivatives
                  if i != self.ic]
        self.derivatives = (*qs.derivatives, *copy_d, *(self.index[v] for v in extra_rates))
        self.signals = ("1", *self.variables, *(self.variables[i] + "'"
                                                for i in self.derivatives), qs.parameter)
        self._d = {i: k for k, i in enumerate(self.derivatives)}
        # the natural unknowns' indices (the norm's sum), those of qs but the constant
        self.natural = [i for i in self.nullable if qs.variables[i] in qs.natural] or \
            self.nullable

    def var(self, name) -> int:
        """The signal of unknown `name`."""
        return 1 + self.index[name]

    def rate(self, name) -> int:
        """The signal of unknown `name`'s tau-derivative."""
        return 1 + len(self.variables) + self._d[self.index[name]]

    def row(self, prefix, e) -> int | None:
        """The equation of the copy `prefix` of equation e of qs (None: the constant's)."""
        return None if e == self.ic else self.index[prefix + self.qs.variables[e]]

    def old(self, s, prefix=None):
        """The new signal of signal s of qs (prefix None), or that of its copy `prefix` (None
        where it has none: the constant signal, lambda, the constant unknown)."""
        qs, n = self.qs, self.n
        if s == ONE:
            return None if prefix else ONE
        if s == qs.lam_index:
            return None if prefix else len(self.signals) - 1
        i = s - 1 if s <= n else qs.derivatives[s - n - 1]
        if prefix and i == self.ic:
            return None
        name = (prefix or "") + qs.variables[i]
        return self.var(name) if s <= n else self.rate(name)

    def linearised(self, prefix):
        """The terms of R_X v for the copy `prefix` (v: its unknowns), equation by equation."""
        out = []
        for t in self.qs.terms:
            e = self.row(prefix, t.equation)
            if e is None:
                continue
            a, b = t.factors
            for mine, other in ((a, b), (b, a)):
                d = self.old(mine, prefix)
                if d is not None:
                    out.append(Term(e, tuple(sorted((d, self.old(other)))), t.trig,
                                    t.coefficient))
        return out

    def norm_terms(self, name, prefixes):
        """name - sum over the natural unknowns of the copies' squares = 0."""
        e = self.index[name]
        out = [Term(e, (ONE, self.var(name)), (), 1)]
        for p in prefixes:
            for i in self.natural:
                s = self.var(p + self.qs.variables[i])
                out.append(Term(e, (s, s), (), -1))
        return out

    def system(self, terms, extra_forms, conditions) -> QuadraticSystem:
        qs, k = self.qs, len(self.prefixes)
        forms = (*qs.forms, *[qs.forms[i] for i in self.nullable] * k, *extra_forms)
        differential = (*qs.differential, *[qs.differential[i] for i in self.nullable] * k,
                        *(False for _ in extra_forms))
        cyclic = (*qs.cyclic, *((self.index[p + qs.variables[y]], self.index[p + qs.variables[x]],
                                 N) for p in self.prefixes for y, x, N in qs.cyclic))
        natural = (*qs.natural, *(p + qs.variables[i] for p in self.prefixes
                                  for i in self.nullable if qs.variables[i] in qs.natural),
                   *self.variables[len(self.variables) - len(extra_forms):])
        lines = dict(qs.lines)
        lines.update({p + v: lines[v] for p in self.prefixes for v in qs.variables
                      if v in lines})
        return dataclasses.replace(qs, variables=self.variables, differential=differential,
                                   signals=self.signals, terms=tuple(terms),
                                   derivatives=self.derivatives, forms=forms, natural=natural,
                                   cyclic=cyclic, normalisation=tuple(conditions), lines=lines)

    def copied(self):
        """The terms of qs on the new signals."""
        return [Term(t.equation, tuple(sorted((self.old(t.factors[0]), self.old(t.factors[1])))),
                     t.trig, t.coefficient) for t in self.qs.terms]


def fold_system(qs: QuadraticSystem, constant: str) -> QuadraticSystem:
    """The augmented quadratic system of the folds of `qs` (built with `constant` a constant
    unknown: ``build(system, mu, constant=lambda)``): R = 0, R_X phi = 0 (phi: the unknowns
    ``null_<x>`` of every unknown but `constant`), mean(sum of phi^2 over the natural
    unknowns) = 1 (the unknown ``null_norm``, whose mean replaces the mean row of the constant's
    relation)."""
    aug = _Augmented(qs, constant, (NULL,), (NORM,))
    terms = aug.copied() + aug.linearised(NULL) + aug.norm_terms(NORM, (NULL,))
    return aug.system(terms, ("algebraic",), [(aug.ic, aug.index[NORM], 1.0)])


def ns_system(qs: QuadraticSystem, constant: str, reference: np.ndarray, H: int,
              omega: str = "omega") -> QuadraticSystem:
    """The augmented quadratic system of the Neimark-Sacker points of `qs` (built with
    `constant` a constant unknown): R = 0 and the critical Floquet mode exp(i nu t) (p + i q)(tau)
    of the linearisation, (J_X + i nu (period/omega) B)(p + i q) = 0 (p: ``null_<x>``, q:
    ``nulli_<x>``, nu: the constant unknown ``null_nu``, B the tau-derivatives' multipliers,
    as in Hill's method), with mean(sum p^2 + q^2) = 1 (``null_norm``, replacing the mean row
    of nu's relation) and mean(sum p_0 q) = 0 (``null_phase``, p_0 = `reference`: the real part
    of the start's mode, full layout of the natural unknowns but the constant, H harmonics;
    replacing the mean row of the constant's relation).

    A tau-derivative enters the linearisation with the factor period/omega: its terms are
    quadratic where the derivative's partner is omega itself (the constant, or the
    continuation parameter) or the constant signal with omega a fixed parameter; other
    partners are refused."""
    aug = _Augmented(qs, constant, (NULL, NULL_IM), (NU, NORM, PHASE), extra_rates=(NU,))
    nu = aug.var(NU)
    n = qs.n
    omega_signal = (aug.var(omega) if omega in qs.variables else
                    len(aug.signals) - 1 if qs.parameter == omega else None)
    terms = aug.copied() + aug.linearised(NULL) + aug.linearised(NULL_IM)
    for t in qs.terms:
        a, b = t.factors
        for d, other in ((a, b), (b, a)):
            if not n < d < qs.lam_index:           # a tau-derivative factor
                continue
            i = qs.derivatives[d - n - 1]
            if i == aug.ic:
                continue
            if other == ONE:
                if omega_signal is not None:
                    raise _partner_error(qs, t)
                factor = t.coefficient * qs.period / _symbol(omega)
            elif aug.old(other) == omega_signal and omega_signal is not None:
                factor = t.coefficient * qs.period
            else:
                raise _partner_error(qs, t)
            v = qs.variables[i]
            e_re, e_im = aug.row(NULL, t.equation), aug.row(NULL_IM, t.equation)
            if e_re is None:
                continue
            terms.append(Term(e_re, tuple(sorted((nu, aug.var(NULL_IM + v)))), t.trig, -factor))
            terms.append(Term(e_im, tuple(sorted((nu, aug.var(NULL + v)))), t.trig, factor))
    terms.append(Term(aug.index[NU], (ONE, aug.rate(NU)), (), 1))      # nu' = 0: a constant
    terms += aug.norm_terms(NORM, (NULL, NULL_IM))
    e = aug.index[PHASE]
    terms.append(Term(e, (ONE, aug.var(PHASE)), (), 1))
    ref = np.asarray(reference, dtype=float).reshape(len(aug.natural), 2 * H + 1)
    for row, i in zip(ref, aug.natural):
        q = aug.var(NULL_IM + qs.variables[i])
        for slot, c in enumerate(row):
            if c == 0.0:
                continue
            k = (slot + 1) // 2
            trig = () if slot == 0 else ((("cos" if slot % 2 else "sin"), k, 1),)
            terms.append(Term(e, (ONE, q), trig, -float(c)))
    out = aug.system(terms, ("phase", "algebraic", "algebraic"),
                     [(aug.index[NU], aug.index[NORM], 1.0), (aug.ic, aug.index[PHASE], 0.0)])
    if omega_signal is None and omega not in {str(p) for p in out.param_symbols}:
        out = dataclasses.replace(out, param_symbols=(*out.param_symbols, _symbol(omega)))
    return out


def _omega(system, lam_name: str, free: str, lam, mu):
    """The solution's angular frequency where the first parameter is `lam` and the second
    `mu` (arrays broadcast): one of them if it is omega, else the system's fixed omega."""
    if lam_name == "omega":
        return lam
    if free == "omega":
        return mu
    return np.full(np.shape(lam), float(system.parameters["omega"]))[()]


def _symbol(name):
    import sympy as sp

    return sp.Symbol(name)


def _partner_error(qs, t):
    var = qs.variables[t.equation]
    return InputError("the Neimark-Sacker continuation needs every tau-derivative in the form "
                      "omega x' (a differential equation): a derivative times another unknown "
                      "is not supported yet", source=qs.source, line=qs.lines.get(var),
                      where=f"equation {var!r}")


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
    #: the original system's balance at each value of mu asked (:meth:`multipliers`)
    _problems: dict = dataclasses.field(default_factory=dict, repr=False, compare=False)

    @property
    def label(self) -> str:
        """The kind in words, plural ("folds", "period doublings")."""
        return {"fold": "folds", "period_doubling": "period doublings",
                "neimark_sacker": "Neimark-Sacker points"}[self.kind]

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

    @property
    def _lam_slot(self) -> int:
        """The position of lambda (the constant unknown's mean) in the curve's vectors."""
        return self.branch.variables.index(self.parameter) * (2 * self.branch.H + 1)

    def values(self, s) -> tuple[np.ndarray, np.ndarray]:
        """(lambda, mu) at arclengths `s` along the curve (on its series)."""
        U = np.atleast_2d(self.branch.evaluate(np.atleast_1d(s)))
        return U[:, self._lam_slot].copy(), U[:, -1].copy()

    def dense_s(self, per_step: int = 12) -> np.ndarray:
        """Arclengths of `per_step` points per step and the end (for plots)."""
        return np.concatenate([st.s0 + np.linspace(0.0, st.length, per_step, endpoint=False)
                               for st in self.branch.steps] + [[self.branch.s[-1]]])

    def dense(self, per_step: int = 12) -> tuple[np.ndarray, np.ndarray]:
        """(lambda, mu) on `per_step` points per step (for plots)."""
        return self.values(self.dense_s(per_step))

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
        i = self._lam_slot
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

    # -- codimension two: where another multiplier reaches the unit circle ---------------------

    @property
    def period_factor(self) -> int:
        """2 for a period-doubling curve (its branch in the balance of twice the period)."""
        return 2 if self.kind == "period_doubling" else 1

    def orbit(self, U) -> np.ndarray:
        """The periodic solution at the curve's vector U (full layout), in the full layout of
        the original system's branch in `parameter` (period 1: a period doubling's on the even
        harmonics of its doubled balance)."""
        b = self.branch
        w = 2 * b.H + 1
        names = build(self.system, self.parameter).variables
        X = np.array([np.asarray(U)[b.variables.index(v) * w:(b.variables.index(v) + 1) * w]
                      for v in names])
        if self.period_factor == 2:
            k = np.arange(1, b.H // 2 + 1)
            X = X[:, np.r_[0, np.ravel(np.column_stack([4 * k - 1, 4 * k]))]]
        return np.r_[X.reshape(-1), float(np.asarray(U)[self._lam_slot])]

    def multipliers(self, U) -> np.ndarray:
        """The Floquet multipliers of the periodic solution at the curve's vector U (the
        original system's balance at the point's two parameters; the monodromy matrix of the
        orbit, anm.floquet), sorted by decreasing modulus."""
        from .floquet import floquet

        mu = float(np.asarray(U)[-1])
        problem = self._problem_at(mu)
        m = floquet(problem, self.orbit(U)).multipliers
        return m[np.argsort(-np.abs(m))]

    def _problem_at(self, mu: float):
        cache = self._problems
        if mu not in cache:
            b, f = self.branch, self.period_factor
            H = b.harmonics // f
            Ha = b.H // f if b.H != b.harmonics else None
            hb = HarmonicBalance.build(build(self.system, self.parameter), H,
                                       {**self.system.parameters, self.free: mu},
                                       stride=self.branch.stride, auxiliary_harmonics=Ha)
            if len(cache) > 64:
                cache.clear()
            cache[mu] = PeriodicProblem(self.system, hb, self.parameter)
        return cache[mu]

    def _others(self, U) -> np.ndarray:
        """The multipliers at U but the curve's own critical one(s)."""
        m = self.multipliers(U)
        if self.kind == "fold":
            drop = [int(np.argmin(np.abs(m - 1)))]
        elif self.kind == "period_doubling":
            drop = [int(np.argmin(np.abs(m + 1)))]
        else:
            b = self.branch
            w = 2 * b.H + 1
            nu = float(np.asarray(U)[b.variables.index(NU) * w])
            omega = float(_omega(self.system, self.parameter, self.free,
                                 self.orbit(U)[-1], np.asarray(U)[-1]))
            target = np.exp(1j * nu * 2 * np.pi * self.system.period / omega)
            i = int(np.argmin(np.abs(m - target)))
            j = int(np.argmin(np.abs(m - np.conj(m[i])) + (np.arange(m.size) == i) * 1e9))
            drop = [i, j]
        return np.delete(m, drop)

    def crossings(self, samples: int = 4) -> list["Crossing"]:
        """Where another multiplier of the orbit reaches the unit circle along the curve: the
        curve meets a fold curve (a multiplier 1: on a fold curve, a Bogdanov-Takens point),
        a period-doubling curve (-1) or a Neimark-Sacker curve (a complex pair: its test
        prod_{i<j}(mu_i mu_j - 1), at a pair that is complex), located on the series by root
        finding in the path parameter; `samples` per step are examined.  Costs a Floquet
        computation (and a balance) per sample."""
        tests = {"fold": lambda m: np.prod(m - 1).real,
                 "period_doubling": lambda m: np.prod(m + 1).real,
                 "neimark_sacker": lambda m: np.prod([m[i] * m[j] - 1 for i in range(m.size)
                                                      for j in range(i + 1, m.size)]).real}
        out = []
        for k, st in enumerate(self.branch.steps):
            grid = np.linspace(0.0, st.length, samples + 1)
            others = [self._others(st.evaluate(a)) for a in grid]
            vals = [{n: t(m) for n, t in tests.items()} for m in others]
            for n, t in tests.items():
                for j in range(samples):
                    if vals[j][n] * vals[j + 1][n] >= 0:
                        continue
                    a = brentq(lambda a: t(self._others(st.evaluate(a))), grid[j],
                               grid[j + 1], xtol=1e-12 * max(1.0, st.length))
                    U = st.evaluate(a)
                    m = self._others(U)
                    if n == "neimark_sacker" and not np.any(np.abs(m.imag) > 1e-6):
                        continue          # a real pair mu_i mu_j = 1: a neutral saddle
                    lam = float(self.orbit(U)[-1])
                    out.append(Crossing(meets=n, s=st.s0 + a, step=k, lam=lam,
                                        mu=float(U[-1]), multipliers=self.multipliers(U),
                                        U=U, name=_crossing_name(self.kind, n)))
        return sorted(out, key=lambda c: c.s)


#: the classical names of the codimension-two points (curve kind, the curve it meets)
CROSSING_NAMES = {("fold", "fold"): "Bogdanov-Takens point (a double multiplier 1)",
                  ("fold", "period_doubling"): "fold-flip point (multipliers 1 and -1)",
                  ("fold", "neimark_sacker"): "fold-Neimark-Sacker point",
                  ("period_doubling", "fold"): "fold-flip point (multipliers -1 and 1)",
                  ("period_doubling", "period_doubling"): "double period doubling",
                  ("period_doubling", "neimark_sacker"): "flip-Neimark-Sacker point",
                  ("neimark_sacker", "fold"): "fold-Neimark-Sacker point",
                  ("neimark_sacker", "period_doubling"): "flip-Neimark-Sacker point",
                  ("neimark_sacker", "neimark_sacker"): "double Neimark-Sacker point"}


def _crossing_name(kind, meets) -> str:
    return CROSSING_NAMES[(kind, meets)]


@dataclasses.dataclass(frozen=True)
class Crossing:
    """A codimension-two point on a curve: another multiplier reaches the unit circle there,
    so the curve meets one of kind `meets` ("fold", "period_doubling", "neimark_sacker") at
    (lam, mu), arclength `s` on step `step`; `name` says it classically; `multipliers` all of
    the orbit's there."""

    meets: str
    s: float
    step: int
    lam: float
    mu: float
    multipliers: np.ndarray = dataclasses.field(repr=False)
    U: np.ndarray = dataclasses.field(repr=False)
    name: str = ""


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
    kind = getattr(point, "kind", None) or point.get("kind")
    try:
        kind = Kind(kind).value
    except ValueError:
        kind = str(kind)
    if kind not in KINDS:
        raise InputError(f"a curve of special points starts at a fold, a period doubling or a "
                         f"Neimark-Sacker point (records of branch.folds() or "
                         f"branch.special_points()), got a {kind.replace('_', ' ')!r} point")
    if system.autonomous or system.free:
        raise InputError("curves of special points of an autonomous system (or one with a "
                         "`free` parameter) are not supported yet", source=system.source)
    if system.quasi_periodic is not None:
        raise InputError("curves of special points of a quasi-periodic branch (folds of tori) "
                         "are not supported yet: continue the torus at other values of the "
                         "second parameter", source=system.source)
    if kind == "neimark_sacker" and branch.stride > 1:
        raise InputError(f"the branch is solved on a harmonic lattice (every {branch.stride}th "
                         "harmonic): its Neimark-Sacker mode need not be; continue the branch "
                         "with `lattice: full` first (anm continue --lattice full)",
                         source=system.source)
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
        modes = {NULL: np.asarray(k.derivative(point["s"] - k.s0), dtype=float)[:-1]}
    elif kind == "period_doubling":
        system = system.replace(period=2 * system.period)
        H, Ha = 2 * H, (2 * Ha if Ha else None)
        U = embed_period(branch, U)
        modes = {NULL: _critical_mode(system, U, H, Ha, stride, lam_name)}
    else:
        stride = 1                       # the mode's harmonics are not the lattice's
        nu, p, q = ns_mode(system, U, H, Ha, lam_name)
        modes = {NULL: p, NULL_IM: q}
    H_full = (U.size - 1) // len(branch.variables) // 2
    if kind == "neimark_sacker":
        w = 2 * H_full + 1
        rows = [i for i, v in enumerate(branch.variables) if v in build(system, lam_name).natural]
        reference = modes[NULL].reshape(-1, w)[rows] / _rms(modes, rows, w)
        qs = ns_system(build(system, free, constant=lam_name), lam_name, reference, H_full)
    else:
        qs = fold_system(build(system, free, constant=lam_name), lam_name)
    hb = HarmonicBalance.build(qs, H, system.parameters, stride=stride, auxiliary_harmonics=Ha)
    if kind == "period_doubling":
        hb = _on_parities(hb)
    problem = PeriodicProblem(system, hb, free)
    U0 = start_vector(branch.variables, U, modes, problem, lam_name, mu0,
                      {NU: nu} if kind == "neimark_sacker" else {})
    resonance = _Resonance(problem, lam_name, free, system) if kind == "neimark_sacker" else None
    run = Continuation(problem, alg, options, U_start=problem.compress(U0),
                       events=[resonance] if resonance else [])
    bar = _bar(progress, kind)
    what = {"fold": "fold's", "period_doubling": "period doubling's",
            "neimark_sacker": "Neimark-Sacker point's"}[kind]
    i = qs.variables.index(lam_name) * (2 * problem.H + 1)      # lambda in the full layout
    try:
        for step in run:
            lam = float(step.U_end[i])
            if bar is not None:
                bar.update(1)
                bar.set_postfix({lam_name: f"{lam:.6g}", free: f"{step.U_end[-1]:.6g}"})
            if resonance is not None and _ended_at_resonance(run, resonance):
                continue
            if not lam_lo <= lam <= lam_hi:          # cut where it leaves: on the bound
                bound = lam_lo if lam < lam_lo else lam_hi
                st = run.steps[-1]
                a = brentq(lambda a: st.evaluate(a)[i] - bound, 0.0, st.length, xtol=1e-14)
                _cut(run, a)
                run.terminate(Status.LEFT_RANGE, {
                    "unknown": f"the {what} {lam_name}", "reached": bound, "lo": lam_lo,
                    "hi": lam_hi, "value": float(run.steps[-1].U_end[-1])})
    except KeyboardInterrupt:
        run.terminate(Status.INTERRUPTED, {"cause": "by the user"})
    finally:
        if bar is not None:
            bar.close()
    return Curve(run.branch(), lam_name, free, branch.system, kind, point)


def _cut(run, a: float) -> None:
    """The run's last step ended at path parameter `a` (where the curve ends), its events
    beyond dropped."""
    k = len(run.steps) - 1
    step = run.steps[k]
    run.steps[k] = dataclasses.replace(step, length=a, U_end=step.evaluate(a))
    run.special_points[:] = [p for p in run.special_points
                             if p.step != k or p.s <= step.s0 + a * (1 + 1e-12)]


class _Resonance(Event):
    """The strong resonances on a Neimark-Sacker curve: sin(2 pi nu period/omega) = 0, where
    the multipliers' angle nu T is a multiple of pi (1:1, a double multiplier 1: the curve
    meets a fold curve; 1:2, a double -1: a period-doubling curve).  Beyond it the augmented
    system's solution retraces the curve with the conjugate mode."""

    samples = 33

    def __init__(self, problem, lam_name, free, system):
        w = 2 * problem.H + 1
        v = problem.qs.variables
        self.i_nu = v.index(NU) * w
        self.i_lam = v.index(lam_name) * w
        self.system, self.lam_name, self.free = system, lam_name, free
        self.period = problem.qs.period
        self.name, self.function, self._layout = "resonance", None, None

    def bind(self, variables, H: int) -> "_Resonance":
        return self

    def ratio(self, U) -> np.ndarray:
        """nu period/omega at the vectors U (last axis)."""
        U = np.asarray(U)
        omega = _omega(self.system, self.lam_name, self.free, U[..., self.i_lam], U[..., -1])
        return U[..., self.i_nu] * self.period / omega

    def values(self, step, a) -> np.ndarray:
        U = step.evaluate(np.atleast_1d(np.asarray(a, dtype=float)))
        return np.sin(2 * np.pi * self.ratio(U))


def _ended_at_resonance(run, resonance) -> bool:
    """Where the last step passed a strong resonance: the step cut there and the curve ended
    (status resonance)."""
    k = len(run.steps) - 1
    hits = [p for p in run.special_points if p.name == "resonance" and p.step == k
            and p.s > run.steps[k].s0 + 1e-12 * max(1.0, run.steps[k].length)]
    if not hits:
        return False
    p = hits[0]
    _cut(run, p.s - run.steps[k].s0)
    r = float(resonance.ratio(p.U))
    one = abs(r - round(r)) < 0.25
    run.terminate(Status.RESONANCE, {
        "which": "1 (1:1 resonance)" if one else "-1 (1:2 resonance)",
        "meets": "on a fold curve: a Bogdanov-Takens point" if one else
                 "on a period-doubling curve", "value": p.param})
    return True


#: the special points a curve is continued from
KINDS = ("fold", "period_doubling", "neimark_sacker")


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


def _on_parities(hb: HarmonicBalance) -> HarmonicBalance:
    """The doubled balance of a period-doubling curve solved on the coefficients that keep its
    symmetry: the orbit (and the constants, the norm) on the even multiples of the lattice's
    harmonic (period 1), the mode (``null_*``) on the odd ones (anti-periodic).  Without it the
    orbit may drift off period 1 along the curve, onto the period-2 solutions' own folds; with
    it the balance's rows for the other coefficients, identically zero, are not solved."""
    w = 2 * hb.H + 1
    odd = (slot_harmonics(hb.H) % 2).astype(bool)
    keep = np.arange(hb.n * w) if hb.keep is None else np.asarray(hb.keep)
    var, slot = np.divmod(keep, w)
    null = np.array([v.startswith(NULL) and v != NORM for v in hb.qs.variables])[var]
    keep = keep[odd[slot] == null].astype(np.int32)
    return dataclasses.replace(hb, keep=keep, harmonics=hb.harmonics or hb.H_full,
                               ops=hb.ops._replace(keep=jnp.asarray(keep)), derived={})


#: a period doubling's J_X (doubled balance): its smallest singular value below this times the
#: next one
SINGULAR = 1e-5


def _bar(enabled, kind):
    if not enabled:
        return None
    from tqdm.auto import tqdm

    return tqdm(desc=f"anm {kind.replace('_', ' ')} curve", unit="step", leave=False)


def _rms(modes, rows, w) -> float:
    """sqrt(mean over tau of the sum of the modes' squares over the unknowns `rows`)."""
    H = (w - 1) // 2
    weight = np.r_[1.0, np.full(2 * H, 0.5)]       # mean of a series' square from its slots
    return math.sqrt(sum(float(np.sum(weight * m.reshape(-1, w)[rows] ** 2))
                         for m in modes.values()))


def ns_mode(system, U, H, Ha, lam_name):
    """(nu, p, q) at the Neimark-Sacker point U (full layout): the critical Floquet exponent
    i nu of Hill's eigenproblem (the copy whose mode is most concentrated on the central
    harmonics, as anm.floquet selects) and its mode p + i q (full layout of the unknowns),
    rotated so that the phase condition mean(sum p q) = 0 holds, p the larger part."""
    import jax.numpy as jnp

    from .floquet import hill_eig
    from .hbm import hill_matrices

    hb = HarmonicBalance.build(build(system, lam_name), H, system.parameters,
                               auxiliary_harmonics=Ha).unmasked
    qs = hb.qs
    size = 2 * hb.H + 1
    omega = float(_omega(system, lam_name, None, U[-1], None))
    J, B = (np.asarray(m) for m in hill_matrices(hb.ops, jnp.asarray(U)))
    w, V = hill_eig(J, -(qs.period / omega) * B, size)
    ok = np.isfinite(w) & (np.abs(w) < 1e12) & (w.imag > 1e-9 * omega)
    if not ok.any():
        raise InputError(f"no oscillating Floquet exponent at {lam_name} = {U[-1]:.10g}: not "
                         "a Neimark-Sacker point")
    w, V = w[ok], V[:, ok]
    crit = np.abs(w.real) <= 1e-6 * omega + np.min(np.abs(w.real))
    harm = np.tile(slot_harmonics(hb.H), qs.n)
    energy = np.abs(V) ** 2
    mean_k = (harm @ energy) / np.maximum(energy.sum(axis=0), 1e-300)
    c = np.flatnonzero(crit)[np.argmin(mean_k[crit])]
    if abs(w[c].real) > 1e-5 * omega:
        raise InputError(f"the exponents at {lam_name} = {U[-1]:.10g} are not on the imaginary "
                         f"axis (nearest real part {w[c].real:.3g}): not a Neimark-Sacker point")
    v = V[:, c]
    # rotate so that the phase condition holds at the start: mean over tau of the natural
    # unknowns' sum p q = 0 (the slots' weights 1, 1/2, ...), with p the larger part
    natural = np.array([var in qs.natural for var in qs.variables])
    weight = (np.repeat(natural, size) * np.tile(np.r_[1.0, np.full(size - 1, 0.5)], qs.n))

    def dot(a, b):
        return float(np.sum(weight * a * b))

    theta = 0.5 * math.atan2(-2 * dot(v.real, v.imag),
                             dot(v.real, v.real) - dot(v.imag, v.imag))
    v = v * np.exp(1j * theta)
    if dot(v.real, v.real) < dot(v.imag, v.imag):
        v = v * 1j
    return float(w[c].imag), v.real.copy(), v.imag.copy()


def start_vector(variables, U, modes: dict, problem: PeriodicProblem, lam_name: str,
                 mu0: float, constants: dict | None = None) -> np.ndarray:
    """The augmented system's start (its full layout): the point U's coefficients (full
    layout of the unknowns `variables`), lambda as the constant unknown, the null vector's
    parts `modes` (prefix -> the unknowns' part, full layout) normalised together (mean of the
    sum of their squares 1), the norm's and phase's auxiliaries, `constants` (name -> value),
    and `mu0`."""
    qs = problem.qs
    H = problem.H
    w = 2 * H + 1
    if U.size != len(variables) * w + 1:
        raise InputError(f"the point has {U.size} entries where the curve's balance has "
                         f"{len(variables) * w + 1} ({len(variables)} unknowns, {H} harmonics)")
    missing = [v for v in variables if v not in qs.variables]
    if missing:
        raise InputError(f"with {lam_name} as an unknown the recast differs from the branch's "
                         f"(its auxiliaries {', '.join(missing)} are not there: {lam_name} "
                         "multiplies a product of unknowns): continue the branch in another "
                         "parameter, or write that product as an unknown of its own")
    out = np.zeros((qs.n, w))
    Xb = U[:-1].reshape(-1, w)
    rows = [i for i, v in enumerate(variables) if v in qs.natural] or list(range(len(variables)))
    scale = _rms(modes, rows, w)
    if not scale > 0:
        raise InputError("the null vector has no component in the natural unknowns: not a "
                         "fold or period doubling of them")
    for i, v in enumerate(variables):
        out[qs.variables.index(v)] = Xb[i]
        for prefix, m in modes.items():
            out[qs.variables.index(prefix + v)] = m.reshape(-1, w)[i] / scale
    out[qs.variables.index(lam_name), 0] = float(U[-1])
    for name, value in (constants or {}).items():
        out[qs.variables.index(name), 0] = value
    # the auxiliaries' harmonics 0..H from samples on a uniform grid (exact: their products
    # have 2H < (4H + 2) / 2 harmonics)
    E, _ = synthesis_matrices(H, 2 * math.pi * np.arange(4 * H + 2) / (4 * H + 2))
    samples = {p: [E @ out[qs.variables.index(p + variables[i])] for i in rows] for p in modes}
    out[qs.variables.index(NORM)] = fourier_coefficients(
        sum(x ** 2 for xs in samples.values() for x in xs), H)
    if PHASE in qs.variables:        # mean(sum p_0 q): p_0 = p at the start
        out[qs.variables.index(PHASE)] = fourier_coefficients(sum(
            a * b for a, b in zip(samples[NULL], samples[NULL_IM])), H)
    return np.r_[out.reshape(-1), mu0]


#: the root attribute that marks a branch file as a fold curve's
KIND_ATTR = "two_parameter"


def save_curve(curve: Curve, path, settings: dict | None = None) -> None:
    """Write `curve` to `path`: the augmented branch in the layout of an anm branch file
    (:func:`anm.writer.write_branch`; ``points/omega`` is then the special point's frequency),
    the root attributes ``two_parameter`` (the curve's kind), ``fold_parameter``, ``free``, and
    the group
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


def curve_of_branch(branch, attrs, source=None) -> Curve:
    """The :class:`Curve` of an augmented branch read from the file `source` with the root
    attributes `attrs` (:func:`save_curve`)."""
    kind = attrs[KIND_ATTR]
    kind = kind.decode() if isinstance(kind, bytes) else str(kind)
    if kind not in KINDS:
        raise InputError(f"damaged curve file: attribute `{KIND_ATTR}` is {kind!r}, not one of "
                         f"{', '.join(KINDS)}; write the file again with anm continue --free",
                         source=None if source is None else str(source))
    system = branch.system       # a period doubling's: the balance of twice the period
    if kind == "period_doubling":
        system = system.replace(period=system.period // 2)
    return Curve(branch, str(attrs["fold_parameter"]), str(attrs["free"]), system, kind)
