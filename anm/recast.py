"""Automatic quadratic recast: natural right-hand sides -> quadratic residuals + auxiliaries.

The parser (:mod:`anm.quadratic`) turns each equation into a sympy residual that may contain any
polynomial degree, divisions, roots and powers of expressions of the unknowns.  :class:`Recaster`
rewrites it into residuals of degree <= 2 in the unknowns, the auxiliaries and the continuation
parameter, introducing auxiliary unknowns with *algebraic* quadratic defining relations:

=====================  ==================================  ===================================
natural                auxiliary (explicit definition)      quadratic relation (residual = 0)
=====================  ==================================  ===================================
``x*x*x``              ``x_sq = x**2``                      ``x_sq - x*x``; the term is ``x*x_sq``
``a/(1 + x*x)``        ``u = 1 + x**2``, ``w = 1/u``        ``u - (1 + x*x)``, ``w*u - 1``
``sqrt(B)``            ``y = sqrt(B)``                      ``y*y - B``   (B of degree <= 2)
``B**(1/3)``           ``y = B**(1/3)``, ``y_sq = y**2``    ``y_sq - y*y``, ``y*y_sq - B``
``B**(m/q)``           the root, then its integer powers    as above (q <= 4)
=====================  ==================================  ===================================

Every auxiliary keeps its explicit definition in terms of the natural unknowns, so initial
guesses (and a time integrator) can evaluate it.  Common sub-expressions share one auxiliary:
the cache is keyed on the natural sub-expression and on each product pair.  A division or root
whose argument is of degree 2 first gets a linear auxiliary ``u = argument`` so the defining
relation stays quadratic.  See ``docs/recast.md``.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Callable

import sympy as sp

from .errors import InputError
from .functions import BY_NAME, KINDS, matching

_MAX_ROOT = 4


@dataclasses.dataclass(frozen=True)
class Auxiliary:
    """An auxiliary unknown: its name, explicit definition and quadratic defining relation."""

    name: str
    definition: sp.Expr       # in the natural unknowns, parameters, lambda and known signals
    relation: sp.Expr         # quadratic residual (= 0) in unknowns and auxiliaries
    kind: str                 # "product", "linear", "inverse", "root", "transcendental"
    positive_root: bool = False   # a root: the principal (positive) branch is meant
    #: for a differential (transcendental) auxiliary z = f(B): (f, B's name, exponent); the
    #: constant of its differential relation is fixed by the anchor z(tau=0) = f(B(tau=0)),
    #: which replaces the mean-value row of the relation in the harmonic balance
    anchor: tuple | None = None
    #: where it comes from, for messages: the file, the line and the place (the equation that
    #: first needed it, e.g. "equation 'v'", or "definition of 'r'")
    source: str | None = dataclasses.field(default=None, compare=False)
    line: int | None = dataclasses.field(default=None, compare=False)
    where: str | None = dataclasses.field(default=None, compare=False)

    def error(self, message: str) -> InputError:
        """An InputError about this auxiliary, naming its file, line and equation."""
        return InputError(message, source=self.source, line=self.line, where=self.where)


class Recaster:
    """Rewrites sympy residuals into quadratic form, collecting auxiliaries.

    Parameters
    ----------
    unknowns: symbols of the unknowns (natural variables and the continuation parameter).
    known: symbols of known time signals (cos/sin of m tau): polynomial in them is fine, but a
        non-polynomial function of them gets an auxiliary like a function of an unknown.
    taken: names already used (unknowns, parameters); auxiliary names avoid them.
    error: callable(message) -> Exception, for messages that name the equation.
    lam: the continuation parameter's symbol: product auxiliaries pair other factors first.

    The attribute `origin`, (source, line, where), is recorded in the auxiliaries created from
    then on (set it to the equation being recast), for the messages about them.
    """

    def __init__(self, unknowns, known, taken, error: Callable[[str], Exception], lam=None):
        self.lam = lam
        self.unknowns = set(unknowns)
        self.known = set(known)
        self.taken = set(taken)
        self.error = error
        self.aux: list[Auxiliary] = []
        self.symbols: dict[str, sp.Symbol] = {}
        self._cache: dict[sp.Expr, sp.Symbol] = {}
        self._products: dict[tuple[sp.Symbol, sp.Symbol], sp.Symbol] = {}
        self._definition: dict[sp.Symbol, sp.Expr] = {}
        self.origin: tuple = (None, None, None)

    # -- public -----------------------------------------------------------------------------

    @property
    def aux_symbols(self) -> set:
        return set(self.symbols.values())

    def recast(self, expr: sp.Expr) -> sp.Expr:
        """An expression of degree <= 2 in unknowns and auxiliaries equal to `expr`."""
        return self._reduce(self._rec(expr))

    def definition(self, s: sp.Symbol) -> sp.Expr:
        return self._definition.get(s, s)

    # -- helpers ----------------------------------------------------------------------------

    def _deg_symbols(self):
        return self.unknowns | self.aux_symbols

    def _dep(self, e) -> bool:
        return bool(e.free_symbols & (self._deg_symbols() | self.known))

    def _degree(self, e) -> int:
        gens = sorted(e.free_symbols & self._deg_symbols(), key=str)
        if not gens:
            return 0
        return sp.Poly(sp.expand(e), *gens).total_degree()

    def _natural(self, e):
        """Explicit definition of an expression of unknowns and auxiliaries."""
        return e.xreplace(self._definition)

    def _new(self, stem: str, definition, relation_of, kind, positive_root=False,
             anchor=None, exact_name=False) -> sp.Symbol:
        name = stem if exact_name else self._fresh(stem)
        s = sp.Symbol(name)
        self.symbols[name] = s
        self.unknowns.add(sp.Symbol(name + "'"))
        self._definition[s] = definition
        relation = relation_of(s)
        source, line, where = self.origin
        self.aux.append(Auxiliary(name, definition, relation, kind, positive_root, anchor,
                                  source=source, line=line, where=where))
        return s

    def _fresh(self, stem: str) -> str:
        stem = "aux_" + "".join(ch if ch.isalnum() or ch == "_" else "_" for ch in stem)
        stem = stem[:40].rstrip("_")
        name, k = stem, 1
        while name in self.taken or name in self.symbols:
            k += 1
            name = f"{stem}{k}"
        return name

    def _stem(self, e):
        return _stem(e, {str(u) for u in self.unknowns} | set(self.symbols))

    # -- non-polynomial operations, bottom up ------------------------------------------------

    def _rec(self, e):
        if not self._dep(e) or e.is_Symbol or e.is_Number:
            return e
        if e.is_Add:
            return sp.Add(*[self._rec(a) for a in e.args])
        if e.is_Mul:
            return sp.Mul(*[self._rec(a) for a in e.args])
        if e.is_Pow:
            base, p = e.args
            if self._dep(p):
                raise self.error(f"the exponent of {e} depends on the unknowns or on time; "
                                 "exponents must be constants")
            rb = self._rec(base)
            if p.is_Integer:
                if p >= 0:
                    return rb ** p
                return self._inverse(rb, base) ** (-p)
            q = sp.nsimplify(p, rational=True, tolerance=1e-12 * abs(p)) if p.is_Float else p
            if q.is_Integer:                                  # x**2.0
                return rb ** q if q >= 0 else self._inverse(rb, base) ** (-q)
            if q.is_Rational and q.q <= _MAX_ROOT:
                root = self._root(rb, base, int(q.q))
                m = int(q.p)
                return root ** m if m >= 0 else self._inverse(root, self._natural(root)) ** (-m)
            if not p.is_real:
                raise self.error(f"{e} is not a real power")
            return self._transcendental("pow", rb, base, float(p))
        fn = matching(e)
        if fn is not None:
            return self._transcendental(fn.name, self._rec(e.args[0]), e.args[0])
        if isinstance(e, (sp.sinh, sp.cosh, sp.tan)):
            return self._rec(e.rewrite(sp.exp) if not isinstance(e, sp.tan) else
                             sp.sin(e.args[0]) / sp.cos(e.args[0]))
        name = type(e).__name__
        known = ", ".join(k for k in KINDS if BY_NAME[k].sympy is not None)
        raise self.error(f"{e}: {name}() of the unknowns or of time cannot be recast into "
                         "quadratic form; recastable: polynomials, divisions, sqrt and powers, "
                         f"{known}, tan, sinh, cosh, and the smoothed forms")

    def _argument(self, rb, natural):
        """The argument of a transcendental function as one unknown B (a linear auxiliary if
        it is an expression), so that the anchor B(tau=0) is one unknown's value."""
        reduced = self._reduce(rb)
        if reduced.is_Symbol and reduced in self._deg_symbols() and reduced != self.lam:
            return reduced
        if not (reduced.free_symbols & ((self._deg_symbols() - {self.lam}) | self.known)):
            raise self.error(f"{natural}: a transcendental function of the continuation "
                             "parameter alone cannot be recast; continue another parameter "
                             "or make it a parameter")
        key = ("lin", sp.expand(natural))
        if key in self._cache:
            return self._cache[key]
        u = self._new(self._stem(natural), natural, lambda s: s - reduced, "linear")
        self._cache[key] = u
        return u

    def _transcendental(self, kind, rb, natural, exponent=None):
        """z = f(B) by its differential relation in tau, anchored at tau = 0 (see Auxiliary);
        the relation is the registered function's (anm.functions)."""
        key = ("fn", kind, exponent, sp.expand(natural))
        if key in self._cache:
            return self._cache[key]
        B = self._argument(rb, natural)
        z = BY_NAME[kind].recast(self, B, self.derivative_symbol(B), natural, exponent)
        self._cache[key] = z
        return z

    # -- the helpers an elementary function builds its relations with (anm.functions) ------

    @staticmethod
    def derivative_symbol(s) -> sp.Symbol:
        """The rate s' (d/dtau) of an unknown or auxiliary s."""
        return sp.Symbol(str(s) + "'")

    def stem(self, e) -> str:
        """A short readable name for an expression (for auxiliary names)."""
        return self._stem(e)

    def fresh(self, stem: str) -> str:
        """An auxiliary name from `stem` that no unknown, parameter or auxiliary has."""
        return self._fresh(stem)

    def new_auxiliary(self, stem: str, definition, relation_of, kind, positive_root=False,
                      anchor=None, exact_name=False) -> sp.Symbol:
        """A new auxiliary unknown with explicit `definition` and relation ``relation_of(s)``
        (`stem` is made fresh unless `exact_name`: then it is the name, from :meth:`fresh`)."""
        return self._new(stem, definition, relation_of, kind, positive_root, anchor,
                         exact_name)

    def inverse(self, rb, natural) -> sp.Symbol:
        """The auxiliary w = 1/natural (`rb`: natural in the unknowns and auxiliaries)."""
        return self._inverse(rb, natural)

    def product(self, a, b) -> sp.Symbol:
        """The product auxiliary a*b."""
        return self._product(a, b)

    def set_relation(self, s, relation) -> None:
        """Replace the relation of the auxiliary s."""
        self._set_relation(s, relation)

    def remember(self, key, s) -> None:
        """Record s as the auxiliary of a cache key (e.g. the partner of a pair)."""
        self._cache[key] = s

    def _set_relation(self, s, relation):
        for k, a in enumerate(self.aux):
            if a.name == str(s):
                self.aux[k] = dataclasses.replace(a, relation=relation)

    def _product(self, a, b):
        key = tuple(sorted((a, b), key=str))
        if key not in self._products:
            stem = f"{key[0]}_sq" if key[0] == key[1] else f"{key[0]}_{key[1]}"
            self._products[key] = self._new(stem.replace("aux_", ""),
                                            self.definition(key[0]) * self.definition(key[1]),
                                            lambda s, a=key[0], b=key[1]: s - a * b, "product")
        return self._products[key]

    def _linear(self, rb, natural, stem) -> sp.Expr:
        """rb itself if of degree <= 1, else a linear auxiliary u = rb."""
        reduced = self._reduce(rb)
        if self._degree(reduced) <= 1:
            return reduced
        key = ("lin", sp.expand(natural))
        if key in self._cache:
            return self._cache[key]
        u = self._new(stem, natural, lambda s: s - reduced, "linear")
        self._cache[key] = u
        return u

    def _inverse(self, rb, natural) -> sp.Symbol:
        key = ("inv", sp.expand(natural))
        if key in self._cache:
            return self._cache[key]
        if rb.is_Symbol and rb in self._definition and self._definition[rb] != natural:
            natural = self._definition[rb]
        lin = self._linear(rb, natural, self._stem(natural))
        w = self._new(f"inv_{self._stem(natural)}", 1 / natural, lambda s: s * lin - 1, "inverse")
        self._cache[key] = w
        return w

    def _root(self, rb, natural, q: int) -> sp.Symbol:
        key = ("root", q, sp.expand(natural))
        if key in self._cache:
            return self._cache[key]
        reduced = self._reduce(rb)
        if q == 2:
            arg = reduced if self._degree(reduced) <= 2 else self._linear(rb, natural,
                                                                           self._stem(natural))

            def rel(s):
                return s * s - arg
        else:
            arg = self._linear(rb, natural, self._stem(natural))

            def rel(s):
                return self._reduce(s ** q) - arg
        name = {2: "sqrt", 3: "cbrt", 4: "root4"}[q]
        y = self._new(f"{name}_{self._stem(natural)}", natural ** sp.Rational(1, q), rel, "root",
                      positive_root=True)
        self._cache[key] = y
        # the relation of a cube or fourth root may need products of y: recast them now
        self.aux[-1] = dataclasses.replace(self.aux[-1], relation=self._reduce(self.aux[-1].relation))
        return y

    # -- polynomial degree reduction ---------------------------------------------------------

    def _reduce(self, e):
        """Expand and replace every monomial factor beyond degree 2 by product auxiliaries."""
        e = sp.expand(e)
        gens = sorted(e.free_symbols & self._deg_symbols(), key=str)
        if not gens:
            return e
        terms = monomials(e, gens)
        if isinstance(terms, sp.Expr):          # not polynomial: as sympy says it
            terms = sp.Poly(e, *gens).terms()
        if max(sum(m) for m, _ in terms) <= 2:
            return e
        out = []
        for monom, coeff in terms:
            factors = [g for g, p in zip(gens, monom) for _ in range(p)]
            while len(factors) > 2:
                factors = self._pair(factors)
            out.append(coeff * sp.Mul(*factors))
        return sp.Add(*out)

    def _pair(self, factors):
        """Replace two factors by their product auxiliary, preferring existing products and
        factors other than the continuation parameter (ties: the first pair in the order of
        the factors).  The score is that of the pair of values, so a power x**64 of one
        unknown costs one look-up per pairing, not one per pair of its 64 factors."""
        names = {f: str(f) for f in factors}
        score = {}
        for a in names:
            for b in names:
                if names[a] <= names[b] and (a != b or factors.count(a) > 1):
                    key = (a, b)
                    score[key] = (key in self._products, self.lam not in key, a == b)
        best = max(score.values())
        for i in range(len(factors)):
            for j in range(i + 1, len(factors)):
                a, b = factors[i], factors[j]
                key = (a, b) if names[a] <= names[b] else (b, a)
                if score[key] == best:
                    rest = [f for k, f in enumerate(factors) if k not in (i, j)]
                    return rest + [self._product(*key)]
        raise AssertionError("no pair")  # pragma: no cover - len(factors) > 2


def monomials(e, gens):
    """(exponents, coefficient) of the expanded polynomial `e` in `gens`, in the order of
    ``sympy.Poly(e, *gens).terms()`` (lexicographic, descending), or the first factor of a term
    that is not polynomial in them.  Sparse, one pass over the terms: Poly's dense recursive
    form took 52 s for an equation with 400 time functions (a mesh stiffness of 200
    harmonics) and overflowed the stack at 800."""
    index = {g: k for k, g in enumerate(gens)}
    found: dict[tuple, list] = {}
    for term in sp.Add.make_args(e):
        monom = [0] * len(gens)
        rest = []
        for factor in sp.Mul.make_args(term):
            base, p = factor.as_base_exp()
            if base in index and p.is_Integer and p >= 0:
                monom[index[base]] += int(p)
            elif factor.free_symbols & index.keys():
                return factor
            else:
                rest.append(factor)
        found.setdefault(tuple(monom), []).append(sp.Mul(*rest))
    return [(m, sp.Add(*found[m])) for m in sorted(found, reverse=True)]


def _stem(e, names=None) -> str:
    """A short readable name for an expression (for auxiliary names): its unknowns."""
    if e.is_Symbol:
        return str(e).replace("aux_", "")
    syms = sorted(str(s) for s in e.free_symbols if names is None or str(s) in names)
    return "_".join(s.replace("aux_", "").replace("#", "") for s in syms[:3]) or "t"


@functools.lru_cache(maxsize=4096)
def _numpy_function(syms: tuple, expr):
    """sympy.lambdify(syms, expr, "numpy"), once per expression (lambdify takes milliseconds,
    and every continuation of a recast system evaluates its auxiliaries)."""
    return sp.lambdify(syms, expr, "numpy")


def evaluate_auxiliaries(auxiliaries, values: dict, describe=str):
    """Sample the explicit definitions of the auxiliaries.

    `values` maps symbol names (natural unknowns, parameters, the continuation parameter,
    known signals ``cos#m``/``sin#m``) to numbers or sample arrays; returns name -> samples.
    Raises InputError when a definition is singular on these samples (a root of a non-positive
    value, a division by a value that reaches zero), naming the expression.
    """
    import numpy as np

    out = {}
    for aux in auxiliaries:
        syms = tuple(sorted(aux.definition.free_symbols, key=str))
        missing = [str(s) for s in syms if str(s) not in values]
        if missing:
            raise aux.error(f"cannot evaluate the auxiliary {aux.name} = {aux.definition}: "
                            f"no value for {', '.join(missing)}")
        args = [np.asarray(values[str(s)], dtype=float) for s in syms]
        with np.errstate(all="ignore"):     # non-finite samples are refused below, by name
            if aux.kind == "root":
                radicand = aux.definition.base if aux.definition.is_Pow else aux.definition
                r = np.asarray(_numpy_function(syms, radicand)(*args), dtype=float)
                if np.min(r) <= 0:
                    raise aux.error(f"singular recast: {describe(radicand)} reaches "
                                    f"{np.min(r):.3g} <= 0 at the start guess, so its root "
                                    f"{aux.name} = {aux.definition} is not real or has a "
                                    "singular relation there; give an `initial_guess` where it "
                                    "stays positive")
            if aux.kind == "inverse":
                den = 1 / aux.definition
                d = np.asarray(_numpy_function(syms, den)(*args), dtype=float)
                if np.min(np.abs(d)) < 1e-12 * max(1.0, np.max(np.abs(d))) or \
                        (np.min(d) < 0 < np.max(d)):
                    raise aux.error(f"singular recast: the denominator {describe(den)} reaches "
                                    "zero at the start guess; give an `initial_guess` where it "
                                    "keeps one sign")
            v = _numpy_function(syms, aux.definition)(*args)
            v = np.broadcast_to(np.asarray(v, dtype=float),
                                np.broadcast(*args).shape if args else ())
        if not np.all(np.isfinite(v)):
            raise aux.error(f"singular recast: the auxiliary {aux.name} = {aux.definition} is "
                            "not finite at the start guess; give an `initial_guess`")
        out[aux.name] = v
        values = {**values, aux.name: v}
    return out
