"""From equation text to a quadratic system R(U) = c + L(U) + Q(U, U).

Each equation is parsed with Python's :mod:`ast` (only arithmetic, names and a few functions are
accepted), converted to a :mod:`sympy` expression and expanded into terms

    coefficient(parameters) * known(t) * s_a * s_b

where ``s_a, s_b`` are *signals*: the constant 1, an unknown ``x(t)``, the derivative ``x'(t)``
of a differential unknown, or the continuation parameter lambda (a constant signal), and
``known(t)`` is a product of ``cos(m tau)``, ``sin(m tau)`` with integer ``m``.  A term with two
non-constant signals is bilinear (Q), with one linear (L), with none constant (c).  Terms of higher
degree, divisions by unknowns and functions of unknowns are rejected with a message that names the
equation and the term.

Time is scaled to ``tau = omega t / period`` so that the solution is 2*pi-periodic in tau; a
differential equation ``x' = f`` becomes the residual ``(omega/period) x'(tau) - f = 0``.
"""

from __future__ import annotations

import ast
import dataclasses
import difflib
import functools
import keyword
import math
import re
from typing import Mapping, Sequence

import numpy as np
import sympy as sp
from sympy.printing.str import StrPrinter
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import maximum_bipartite_matching

from .errors import InputError
from .functions import REGISTRY, matching
from .recast import Auxiliary, Recaster, monomials
from .system import System

ONE = 0  # index of the constant signal

_FUNCS = {"sqrt": sp.sqrt, "exp": sp.exp, "log": sp.log, "sin": sp.sin, "cos": sp.cos,
          "tan": sp.tan, "tanh": sp.tanh, "sinh": sp.sinh, "cosh": sp.cosh, "atan": sp.atan,
          "abs": sp.Abs}
#: Non-smooth functions and the smoothed form to use instead (abs of a parameter is fine).
_NONSMOOTH = {"abs": "smooth_abs(x, eta)", "sign": "smooth_sign(x, eta)",
              "max": "smooth_max(x, y, eta)", "min": "smooth_min(x, y, eta)",
              "Heaviside": "(1 + smooth_sign(x, eta))/2", "heaviside": "(1 + smooth_sign(x, eta))/2"}
_SMOOTH = ("smooth_abs", "smooth_sign", "smooth_max", "smooth_min", "deadzone")
_RATE = "__rate"   # internal name of y' in a right side


def _smooth_expr(fname, args, exact=False):
    """The smoothed forms, or with `exact` their non-smooth twins (abs, sign, max, min and the
    piecewise dead zone of thesis eq. 24), which they approach as eta -> 0."""
    if exact:
        x = args[0]
        if fname == "smooth_abs":
            return sp.Abs(x)
        if fname == "smooth_sign":
            return sp.sign(x)
        if fname == "smooth_max":
            return sp.Max(x, args[1])
        if fname == "smooth_min":
            return sp.Min(x, args[1])
        h = args[1]
        return sp.Piecewise((x - h, x > h), (x + h, x < -h), (0, True))
    if fname == "smooth_abs":
        x, eta = args
        return sp.sqrt(x**2 + eta**2)
    if fname == "smooth_sign":
        x, eta = args
        return x / sp.sqrt(x**2 + eta**2)
    if fname == "smooth_max":
        x, y, eta = args
        return (x + y + sp.sqrt((x - y) ** 2 + eta**2)) / 2
    if fname == "smooth_min":
        x, y, eta = args
        return (x + y - sp.sqrt((x - y) ** 2 + eta**2)) / 2
    x, h, eta = args   # deadzone, thesis eq. 25 with half gap h
    return x + (sp.sqrt((x - h) ** 2 + 4 * eta**2) - sp.sqrt((x + h) ** 2 + 4 * eta**2)) / 2
_CONSTANTS = {"pi": sp.pi}
# Sizes beyond any sensible equation, refused before the symbolic work (which would take
# minutes on them): the longest equation of the bundled systems (the planar idler train) has
# 1674 characters and expands into 158 terms of degree 2.
_MAX_LEN = 20000          # characters of one equation or definition
_MAX_DEPTH = 60           # nesting of parentheses, powers, calls and signs (a long sum is flat)
_MAX_TERMS = 10000        # terms of one equation once expanded
_MAX_WORK = 20000         # the same times their degree in the unknowns (sympy's expansion of
                          # (x + 1 + F)**40, 861 terms of degree 40, takes 8 s)
_MAX_POWER = 64
_MAX_HARMONIC = 10000


@dataclasses.dataclass(frozen=True)
class Term:
    """One term ``coefficient * known(tau) * s[a] * s[b]`` of equation `equation`.

    `factors` are signal indices with ``a <= b``; index 0 is the constant signal.  `trig` is the
    known time function as a tuple of ``(kind, m, power)`` with kind ``"cos"`` or ``"sin"`` and
    ``m`` the harmonic of the base frequency ``omega/period``.
    """

    equation: int
    factors: tuple[int, int]
    trig: tuple[tuple[str, int, int], ...]
    coefficient: sp.Expr

    @property
    def degree(self) -> int:
        return sum(f != ONE for f in self.factors)


@dataclasses.dataclass(frozen=True)
class QuadraticSystem:
    """A system in quadratic form, ready for harmonic balance.

    Attributes
    ----------
    variables: the unknowns, in equation order.
    differential: for each unknown, whether its equation is ``x' = f``.
    derivatives: indices of the unknowns whose tau-derivative is a signal (the differential
        unknowns and the arguments and values of transcendental auxiliaries).
    parameter: the continuation parameter (lambda).
    period: n of the period ``n * 2 pi / omega``.
    signals: names of the signals: ``["1", *variables, *derivatives, parameter]``.
    terms: all terms of all equations.
    parameters: fixed parameter values the coefficients were built with.
    """

    variables: tuple[str, ...]
    differential: tuple[bool, ...]
    parameter: str
    period: int
    signals: tuple[str, ...]
    terms: tuple[Term, ...]
    parameters: Mapping[str, float]
    param_symbols: tuple[sp.Symbol, ...]
    auxiliaries: tuple[Auxiliary, ...] = ()
    natural: tuple[str, ...] = ()
    derivatives: tuple[int, ...] = ()
    definitions: tuple[Auxiliary, ...] = ()
    #: per equation: "differential" (x' = f, balanced with omega), "rate" (a relation between
    #: rates, balanced in tau) or "algebraic"
    forms: tuple[str, ...] = ()
    #: autonomous systems: (row unknown omega, unknown whose s1 coefficient vanishes)
    phase: tuple[int, int] | None = None
    #: augmented systems (anm.twoparam): conditions (row unknown c, unknown q, value): the mean
    #: row of the constant unknown c's relation is replaced by mean(q) = value
    normalisation: tuple[tuple[int, int, float], ...] = ()
    #: cyclic sums ``y = cyclic_sum(x, N)``: (row unknown y, unknown x, N); y's residual is
    #: ``y - sum_k x(t - k T/N)``, whose second part harmonic balance adds as a linear operator
    cyclic: tuple[tuple[int, int, int], ...] = ()
    #: the file the system came from and the line of each unknown's equation, for messages
    source: str | None = dataclasses.field(default=None, compare=False)
    lines: Mapping[str, int] = dataclasses.field(default_factory=dict, compare=False,
                                                 repr=False)

    @property
    def anchors(self) -> list[tuple[int, str, int, float]]:
        """(row unknown z, function, argument unknown B, exponent) of each anchored auxiliary:
        the mean-value row of z's differential relation is replaced by z(0) = f(B(0))."""
        out = []
        for a in (*self.definitions, *self.auxiliaries):
            if a.anchor is not None:
                f, B, p = a.anchor
                out.append((self.variables.index(a.name), f, self.variables.index(B),
                            0.0 if p is None else float(p)))
        return out

    @property
    def n_natural(self) -> int:
        """Unknowns of the natural system (user unknowns and velocities of x'' equations)."""
        return len(self.natural)

    @property
    def auxiliary_unknowns(self) -> list[str]:
        """The recast's auxiliaries: the unknowns that are not the natural system's (none for a
        hand-made quadratic form, whose natural unknowns are not known)."""
        natural = set(self.natural)
        return [v for v in self.variables if natural and v not in natural]

    @property
    def oscillating(self) -> list[int]:
        """Indices of the natural unknowns that vary in time: all but the constant unknown of a
        phase condition (omega of an autonomous system, a `free` parameter)."""
        return [i for i in range(self.n_natural) if self.phase is None or i != self.phase[0]]

    @property
    def n(self) -> int:
        return len(self.variables)

    @property
    def lam_index(self) -> int:
        return len(self.signals) - 1

    @property
    def max_known_harmonic(self) -> int:
        """Highest harmonic of the known time functions, over the terms with an unknown."""
        return max([_trig_harmonic(t.trig) for t in self.terms if t.degree > 0], default=0)

    @property
    def max_forcing_harmonic(self) -> int:
        return max([_trig_harmonic(t.trig) for t in self.terms], default=0)

    def coefficients(self, parameters: Mapping[str, float] | None = None) -> np.ndarray:
        """Numerical coefficients of the terms for the given fixed parameter values."""
        vals = dict(self.parameters)
        if parameters:
            vals.update(parameters)
        args = [vals[str(s)] for s in self.param_symbols]
        coeffs = tuple(t.coefficient for t in self.terms)
        try:
            with np.errstate(all="ignore"):
                c = np.array(_coefficient_function(self.param_symbols, coeffs)(*args),
                             dtype=float).reshape(len(self.terms))
            if np.all(np.isfinite(c)):
                return c
        except (ValueError, ZeroDivisionError, OverflowError, TypeError):
            pass
        # find and name the culprit
        c = np.empty(len(self.terms))
        for k, t in enumerate(self.terms):
            fn = _coefficient_function(self.param_symbols, (t.coefficient,))
            try:
                c[k] = float(fn(*args)[0])
            except (ValueError, ZeroDivisionError, OverflowError, TypeError) as exc:
                c[k] = np.nan
                why = f" ({exc})"
            else:
                why = ""
            if not np.isfinite(c[k]):
                var = self.variables[t.equation]
                raise InputError(f"the coefficient {_show(t.coefficient)} of a term is not a "
                                 f"finite number with the given parameter values{why}: check "
                                 "the parameters", source=self.source,
                                 line=self.lines.get(var), where=f"equation {var!r}")
        return c.reshape(len(self.terms))

    def evaluate(self, values: Mapping[str, float], parameters: Mapping[str, float] | None = None):
        """The residual of every equation at one instant, from signal values.

        `values` maps signal names -- unknowns, derivatives ``"x'"`` (d/dtau), the continuation
        parameter, known signals ``"cos#m"``/``"sin#m"`` (cos/sin of m tau) -- to numbers.
        Anchored rows are evaluated as their differential relation (no anchor).
        """
        coef = self.coefficients(parameters)
        sig = np.array([1.0] + [float(values[name]) for name in self.signals[1:]])
        out = np.zeros(self.n)
        for t, c in zip(self.terms, coef):
            known = 1.0
            for kind, m, p in t.trig:
                known *= float(values[f"{kind}#{m}"]) ** p
            out[t.equation] += c * known * sig[t.factors[0]] * sig[t.factors[1]]
        return out

    def describe(self) -> str:
        """The quadratic system as readable text, one residual per unknown."""
        lines = [f"unknowns: {', '.join(self.variables)};  continuation parameter: "
                 f"{self.parameter};  time tau = omega*t/{self.period}"]
        for i, var in enumerate(self.variables):
            parts = []
            for t in self.terms:
                if t.equation != i:
                    continue
                fac = [self.signals[f] for f in t.factors if f != ONE]
                fac += [f"{k}({m}*tau)" + (f"**{p}" if p > 1 else "") for k, m, p in t.trig]
                parts.append(f"({t.coefficient})" + "".join("*" + f for f in fac))
            parts += [f"(-1)*cyclic_sum({self.variables[c]}, {N})"
                      for r, c, N in self.cyclic if r == i]
            kind = self.forms[i] if self.forms else "?"
            lines.append(f"  R[{var}] ({kind}) = " + (" + ".join(parts) or "0"))
        defs = [*self.definitions, *self.auxiliaries]
        if defs:
            lines.append("definitions:")
            for a in defs:
                anchor = " (anchored at t = 0)" if a.anchor else ""
                lines.append(f"  {a.name} = {_printable(a.definition, self.period)}{anchor}")
        return "\n".join(lines)

    def residual_expression(self, i: int) -> sp.Expr:
        """Residual of equation i as a sympy expression of the signals (names as in
        `signals`: ``x``, ``x'`` for d/dtau, the continuation parameter)."""
        out = sp.Integer(0)
        for t in self.terms:
            if t.equation != i:
                continue
            e = t.coefficient
            for kind, m, p in t.trig:
                e = e * sp.Symbol(f"{kind}#{m}") ** p
            for f in t.factors:
                if f != ONE:
                    e = e * sp.Symbol(self.signals[f])
            out += e
        return out

    def to_yaml(self, system) -> str:
        """This quadratic form as a system file that ``anm continue`` accepts unchanged."""
        import yaml

        omega = sp.Symbol("omega")
        eqs = {}
        # a cyclic sum's unknown is written back as cyclic_sum(x, N) where it is used
        cyc = {sp.Symbol(self.variables[r]): sp.Function("cyclic_sum")(
            sp.Symbol(self.variables[c]), sp.Integer(N)) for r, c, N in self.cyclic}
        for i, var in enumerate(self.variables):
            R = self.residual_expression(i).xreplace(cyc)
            form = self.forms[i]
            if form == "phase" or sp.Symbol(var) in cyc:
                continue
            if form == "algebraic":
                eqs[var] = f"0 = {_printable(R, self.period)}"
                continue
            rate = sp.Symbol(var + "'")
            lhs = rate * (omega / self.period if form == "differential" else 1)
            rhs = sp.expand(lhs - R)
            if rate in rhs.free_symbols:
                raise InputError(f"cannot write the equation of {var!r} as {var}' = ...",
                                 source=self.source, line=self.lines.get(var),
                                 where=f"equation {var!r}")
            eqs[var] = f"{var}' = {_printable(rhs, self.period)}"
        # an anchored auxiliary is written as f(B) of its argument's unknown B: the form a
        # definition of a relation between rates must have (its natural definition is f of an
        # expression when B is a linear auxiliary)
        defs = {a.name: _printable(_anchored_form(a) if a.anchor else a.definition,
                                   self.period)
                for a in (*self.definitions, *self.auxiliaries)}
        d = {"name": f"{system.name}_quadratic",
             "description": f"quadratic form of {system.name!r}, written by `anm recast`"
                            + (f": {system.description}" if system.description else ""),
             "recast": False, "parameters": dict(system.parameters), "equations": eqs}
        if defs:
            d["definitions"] = defs
        d["harmonics"] = system.harmonics
        d["period"] = system.period
        if system.autonomous:
            d["autonomous"] = True
        if system.free:
            d["free"] = system.free
        if system.continuation is not None:
            d["continuation"] = system.continuation.to_dict()
        if system.initial_guess:
            d["initial_guess"] = {k: v for k, v in system.initial_guess.items()}
        if getattr(system, "units", None) is not None:
            d["units"] = system.units.to_dict()
        return yaml.safe_dump(d, sort_keys=False, width=100)


@functools.lru_cache(maxsize=256)
def _coefficient_function(symbols, coeffs):
    """Compiled numerical function of the fixed parameters returning all coefficients."""
    return sp.lambdify(symbols, list(coeffs), "math")


def _printable(e, period: int) -> str:
    """sympy expression -> equation text: known signals back to cos(k*omega*t)."""
    omega, t = sp.Symbol("omega"), sp.Symbol("t")
    subs = {}
    for s in e.free_symbols:
        name = str(s)
        if "#" in name:
            kind, m = name.split("#")
            subs[s] = getattr(sp, kind)(sp.Integer(int(m)) / period * omega * t)
    return _EquationPrinter().doprint(e.xreplace(subs))


class _EquationPrinter(StrPrinter):
    """sympy's text with the names the equation parser reads: abs (sympy's Abs) and exp(1)
    (sympy's E), so that `anm recast -o` writes a file `anm check` reads back."""

    def _print_Abs(self, e):
        return f"abs({self._print(e.args[0])})"

    def _print_Exp1(self, e):
        return "exp(1)"


def _anchored_form(a: Auxiliary) -> sp.Expr:
    """f(B) of an anchored auxiliary, B the unknown its anchor names."""
    f, B, p = a.anchor
    return sp.Symbol(B) ** sp.Float(p, 17) if f == "pow" else getattr(sp, f)(sp.Symbol(B))


def _trig_harmonic(trig) -> int:
    """The highest harmonic of tau of a known time function (the second frequency's
    cos2/sin2 factors apart: anm.torus balances them)."""
    return sum(m * p for kind, m, p in trig if kind in ("cos", "sin"))


# --------------------------------------------------------------------------------------------


def build(system: System, parameter: str | None = None,
          constant: str | None = None) -> QuadraticSystem:
    """Parse and check the equations of `system`; return its quadratic form.

    Parameters
    ----------
    system: the system.
    parameter: the continuation parameter (default: ``system.continuation.parameter``).
    constant: a parameter made a constant unknown (its equation ``constant' = 0``, whose mean
        row no condition replaces here: the caller adds one, as the normalisation of
        :func:`anm.twoparam.fold_system`); time functions are allowed, unlike with `free`.

    Results are cached on the equations, parameter values, period and continuation parameter
    (a cached build is reused only when its error messages would name the same file).
    """
    if parameter is None and system.continuation is not None:
        parameter = system.continuation.parameter
    key = (tuple(system.equations.items()), tuple(system.parameters.items()), system.period,
           parameter, constant, system.source, tuple(sorted(system.lines.items())))
    qs = _BUILD_CACHE.get(key)
    if qs is None:
        qs = _build(system, parameter, constant)
        if len(_BUILD_CACHE) > 128:
            _BUILD_CACHE.clear()
        _BUILD_CACHE[key] = qs
    return qs


_BUILD_CACHE: dict = {}


def _build(system: System, parameter: str | None,
           constant: str | None = None) -> QuadraticSystem:
    if parameter is None:
        if system.continuation is None:
            raise InputError("no continuation parameter: give `continuation: {parameter: ..., "
                             "start: ..., end: ...}`", source=system.source)
        parameter = system.continuation.parameter
    if parameter not in system.parameters:
        raise InputError(f"continuation parameter {parameter!r} is not a parameter",
                         source=system.source, line=system.lines.get("continuation.parameter")
                         or None)
    orders = {var: _equation_order(system, var) for var in system.equations}
    _check_names(system, orders)
    variables = []
    for var in system.equations:
        if var.startswith("aux_") and system.recast:
            raise InputError(f"the unknown name {var!r} starts with 'aux_', which is reserved for "
                             "the auxiliaries of the automatic recast: rename it (or set "
                             "`recast: false` for a system already in quadratic form)",
                             source=system.source, line=system.equation_line(var))
        variables.append(var)
        if orders[var] == 2:
            variables.append(var + "_dot")
    free = "omega" if system.autonomous else system.free
    if constant is not None:
        if free or constant == parameter or constant not in system.parameters:
            raise InputError(f"{constant!r} cannot be made a constant unknown: it must be a "
                             "parameter other than the continuation parameter, of a system "
                             "that is neither autonomous nor has a `free` parameter",
                             source=system.source)
        free = constant
    if free:
        if free in variables:
            raise InputError(f"`{free}` is solved for (autonomous/free); do not give it an "
                             "equation", source=system.source,
                             line=system.equation_line(free) or None)
        variables.append(free)
    parser = _Parser(system, parameter, variables, orders)
    natural, residuals, differential = [], [], []
    for var in system.equations:
        for name, r, is_diff in parser.equation(var, system.equations[var]):
            natural.append((var, name, r))
            differential.append(is_diff)
    if free:
        if parser.trig_syms and constant is None:
            timed = next((v for v, _, r in natural if r.free_symbols & set(parser.trig_syms)),
                         None)
            raise InputError("an autonomous system (or one with a `free` unfolding parameter) "
                             "cannot contain time functions cos/sin(omega*t): the phase "
                             "condition needs time-shift invariance", source=system.source,
                             line=system.equation_line(timed) if timed else None,
                             where=f"equation {timed!r}" if timed else None)
        # the free unknown is constant (all its harmonics but the mean vanish); the mean row is
        # replaced by the phase condition s1(first unknown) = 0
        natural.append((free, free, sp.Symbol(free + "'")))
        differential.append(False)
    for name in parser.cyclic:       # y = cyclic_sum(x, N): residual y (the sum: see hbm)
        variables.append(name)
        natural.append((name, name, parser.sym[name]))
        differential.append(False)
    defined = []
    for name, text in (system.definitions or {}).items():
        if name not in variables:
            raise InputError(f"`definitions` names {name!r}, which is not an unknown",
                             source=system.source, line=system.lines.get(f"definitions.{name}"))
        parser.definition_of = name
        try:
            expr = parser.expr(name, text)
            anchor = parser.definition_anchor(name, expr) if name in parser.rate_vars else None
        finally:
            parser.definition_of = None
        defined.append(Auxiliary(name, expr, sp.Integer(0), "definition", anchor=anchor,
                                 source=system.source,
                                 line=system.lines.get(f"definitions.{name}") or None,
                                 where=f"definition of {name!r}"))
    recaster = Recaster(unknowns=[parser.sym[v] for v in variables] + [parser.params[parameter]]
                        + [parser.sym[v + "'"] for v in variables],
                        known=parser.trig_syms, taken=[*variables, *system.parameters],
                        error=lambda msg: InputError(msg), lam=parser.params[parameter])
    for var, _, r in natural:
        if not system.recast:
            parser.strict(var, r)
            residuals.append(sp.expand(r))
            continue
        recaster.origin = (system.source, system.equation_line(var), f"equation {var!r}")
        try:
            residuals.append(recaster.recast(r))
        except InputError as exc:
            raise parser.error(var, exc.message) from None
    for aux in recaster.aux:
        variables.append(aux.name)
        parser.sym[aux.name] = recaster.symbols[aux.name]
        parser.sym[aux.name + "'"] = sp.Symbol(aux.name + "'")
        residuals.append(aux.relation)
        differential.append(False)
    variables = tuple(variables)
    forms = ["phase" if free and name == free else
             "rate" if name in parser.rate_vars else ("differential" if d else "algebraic")
             for (_, name, _), d in zip(natural, differential)]
    forms += ["rate" if a.anchor is not None else "algebraic" for a in recaster.aux]
    used = set().union(*(r.free_symbols for r in residuals))
    derivatives = tuple(i for i, v in enumerate(variables) if parser.sym[v + "'"] in used)
    derivs = tuple(variables[i] + "'" for i in derivatives)
    signals = ("1", *variables, *derivs, parameter)
    sig_sym = [parser.sym[s] for s in signals[1:]]
    terms = []
    incidence = np.zeros((len(variables), len(variables)), dtype=bool)
    owners = [v for v, _, _ in natural] + [a.name for a in recaster.aux]
    for i, (var, r) in enumerate(zip(owners, residuals)):
        terms.extend(parser.terms(i, var, r, sig_sym, signals))
    cyclic = tuple((variables.index(y), variables.index(x), N)
                   for y, (x, N) in parser.cyclic.items())
    for row, col, _ in cyclic:
        incidence[row, col] = True
    for t in terms:
        for f in t.factors:
            if 1 <= f <= len(variables):
                incidence[t.equation, f - 1] = True
            elif len(variables) < f < len(signals) - 1:
                j = variables.index(derivs[f - len(variables) - 1][:-1])
                incidence[t.equation, j] = True
    _check_structure(system, variables, incidence)
    fixed = sorted(s for s in parser.used_params if s not in (parameter, free))
    qs = QuadraticSystem(variables=variables, differential=tuple(differential),
                         parameter=parameter, period=system.period, signals=signals,
                         terms=tuple(terms), parameters=dict(system.parameters),
                         param_symbols=tuple(sp.Symbol(p) for p in fixed),
                         auxiliaries=tuple(recaster.aux), derivatives=derivatives,
                         definitions=tuple(defined), forms=tuple(forms),
                         natural=tuple(v for v in variables if not v.startswith("aux_")),
                         phase=(variables.index(free), 0) if free and not constant else None,
                         cyclic=cyclic, source=system.source, lines=_equation_lines(system))
    qs.coefficients()  # fail now, naming the term, if a coefficient is not finite
    return qs


def _equation_lines(system: System) -> dict[str, int]:
    """The YAML line of the equation of each unknown (a velocity x_dot: that of x)."""
    out = {}
    for var in system.equations:
        line = system.equation_line(var)
        if line:
            out[var] = out[var + "_dot"] = line
    return out


def _equation_order(system: System, var: str) -> int:
    """0 for ``0 = ...``, 1 for ``x' = ...``, 2 for ``x'' = ...`` (errors are reported later)."""
    lhs = system.equations[var].partition("=")[0].strip()
    m = re.fullmatch(r"([A-Za-z_]\w*)\s*('+)", lhs)
    return len(m.group(2)) if m and m.group(1) == var and len(m.group(2)) <= 2 else 0


def natural_parser(system: System, exact: bool = False):
    """(parser, names) for the natural equations, without recast: names are the unknowns with
    the velocity ``x_dot`` after each second-order unknown.  Used by the time integrator and
    :func:`anm.natural.natural_rhs`.  The names and the `definitions` are checked here as by
    :func:`build` (errors name their file and line)."""
    orders = {v: _equation_order(system, v) for v in system.equations}
    _check_names(system, orders)
    names = []
    for v in system.equations:
        names.append(v)
        if orders[v] == 2:
            names.append(v + "_dot")
    if not system.parameters:
        raise InputError("the system has no parameters: time integration needs `omega`, the "
                         "frequency of the periodic solution, among them",
                         source=system.source, line=system.lines.get("parameters") or None)
    parameter = system.continuation.parameter if system.continuation else "omega"
    if parameter not in system.parameters:
        parameter = next(iter(system.parameters))
    parser = _Parser(system, parameter, names, orders, exact=exact)
    parser.time_domain = True
    free = "omega" if system.autonomous else system.free
    for name, text in (system.definitions or {}).items():   # refused here, by their lines
        if name not in names and name != free:
            raise InputError(f"`definitions` names {name!r}, which is not an unknown",
                             source=system.source, line=system.lines.get(f"definitions.{name}"))
        parser.definition_of = name
        try:
            parser.expr(name, text)
        finally:
            parser.definition_of = None
    return parser, names


def _check_names(system: System, orders) -> None:
    """The names of the unknowns and parameters: ASCII identifiers, not reserved, and no
    velocity x_dot of a second-order unknown already a user name."""
    for name in (*system.parameters, *system.equations):
        kind = "unknown" if name in system.equations else "parameter"
        line = system.equation_line(name) if kind == "unknown" else \
            system.lines.get(f"parameters.{name}")
        where = None if line else f"{kind} {name!r}"
        if not name.isascii():
            raise InputError(f"the {kind} name {name!r} is not an ASCII identifier: names are "
                             "ASCII letters, digits and _ (unicode letters, Greek ones "
                             f"included, are not allowed): rename it{_ascii_hint(name)}",
                             source=system.source, line=line, where=where)
        if keyword.iskeyword(name) or name in _FUNCS or name in _CONSTANTS or name in _SMOOTH \
                or name in _NONSMOOTH or name == "cyclic_sum" or "__cyclic" in name \
                or name.endswith(_RATE):
            raise InputError(f"{name!r} is a reserved word (Python keyword, function, constant "
                             "or an internal name): rename it", source=system.source, line=line,
                             where=where)
    for var in system.equations:
        dot = var + "_dot"
        if orders[var] == 2 and (dot in system.equations or dot in system.parameters):
            raise InputError(f"the second-order equation of {var!r} introduces its velocity "
                             f"{dot!r}, but {dot!r} is already a user name: rename it or "
                             f"write the first-order form yourself",
                             source=system.source, line=system.equation_line(var),
                             where=None if system.equation_line(var) else f"equation {var!r}")


def _check_structure(system: System, variables, incidence):
    """Each unknown must be determined by an equation it appears in (a perfect matching)."""
    for j, var in enumerate(variables):
        if not incidence[:, j].any():
            raise InputError(f"unknown {var!r} does not appear in any equation, so nothing "
                             "determines it: use it in the equations or remove it",
                             source=system.source, line=system.equation_line(var),
                             where=None if system.equation_line(var) else f"unknown {var!r}")
    for i, var in enumerate(variables):
        if not incidence[i].any():
            raise InputError(f"the equation of {var!r} contains no unknown (it is a constant "
                             "condition): it cannot determine anything", source=system.source,
                             line=system.equation_line(var),
                             where=None if system.equation_line(var) else f"equation {var!r}")
    match = maximum_bipartite_matching(csr_matrix(incidence.astype(np.int8)), perm_type="column")
    unmatched = [variables[i] for i in np.flatnonzero(match < 0)]
    if unmatched:
        line = next((system.equation_line(v) for v in unmatched if system.equation_line(v)),
                    None)
        raise InputError(f"the equations of {', '.join(map(repr, unmatched))} cannot determine "
                         "all unknowns: some unknowns appear in too few equations (structurally "
                         "singular system); check which unknown each algebraic equation fixes",
                         source=system.source, line=line)


class _Parser:
    """Converts equation text to sympy, checking every construct on the way."""

    def __init__(self, system: System, parameter: str, variables=None, orders=None,
                 exact=False):
        self.system = system
        self.exact = exact
        self.time_domain = False     # set by natural_parser: no harmonic-only operators
        self.rhs: dict[str, sp.Expr] = {}   # natural right side of each differential unknown
        self.parameter = parameter
        self.variables = list(variables if variables is not None else system.equations)
        self.orders = dict(orders or {})
        self.sym = {v: sp.Symbol(v) for v in self.variables}
        self.sym.update({v + "'": sp.Symbol(v + "'") for v in self.variables})
        self.params = {p: sp.Symbol(p) for p in system.parameters}
        self.sym[parameter] = self.params[parameter]
        self.t = sp.Symbol("t")
        self.used_params: set[str] = set()
        self.unknown_syms = {self.sym[v] for v in self.variables} | {self.params[parameter]}
        self.trig_syms: dict[sp.Symbol, tuple[str, int]] = {}
        self.rate_vars: set[str] = set()
        #: cyclic sums met: internal unknown name -> (summed unknown, N)
        self.cyclic: dict[str, tuple[str, int]] = {}
        #: the unknown whose `definitions` entry is being read (its errors name that line)
        self.definition_of: str | None = None
        self._depth = 0              # of the expression node being read (see `node`)

    # -- errors --------------------------------------------------------------------------

    def error(self, var, msg) -> InputError:
        if var == self.definition_of:
            return InputError(msg, source=self.system.source,
                              line=self.system.lines.get(f"definitions.{var}") or None,
                              where=f"definition of {var!r}")
        line = self.system.equation_line(var)
        return InputError(msg, source=self.system.source, line=line,
                          where=f"equation {var!r}")

    # -- equations -----------------------------------------------------------------------

    def equation(self, var: str, text: str) -> list[tuple[str, sp.Expr, bool]]:
        """Residuals (name, residual, differential?) of one equation: one, or two for x''."""
        if len(text) > _MAX_LEN:
            raise self.error(var, f"the equation has {len(text)} characters, above the limit of "
                             f"{_MAX_LEN}: split it with auxiliary unknowns (\"0 = u - ...\")")
        lhs, sep, rhs = text.partition("=")
        if not sep:
            raise self.error(var, f"{text!r} has no '=': write \"{var}' = ...\" (differential) "
                             "or \"0 = ...\" (algebraic)")
        if rhs.startswith("="):
            raise self.error(var, "use a single '=' between the two sides")
        lhs = lhs.strip()
        rhs = self._velocities(var, rhs)
        m = re.fullmatch(r"([A-Za-z_]\w*)\s*('+)", lhs)
        if m:
            name, primes = m.group(1), m.group(2)
            if len(primes) > 2:
                raise self.error(var, f"derivatives above the second ({name}{primes}) are not "
                                 f"supported: write a first-order system")
            if name != var:
                if name in self.system.equations:
                    hint = f"the equation of {name!r} is listed under {var!r}"
                else:
                    hint = f"{name!r} is not an unknown"
                raise self.error(var, f"the left side is {name}{primes} but the equation is "
                                 f"listed under {var!r} ({hint}): each unknown needs its own "
                                 f"equation, \"{var}' = ...\" or \"0 = ...\"")
            f = self.expr(var, rhs)
            rates = {self.sym[v + "'"] for v in self.variables} & f.free_symbols
            if rates:
                return [(var, self.rate_relation(var, primes, f), True)]
            lam = self.params[self.parameter]
            omega = lam if self.parameter == "omega" else self._omega(var)
            d = omega / self.system.period
            if len(primes) == 2:
                dot = var + "_dot"
                self.rhs[var], self.rhs[dot] = self.sym[dot], f
                return [(var, d * self.sym[var + "'"] - self.sym[dot], True),
                        (dot, d * self.sym[dot + "'"] - f, True)]
            self.rhs[var] = f
            return [(var, d * self.sym[var + "'"] - f, True)]
        try:
            zero = float(lhs)
        except ValueError:
            zero = None
        if zero != 0.0:
            if not lhs.isascii():
                raise self.error(var, f"the left side {lhs!r} is not ASCII: names are ASCII "
                                 "letters, digits and _ (unicode letters are not allowed)")
            raise self.error(var, f"the left side must be \"{var}'\" (differential equation), "
                             f"\"{var}''\" (second order) or \"0\" (algebraic equation), got "
                             f"{lhs!r}")
        return [(var, self.expr(var, rhs), False)]

    def rate_relation(self, var, primes, f):
        """z' = f with rates in f (every term with exactly one rate factor): a relation between
        rates, balanced in tau without the omega factor; its constant is fixed by the anchor
        z(0) = definition(z) at tau = 0 (the `definitions` entry of z)."""
        if len(primes) != 1:
            raise self.error(var, "rates (y') may appear only in a first-order equation z' = ...")
        rate_syms = {self.sym[v + "'"] for v in self.variables}
        for term in sp.Add.make_args(sp.expand(f)):
            n = sum(int(p) for b, p in term.as_powers_dict().items() if b in rate_syms)
            if n != 1:
                raise self.error(var, f"in a relation between rates every term must contain "
                                 f"exactly one rate (y'); the term {term} has {n}")
        if var not in (self.system.definitions or {}):
            raise self.error(var, f"the relation between rates {var}' = ... fixes {var} only up "
                             "to a constant: give its explicit definition, e.g. "
                             f"definitions: {{{var}: \"exp(x)\"}}, whose value at t = 0 "
                             "anchors it")
        self.rate_vars.add(var)
        return self.sym[var + "'"] - f

    def definition_anchor(self, var, expr):
        """(function, argument, exponent) of a definition f(B), B an unknown."""
        fn = matching(expr)
        if fn is not None and expr.args[0].is_Symbol and str(expr.args[0]) in self.variables:
            return (fn.name, str(expr.args[0]), None)
        if expr.is_Pow and expr.base.is_Symbol and str(expr.base) in self.variables and \
                expr.exp.is_number:
            return ("pow", str(expr.base), float(expr.exp))
        names = ", ".join(f.name for f in REGISTRY if f.sympy is not None)
        raise self.error(var, f"the definition {expr} of an unknown with a relation between "
                         f"rates must be one of {names} of one unknown, or a real power of "
                         "one unknown")

    def strict(self, var, r):
        """With ``recast: false``: reject what only the recast could make quadratic."""
        off = " (automatic recast is off: set `recast: true`, or introduce the auxiliary yourself)"
        for e in sp.preorder_traversal(r):
            if e.is_Pow and (self._depends(e.base) or self._timed(e.base)) and \
                    not (e.exp.is_Integer and e.exp >= 0):
                if e.exp.is_Integer:
                    raise self.error(var, f"{e} divides by an expression of the unknowns or of "
                                     "time; the quadratic form has no division: introduce an "
                                     "auxiliary unknown w with \"0 = w*(...) - 1\" and multiply "
                                     "by w" + off)
                raise self.error(var, f"{e}: only non-negative integer powers of unknowns are "
                                 "quadratic; introduce an auxiliary unknown y with "
                                 "\"0 = y*y - (...)\"" + off)

    def _velocities(self, var, rhs: str) -> str:
        """In a right side, y' of a second-order unknown y is its velocity y_dot; any other
        y' is a rate (allowed only in a relation between rates, see `equation`)."""
        def sub(m):
            name = m.group(1)
            if self.orders.get(name) == 2:
                return name + "_dot"
            if name in self.variables:
                return name + _RATE
            raise self.error(var, f"{name}' is the derivative of {name!r}, which is not an "
                             "unknown")
        rhs = re.sub(r"\b([A-Za-z_]\w*)\s*'(?!')", sub, rhs)
        if "'" in rhs:
            raise self.error(var, "a derivative (') may only stand on the left side, as "
                             f"\"{var}' = ...\"")
        return rhs

    def _omega(self, var):
        if "omega" not in self.params:
            raise self.error(var, "`omega` (the angular frequency of the periodic solution) is "
                             "not among the parameters: add it, e.g. parameters: {omega: 1.0}")
        self.used_params.add("omega")
        return self.params["omega"]

    # -- expressions ---------------------------------------------------------------------

    def expr(self, var: str, text: str) -> sp.Expr:
        text = text.strip()
        if not text:
            raise self.error(var, "the right side is empty")
        if len(text) > _MAX_LEN:
            raise self.error(var, f"the expression has {len(text)} characters, above the limit "
                             f"of {_MAX_LEN}: split it with auxiliary unknowns")
        if not text.isascii():
            k, ch = next((k, ch) for k, ch in enumerate(text) if not ch.isascii())
            raise self.error(var, f"the character {ch!r} ({_char_name(ch)}) at column {k + 1} of "
                             f"{_short(text)} is not allowed: equations are ASCII (names are "
                             "ASCII letters, digits and _; operators + - * / **)")
        try:
            tree = ast.parse(text, mode="eval")
            e = self.node(var, tree.body)
        except InputError:
            raise
        except SyntaxError as exc:
            col = f" at column {exc.offset}" if exc.offset else ""
            raise self.error(var, f"cannot parse {_short(text)}{col}: {exc.msg}") from None
        except (RecursionError, MemoryError):
            # a sum of thousands of terms is nested that deep in Python's syntax tree: parse
            # its top-level terms one by one
            e = self._long_sum(var, text)
        except ValueError as exc:
            raise self.error(var, f"cannot parse {_short(text)}: {exc}") from None
        if e.has(sp.zoo, sp.nan, sp.oo, -sp.oo):
            raise self.error(var, f"{_short(text)} evaluates to an infinite or undefined value "
                             "(division by zero?)")
        terms, degree = _expanded_size(e, self.unknown_syms)
        if terms > _MAX_TERMS:
            raise self.error(var, f"{_short(text)} expands into {_count(terms)} terms, above the "
                             f"limit of {_MAX_TERMS}: give the factors that multiply out (sums "
                             "raised to powers, products of sums) auxiliary unknowns")
        if terms * max(degree, 1) > _MAX_WORK:
            raise self.error(var, f"{_short(text)} expands into {_count(terms)} terms of degree "
                             f"up to {degree} in the unknowns, above the limit of {_MAX_WORK} "
                             "for terms times degree: give the factors that multiply out "
                             "auxiliary unknowns, or lower the powers")
        return e

    def _long_sum(self, var, text) -> sp.Expr:
        """A sum too long for Python's parser as one tree, term by term (its top-level + and
        -); anything else that deep is refused as nested too deeply."""
        parts = _top_level_terms(text)
        if len(parts) < 2:
            raise self.error(var, f"{_short(text)} is nested too deeply to parse (the limit is "
                             f"{_MAX_DEPTH} levels of parentheses, powers, calls and signs): "
                             "split it with auxiliary unknowns or parameters")
        out = []
        for sign, start, chunk in parts:
            try:
                tree = ast.parse(chunk, mode="eval")
                e = self.node(var, tree.body)
            except InputError:
                raise
            except SyntaxError as exc:
                col = f" at column {start + exc.offset}" if exc.offset else ""
                raise self.error(var, f"cannot parse {_short(text)}{col}: {exc.msg}") from None
            except (RecursionError, MemoryError):
                raise self.error(var, f"the term {_short(chunk)} at column {start + 1} is "
                                 f"nested too deeply to parse (the limit is {_MAX_DEPTH} levels "
                                 "of parentheses, powers, calls and signs): split it with "
                                 "auxiliary unknowns or parameters") from None
            out.append(-e if sign == "-" else e)
        return sp.Add(*out)

    def node(self, var, n) -> sp.Expr:
        self._depth += 1
        try:
            if self._depth > _MAX_DEPTH:
                raise self.error(var, f"the expression is nested more than {_MAX_DEPTH} levels "
                                 "deep (parentheses, powers, function calls, signs): split it "
                                 "with auxiliary unknowns or parameters")
            return self._node(var, n)
        finally:
            self._depth -= 1

    def _node(self, var, n) -> sp.Expr:
        src = _Src(n)
        if isinstance(n, ast.Constant):
            if isinstance(n.value, bool) or not isinstance(n.value, (int, float)):
                raise self.error(var, f"{n.value!r} is not a number")
            if isinstance(n.value, float):
                if not math.isfinite(n.value):
                    raise self.error(var, f"{src} is not a finite number")
                return sp.Float(n.value, 17)
            if _huge_rational(sp.Integer(n.value)):
                if _float(n.value) is None:
                    raise self.error(var, f"the number {_show(sp.Integer(n.value))} is beyond "
                                     "the range of floating-point numbers (about 1.8e308)")
                return sp.Float(float(n.value), 17)
            return sp.Integer(n.value)
        if isinstance(n, ast.Name):
            return self.name(var, n.id)
        if isinstance(n, ast.UnaryOp) and isinstance(n.op, (ast.USub, ast.UAdd)):
            e = self.node(var, n.operand)
            return -e if isinstance(n.op, ast.USub) else e
        if isinstance(n, ast.BinOp):
            if isinstance(n.op, ast.BitXor):
                raise self.error(var, f"`^` in {src!r}: use ** for powers")
            if not isinstance(n.op, (ast.Add, ast.Sub, ast.Mult, ast.Div, ast.Pow)):
                raise self.error(var, f"operator in {src!r} is not supported (use + - * / **)")
            if isinstance(n.op, ast.Pow):
                return self.power(var, self.node(var, n.left), self.node(var, n.right), src)
            # a chain a + b - c + ... (or a*b/c*...) is one flat level, however long
            group = (ast.Add, ast.Sub) if isinstance(n.op, (ast.Add, ast.Sub)) else \
                (ast.Mult, ast.Div)
            chain = []
            while isinstance(n, ast.BinOp) and isinstance(n.op, group):
                chain.append((n.op, n.right, _Src(n)))
                n = n.left
            first = self.node(var, n)
            if group[0] is ast.Add:
                return sp.Add(first, *[self.node(var, r) if isinstance(op, ast.Add)
                                       else -self.node(var, r) for op, r, _ in reversed(chain)])
            out = first
            for op, r, where in reversed(chain):
                b = self.node(var, r)
                out = out * b if isinstance(op, ast.Mult) else self.divide(var, out, b, where)
                c, rest = out.as_coeff_Mul()
                if c.is_Number and _float(c) is None:
                    raise self.error(var, f"{where!r}: the number {_show(c)} is beyond the "
                                     "range of floating-point numbers (about 1.8e308)")
                if _huge_rational(c):
                    out = sp.Float(float(c), 17) * rest
            return out
        if isinstance(n, ast.Call):
            return self.call(var, n, src)
        what = {ast.Compare: "a comparison", ast.BoolOp: "a logical operator",
                ast.Attribute: "an attribute access", ast.Subscript: "an index",
                ast.IfExp: "a conditional"}.get(type(n), f"a {type(n).__name__} expression")
        raise self.error(var, f"{src!r} is {what}, which is not allowed in an equation "
                         "(only numbers, names, + - * / ** and functions)")

    def name(self, var, name) -> sp.Expr:
        if name in self.variables:
            return self.sym[name]
        if name.endswith(_RATE) and name[: -len(_RATE)] in self.variables:
            return self.sym[name[: -len(_RATE)] + "'"]
        if name in self.params:
            self.used_params.add(name)
            return self.params[name]
        if name == "t":
            return self.t
        if name in _CONSTANTS:
            return _CONSTANTS[name]
        if name in _FUNCS:
            raise self.error(var, f"{name!r} is a function: call it, e.g. {name}(x)")
        if name in _NONSMOOTH or name in _SMOOTH:
            raise self.error(var, f"{name!r} is a function: call it")
        known = [*self.system.equations, *self.params, "t", *_CONSTANTS]
        close = difflib.get_close_matches(name, known, n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise self.error(var, f"unknown name {name!r}{hint}: declare it under `parameters` or "
                         "give it an equation under `equations`")

    def _depends(self, e) -> set:
        """Unknowns (and the continuation parameter) that `e` depends on."""
        return e.free_symbols & self.unknown_syms

    def _timed(self, e) -> bool:
        return self.t in e.free_symbols or bool(e.free_symbols & set(self.trig_syms))

    def divide(self, var, a, b, src):
        if b == 0:
            raise self.error(var, f"{src!r} divides by zero")
        return a / b   # by unknowns or time functions: the recast introduces an inverse

    def power(self, var, a, b, src):
        if self._depends(b) or self._timed(b):
            raise self.error(var, f"the exponent in {src!r} depends on the unknowns or on time; "
                             "exponents must be constants")
        if b.is_number and abs(b) > 1000:
            raise self.error(var, f"the exponent in {src!r} is too large")
        if self._depends(a) or self._timed(a):
            if not b.is_number:
                b = self._evaluate(var, b, src)
            if b.is_Integer and b > _MAX_POWER:
                raise self.error(var, f"{src!r}: a power above {_MAX_POWER} of the unknowns or "
                                 "of time functions is not supported")
            if not b.is_Integer and not b.is_real:
                raise self.error(var, f"{src!r} is not a real power")
            return a ** b
        if a.is_number and b.is_number:
            try:
                val = float(a) ** float(b)
            except (OverflowError, ZeroDivisionError, TypeError):
                raise self.error(var, f"{src!r} cannot be evaluated") from None
            if isinstance(val, complex) or not math.isfinite(val):
                raise self.error(var, f"{src!r} is not a finite real number")
            exact = a ** b
            return sp.Float(val, 17) if _huge_rational(exact) else exact
        return a ** b

    def _evaluate(self, var, e, src):
        """A constant expression of parameters, as a number (exponents of unknowns)."""
        vals = {self.params[p]: v for p, v in self.system.parameters.items()}
        try:
            v = float(e.subs(vals))
        except (TypeError, ValueError):
            raise self.error(var, f"the exponent in {src!r} cannot be evaluated") from None
        for s in e.free_symbols:
            self.used_params.add(str(s))
        return sp.Integer(round(v)) if abs(v - round(v)) < 1e-12 else sp.Float(v, 17)

    def call(self, var, n, src):
        if not isinstance(n.func, ast.Name):
            raise self.error(var, f"{src!r}: only plain function calls such as cos(x) are allowed")
        fname = n.func.id
        if n.keywords:
            raise self.error(var, f"{src!r}: keyword arguments are not allowed")
        if fname in _SMOOTH:
            return self.smooth(var, fname, n, src)
        if fname == "cyclic_sum":
            return self.cyclic_sum(var, n, src)
        if fname not in _FUNCS and fname not in _NONSMOOTH:
            known = difflib.get_close_matches(fname, [*_FUNCS, *_SMOOTH, "cyclic_sum"], n=1)
            hint = f" (did you mean {known[0]!r}?)" if known else ""
            raise self.error(var, f"unknown function {fname!r}{hint}; allowed: "
                             f"{', '.join([*_FUNCS, *_SMOOTH, 'cyclic_sum'])}")
        args = [self.node(var, a) for a in n.args]
        dependent = any(self._depends(a) or self._timed(a) for a in args)
        if fname in _NONSMOOTH and (dependent or fname != "abs"):
            raise self.error(var, f"{fname}() is not smooth, so harmonic balance cannot treat it; "
                             f"use its smoothed form {_NONSMOOTH[fname]} with an explicit "
                             "regularisation parameter eta")
        if len(args) != 1:
            raise self.error(var, f"{fname}() takes exactly one argument, in {src!r}")
        arg = args[0]
        if self.t in arg.free_symbols:
            if fname in ("cos", "sin") and not (arg.free_symbols & set(self.trig_syms)):
                return self.trig(var, fname, arg, src)
            raise self.error(var, f"{src!r}: time may only appear as cos(k*omega*t + phase) or "
                             "sin(k*omega*t + phase)")
        if self._depends(arg) or self._timed(arg):
            if fname == "sqrt":
                return sp.sqrt(arg)
            return self.transcendental(var, fname, arg, src)
        if arg.is_number and _float(arg) is None:
            raise self.error(var, f"{src!r}: the argument {_show(arg)} is not a finite real "
                             "number")
        e = _FUNCS[fname](arg)
        if e.is_number and not e.is_real:
            raise self.error(var, f"{src!r} is not a real number")
        if e.is_number and _float(e) is None:
            raise self.error(var, f"{src!r} overflows: its value is beyond the range of "
                             "floating-point numbers (about 1.8e308)")
        return e

    def transcendental(self, var, fname, arg, src):
        """A function of the unknowns (or of time): kept symbolic for the recast."""
        if fname == "abs":
            raise self.error(var, f"{src!r}: abs() is not smooth; use smooth_abs(x, eta)")
        return _FUNCS[fname](arg)

    def cyclic_sum(self, var, n, src):
        """cyclic_sum(x, N) = sum_{k=0}^{N-1} x(t - k T/N), T the solution's period: the sum of
        N identical subsystems running 1/N of a period apart (the pistons of a pump, the blades
        of a rotor), of which only one is modelled.  Linear: harmonic k of the sum is N times
        harmonic k of x where k is a multiple of N, else 0.  It has no time-domain form (the
        shifted copies are not states), so time integration needs the full model."""
        if self.time_domain:
            raise self.error(var, f"{src!r}: a cyclic sum couples shifted copies of the periodic "
                             "solution and has no time-domain form; integrate the full model "
                             "(all N copies written out) instead")
        if len(n.args) != 2 or not isinstance(n.args[0], ast.Name) or \
                n.args[0].id not in self.variables:
            raise self.error(var, f"{src!r}: write cyclic_sum(x, N) with x an unknown and N a "
                             "positive integer (for an expression, give it an unknown first)")
        x = n.args[0].id
        N = self.node(var, n.args[1]).subs(
            {self.params[p]: v for p, v in self.system.parameters.items()})
        if not (N.is_number and N == int(N) and int(N) >= 1):
            raise self.error(var, f"{src!r}: the number of copies N must be a positive integer")
        N = int(N)
        name = f"{x}__cyclic{N}"
        if name not in self.sym:
            self.sym[name] = sp.Symbol(name)
            self.sym[name + "'"] = sp.Symbol(name + "'")
            self.unknown_syms.add(self.sym[name])
        self.cyclic[name] = (x, N)
        return self.sym[name]

    def smooth(self, var, fname, n, src):
        """Smoothed non-smooth functions, with an explicit regularisation parameter."""
        arity = {"smooth_abs": 2, "smooth_sign": 2, "smooth_max": 3, "smooth_min": 3,
                 "deadzone": 3}[fname]
        if len(n.args) != arity:
            sig = {"smooth_abs": "smooth_abs(x, eta)", "smooth_sign": "smooth_sign(x, eta)",
                   "smooth_max": "smooth_max(x, y, eta)", "smooth_min": "smooth_min(x, y, eta)",
                   "deadzone": "deadzone(x, half_gap, eta)"}[fname]
            raise self.error(var, f"{src!r}: {fname} takes {arity} arguments, {sig}")
        args = [self.node(var, a) for a in n.args]
        consts = args[1:] if fname in ("smooth_abs", "smooth_sign", "deadzone") else args[2:]
        for c in consts:
            if self._depends(c) or self._timed(c):
                raise self.error(var, f"{src!r}: the regularisation parameter (and the half gap "
                                 "of deadzone) must be constants, not unknowns or time functions")
        self._check_smooth_constants(var, fname, consts, src)
        return _smooth_expr(fname, args, exact=self.exact)

    def _check_smooth_constants(self, var, fname, consts, src):
        """The constants of a smoothed form in their ranges, with the parameters' values:
        the half gap h of deadzone(x, h, eta) (the dead zone is -h < x < h) and every
        smoothing eta must be positive (eta = 0 is the non-smooth form itself, which harmonic
        balance cannot treat; a negative eta is a sign slip), eta small or large enough that
        eta**2 is a normal float."""
        sig = {"deadzone": "deadzone(x, half_gap, eta)", "smooth_abs": "smooth_abs(x, eta)",
               "smooth_sign": "smooth_sign(x, eta)", "smooth_max": "smooth_max(x, y, eta)",
               "smooth_min": "smooth_min(x, y, eta)"}[fname]
        names = ["half_gap", "eta"] if fname == "deadzone" else ["eta"]
        vals = {self.params[p]: v for p, v in self.system.parameters.items()}
        for c, what in zip(consts, names):
            v = _float(c.xreplace(vals))
            given = f"{src!r}: the {what} of {sig}"
            if v is None:
                raise self.error(var, f"{given} is not a finite real number ({_show(c)})")
            if what == "half_gap" and not v > 0:
                raise self.error(var, f"{given} must be positive (half_gap > 0: x is inside "
                                 f"the dead zone for -half_gap < x < half_gap), got {v:g}")
            if what == "eta" and not 1e-150 <= v <= 1e150:
                raise self.error(var, f"{given} must be positive, from 1e-150 to 1e150 (eta > 0 "
                                 "smooths the corner; eta = 0 is the non-smooth form, which "
                                 f"harmonic balance cannot treat), got {v:g}")

    def trig(self, var, fname, arg, src):
        """cos/sin(k*omega*t + phase): a known periodic signal; with a second base frequency
        omega2 (``quasi_periodic``), cos/sin(k1*omega*t + k2*omega2*t + phase), written with
        the known signals cos#m, sin#m of tau and cos2#m, sin2#m of theta2 = omega2 t."""
        a = sp.diff(arg, self.t)
        if self.t in a.free_symbols:
            raise self.error(var, f"{src!r}: the argument must be linear in t, k*omega*t + phase")
        phase = sp.expand(arg - a * self.t)
        qp = self.system.quasi_periodic
        m2 = 0
        if qp is not None:
            w2 = self.params[qp.frequency]
            k2 = sp.expand(sp.diff(a, w2))
            if k2 != 0:
                if qp.free:
                    raise self.error(var, f"{src!r}: the free second frequency {qp.frequency} is "
                                     "solved for and cannot be a forcing frequency; a forced "
                                     "second frequency has `free: false`")
                if not k2.is_number or abs(float(k2) - round(float(k2))) > 1e-9:
                    raise self.error(var, f"{src!r}: the multiple of the second frequency "
                                     f"{qp.frequency} must be an integer, got {k2}")
                m2 = int(round(float(k2)))
                a = sp.expand(a - k2 * w2)
                self.used_params.add(qp.frequency)
            if a == 0:
                if self._depends(phase) or self._timed(phase):
                    raise self.error(var, f"{src!r}: the phase must not depend on the unknowns "
                                     "or the continuation parameter")
                self.used_params.update(str(x) for x in phase.free_symbols)
                return self._second(fname, self._trig_of(fname, 0, phase), m2)
        m1 = self._harmonic(var, a, phase, src)
        return self._second(fname, self._trig_of(fname, m1, phase), m2)

    def _trig_of(self, fname, m, phase):
        """(cos, sin) of (m tau + phase), or just the wanted one when there is no second
        frequency to combine with (returned as a pair either way)."""
        if m == 0:
            return sp.cos(phase), sp.sin(phase)
        sign = 1 if m > 0 else -1
        c, s = self._trig_sym("cos", abs(m)), self._trig_sym("sin", abs(m))
        # cos(m tau + p) = cos p cos m tau - sin p sin m tau; sin(m tau + p) = sin p cos + cos p sin
        return (sp.cos(phase) * c - sign * sp.sin(phase) * s,
                sp.sin(phase) * c + sign * sp.cos(phase) * s)

    def _second(self, fname, first, m2):
        """cos/sin(A + m2 theta2) from (cos A, sin A)."""
        cA, sA = first
        if m2 == 0:
            return cA if fname == "cos" else sA
        sign = 1 if m2 > 0 else -1
        c, s = self._trig_sym("cos2", abs(m2)), self._trig_sym("sin2", abs(m2))
        if fname == "cos":
            return cA * c - sign * sA * s
        return sA * c + sign * cA * s

    def _harmonic(self, var, a, phase, src) -> int:
        """The harmonic m of omega/period of the frequency `a` (checked: an integer)."""
        if self._depends(phase) or self._timed(phase):
            raise self.error(var, f"{src!r}: the phase must not depend on the unknowns or the "
                             "continuation parameter")
        omega = self.params.get("omega")
        if omega is None:
            self._omega(var)
        k_expr = sp.cancel(a / omega)
        if omega in k_expr.free_symbols or self._depends(k_expr) or self._timed(k_expr):
            second = ("" if self.system.quasi_periodic else " (a second frequency unrelated to "
                      "omega: declare it, quasi_periodic: {frequency: NAME})")
            raise self.error(var, f"{src!r}: the frequency must be an integer multiple of omega, "
                             f"written k*omega with k a number or an integer parameter{second}")
        vals = {self.params[p]: v for p, v in self.system.parameters.items()}
        try:
            k = float(k_expr.subs(vals))
        except (TypeError, ValueError):
            raise self.error(var, f"{src!r}: cannot evaluate the harmonic multiple") from None
        m = k * self.system.period
        if math.isfinite(m) and abs(m) > _MAX_HARMONIC:
            per = f" (k = {k:g} times the period {self.system.period})" \
                if self.system.period != 1 else ""
            raise self.error(var, f"{src!r}: the harmonic multiple {m:g}{per} is above "
                             f"{_MAX_HARMONIC}; such a fast function cannot be balanced")
        if not math.isfinite(m) or abs(m - round(m)) > 1e-9 * max(1.0, abs(m)) or \
                (round(m) == 0 and m != 0):
            per = f" times the period {self.system.period}" if self.system.period != 1 else ""
            raise self.error(var, f"{src!r}: the harmonic multiple k = {k:g}{per} is not an "
                             "integer; the time functions must be periodic with the solution "
                             "(use cos(k*omega*t) with integer k, or set `period`)")
        for s in k_expr.free_symbols:
            self.used_params.add(str(s))
        for s in phase.free_symbols:
            self.used_params.add(str(s))
        return int(round(m))

    def _trig_sym(self, kind, m):
        s = sp.Symbol(f"{kind}#{m}")
        self.trig_syms[s] = (kind, m)
        return s

    # -- terms ---------------------------------------------------------------------------

    def terms(self, i, var, r, sig_sym, signals) -> list[Term]:
        if self.t in r.free_symbols:
            raise self.error(var, "time t appears outside cos(k*omega*t)/sin(k*omega*t)")
        trig_syms = sorted(self.trig_syms, key=str)
        pairs = monomials(sp.expand(r), [*sig_sym, *trig_syms])
        if isinstance(pairs, sp.Expr):
            raise self.error(var, f"the equation is not polynomial in the unknowns: "
                             f"{_show(pairs)} contains an unknown")
        out = []
        nsig = len(sig_sym)
        for monom, coeff in pairs:
            if coeff == 0:
                continue
            sig_pows, trig_pows = monom[:nsig], monom[nsig:]
            factors = [j + 1 for j, p in enumerate(sig_pows) for _ in range(p)]
            if len(factors) > 2:
                names = [signals[f] for f in factors]
                term = "*".join(names)
                aux = f"{names[0]}_{names[1]}".replace("'", "_dot")
                raise self.error(var, f"the term {sp.sstr(coeff)}*{term} is "
                                 f"{_degree_name(len(factors))} in the unknowns and the "
                                 "continuation parameter; the quadratic form allows degree 2 at "
                                 f"most: introduce an auxiliary unknown, e.g. {aux}: \"0 = {aux} "
                                 f"- {names[0]}*{names[1]}\", and write the term with it "
                                 "(automatic recast is off: set `recast: true` to let anm do it)")
            if coeff.free_symbols & ({self.t} | self.unknown_syms):
                raise self.error(var, f"the term with coefficient {coeff} is not polynomial in the "
                                 "unknowns")
            factors = tuple(([ONE, ONE] + factors)[-2:])
            trig = tuple((self.trig_syms[s][0], self.trig_syms[s][1], int(p))
                         for s, p in zip(trig_syms, trig_pows) if p)
            out.append(Term(i, factors, trig, coeff))
        return out


def _ascii_hint(name: str) -> str:
    """' (e.g. 'xi')' for a name of letters with Unicode names (GREEK SMALL LETTER XI), else ''."""
    import unicodedata

    out = []
    for ch in name:
        if ch.isascii():
            out.append(ch)
            continue
        words = unicodedata.name(ch, "").split()
        if "LETTER" not in words or words.index("LETTER") + 1 >= len(words):
            return ""
        w = words[words.index("LETTER") + 1].lower()
        out.append(w.capitalize() if "CAPITAL" in words else w)
    guess = "".join(out)
    return f" (e.g. {guess!r})" if guess.isascii() and guess.isidentifier() else ""


def _huge_rational(c) -> bool:
    """An exact number beyond 64-bit integers (numerator or denominator): kept as a float, as
    the computation goes on in floats anyway (JAX refuses such a Python integer)."""
    return bool(getattr(c, "is_Rational", False)) and (abs(c.p) >= 2**63 or c.q >= 2**63)


def _float(e) -> float | None:
    """A sympy number as a finite float, else None (complex, infinite, beyond the float range)."""
    try:
        v = float(e)
    except (TypeError, ValueError, OverflowError, ZeroDivisionError, RecursionError):
        return None
    return v if math.isfinite(v) else None


def _short(text: str, n: int = 80) -> str:
    return repr(text) if len(text) <= n else repr(text[:n]) + f"... ({len(text)} characters)"


class _Src:
    """The source text of a syntax-tree node for messages, unparsed only when one needs it (at
    every node of a long expression it made the parse quadratic in its length)."""

    __slots__ = ("node",)

    def __init__(self, node):
        self.node = node

    def text(self) -> str:
        try:
            return ast.unparse(self.node)
        except (RecursionError, ValueError):
            return "the expression"

    def __str__(self) -> str:
        t = self.text()
        return t if len(t) <= 80 else t[:80] + f"... ({len(t)} characters)"

    def __repr__(self) -> str:
        return _short(self.text())


def _show(e, n: int = 80) -> str:
    """A sympy expression for a message, at most about `n` characters (sympy's own printing of
    a number of thousands of digits fails)."""
    try:
        text = sp.sstr(e)
    except (ValueError, RecursionError):
        return "a number too large to print"
    return text if len(text) <= n else text[:n] + f"... ({len(text)} characters)"


def _char_name(ch: str) -> str:
    import unicodedata

    return f"U+{ord(ch):04X}" + (f" {unicodedata.name(ch)}" if unicodedata.name(ch, "") else "")


def _count(n: int) -> str:
    return f"more than {_SIZE_CAP}" if n >= _SIZE_CAP else f"up to {n}"


_SIZE_CAP = 10**9


def _expanded_size(e, gens) -> tuple[int, int]:
    """Upper bounds of the number of terms and of the degree in `gens` of `e` once expanded,
    from its tree (without expanding it).  A function or a non-integer or negative power is one
    factor (the recast gives it an auxiliary); its argument, expanded on its own, counts apart."""
    memo: dict = {}
    apart = [0]

    def size(x):
        if x in memo:
            return memo[x]
        if x.is_Atom:
            r = (1, int(x in gens))
        elif x.is_Add or x.is_Mul:
            parts = [size(a) for a in x.args]
            if x.is_Add:
                r = (min(_SIZE_CAP, sum(t for t, _ in parts)), max(d for _, d in parts))
            else:
                t = 1
                for ti, _ in parts:
                    t = min(_SIZE_CAP, t * ti)
                r = (t, sum(d for _, d in parts))
        elif x.is_Pow and x.exp.is_Integer and x.exp > 0:
            tb, db = size(x.base)
            p = int(x.exp)
            # at most C(tb + p - 1, p) monomials: bounded through logarithms, never computed
            if tb <= 1:
                t = 1
            else:
                log_t = math.lgamma(tb + p) - math.lgamma(p + 1) - math.lgamma(tb)
                t = _SIZE_CAP if log_t > math.log(_SIZE_CAP) else round(math.exp(log_t))
            r = (t, db * p)
        else:
            for a in x.args:
                apart[0] = max(apart[0], size(a)[0])
            r = (1, int(bool(x.free_symbols & gens)))
        memo[x] = r
        return r

    t, d = size(e)
    return max(t, apart[0]), d


def _top_level_terms(text: str) -> list[tuple[str, int, str]]:
    """(sign, column, text) of the terms of `text` at its top-level binary + and - (none if
    it does not tokenize: the parser then says what is wrong)."""
    import io
    import tokenize

    try:
        tokens = list(tokenize.generate_tokens(io.StringIO(text).readline))
    except (tokenize.TokenError, SyntaxError):
        return []
    starts = [0] + [k + 1 for k, ch in enumerate(text) if ch == "\n"]
    skip = {tokenize.NL, tokenize.NEWLINE, tokenize.COMMENT, tokenize.ENDMARKER,
            tokenize.INDENT, tokenize.DEDENT}
    cuts, depth, prev = [], 0, None
    for tok in tokens:
        if tok.type in skip:
            continue
        if tok.type == tokenize.OP and tok.string in "([{":
            depth += 1
        elif tok.type == tokenize.OP and tok.string in ")]}":
            depth -= 1
        elif (tok.type == tokenize.OP and tok.string in ("+", "-") and depth == 0
              and prev is not None and (prev.type in (tokenize.NAME, tokenize.NUMBER)
                                        or prev.string in (")", "]", "}"))):
            cuts.append((starts[tok.start[0] - 1] + tok.start[1], tok.string))
        prev = tok
    out, sign, begin = [], "+", 0
    for at, op in [*cuts, (len(text), "+")]:
        chunk = text[begin:at]
        out.append((sign, begin + len(chunk) - len(chunk.lstrip()), chunk.strip()))
        sign, begin = op, at + 1
    return out


def _degree_name(d):
    return {3: "cubic", 4: "quartic"}.get(d, f"of degree {d}")


def trig_samples(trig: Sequence[tuple[str, int, int]], tau: np.ndarray) -> np.ndarray:
    """Samples of a known time function (a product of cos/sin powers) at the phases `tau`."""
    out = np.ones_like(tau)
    for kind, m, p in trig:
        if kind not in ("cos", "sin"):
            raise ValueError(f"{kind}#{m} is a function of the second frequency: balance the "
                             "system with anm.torus")
        out = out * (np.cos(m * tau) if kind == "cos" else np.sin(m * tau)) ** p
    return out
