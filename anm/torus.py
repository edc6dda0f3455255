"""Quasi-periodic solutions: the two-frequency balance, as a quadratic system in tau.

A quasi-periodic solution of the frequencies omega and omega2 lies on a two-torus::

    x(t) = X(tau, theta2),   tau = omega t / period,   theta2 = omega2 t,
    dx/dt = (omega/period) dX/dtau + omega2 dX/dtheta2.

Each unknown is expanded in the second angle, ``X(tau, theta2) = sum_j x@j(tau) phi_j(theta2)``
with ``phi = [1, cos theta2, sin theta2, ..., cos H2 theta2, sin H2 theta2]`` (the slots c0, c1,
s1, ..., as for tau), and every equation is projected onto the same functions (Galerkin).  A
term ``c k(tau) g(theta2) s_a s_b`` of the quadratic system becomes the terms
``c T[m, i, j] k(tau) s_a@i s_b@j`` of the equations' slots m, with ``T[m, i, j]`` the
projection of ``g phi_i phi_j`` onto phi_m: products stay exactly quadratic, and the
projections of the truncated series' products are exact (quadrature on enough points).  The
derivative in theta2 is linear in the slots: ``omega2 (k x@sk, -k x@ck)`` joins the rows of
``x@ck, x@sk`` of every differential equation -- a linear term for a fixed omega2, a product with
lambda when omega2 is the continuation parameter, with the unknown omega2 when it is free
(then ``x@s1``'s mean is 0, the phase condition in theta2, fixes the torus' rotation).

The result (:func:`expand`) is a quadratic system of ``n (2 H2 + 1)`` unknowns, periodic in
tau: the periodic harmonic balance of H harmonics solves it, so the truncation is the box
``|k1| <= H, |k2| <= H2`` of the spectral lines ``k1 omega/period + k2 omega2``, and the ANM,
Newton, the events and the branch continue it unchanged.  :func:`grid`, :func:`rms` and
:func:`lines` read a point's torus; :class:`Torus` says how a branch's unknowns map onto it;
:class:`TorusGuard` stops a branch whose torus the H2 harmonics no longer resolve.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Mapping

import numpy as np
import sympy as sp

from .errors import InputError
from .status import Status
from .fourier import slot_harmonics, synthesis_matrices, torus_grid, torus_mean_square
from .quadratic import ONE, QuadraticSystem, Term

#: separates an unknown's name from its slot in theta2: ``x@c1`` is the cos(theta2) part of x
SEP = "@"


def slot_names(H2: int) -> list[str]:
    return ["c0"] + [f"{cs}{k}" for k in range(1, H2 + 1) for cs in "cs"]


@dataclasses.dataclass(frozen=True)
class Torus:
    """How the unknowns of an expanded system map onto the torus.

    `names`: the unknowns of the system as written (each has ``2 H2 + 1`` slots in theta2),
    `H2`, `frequency` (the parameter omega2), `free` (omega2 solved for: then it is the last
    unknown of the expanded system)."""

    names: tuple[str, ...]
    H2: int
    frequency: str
    free: bool = False

    @property
    def slots(self) -> int:
        return 2 * self.H2 + 1

    @property
    def truncation(self) -> str:
        return f"box: |k1| <= H, |k2| <= {self.H2}"

    def expanded(self, var: str) -> list[str]:
        """The expanded unknowns of `var`, slot by slot."""
        if var not in self.names:
            raise KeyError(f"{var!r} is not an unknown of this quasi-periodic system; unknowns: "
                           f"{', '.join(self.names)}")
        return [f"{var}{SEP}{s}" for s in slot_names(self.H2)]

    @classmethod
    def of(cls, variables, qp) -> "Torus":
        names = tuple(dict.fromkeys(v.split(SEP)[0] for v in variables if SEP in v))
        return cls(names=names, H2=qp.harmonics, frequency=qp.frequency, free=qp.free)


class ExpandedSystem(QuadraticSystem):
    """A quadratic system made by :func:`expand`; its term coefficients are the base system's
    times the projections (computed from the base's numbers, without sympy)."""

    # set by expand (frozen dataclass fields cannot be added to a subclass cheaply)
    base: QuadraticSystem
    torus: Torus
    origin: np.ndarray       # base term of each term (-1: a theta2-derivative term)
    factor: np.ndarray       # its projection factor
    w2_power: np.ndarray     # 1 where the fixed omega2 multiplies the term

    def coefficients(self, parameters: Mapping[str, float] | None = None) -> np.ndarray:
        base = self.base.coefficients(parameters)
        vals = {**self.parameters, **(parameters or {})}
        c = np.where(self.origin >= 0, base[np.maximum(self.origin, 0)], 1.0) * self.factor
        return c * np.where(self.w2_power > 0, float(vals[self.torus.frequency]), 1.0)

    def describe(self) -> str:
        t = self.torus
        return (f"quasi-periodic balance in theta2 = {t.frequency} t ({t.truncation}, "
                f"{'free' if t.free else 'forced'} second frequency): {self.n} unknowns "
                f"{', '.join(self.variables[:3])}, ... and {len(self.terms)} terms, from\n"
                + self.base.describe())


def _basis(H2: int, N: int) -> np.ndarray:
    theta = 2 * np.pi * np.arange(N) / N
    E, _ = synthesis_matrices(H2, theta)
    return E.T                                  # (S, N)


@functools.lru_cache(maxsize=256)
def _projections(H2: int, g: tuple, first: bool, second: bool) -> np.ndarray:
    """T[m, i, j] = projection onto phi_m of g phi_i phi_j (i only 0 where `first` is False:
    a constant factor, likewise j and `second`), g a product of (kind, m, power) of theta2."""
    G = sum(m * p for _, m, p in g)
    N = 2 * (G + 3 * H2) + 4
    Phi = _basis(H2, N)
    theta = 2 * np.pi * np.arange(N) / N
    gs = np.ones(N)
    for kind, m, p in g:
        gs = gs * (np.cos if kind == "cos2" else np.sin)(m * theta) ** p
    Pa = Phi if first else Phi[:1]
    Pb = Phi if second else Phi[:1]
    w = np.r_[1.0, np.full(2 * H2, 2.0)] / N
    T = np.einsum("mn,an,bn,n->mab", Phi, Pa, Pb, gs) * w[:, None, None]
    T[np.abs(T) < 1e-13] = 0.0
    return T


def expand(qs: QuadraticSystem, qp, source: str | None = None) -> ExpandedSystem:
    """The quasi-periodic balance of `qs` in theta2 (see the module's docstring), for the
    ``quasi_periodic`` settings `qp` (:class:`anm.system.QuasiPeriodic`)."""
    def refuse(msg):
        return InputError(f"quasi-periodic balance: {msg}", source=source or qs.source)

    if qs.anchors:
        names = ", ".join(qs.variables[a[0]] for a in qs.anchors)
        raise refuse(f"the transcendental auxiliaries {names} (relations between rates anchored "
                     "at t = 0: exp, tanh, sin of unknowns, ...) are not balanced on a torus yet; "
                     "write the model with polynomials, quotients and square roots (algebraic "
                     "auxiliaries), as the smoothed backlash is")
    if qs.cyclic:
        raise refuse("cyclic sums are not balanced on a torus")
    if qs.phase is not None or qs.normalisation:
        raise refuse("an autonomous system or one with a `free` parameter has no forced first "
                     "frequency: a free second frequency is `quasi_periodic: {free: true}` of a "
                     "forced system")
    n, S, H2 = qs.n, 2 * qp.harmonics + 1, qp.harmonics
    nsig = len(qs.signals)
    lam = nsig - 1
    deriv_of = {n + 1 + k: d for k, d in enumerate(qs.derivatives)}
    w2 = sp.Symbol(qp.frequency)
    for k, t in enumerate(qs.terms):
        if w2 in t.coefficient.free_symbols and qp.free:
            raise refuse(f"the free second frequency {qp.frequency} appears in the equation of "
                         f"{qs.variables[t.equation]!r}: it is solved for, use another name for "
                         "a parameter")
        for f in t.factors:
            if f in deriv_of and not (qs.forms[t.equation] == "differential"
                                      and deriv_of[f] == t.equation):
                raise refuse(f"the equation of {qs.variables[t.equation]!r} holds the rate of "
                             f"{qs.variables[deriv_of[f]]!r}: only x' = f equations are balanced "
                             "on a torus")
    slots = slot_names(H2)
    variables = [f"{v}{SEP}{s}" for v in qs.variables for s in slots]
    nu = None
    if qp.free:
        nu = len(variables)
        variables.append(qp.frequency)
    N = len(variables)
    derivatives = [d * S + j for d in qs.derivatives for j in range(S)]
    if qp.free:
        derivatives.append(nu)
    dpos = {d: k for k, d in enumerate(derivatives)}
    new_lam = 1 + N + len(derivatives)

    def value(i):                       # signal of unknown i (expanded index)
        return 1 + i

    def component(f, j):
        """The expanded signal of base signal f in slot j (None: f is constant in theta2)."""
        if f == ONE:
            return ONE if j == 0 else None
        if f == lam:
            return new_lam if j == 0 else None
        if f <= n:
            return value((f - 1) * S + j)
        return 1 + N + dpos[deriv_of[f] * S + j]

    terms, origin, factor, w2_power = [], [], [], []

    def add(eq, a, b, trig, coef, org, fac, wp):
        a, b = sorted((a, b))
        terms.append(Term(eq, (a, b), trig, coef))
        origin.append(org)
        factor.append(fac)
        w2_power.append(wp)

    for k, t in enumerate(qs.terms):
        tau_trig = tuple(x for x in t.trig if x[0] in ("cos", "sin"))
        g = tuple(x for x in t.trig if x[0] not in ("cos", "sin"))
        a, b = t.factors
        fa = not (a == ONE or a == lam)
        fb = not (b == ONE or b == lam)
        T = _projections(H2, g, fa, fb)
        for m, i, j in zip(*np.nonzero(T)):
            add(t.equation * S + m, component(a, i), component(b, j), tau_trig, t.coefficient,
                k, float(T[m, i, j]), 0)
    # omega2 d/dtheta2 in every differential equation: row x@ck gets k x@sk, row x@sk -k x@ck
    harm = slot_harmonics(H2)
    for e, form in enumerate(qs.forms):
        if form != "differential":
            continue
        for j in range(1, S):
            kk = float(harm[j])
            partner, sign = (j + 1, 1.0) if j % 2 else (j - 1, -1.0)
            sig = value(e * S + partner)
            if qp.free:
                add(e * S + j, sig, value(nu), (), sp.Integer(1), -1, sign * kk, 0)
            elif qp.frequency == qs.parameter:
                add(e * S + j, sig, new_lam, (), sp.Integer(1), -1, sign * kk, 0)
            else:
                add(e * S + j, ONE, sig, (), w2, -1, sign * kk, 1)
    forms = [f for f in qs.forms for _ in range(S)]
    differential = [d for d in qs.differential for _ in range(S)]
    normalisation = ()
    if qp.free:
        # omega2 is constant (its relation omega2' = 0), its mean row the phase condition in
        # theta2: the mean of the first oscillating unknown's sin(theta2) part vanishes
        add(nu, ONE, 1 + N + dpos[nu], (), sp.Integer(1), -1, 1.0, 0)
        forms.append("phase")
        differential.append(False)
        first = qs.oscillating[0] if qs.oscillating else 0
        normalisation = ((nu, first * S + 2, 0.0),)
    derivs = tuple(variables[d] + "'" for d in derivatives)
    signals = ("1", *variables, *derivs, qs.parameter)
    natural = tuple(v for v in variables if v.split(SEP)[0] in qs.natural)
    param_symbols = qs.param_symbols
    if not qp.free and qp.frequency != qs.parameter and w2 not in param_symbols:
        param_symbols = (*param_symbols, w2)
    out = ExpandedSystem(
        variables=tuple(variables), differential=tuple(differential), parameter=qs.parameter,
        period=qs.period, signals=signals, terms=tuple(terms), parameters=dict(qs.parameters),
        param_symbols=param_symbols, natural=natural, derivatives=tuple(derivatives),
        forms=tuple(forms), normalisation=normalisation, source=qs.source,
        lines={f"{v}{SEP}{s}": line for v, line in qs.lines.items() for s in slots})
    torus = Torus(names=tuple(qs.variables), H2=H2, frequency=qp.frequency, free=qp.free)
    for name, val in (("base", qs), ("torus", torus), ("origin", np.array(origin)),
                      ("factor", np.array(factor)), ("w2_power", np.array(w2_power))):
        object.__setattr__(out, name, val)
    out.coefficients()
    return out


# -- reading a torus --------------------------------------------------------------------------


def slots_of(X: np.ndarray, S: int) -> np.ndarray:
    """The coefficients (..., S * (2H+1)) of one unknown's slots as (..., S, 2H+1)."""
    return X.reshape(X.shape[:-1] + (S, -1))


def grid(C: np.ndarray, n1: int = 64, n2: int = 64) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(tau, theta2, X[tau, theta2]) of one unknown's coefficients C (S, 2H+1) on a grid."""
    return torus_grid(C, n1, n2)


def rms(C: np.ndarray) -> np.ndarray:
    """Root mean square over the torus (mean included) of coefficients (..., S, 2H+1)."""
    return np.sqrt(torus_mean_square(C))


def max_abs(C: np.ndarray) -> np.ndarray:
    """max |X| over a grid of the torus of coefficients (..., S, 2H+1) (the peak, to the
    grid's resolution: :func:`anm.fourier.torus_grid`)."""
    return np.max(np.abs(torus_grid(C)[2]), axis=(-2, -1))


def lines(C: np.ndarray, omega1: float, omega2: float) -> list[tuple[int, int, float, float]]:
    """The spectral lines of X(t) = sum c_{k1,k2} exp(i (k1 omega1 + k2 omega2) t): a list of
    (k1, k2, frequency >= 0, amplitude) of the real signal, amplitude the one-sided one (a
    cos of amplitude A is the line A), largest first; omega1 = omega/period, k1 >= 0 and k2 of
    either sign (k2 > 0 where k1 = 0).  The mean is (0, 0, 0, |mean|)."""
    S, w = C.shape
    H1, H2 = (w - 1) // 2, (S - 1) // 2
    # complex coefficients z[k2, k1] of exp(i k2 theta2) exp(i k1 tau), k1, k2 in -H..H
    def cplx(H):
        M = np.zeros((2 * H + 1, 2 * H + 1), dtype=complex)   # rows k + H, columns slots
        M[H, 0] = 1.0
        for k in range(1, H + 1):
            M[H + k, 2 * k - 1] = 0.5
            M[H + k, 2 * k] = -0.5j
            M[H - k, 2 * k - 1] = 0.5
            M[H - k, 2 * k] = 0.5j
        return M
    Z = cplx(H2) @ C @ cplx(H1).T            # (k2, k1)
    out = []
    for k1 in range(0, H1 + 1):
        for k2 in range(-H2, H2 + 1):
            if k1 == 0 and k2 < 0:
                continue
            z = Z[H2 + k2, H1 + k1]
            f = k1 * omega1 + k2 * omega2
            amp = abs(z) if (k1 == 0 and k2 == 0) else 2 * abs(z)
            out.append((k1, k2, abs(f), amp))
    out.sort(key=lambda r: -r[3])
    return out


# -- the torus' own stop ----------------------------------------------------------------------

#: a torus whose highest harmonics of theta2 (|k2| = H2) carry more than this part of the
#: oscillation (the RMS over the torus, means apart, of the natural unknowns) is under-resolved
TAIL = 1e-3


def tail(U: np.ndarray, rows: list[int], S: int, w: int) -> float:
    """The part of the oscillation that the highest slots of theta2 carry at the point U (full
    layout, `w` = 2H+1 coefficients per unknown), over the unknowns whose slot c0 is at
    `rows` (indices of unknowns)."""
    top = total = 0.0
    for i in rows:
        C = U[i * w:(i + S) * w].reshape(S, w) ** 2
        C[0, 0] = 0.0
        total += float(np.sum(C))
        top += float(np.sum(C[-2:]))
    return float(np.sqrt(top / total)) if total > 0 else 0.0


class TorusGuard:
    """The callback :func:`anm.continuation` adds to a quasi-periodic continuation: it ends the
    branch (status ``torus_unresolved``) at the first step end whose torus needs more harmonics
    of the second frequency than it has (:func:`tail` above `limit`), as a torus does where it
    breaks up -- it locks onto a periodic orbit, folds over or turns chaotic -- rather than
    continuing nonsense; and a free torus (status ``torus_resonance``) where its steps collapse
    at a resonance of its rotation number (a near fraction p/q, where the quasi-periodic
    parameterisation of the torus degenerates)."""

    def __init__(self, limit: float = TAIL):
        self.limit = float(limit)
        self.problem = None

    def bind(self, problem):
        self.problem = problem
        qs = problem.qs
        t = qs.torus
        self.rows = [qs.variables.index(f"{v}{SEP}c0") for v in qs.base.natural]
        self.S, self.w, self.t = t.slots, 2 * problem.H + 1, t
        self.longest, self.short = 0.0, 0   # the longest step so far, the short ones in a row

    def __call__(self, step):
        U = np.asarray(step.U_end, dtype=float)
        r = tail(U, self.rows, self.S, self.w)
        if r > self.limit:
            return Status.TORUS_UNRESOLVED, {"value": U[-1], "tail": r, "limit": self.limit,
                                             "H2": self.t.H2, "frequency": self.t.frequency}
        self.longest = max(self.longest, float(step.length))
        self.short = self.short + 1 if step.length < COLLAPSE * self.longest else 0
        if self.short >= 3 and self.t.free:
            from fractions import Fraction

            pb = self.problem
            w1 = _omega(pb, U) / pb.qs.period
            rho = U[pb.qs.variables.index(self.t.frequency) * self.w] / w1
            f = Fraction(rho).limit_denominator(RESONANCE_DENOMINATOR)
            return Status.TORUS_RESONANCE, {"value": U[-1], "rho": rho, "p": f.numerator,
                                         "q": f.denominator, "frequency": self.t.frequency}
        return None


#: a free torus whose steps stay below COLLAPSE times its longest for three steps has met a
#: resonance (its rotation number is reported as the nearest fraction of denominator at most
#: RESONANCE_DENOMINATOR)
COLLAPSE = 1e-3
RESONANCE_DENOMINATOR = 30


def _omega(problem, U) -> float:
    qs = problem.qs
    if qs.parameter == "omega":
        return float(U[-1])
    return float(qs.parameters["omega"])
