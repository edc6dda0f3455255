"""Automatic quadratic recast: exactness of the auxiliaries, equal branches, transcendental
systems against periodic shooting of the natural equations, and its errors."""

import numpy as np
import pytest
import sympy as sp
from hypothesis import given, settings
from hypothesis import strategies as st

import anm
from anm import InputError
from reference import shooting as S

from conftest import SYSTEMS

# -- the auxiliaries are exact: property-based over expression shapes -------------------------

SHAPES = [
    "x**3", "x**2*y", "x**5", "x**3*y**2", "1/(1 + x**2)", "x/(2 + y)", "sqrt(1 + x**2)",
    "sqrt(1 + x**2)/(1 + y**2)", "(2 + x)**0.3", "(1 + x**2)**1.5", "(3 + x)**(1/3)",
    "(2 + y)**(-0.5)", "exp(x)", "exp(-x**2)", "log(2 + x**2)", "sin(x)", "cos(x)*sin(y)",
    "sin(x)*cos(y)", "tanh(x)", "tan(x/3)", "sinh(x) + cosh(y)", "exp(sin(x))",
    "sqrt(exp(x) + y**2)", "smooth_abs(x, 0.1)", "smooth_sign(y, 0.1)", "smooth_max(x, y, 0.1)",
    "smooth_min(x, y, 0.2)", "deadzone(x, 1, 0.05)", "x**4/(1 + exp(y))", "omega*x*y",
]


def _system(expr):
    return anm.System(
        name="shape", parameters={"omega": 1.3, "F": 0.2},
        equations={"x": "x' = y", "y": f"y' = -x + F*cos(omega*t) - ({expr})"},
        continuation={"parameter": "omega", "start": 0.5, "end": 1.5})


@pytest.fixture(scope="module")
def recast_shapes():
    out = {}
    for expr in SHAPES:
        qs = anm.build(_system(expr))
        nat = sp.sympify(expr.replace("smooth_", "_s_"), locals=_SMOOTH_LOCALS)
        out[expr] = (qs, nat)
    return out


_x, _y, _eta = sp.symbols("x y eta")
_SMOOTH_LOCALS = {
    "_s_abs": lambda x, e: sp.sqrt(x**2 + e**2),
    "_s_sign": lambda x, e: x / sp.sqrt(x**2 + e**2),
    "_s_max": lambda x, y, e: (x + y + sp.sqrt((x - y) ** 2 + e**2)) / 2,
    "_s_min": lambda x, y, e: (x + y - sp.sqrt((x - y) ** 2 + e**2)) / 2,
    "deadzone": lambda x, h, e: x + (sp.sqrt((x - h) ** 2 + 4 * e**2) - sp.sqrt((x + h) ** 2 + 4 * e**2)) / 2,
    "x": _x, "y": _y, "omega": sp.Symbol("omega"),
}


def test_at_least_fifteen_shapes_and_all_recast_quadratic(recast_shapes):
    assert len(SHAPES) >= 15
    for expr, (qs, _) in recast_shapes.items():
        assert all(t.degree <= 2 for t in qs.terms), expr
        assert qs.auxiliaries or expr == "omega*x*y", expr


@settings(max_examples=40, deadline=None)
@given(x=st.floats(-1.4, 1.4), y=st.floats(-0.9, 1.4), dx=st.floats(-2, 2), dy=st.floats(-2, 2),
       tau=st.floats(0, 2 * np.pi), omega=st.floats(0.5, 1.5))
def test_auxiliaries_satisfy_relations_and_recast_equals_natural(recast_shapes, x, y, dx, dy,
                                                                 tau, omega):
    for expr, (qs, nat) in recast_shapes.items():
        values = {"x": x, "y": y, "omega": omega, "x'": dx,
                  "cos#1": np.cos(tau), "sin#1": np.sin(tau)}
        subs = {_x: x, _y: y, sp.Symbol("omega"): omega}
        # auxiliaries from their explicit definitions, derivatives by the chain rule
        for aux in qs.auxiliaries:
            d = aux.definition.subs({sp.Symbol("omega"): omega})
            values[aux.name] = float(d.subs(subs))
            values[aux.name + "'"] = float((sp.diff(d, _x) * dx + sp.diff(d, _y) * dy).subs(subs))
        values["y'"] = dy
        R = qs.evaluate(values)
        scale = 1 + max(abs(v) for v in values.values())
        # every defining relation holds (rows of the auxiliaries) ...
        assert np.max(np.abs(R[2:]), initial=0) < 1e-12 * scale, (expr, R)
        # ... and the recast right side equals the natural one
        natural = omega * dy - (-x + 0.2 * np.cos(tau) - float(nat.subs(subs)))
        assert abs(R[1] - natural) < 1e-12 * scale, (expr, R[1], natural)
        assert abs(R[0] - (omega * dx - y)) < 1e-12 * scale


def test_common_subexpressions_share_auxiliaries():
    qs = anm.build(_system("x**3 + x**2*sqrt(1 + x**2) + 1/sqrt(1 + x**2) + sin(x)*cos(x)"))
    names = [a.name for a in qs.auxiliaries]
    assert sum(n.startswith("aux_sqrt") for n in names) == 1
    assert sum(n.startswith("aux_sin") for n in names) == 1 and sum(n.startswith("aux_cos") for n in names) == 1
    assert sum(a.kind == "product" and a.definition == _x**2 for a in qs.auxiliaries) == 1
    assert len(names) <= 6, names


# -- same branches as the hand recast -------------------------------------------------------

def test_natural_duffing_equals_hand_recast():
    hand = anm.load_system(SYSTEMS / "duffing.yaml")
    p = hand.parameters
    for eqs in ({"x": "x' = v", "v": "v' = -2*zeta*v - x - gamma*x**3 + F*cos(omega*t)"},
                {"x": "x'' = -2*zeta*x' - x - gamma*x**3 + F*cos(omega*t)"}):
        # the recast's auxiliary x*x at the hand form's 7 harmonics (by default it carries 21)
        nat = anm.System(name="natural", parameters=p, equations=eqs, harmonics=7,
                         continuation={"parameter": "omega", "start": 0.5, "end": 1.6,
                                       "auxiliary_harmonics": 7})
        b_nat, b_hand = anm.continuation(nat), anm.continuation(hand)
        assert len(b_nat) == len(b_hand)
        np.testing.assert_allclose(b_nat.coefficients("x"), b_hand.coefficients("x"), atol=1e-10)
        np.testing.assert_allclose(b_nat.param, b_hand.param, atol=1e-10)
        np.testing.assert_allclose([f["param"] for f in b_nat.folds()],
                                   [f["param"] for f in b_hand.folds()], atol=1e-10)


GEAR_NATURAL = ("x'' = F - 2*zeta*x' - (1 + dk/pi*(sin(pi*d)*cos(omega*t)"
                " + sin(2*pi*d)/2*cos(2*omega*t) + sin(3*pi*d)/3*cos(3*omega*t)"
                " + sin(4*pi*d)/4*cos(4*omega*t) + sin(5*pi*d)/5*cos(5*omega*t)"
                " + sin(6*pi*d)/6*cos(6*omega*t) + sin(7*pi*d)/7*cos(7*omega*t)"
                " + sin(8*pi*d)/8*cos(8*omega*t)))*deadzone(x, 1, eta)")


def test_natural_gear_pair_with_deadzone_equals_eq29():
    hand = anm.load_system(SYSTEMS / "gear_pair.yaml")           # eq. 29, recast by hand
    nat = hand.replace(equations={"x": GEAR_NATURAL}, initial_guess={"x": 1.47},
                       definitions=None)                                          # eq. 26
    # the recast's square roots at the hand form's harmonics (by default they carry 3 H)
    b_nat = anm.continuation(nat, auxiliary_harmonics=nat.harmonics)
    b_hand = anm.continuation(hand)
    assert b_nat.status == b_hand.status == "end"
    np.testing.assert_allclose([f["param"] for f in b_nat.folds()],
                               [f["param"] for f in b_hand.folds()], rtol=1e-9)
    for w in (0.4, 0.78, 1.2):
        a_nat = b_nat.amplitude("x", U=np.array(b_nat.at(w)))
        a_hand = b_hand.amplitude("x", U=np.array(b_hand.at(w)))
        np.testing.assert_allclose(np.sort(a_nat), np.sort(a_hand), rtol=1e-8)


# -- transcendental systems against shooting of the natural equations ------------------------

TRANSCENDENTAL = [
    # name, equation, natural rhs, omegas
    ("pendulum", "x'' = -2*zeta*x' - sin(x) + F*cos(omega*t)",
     lambda x, v: -0.1 * v - np.sin(x), (0.6, 0.9, 1.2)),
    ("exponential", "x'' = -2*zeta*x' - (exp(x) - 1) + F*cos(omega*t)",
     lambda x, v: -0.1 * v - (np.exp(x) - 1), (0.6, 0.95, 1.3)),
    ("rational", "x'' = -2*zeta*x' - x - 2*x**3/(1 + x**2) + F*cos(omega*t)",
     lambda x, v: -0.1 * v - x - 2 * x**3 / (1 + x**2), (0.7, 1.0, 1.4)),
    ("tanh-log", "x'' = -2*zeta*x' - tanh(x) - 0.2*log(1 + x**2) + F*cos(omega*t)",
     lambda x, v: -0.1 * v - np.tanh(x) - 0.2 * np.log(1 + x**2), (0.6, 0.9, 1.3)),
]


@pytest.mark.parametrize("name, eq, f, omegas", TRANSCENDENTAL, ids=[t[0] for t in TRANSCENDENTAL])
def test_transcendental_systems_match_shooting(name, eq, f, omegas):
    s = anm.System(name=name, parameters={"zeta": 0.05, "F": 0.1, "omega": 0.5},
                   equations={"x": eq}, harmonics=20,
                   continuation={"parameter": "omega", "start": 0.5, "end": 1.5})
    b = anm.continuation(s)
    assert b.status == "end"
    for w in omegas:
        pts = b.at(w)
        assert len(pts) == 1
        X, V = b.coefficients("x", pts[0]), b.coefficients("x_dot", pts[0])

        def rhs(t, y, w=w):
            return [y[1], f(y[0], y[1]) + 0.1 * np.cos(w * t)]

        y0, info = S.periodic_orbit(rhs, np.array([X[0] + X[1::2].sum(), V[0] + V[1::2].sum()]),
                                    2 * np.pi / w)
        # the orbit itself, at 64 instants, and its positive peak
        _, Y = S.orbit_samples(rhs, y0, 2 * np.pi / w, 64)
        xt = anm.branch.synthesize(X, 2 * np.pi * np.arange(64) / 64)
        assert np.max(np.abs(xt - Y[:, 0])) < 1e-6
        peak = S.orbit_max(rhs, y0, 2 * np.pi / w)[0]
        assert float(anm.branch.max_abs(np.r_[X[0] + 10, X[1:]])[0]) - 10 == \
            pytest.approx(peak, rel=1e-6)


# -- errors -------------------------------------------------------------------------------

def _err(eqs, **kw):
    s = anm.System(name="e", parameters={"omega": 1.0, "eta": 0.1},
                   equations=eqs, continuation={"parameter": "omega", "start": 0.5, "end": 1.5},
                   **kw)
    with pytest.raises((InputError, anm.ConvergenceError)) as exc:
        anm.continuation(s, max_steps=2)
    return str(exc.value)


@pytest.mark.parametrize("fn, smooth", [("abs(x)", "smooth_abs(x, eta)"),
                                       ("sign(x)", "smooth_sign(x, eta)"),
                                       ("max(x, 0)", "smooth_max(x, y, eta)"),
                                       ("min(x, 1)", "smooth_min(x, y, eta)"),
                                       ("Heaviside(x)", "smooth_sign(x, eta)")])
def test_non_smooth_functions_name_their_smoothed_form(fn, smooth):
    msg = _err({"x": f"x' = -{fn}"})
    assert "not smooth" in msg and smooth in msg and "equation 'x'" in msg


def test_function_that_cannot_be_recast_is_named():
    # every function the parser reads is recastable (atan since anm.functions.atan): a sympy
    # function without a registered relation is named by the recaster, with what can be done
    import sympy as sp

    from anm.recast import Recaster

    x = sp.Symbol("x")
    rc = Recaster({x}, set(), {"x"}, error=InputError)
    with pytest.raises(InputError) as exc:
        rc.recast(sp.asin(x))
    msg = str(exc.value)
    assert "asin() of the unknowns" in msg and "cannot be recast" in msg and "recastable" in msg
    assert "atan" in msg and "exp" in msg


def test_auxiliary_name_clashes():
    assert "reserved for the auxiliaries" in _err({"aux_y": "aux_y' = -aux_y"})
    msg = _err({"x": "x'' = -x", "x_dot": "0 = x_dot - 1"})
    assert "introduces its velocity 'x_dot'" in msg and "already a user name" in msg


@pytest.mark.parametrize("eq, guess, words", [
    ("x' = -x + sqrt(x)", None, ["singular recast", "x reaches", "<= 0"]),
    ("x' = -x + sqrt(x - 2)", {"x": 1.0}, ["singular recast", "x - 2"]),
    ("x' = -x + 1/(x - 1)", {"x": {"c0": 1.0, "c1": 0.5}}, ["singular recast", "denominator"]),
    ("x' = -x + log(x)", {"x": -1.0}, ["singular recast", "log"]),
])
def test_singular_recast_at_the_start_point(eq, guess, words):
    msg = _err({"x": eq}, initial_guess=guess)
    for w in words:
        assert w in msg, msg


# -- `anm recast`: the written quadratic form is accepted unchanged ---------------------------

@pytest.mark.parametrize("name", ["gear_pair_natural.yaml", "pendulum"])
def test_recast_cli_writes_a_quadratic_system_that_continues_identically(tmp_path, name, capsys):
    from anm.cli import main

    if name == "pendulum":
        src = tmp_path / "pendulum.yaml"
        src.write_text("name: pendulum\nparameters: {zeta: 0.05, F: 0.1, omega: 0.5}\n"
                       "equations:\n  x: \"x'' = -2*zeta*x' - sin(x) + F*cos(omega*t)\"\n"
                       "harmonics: 15\ncontinuation: {parameter: omega, start: 0.5, end: 1.5}\n")
    else:
        src = SYSTEMS / name
    out = tmp_path / "quadratic.yaml"
    assert main(["recast", str(src), "-o", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "definitions:" in printed and "aux_" in printed
    quad = anm.load_system(out)
    assert not quad.recast and quad.definitions
    assert not anm.build(quad).auxiliaries          # nothing left to recast
    b_nat = anm.continuation(anm.load_system(src))
    b_quad = anm.continuation(quad)
    np.testing.assert_allclose(b_quad.points, b_nat.points, atol=1e-12)


def test_hand_written_rate_relation_with_definition():
    # the exponential oscillator written the way `anm recast` writes it
    s = anm.System(name="e", parameters={"zeta": 0.05, "F": 0.1, "omega": 0.5}, recast=False,
                   equations={"x": "x' = v", "v": "v' = -2*zeta*v - (e - 1) + F*cos(omega*t)",
                              "e": "e' = e*x'"},
                   definitions={"e": "exp(x)"}, harmonics=20,
                   continuation={"parameter": "omega", "start": 0.5, "end": 1.5})
    nat = s.replace(equations={"x": "x'' = -2*zeta*x' - (exp(x) - 1) + F*cos(omega*t)"},
                    definitions=None, recast=True)
    np.testing.assert_allclose(anm.continuation(s).coefficients("x"),
                               anm.continuation(nat, auxiliary_harmonics=20).coefficients("x"),
                               atol=1e-12)


@pytest.mark.parametrize("eqs, defs, words", [
    ({"x": "x' = v", "v": "v' = -e", "e": "e' = e*x'"}, None, ["up to a constant", "definitions"]),
    ({"x": "x' = v", "v": "v' = -e", "e": "e' = e*x' + x"}, {"e": "exp(x)"}, ["exactly one rate"]),
    ({"x": "x' = v", "v": "v' = -e", "e": "e' = e*x'"}, {"e": "exp(x + 1)"}, ["of one unknown"]),
    ({"x": "x' = v", "v": "v' = -x"}, {"y": "x"}, ["not an unknown"]),
])
def test_rate_relation_errors(eqs, defs, words):
    s = anm.System(name="e", parameters={"omega": 1.0}, equations=eqs, definitions=defs,
                   recast=False, continuation={"parameter": "omega", "start": 0.5, "end": 1.5})
    with pytest.raises(InputError) as exc:
        anm.build(s)
    for w in words:
        assert w in str(exc.value), str(exc.value)


# -- the natural equations and the exact twins of the smoothed forms --------------------------

def test_natural_rhs_matches_independent_gear_rhs():
    from anm.natural import natural_rhs

    g = anm.load_system(SYSTEMS / "gear_pair_natural.yaml")
    p = g.parameters
    j = np.arange(1, 9)
    ref = S.smoothed_gear_rhs(p["zeta"], p["F"], p["eta"], 0.6,
                              p["dk"] * np.sin(j * np.pi * p["d"]) / (j * np.pi), np.zeros(8))
    f, names = natural_rhs(g, parameters={"omega": 0.6})
    assert names == ["x", "x_dot"]
    rng = np.random.default_rng(0)
    for t, x, v in rng.uniform([0, -3, -1], [10, 3, 1], size=(20, 3)):
        np.testing.assert_allclose(f(t, [x, v]), ref(t, np.array([x, v])), rtol=1e-13, atol=1e-14)


@pytest.mark.parametrize("fn, exact", [
    ("smooth_abs(x, eta)", np.abs), ("smooth_sign(x, eta)", np.sign),
    ("smooth_max(x, 0.3, eta)", lambda x: np.maximum(x, 0.3)),
    ("smooth_min(x, 0.3, eta)", lambda x: np.minimum(x, 0.3)),
    ("deadzone(x, 1, eta)", lambda x: np.where(x > 1, x - 1, np.where(x < -1, x + 1, 0.0))),
])
def test_exact_twins_and_smoothed_forms_converge(fn, exact):
    from anm.natural import natural_rhs

    xs = np.linspace(-3, 3, 601)
    errs = []
    for eta in (1e-1, 1e-2, 1e-3):
        s = anm.System(name="s", parameters={"eta": eta, "omega": 1.0},
                       equations={"x": f"x' = {fn}"},
                       continuation={"parameter": "omega", "start": 1, "end": 2})
        smooth, _ = natural_rhs(s)
        sharp, _ = natural_rhs(s, exact=True)
        ys = np.array([smooth(0.0, [x])[0] for x in xs])
        ye = np.array([sharp(0.0, [x])[0] for x in xs])
        np.testing.assert_allclose(ye, exact(xs), atol=1e-15)
        far = np.min(np.abs(xs[:, None] - np.array([-1.0, 0.0, 0.3, 1.0])[None]), axis=1) > 0.1
        errs.append(np.max(np.abs(ys - ye)[far]))
    # away from the kinks (distance d >= 0.1) the error is O(eta^2 / d^2) (O(eta) for abs-like)
    assert errs[0] > errs[1] > errs[2] and errs[2] < 1e-4


def test_natural_rhs_rejects_daes():
    from anm.natural import natural_rhs

    with pytest.raises(InputError, match="algebraic"):
        natural_rhs(anm.load_system(SYSTEMS / "duffing.yaml"))


# -- sizes, sparse monomials, names, messages (issue 22) -------------------------------------

def _one(eq, parameters=None, **kw):
    return anm.System(name="s", parameters=parameters or {"omega": 1.0, "F": 0.1},
                      equations={"x": eq}, continuation={"parameter": "omega", "start": 0.5,
                                                         "end": 1.5}, **kw)


def test_a_flat_sum_of_thousands_of_terms_is_read():
    """A flat sum is one level of the expression, not 1000 (or 4000: Python's own parser
    cannot hold that as one tree, so its terms are read one by one)."""
    for n, sep in ((1000, " + "), (4000, "+")):
        qs = anm.build(_one("x' = -x + " + sep.join(["F*x"] * n) + " + cos(omega*t)"))
        coef = dict(zip([t.factors for t in qs.terms], qs.coefficients()))
        assert coef[(0, 1)] == pytest.approx(1 - n * 0.1)           # -x + n*F*x
    # an error in the last of 4000 terms is still found, with its column
    with pytest.raises(InputError, match="unknown name 'foo'"):
        anm.build(_one("x' = -x + " + "+".join(["x"] * 4000) + " + foo"))


@pytest.mark.parametrize("eq, words", [
    ("x' = -x + " + "x" * 20001, ["20011 characters, above the limit of 20000"]),
    ("x' = -x + " + "exp(" * 70 + "x" + ")" * 70, ["nested more than 60 levels"]),
    ("x' = -x + " + "-" * 15000 + "x", ["nested too deeply", "60 levels"]),
    ("x' = -x + (x + F + omega + 1)**64", ["up to 47906 terms", "limit of 10000"]),
    ("x' = -x + (x*F + 1)**64*(x + 2)**64", ["degree up to 128", "limit of 20000"]),
])
def test_sizes_beyond_the_limits_are_refused_at_once(eq, words, monkeypatch):
    """Refused from the text and the parsed tree, before the recast expands anything."""
    from anm.recast import Recaster

    def recast(self, expr):
        raise AssertionError("the recast was reached")

    monkeypatch.setattr(Recaster, "recast", recast)
    with pytest.raises(InputError) as exc:
        anm.build(_one(eq))
    for w in words:
        assert w in str(exc.value), str(exc.value)


def test_overflowing_constants_are_refused_without_hanging(monkeypatch):
    """exp(1e6) hung `anm recast` (sympy's nsimplify of the huge coefficient, for the message):
    it is refused where it is parsed, and no message calls nsimplify."""
    def nsimplify(*args, **kw):
        raise AssertionError("nsimplify called")

    monkeypatch.setattr(sp, "nsimplify", nsimplify)
    for eq, words in (("x' = -x + exp(1e6)*cos(omega*t)", ["'exp(1000000.0)' overflows"]),
                      ("x' = -x + exp(exp(exp(exp(10))))", ["overflows"]),
                      ("x' = -x + 1e300*1e300*x", ["beyond the range"]),
                      ("x' = -x + " + "*".join(["9" * 1000] * 6) + "*x", ["beyond the range"])):
        with pytest.raises(InputError) as exc:
            anm.build(_one(eq))
        for w in words:
            assert w in str(exc.value), str(exc.value)
    # through a parameter: found when the coefficients are evaluated, printed without nsimplify
    with pytest.raises(InputError, match=r"coefficient -exp\(a\) of a term is not a finite"):
        anm.build(_one("x' = -x + exp(a)*cos(omega*t)", {"omega": 1.0, "a": 1e6}))


def test_numbers_beyond_64_bits_become_floats():
    from anm.quadratic import natural_parser

    s = _one("x' = -x + sin(2**999)*cos(omega*t) + 99999999999999999999999*x")
    parser, _ = natural_parser(s)
    rhs = parser.expr("x", s.equations["x"].partition("=")[2])
    assert not any(a.is_Integer and abs(a) >= 2**63 for a in sp.preorder_traversal(rhs))


@given(st.lists(st.tuples(st.integers(-3, 3), st.integers(0, 3), st.integers(0, 3),
                          st.integers(0, 2), st.sampled_from([1, "F", "2*F", "F**2", "cos(F)"])),
                max_size=12))
@settings(max_examples=60, deadline=None)
def test_sparse_monomials_are_those_of_sympy_poly(terms):
    """anm.recast.monomials (one pass over the terms) gives Poly(e, *gens).terms(), in order."""
    from anm.recast import monomials

    x, v, c, F = sp.symbols("x v c#1 F")
    e = sp.expand(sum((k * x**i * v**j * c**m * sp.sympify(f, locals={"F": F})
                       for k, i, j, m, f in terms), sp.Integer(0)))
    gens = [x, v, c]
    mine = monomials(e, gens)
    theirs = sp.Poly(e, *gens).terms() if e != 0 else [((0, 0, 0), 0)]
    assert [m for m, _ in mine if _ != 0] == [m for m, k in theirs if k != 0]
    for (m1, c1), (m2, c2) in zip([p for p in mine if p[1] != 0],
                                  [p for p in theirs if p[1] != 0]):
        assert sp.simplify(c1 - c2) == 0
    assert monomials(sp.exp(x) + x, gens) == sp.exp(x)          # not polynomial: the factor


def test_many_time_functions_and_high_powers_build():
    """800 time functions in one equation (sympy's dense Poly overflowed the stack: 52 s at
    400, RecursionError at 800; 1.8 s now) and (x + 1)**64 (30 s, now 1.7 s: the pairing of
    product auxiliaries scored every pair of its 64 factors)."""
    qs = anm.build(_one("x' = -x + " + "+".join(f"x*cos({j}*omega*t)" for j in range(1, 800))))
    assert len(qs.terms) == 801 and qs.max_known_harmonic == 799
    qs = anm.build(_one("x' = -x - 1e-30*(x + 1)**64 + cos(omega*t)"))
    assert all(t.degree <= 2 for t in qs.terms)
    assert sum(a.kind == "product" for a in qs.auxiliaries) == 19


def test_float_exponents_near_integers_and_tiny_ones():
    qs = anm.build(_one("x' = -x - x**3.0 + cos(omega*t)"))          # an integer power
    assert {a.kind for a in qs.auxiliaries} == {"product"}
    qs = anm.build(_one("x' = -x - x**1e-13 + cos(omega*t)"))        # a real power, not 1
    assert any(a.anchor and a.anchor[0] == "pow" for a in qs.auxiliaries)


@pytest.mark.parametrize("equations, parameters, words", [
    ({"ξ": "ξ' = -ξ + cos(omega*t)"}, {"omega": 1.0},
     ["unknown name 'ξ' is not an ASCII identifier", "e.g. 'xi'"]),
    ({"x": "x' = -x + ζ*cos(omega*t)"}, {"omega": 1.0, "ζ": 0.1},
     ["parameter name 'ζ' is not an ASCII identifier", "e.g. 'zeta'"]),
    ({"x": "x' = -x + ξ*cos(omega*t)"}, {"omega": 1.0},
     ["the character 'ξ' (U+03BE GREEK SMALL LETTER XI) at column 6", "ASCII"]),
    ({"x": "x' = -ｘ + cos(omega*t)"}, {"omega": 1.0}, ["U+FF58 FULLWIDTH LATIN SMALL LETTER X"]),
    ({"x": "x' = -x + x__rate"}, {"omega": 1.0, "x__rate": 1.0}, ["reserved"]),
])
def test_names_that_are_not_ascii_or_reserved(equations, parameters, words):
    """The message says what was given and what is allowed (the left-side message quoted the
    expected "ξ'" and the given "ξ'" identically)."""
    s = anm.System(name="n", parameters=parameters, equations=equations,
                   continuation={"parameter": "omega", "start": 0.5, "end": 1.5})
    with pytest.raises(InputError) as exc:
        anm.build(s)
    msg = str(exc.value)
    for w in words:
        assert w in msg, msg
    assert "got \"ξ'\"" not in msg


def test_errors_about_an_equation_name_the_file_and_line(write_yaml):
    text = ("name: f\nparameters: {omega: 1.0, a: 1.0}\nequations:\n"
            "  x: \"x' = -a*x + cos(omega*t)\"\n"
            "  v: \"v' = -v + log(v)\"\n"
            "continuation: {parameter: omega, start: 0.5, end: 1.5}\n")
    p = write_yaml(text)
    s = anm.load_system(p)
    qs = anm.build(s)
    # a coefficient that overflows with other parameter values (a sweep's), evaluated later
    with pytest.raises(InputError) as exc:
        qs.coefficients({"a": float("inf")})
    assert str(exc.value).startswith(f"{p}:4: equation 'x':"), str(exc.value)
    # the singular recast at the start point (v = 0: log(v)), raised by the continuation
    with pytest.raises(InputError) as exc:
        anm.continuation(s, max_steps=2)
    assert str(exc.value).startswith(f"{p}:5: equation 'v': singular recast"), str(exc.value)
    # a definition's error names the definition's line
    p = write_yaml(text.replace("log(v)", "v*v") + "definitions: {v: \"x**\"}\n", "d.yaml")
    with pytest.raises(InputError) as exc:
        anm.build(anm.load_system(p))
    assert str(exc.value).startswith(f"{p}:7: definition of 'v': cannot parse"), str(exc.value)
    # a structurally singular system names the equation found unmatched
    p = write_yaml("name: f\nparameters: {omega: 1.0}\nequations:\n  x: \"x' = v\"\n"
                   "  v: \"v' = -x + cos(omega*t)\"\n  a: \"0 = a + b\"\n  b: \"0 = v - x\"\n"
                   "continuation: {parameter: omega, start: 0.5, end: 1.5}\n", "s.yaml")
    with pytest.raises(InputError, match="structurally singular") as exc:
        anm.build(anm.load_system(p))
    assert str(exc.value).startswith(f"{p}:7:"), str(exc.value)


@pytest.mark.parametrize("eq", ["x' = -x + 0.1*exp(0.5*x) + cos(omega*t)",
                                "x' = -x + 0.01*(x + 2)**0.3 + 0.1*atan(x + 1) + cos(omega*t)",
                                "x' = -x + abs(F)*x + exp(1)*cos(omega*t)"])
def test_the_written_quadratic_form_reads_back(eq):
    """Anchored auxiliaries of an expression are written as f(B) of its linear auxiliary B (the
    natural exp(0.5*x) was refused as the definition of a relation between rates), Abs as abs
    and E as exp(1)."""
    s = _one(eq, {"omega": 1.0, "F": -0.1})
    qs = anm.build(s)
    back = anm.build(anm.System.from_yaml_text(qs.to_yaml(s)))
    assert back.variables == qs.variables and len(back.terms) == len(qs.terms)
    np.testing.assert_allclose(np.sort(back.coefficients()), np.sort(qs.coefficients()),
                               rtol=1e-15)
