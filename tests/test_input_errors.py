"""Every kind of bad input gets a clear InputError naming the place and saying what to do."""

import textwrap

import numpy as np
import pytest

import anm
from anm import ConvergenceError, InputError, System, build, load_system


def system(equations, parameters=None, **kw):
    """A test system; quadratic only (recast off) unless recast=True is passed."""
    kw.setdefault("recast", False)
    parameters = parameters or {"zeta": 0.05, "F": 0.1, "omega": 1.0, "gamma": 0.1}
    kw.setdefault("continuation", {"parameter": "omega", "start": 0.5, "end": 1.5})
    return System(name="t", equations=equations, parameters=parameters, **kw)


def build_error(equations, **kw):
    with pytest.raises(InputError) as exc:
        build(system(equations, **kw))
    return str(exc.value)


def test_cubic_term_names_equation_term_and_fix():
    msg = build_error({"x": "x' = v", "v": "v' = -x - gamma*x*x*x"})
    assert "equation 'v'" in msg and "cubic" in msg and "x*x*x" in msg
    assert "auxiliary" in msg and "x_x" in msg and "recast: true" in msg


def test_cubic_through_power_and_through_parameter():
    assert "cubic" in build_error({"x": "x' = v", "v": "v' = -x**3"})
    # omega is the continuation parameter: omega*x*v is cubic in (unknowns, lambda)
    msg = build_error({"x": "x' = v", "v": "v' = -omega*x*v"})
    assert "cubic" in msg and "omega" in msg


def test_cubic_error_has_file_and_line(write_yaml):
    p = write_yaml(textwrap.dedent("""\
        name: bad
        recast: false
        parameters: {omega: 1.0}
        equations:
          x: "x' = v"
          v: "v' = -x*x*x"
        continuation: {parameter: omega, start: 0.5, end: 1.5}
        """))
    with pytest.raises(InputError) as exc:
        build(load_system(p))
    assert str(exc.value).startswith(f"{p}:6: equation 'v':")


def test_undefined_name_with_suggestion():
    msg = build_error({"x": "x' = v", "v": "v' = -gama*x"})
    assert "unknown name 'gama'" in msg and "did you mean 'gamma'" in msg


def test_unknown_used_without_equation():
    msg = build_error({"x": "x' = v", "v": "v' = -x - y"})
    assert "unknown name 'y'" in msg and "give it an equation" in msg


def test_left_side_names_another_unknown():
    msg = build_error({"x": "y' = v", "v": "v' = -x"})
    assert "left side is y'" in msg


def test_equation_determining_nothing():
    msg = build_error({"x": "x' = v", "v": "v' = -x", "r": "0 = x - 1"})
    assert "unknown 'r' does not appear" in msg
    msg = build_error({"x": "x' = v", "v": "v' = -x", "r": "0 = 1 + F"})
    assert "'r'" in msg


def test_structurally_singular_system():
    # a and b appear only in the equation of a: nothing determines both
    msg = build_error({"x": "x' = v", "v": "v' = -x", "a": "0 = a + b", "b": "0 = v - x"})
    assert "structurally singular" in msg


@pytest.mark.parametrize("expr, words", [
    ("F*cos(1.5*omega*t)", ["harmonic multiple k = 1.5", "not an integer"]),
    ("F*cos(omega*F*t)", ["harmonic multiple", "not an integer"]),
    ("F*cos(2*t)", ["integer multiple of omega"]),
    ("F*cos(omega*t*t)", ["linear in t"]),
    ("F*cos(omega*t + x)", ["phase must not depend"]),
    ("F*exp(t)", ["time may only appear as cos"]),
    ("F*t", ["outside cos"]),
])
def test_bad_time_functions(expr, words):
    msg = build_error({"x": "x' = v", "v": f"v' = -x + {expr}"})
    for w in words:
        assert w in msg, msg


def test_integer_parameter_as_harmonic_multiple_is_accepted():
    qs = build(system({"x": "x' = v", "v": "v' = -x + F*cos(k*omega*t)"},
                      parameters={"F": 1.0, "k": 3, "omega": 1.0}))
    assert qs.max_forcing_harmonic == 3
    msg = build_error({"x": "x' = v", "v": "v' = -x + F*cos(k*omega*t)"},
                      parameters={"F": 1.0, "k": 2.5, "omega": 1.0})
    assert "k = 2.5" in msg


def test_subharmonic_period_allows_fractional_multiples():
    qs = build(system({"x": "x' = v", "v": "v' = -x + F*cos(omega*t/2)"}, period=2))
    assert qs.max_forcing_harmonic == 1
    qs = build(system({"x": "x' = v", "v": "v' = -x + F*cos(omega*t)"}, period=3))
    assert qs.max_forcing_harmonic == 3


@pytest.mark.parametrize("expr, words", [
    ("F/x", ["divides by an expression of the unknowns", "w*(...) - 1", "recast: true"]),
    ("F/(1 + x*x)", ["divides by"]),
    ("x/omega", ["divides by"]),
    ("sqrt(x)", ["non-negative integer powers", "y*y"]),
    ("x**0.5", ["non-negative integer powers"]),
    ("2**x", ["exponent"]),
    ("sign(x)", ["not smooth"]),
    ("abs(x)", ["not smooth", "smooth_abs(x, eta)"]),
    ("x^2", ["use ** for powers"]),
    ("x if x else 1", ["conditional"]),
    ("x > 1", ["comparison"]),
    ("foo(x)", ["unknown function 'foo'"]),
    ("cos", ["is a function"]),
    ("x.real", ["attribute"]),
    ("F/0", ["divides by zero"]),
    ("1e999*x", ["finite"]),
    ('"a"', ["not a number"]),
    ("x +", ["cannot parse"]),
    ("", ["right side is empty"]),
])
def test_bad_expressions(expr, words):
    msg = build_error({"x": "x' = v", "v": f"v' = {expr}" if expr else "v' ="})
    assert "equation 'v'" in msg
    for w in words:
        assert w in msg, msg


@pytest.mark.parametrize("eq, words", [
    ("v' == -x", ["single '='"]),
    ("v' -x", ["no '='"]),
    ("v''' = -x", ["derivatives above the second"]),
    ("1 = v", ["left side must be"]),
    ("v' = x'", ["relation between rates", "up to a constant"]),
])
def test_bad_equation_forms(eq, words):
    msg = build_error({"x": "x' = v", "v": eq})
    for w in words:
        assert w in msg, msg


def test_parameter_values_giving_infinite_coefficient():
    msg = build_error({"x": "x' = v", "v": "v' = -x/zeta"}, parameters={"zeta": 0.0, "omega": 1.0})
    assert "equation 'v'" in msg and "not a finite number" in msg and "zeta" in msg


def test_omega_required_for_differential_equations():
    with pytest.raises(InputError, match="`omega`"):
        build(System(name="t", equations={"x": "x' = -F*x"}, parameters={"F": 1.0},
                     continuation={"parameter": "F", "start": 0.1, "end": 1.0}))


# -- YAML and schema --------------------------------------------------------------------------

GOOD = """name: t
parameters: {zeta: 0.05, omega: 0.5}
equations:
  x: "x' = v"
  v: "v' = -2*zeta*v - x + cos(omega*t)"
harmonics: 3
continuation: {parameter: omega, start: 0.5, end: 1.6}
"""


def load_error(write_yaml, text):
    p = write_yaml(text)
    with pytest.raises(InputError) as exc:
        build(load_system(p))
    return str(exc.value), str(p)


def test_good_yaml_loads(write_yaml):
    s = load_system(write_yaml(GOOD))
    assert s.variables == ["x", "v"] and s.harmonics == 3
    assert s.equation_line("v") == 5


@pytest.mark.parametrize("bad, line, words", [
    (GOOD.replace("harmonics: 3", "harmonic: 3"), 6, ["unknown key 'harmonic'", "did you mean 'harmonics'"]),
    (GOOD.replace("harmonics: 3", "harmonics: three"), 6, ["`harmonics` must be an integer"]),
    (GOOD.replace("harmonics: 3", "harmonics: 0"), 6, ["between 1 and"]),
    (GOOD.replace("start: 0.5,", "strat: 0.5,"), 7, ["unknown continuation setting 'strat'"]),
    (GOOD.replace("parameter: omega", "parameter: omga"), 7, ["'omga' is not among the parameters", "did you mean 'omega'"]),
    (GOOD.replace("zeta: 0.05", "zeta: abc"), 2, ["'zeta' must be a finite number"]),
    (GOOD.replace('  x: "x\' = v"', '   x: "x\' = v"'), 5, ["YAML syntax error"]),
    (GOOD.replace("{zeta: 0.05, omega: 0.5}", "{zeta: 0.05, omega: 0.5"), 3, ["YAML syntax error"]),
    (GOOD + "harmonics: 4\n", 8, ["appears twice"]),
    (GOOD + "period: 0\n", 8, ["`period` must be a positive integer"]),
    (GOOD.replace("end: 1.6", "end: 0.5"), 7, ["equal"]),
    (GOOD.replace("end: 1.6", "end: 1.6, order: 1"), 7, ["`order`"]),
    (GOOD + "initial_guess: {y: 1}\n", 8, ["'y', which is not an unknown"]),
    (GOOD + "initial_guess: {x: {c1: 1, q2: 3}}\n", 8, ["'q2' is not a coefficient name"]),
])
def test_yaml_errors_name_file_and_line(write_yaml, bad, line, words):
    msg, path = load_error(write_yaml, bad)
    assert msg.startswith(f"{path}:{line}:"), msg
    for w in words:
        assert w in msg, msg


@pytest.mark.parametrize("text, words", [
    ("", ["empty"]),
    ("- 1\n- 2\n", ["must be a mapping"]),
    ("name: t\nparameters: {}\n", ["missing required key `equations`"]),
    ("name: t\nequations: {x: \"x' = -x\"}\n", ["missing required key `parameters`"]),
    ("name: t\nparameters: {}\nequations: [1, 2]\n", ["`equations` must be a mapping"]),
    ("name: t\nparameters: {omega: 1}\nequations: {x: 3}\n", ["must be a string"]),
])
def test_yaml_schema_errors(write_yaml, text, words):
    msg, path = load_error(write_yaml, text)
    assert msg.startswith(path)
    for w in words:
        assert w in msg, msg


def test_missing_file():
    with pytest.raises(InputError, match="cannot read"):
        load_system("/nonexistent/system.yaml")


# -- numerical failures -----------------------------------------------------------------------

def test_start_point_that_does_not_converge_says_what_to_try():
    # r*r = x*x + 1 from the zero guess: the Jacobian d/dr (r*r) = 2r vanishes
    s = system({"x": "x' = v", "v": "v' = -2*zeta*v - x - gamma*x*r + F*cos(omega*t)",
                "r": "0 = r*r - x*x - 1"}, harmonics=3)
    with pytest.raises(ConvergenceError) as exc:
        anm.continuation(s)
    msg = str(exc.value)
    assert "start point at omega = 0.5 did not converge" in msg and "initial_guess" in msg
    # with a guess of the right sign it converges
    b = anm.continuation(s.replace(initial_guess={"r": 1.0}), max_steps=2)
    assert np.all(b.coefficients("r")[:, 0] > 1.0)


def test_start_point_far_from_solution_reports_residual():
    s = system({"x": "x' = v", "v": "v' = -2*zeta*v - x - gamma*x*r + F*cos(omega*t)",
                "r": "0 = r - x*x"}, parameters={"zeta": 0.01, "F": 50.0, "gamma": 5.0, "omega": 1.0},
               harmonics=5, initial_guess={"x": {"c1": 1e30}})
    with pytest.raises(ConvergenceError, match="did not converge"):
        anm.continuation(s, max_newton=15)
