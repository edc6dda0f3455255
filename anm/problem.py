"""The problem: the harmonic-balance discretisation of a system's periodic solutions.

A :class:`PeriodicProblem` is what the continuation solves and what everything after it (the
branch, stability, switching, time-integration cross-checks) reads instead of rebuilding it: the
system, its quadratic form (:mod:`anm.quadratic`), the continuation parameter (the last unknown),
and the harmonic balance (:class:`anm.hbm.HarmonicBalance`: H, the harmonic lattice, the Fourier
layout, residual, Jacobian and products).  Vectors of the problem's own layout (``size``) hold
only the lattice's harmonics; :meth:`PeriodicProblem.expand` gives the full layout of H harmonics
(``full_size``) that branches and files use.

The lattice is the problem's choice (``lattice: auto`` or ``full``, :func:`choose_stride`);
how its Jacobian is factored is the algorithm's (:mod:`anm.linsolve`).
"""

from __future__ import annotations

import math
from typing import Mapping

import numpy as np

from .errors import InputError
from .hbm import HarmonicBalance, lattice, slot_harmonics
from .quadratic import QuadraticSystem, build
from .recast import evaluate_auxiliaries
from .torus import SEP, ExpandedSystem, expand

#: the values of the setting ``lattice``
LATTICES = ("auto", "full")


class PeriodicProblem:
    """The harmonic balance of `system` with `harmonics` harmonics, continued in `parameter`.

    Build it with :meth:`from_system`.  Attributes: ``system``, ``parameter``, ``qs`` (the
    quadratic system), ``hb`` (the harmonic balance solved: on the lattice ``stride``),
    ``H`` (harmonics of the full layout), ``variables``.
    """

    def __init__(self, system, hb: HarmonicBalance, parameter: str):
        self.system = system
        self.hb = hb
        self.parameter = parameter

    @classmethod
    def from_system(cls, system, parameter: str | None = None, *, harmonics: int | None = None,
                    lattice: str = "auto", U_start=None, stride: int | None = None,
                    auxiliary_harmonics="auto") -> "PeriodicProblem":
        """The problem of `system` (its ``harmonics`` and continuation parameter unless given).

        `lattice`: "auto" solves only the harmonics 0, g, 2g, ... where every time function is
        a harmonic of g omega/period and the start (the initial guess, or `U_start` in the full
        layout) lies on that lattice; "full" every harmonic.  `stride`: a given lattice instead.
        `auxiliary_harmonics`: those of the recast's auxiliaries ("auto" or an integer >= H,
        see :func:`auxiliary_harmonics`).
        """
        if parameter is None:
            if system.continuation is None:
                raise InputError("no continuation parameter: give `continuation: {parameter: "
                                 "..., start: ..., end: ...}`", source=system.source)
            parameter = system.continuation.parameter
        H = int(system.harmonics if harmonics is None else harmonics)
        qs = quadratic_system(system, parameter)
        Ha = _auxiliary_harmonics(qs, H, auxiliary_harmonics, system)
        if U_start is not None:
            U_start = full_vector(qs, Ha, U_start, "the start vector", H)
        hb = harmonic_balance(qs, H, lattice, system.initial_guess, U_start, stride, Ha)
        return cls(system, hb, parameter)

    # -- layout ----------------------------------------------------------------------------

    @property
    def qs(self) -> QuadraticSystem:
        return self.hb.qs

    @property
    def H(self) -> int:
        """Harmonics of the full layout (those of the system; the auxiliaries' where they carry
        more, see :attr:`harmonics`)."""
        return self.hb.H_full

    @property
    def harmonics(self) -> int:
        """Harmonics of the primary unknowns (the system's ``harmonics``)."""
        return self.hb.primary_harmonics

    @property
    def auxiliary_harmonics(self) -> int | None:
        """Harmonics of the auxiliaries where they carry more than the primaries, else None."""
        return self.hb.auxiliary_harmonics

    @property
    def stride(self) -> int:
        return self.hb.stride

    @property
    def variables(self) -> tuple:
        return tuple(self.qs.variables)

    @property
    def size(self) -> int:
        """Length of the problem's own vectors (the lattice's coefficients and the parameter)."""
        return self.hb.size

    @property
    def full_size(self) -> int:
        return self.hb.full_size

    def expand(self, U) -> np.ndarray:
        """Vector(s) of the problem's layout in the full layout of H harmonics."""
        return self.hb.expand(U)

    def compress(self, U) -> np.ndarray:
        """Full-layout vector(s) in the problem's layout (the lattice's entries)."""
        return self.hb.compress(U)

    def full_vector(self, U, what: str = "the vector") -> np.ndarray:
        """`U` checked as a float vector of the full layout (InputError saying what is
        expected otherwise)."""
        return full_vector(self.qs, self.H, U, what, self.harmonics)

    def initial_vector(self, lam: float, guess: Mapping | None = None,
                       parameters: Mapping[str, float] | None = None) -> np.ndarray:
        """U (the problem's layout) from `guess` (default: the system's ``initial_guess``) at
        parameter value `lam`."""
        if guess is None:
            guess = self.system.initial_guess
        if isinstance(self.qs, ExpandedSystem):     # a guess of x is one of x@c0
            guess = {(v if SEP in v or v not in self.qs.torus.names else v + SEP + "c0"): g
                     for v, g in (guess or {}).items()}
        with np.errstate(all="ignore"):
            U = self.hb.from_uniform(initial_vector(self.hb.unmasked, guess, lam, parameters))
        if not np.all(np.isfinite(U)):
            raise InputError("the initial guess is too large: the unknowns that follow from it "
                             "(products, definitions) overflow; give guesses of the size of "
                             "the solution", source=self.system.source,
                             line=self.system.lines.get("initial_guess"))
        return U

    def __repr__(self) -> str:
        lat = f", lattice of {self.stride}" if self.stride > 1 else ""
        if self.auxiliary_harmonics:
            lat += f", auxiliaries {self.auxiliary_harmonics}"
        return (f"PeriodicProblem({self.system.name!r}, H = {self.harmonics}{lat}, {self.qs.n} "
                f"unknowns, parameter {self.parameter!r})")


def quadratic_system(system, parameter: str) -> QuadraticSystem:
    """The quadratic system a problem balances: :func:`anm.quadratic.build`'s, expanded on
    the torus of the second frequency for a ``quasi_periodic`` system (:mod:`anm.torus`)."""
    qs = build(system, parameter)
    qp = system.quasi_periodic
    if qp is None:
        return qs
    key = (id(qs), qp)
    hit = _EXPANDED.get(key)
    if hit is None or hit[0] is not qs:
        if len(_EXPANDED) > 32:
            _EXPANDED.clear()
        hit = _EXPANDED[key] = (qs, expand(qs, qp, system.source))
    return hit[1]


_EXPANDED: dict = {}


def initial_vector(hb: HarmonicBalance, guess: Mapping | None, lam: float,
                   parameters: Mapping[str, float] | None = None) -> np.ndarray:
    """U from an initial guess mapping (unknown -> mean value or {c0, c1, s1, ...}); the
    auxiliaries of the recast are evaluated from their explicit definitions on that guess."""
    U = np.zeros(hb.size)
    U[-1] = lam
    for var, val in (guess or {}).items():
        items = {"c0": val} if not isinstance(val, Mapping) else val
        for coeff, v in items.items():
            k = int(coeff[1:])
            if k > hb.H_full or k % hb.stride:   # off a lattice only when zero (choose_stride)
                continue
            U[hb.index(var, coeff)] = float(v)
    values = {**hb.qs.parameters, **(parameters or {})}
    if hb.qs.phase is not None:
        free = hb.qs.variables[hb.qs.phase[0]]
        if not (guess or {}).get(free):
            U[hb.index(free, "c0")] = float(values[free])
    given = {var for var in (guess or {})}
    if hb.qs.phase is not None:
        given.add(hb.qs.variables[hb.qs.phase[0]])
    if isinstance(hb.qs, ExpandedSystem) and hb.qs.torus.free:
        free = hb.qs.torus.frequency
        if not (guess or {}).get(free):
            U[hb.index(free, "c0")] = float(values[free])
        given.add(free)
    if given:
        derive_guesses(hb, U, given, parameters)
    fill_auxiliaries(hb, U, parameters)
    return U


def derive_guesses(hb: HarmonicBalance, U: np.ndarray, given: set,
                   parameters: Mapping[str, float] | None = None) -> list[str]:
    """Fill in U the guesses of the unknowns that the equations define from the `given` ones:
    an algebraic equation ``0 = r - x*x`` defines its unknown r where r appears linearly and
    every other signal is known; a differential equation ``x' = v`` of a known x defines the one
    unknown of its right side (a velocity), where it appears linearly.  Algebraic definitions
    come first, as often as they apply, then one velocity, and so on: ``x' = v``,
    ``0 = r - x*x``, ``0 = w - r*v`` from a guess of x alone give v = x', r = x^2, w = r v, on
    the time grid of the balance.  Returns the unknowns filled, in order."""
    qs = hb.qs
    E, Ed, A, tau = hb.fourier()
    w = 2 * hb.H + 1
    X = U[:-1].reshape(hb.n, w)
    coef = qs.coefficients(parameters)
    known = set(given)
    samples = {"1": np.ones_like(tau), qs.parameter: np.full_like(tau, U[-1])}

    def sample(name):
        """The samples of a signal, None while it is unknown."""
        if name in samples:
            return samples[name]
        base = name[:-1] if name.endswith("'") else name
        if base not in known:
            return None
        i = qs.variables.index(base)
        samples[name] = (Ed if name.endswith("'") else E) @ X[i]
        return samples[name]

    def trig(t):
        out = np.ones_like(tau)
        for kind, m, p in t.trig:
            out = out * (np.cos if kind == "cos" else np.sin)(m * tau) ** p
        return out

    def solve(e, target):
        """target(tau) from equation e, or None where e does not define it."""
        a, b = np.zeros_like(tau), np.zeros_like(tau)
        for t, c in zip(qs.terms, coef):
            if t.equation != e:
                continue
            names = [qs.signals[f] for f in t.factors]
            if f"{target}'" in names or names.count(target) > 1:
                return None
            if target in names:
                other = sample(names[1 - names.index(target)])
                if other is None:
                    return None
                a += c * trig(t) * other
            else:
                sa, sb = sample(names[0]), sample(names[1])
                if sa is None or sb is None:
                    return None
                b += c * trig(t) * sa * sb
        scale = np.max(np.abs(a))
        if not scale > 0 or np.min(np.abs(a)) < 1e-8 * scale:
            return None          # absent, or its coefficient vanishes somewhere
        return -b / a

    filled = []
    while True:
        progress = False
        for e, var in enumerate(qs.variables):       # algebraic definitions, as often as apply
            if var not in known and qs.forms[e] == "algebraic":
                v = solve(e, var)
                if v is not None:
                    X[e] = A @ v
                    known.add(var)
                    filled.append(var)
                    progress = True
        if progress:
            continue
        for e, var in enumerate(qs.variables):       # then one velocity
            if var not in known or qs.forms[e] != "differential":
                continue
            missing = {qs.signals[f] for t in qs.terms if t.equation == e for f in t.factors}
            missing = [m for m in missing if m in qs.variables and m not in known]
            if len(missing) == 1 and (v := solve(e, missing[0])) is not None:
                X[qs.variables.index(missing[0])] = A @ v
                known.add(missing[0])
                filled.append(missing[0])
                progress = True
                break
        if not progress:
            break
    U[:-1] = X.reshape(-1)
    return filled


def fill_auxiliaries(hb: HarmonicBalance, U: np.ndarray, parameters=None) -> None:
    """Set the auxiliaries' coefficients in U from their definitions and the natural unknowns."""
    qs = hb.qs
    if isinstance(qs, ExpandedSystem):
        return _fill_torus_auxiliaries(hb, U, parameters)
    if not qs.auxiliaries and not qs.definitions:
        return
    E, _, A, tau = hb.fourier()
    X = U[:-1].reshape(hb.n, -1)
    values = {**qs.parameters, **(parameters or {})}
    values[qs.parameter] = U[-1]
    for i, var in enumerate(qs.variables[:qs.n_natural]):
        values[var] = E @ X[i]
    m = np.arange(1, 4 * hb.H_full + qs.max_forcing_harmonic + 2)
    for k in m:
        values[f"cos#{k}"] = np.cos(k * tau)
        values[f"sin#{k}"] = np.sin(k * tau)
    samples = evaluate_auxiliaries((*qs.definitions, *qs.auxiliaries), values)
    for name, v in samples.items():
        i = qs.variables.index(name)
        X[i] = A @ np.broadcast_to(v, tau.shape)
    U[:-1] = X.reshape(-1)


def _fill_torus_auxiliaries(hb: HarmonicBalance, U: np.ndarray, parameters=None) -> None:
    """fill_auxiliaries of an expanded system: the base system's definitions evaluated on a
    grid of the torus, projected onto the slots in both angles."""
    from .fourier import synthesis_matrices

    qs = hb.qs
    base, t = qs.base, qs.torus
    defs = (*base.definitions, *base.auxiliaries)
    if not defs:
        return
    E, _, A, tau = hb.fourier()
    S = t.slots
    n2 = 4 * t.H2 + 4
    th = 2 * np.pi * np.arange(n2) / n2
    E2, _ = synthesis_matrices(t.H2, th)
    A2 = E2.T * (2.0 / n2)
    A2[0] /= 2.0
    X = U[:-1].reshape(hb.n, -1)
    values = {**qs.parameters, **(parameters or {})}
    values[qs.parameter] = np.full((n2, tau.size), U[-1])
    for b, var in enumerate(base.variables[:base.n_natural]):
        values[var] = E2 @ (X[b * S:(b + 1) * S] @ E.T)            # (theta2, tau)
    for k in range(1, 4 * hb.H_full + base.max_forcing_harmonic + 2):
        values[f"cos#{k}"] = np.cos(k * tau)[None, :]
        values[f"sin#{k}"] = np.sin(k * tau)[None, :]
    for k in range(1, 4 * t.H2 + 2):
        values[f"cos2#{k}"] = np.cos(k * th)[:, None]
        values[f"sin2#{k}"] = np.sin(k * th)[:, None]
    samples = evaluate_auxiliaries(defs, values)
    for name, v in samples.items():
        b = base.variables.index(name)
        X[b * S:(b + 1) * S] = A2 @ np.broadcast_to(v, (n2, tau.size)) @ A.T
    U[:-1] = X.reshape(-1)


def choose_stride(qs, H: int, lattice_choice: str = "auto", guess: Mapping | None = None,
                  U_start=None) -> int:
    """The harmonic lattice a continuation solves (see :func:`anm.hbm.lattice`): the system's
    lattice g, reduced to the harmonics the start guess or `U_start` (full layout) holds, when
    `lattice_choice` is "auto" and at least harmonic g is kept; else 1 (all harmonics, for
    "full")."""
    if lattice_choice not in LATTICES:
        raise InputError(f"`lattice` must be one of {', '.join(LATTICES)}, got "
                         f"{lattice_choice!r}", where="continuation")
    g = lattice(qs) if lattice_choice == "auto" else 1
    if g <= 1 or H < g:
        return 1
    present = []
    for val in (guess or {}).values():
        if isinstance(val, Mapping):
            present += [int(c[1:]) for c, v in val.items() if float(v) != 0.0]
    if U_start is not None:
        X = np.asarray(U_start, dtype=float)[:-1].reshape(qs.n, 2 * H + 1)
        mag = np.max(np.abs(X), axis=0)
        harm = slot_harmonics(H)
        present += list(harm[mag > 1e-13 * max(float(mag.max()), 1e-300)])
    for k in present:
        if k <= H:
            g = math.gcd(g, int(k))
    return g if g > 1 and H >= g else 1


#: ``auxiliary_harmonics: auto`` gives the recast's auxiliaries this many times H harmonics
#: (docs/method.md, "Auxiliaries with more harmonics": on the gear pair of eq. 26 the folds at
#: H = 30 move from 2e-5 to 2.5e-9 of the shooting reference)
AUXILIARY_FACTOR = 3


def _auxiliary_harmonics(qs, H: int, choice, system=None) -> int:
    """The auxiliaries' harmonics for the setting `choice` ("auto" or an integer >= H)."""
    if not qs.auxiliary_unknowns:
        return H
    if choice == "auto":
        return AUXILIARY_FACTOR * H
    if not isinstance(choice, (int, np.integer)) or isinstance(choice, bool) or choice < H:
        raise InputError(f"`auxiliary_harmonics` must be auto or an integer >= harmonics "
                         f"({H}), got {choice!r}", where="continuation",
                         source=getattr(system, "source", None))
    return int(choice)


def harmonic_balance(qs, H: int, lattice_choice: str = "auto", guess=None, U_start=None,
                     stride: int | None = None,
                     auxiliary_harmonics: int | None = None) -> HarmonicBalance:
    """The harmonic balance a continuation solves: strided on the system's harmonic lattice
    where it applies (:func:`choose_stride`), or a given `stride`; the auxiliaries with
    `auxiliary_harmonics` (U_start in that layout)."""
    Ha = max(int(auxiliary_harmonics or H), H)
    if stride is None:
        stride = choose_stride(qs, Ha, lattice_choice, guess, U_start)
        stride = stride if H >= stride else 1
    return HarmonicBalance.build(qs, H, stride=stride, auxiliary_harmonics=Ha)


def full_vector(qs, H: int, U, what: str, harmonics: int | None = None) -> np.ndarray:
    """`U` as a float vector of the full layout (n unknowns x 2H+1 coefficients + the
    parameter), or an InputError saying what was expected.  Where the auxiliaries carry more
    harmonics than the primaries' `harmonics`, a vector of that smaller layout is taken too
    (zero-padded: a start point of a balance without them)."""
    U = np.array(U, dtype=float).reshape(-1)
    full = qs.n * (2 * H + 1) + 1
    if harmonics is not None and harmonics < H and U.shape == (qs.n * (2 * harmonics + 1) + 1,):
        X = np.zeros((qs.n, 2 * H + 1))
        X[:, :2 * harmonics + 1] = U[:-1].reshape(qs.n, -1)
        U = np.r_[X.reshape(-1), U[-1]]
    if U.shape != (full,):
        raise InputError(f"{what} has {U.size} entries, expected {full} ({qs.n} unknowns x "
                         f"{2 * H + 1} coefficients + the parameter)")
    return U
