"""Property-based: malformed expressions and YAML documents always give a clean error."""

import string

import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from anm import InputError, System, build
from anm.cli import main

TOKENS = ["x", "v", "r", "zeta", "F", "omega", "t", "gamma", "foo", "pi", "1", "2", "0", "2.5",
          "1e999", "(", ")", "+", "-", "*", "/", "**", "^", "%", "//", "cos(", "sin(", "sqrt(",
          "exp(", "log(", "tanh(", "abs(", "max(", "sign(", "foo(", ",", "'", "=", "==", " ",
          "x.y", "[", "]", "lambda", "if", "else", "\\", '"', "#", "\n", "\x00", "é", "@", "{",
          "}", ":", ";", "*omega*t", "cos(omega*t)", "x*x", "**3", "**0.5", "**-1", "1j",
          # issue 22: unicode names, overflowing constants, smoothed forms' constants, sizes
          "ξ", "ｘ", "exp(1e6)", "exp(1000)", "2**999", "9" * 30, "deadzone(x, 1, ",
          "smooth_abs(x, ", "smooth_max(x, v, ", "**64", "**1e-13", "**2.0", "1e308", "-" * 70]

expressions = st.one_of(
    st.lists(st.sampled_from(TOKENS), min_size=0, max_size=14).map("".join),
    st.text(alphabet=string.printable, max_size=40),
)

GOOD = """\
name: t
parameters: {zeta: 0.05, gamma: 0.1, F: 0.18, omega: 0.5}
equations:
  x: "x' = v"
  v: "v' = -2*zeta*v - x - gamma*x*r + F*cos(omega*t)"
  r: "0 = r - x*x"
harmonics: 3
continuation: {parameter: omega, start: 0.5, end: 1.6, max_steps: 2}
"""


def _clean(fn):
    """Run fn: it may succeed or raise InputError with a message; anything else fails."""
    try:
        fn()
    except InputError as exc:
        assert str(exc).strip()
        return "error"
    return "ok"


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(expr=expressions, lhs=st.sampled_from(["v' = ", "0 = ", "v'' = ", "x' = ", "", "0 ="]))
def test_malformed_expressions_raise_input_error(expr, lhs):
    eqs = {"x": "x' = v", "v": lhs + expr, "r": "0 = r - x*x"}
    params = {"zeta": 0.05, "gamma": 0.1, "F": 0.18, "omega": 0.5}
    _clean(lambda: build(System(name="f", equations=eqs, parameters=params,
                                continuation={"parameter": "omega", "start": 0.5, "end": 1.6})))


@st.composite
def mutated_documents(draw):
    text = GOOD
    for _ in range(draw(st.integers(1, 4))):
        kind = draw(st.sampled_from(["delete", "insert", "replace_line", "swap"]))
        i = draw(st.integers(0, len(text)))
        if kind == "delete":
            text = text[:i] + text[i + draw(st.integers(1, 12)):]
        elif kind == "insert":
            text = text[:i] + draw(st.text(alphabet=string.printable, max_size=8)) + text[i:]
        elif kind == "replace_line":
            lines = text.split("\n")
            k = draw(st.integers(0, len(lines) - 1))
            lines[k] = draw(st.sampled_from(["harmonics: -1", "period: x", "equations: 3",
                                             "continuation: []", "parameters: {a: b}",
                                             "  q: \"0 = q\"", "initial_guess: 5", "  - 1",
                                             "name:", "harmonics: 2.5", "foo: bar",
                                             "continuation: {parameter: zeta, start: 1, end: 1}"]))
            text = "\n".join(lines)
        else:
            lines = text.split("\n")
            a, b = draw(st.integers(0, len(lines) - 1)), draw(st.integers(0, len(lines) - 1))
            lines[a], lines[b] = lines[b], lines[a]
            text = "\n".join(lines)
    return text


yaml_values = st.recursive(
    st.one_of(st.none(), st.booleans(), st.integers(-5, 5), st.floats(allow_nan=True),
              st.text(max_size=10)),
    lambda inner: st.one_of(st.lists(inner, max_size=3),
                            st.dictionaries(st.text(max_size=8), inner, max_size=4)),
    max_leaves=12)

structured_documents = st.fixed_dictionaries(
    {}, optional={k: yaml_values for k in ("name", "parameters", "equations", "harmonics",
                                           "continuation", "initial_guess", "period")}
).map(lambda d: yaml.safe_dump(d))

documents = st.one_of(mutated_documents(), structured_documents,
                      st.text(alphabet=string.printable, max_size=80))


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(text=documents)
def test_malformed_yaml_raises_input_error(text):
    def load():
        build(System.from_yaml_text(text, source="fuzz.yaml"))
    _clean(load)


@settings(max_examples=60, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(text=st.one_of(mutated_documents(), structured_documents))
def test_cli_gives_one_line_errors(text, tmp_path, capsys):
    p = tmp_path / "fuzz.yaml"
    p.write_text(text)
    for argv in (["check", str(p)], ["recast", str(p), "-o", str(tmp_path / "q.yaml")],
                 ["continue", str(p), "--no-plot", "--no-progress", "--max-steps", "2",
                  "-o", str(tmp_path / "o.h5")]):
        rc = main(argv)
        err = capsys.readouterr().err
        assert rc in (0, 2), err
        assert "Traceback" not in err and "internal error" not in err
        if rc == 2:
            assert err.startswith("anm: error: ") and err.count("\n") == 1
