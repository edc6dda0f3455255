"""A corpus of bad (and borderline good) inputs of the command line, generated deterministically.

Each :class:`Case` is one input -- a system file's text or bytes, a special file (a FIFO, a
directory, a missing path, a sparse 64 MiB file, ...) made in a temporary folder, or a command
line around a good file -- and what must come of it under the commands that read a system
(``anm check``, ``anm recast``, ``anm continue``, ``anm simulate``): exit 2 with one line
``anm: error: <file>[:<line>]: ...`` or a successful run (exit 0); never exit 1 (an internal
error), a traceback, a numpy warning, or more than 10 s to refuse.  ``tests/test_corpus.py``
runs them.

The classes (:data:`CLASSES`): YAML syntax, schema, types, numbers out of range, names, sizes,
special files, encodings, non-quadratic terms with ``recast: false``, bad function arguments,
numerics (overflows, singular recasts at the start) and command-line arguments.  :func:`cases`
lists them; :func:`mutations` adds seeded random edits of a good file (the larger, slow part).

A case whose failure lies in code outside the corpus owner's files carries the reason in
`known` (command -> reason): the test marks it ``xfail(strict=True)``, so it is visible and
turns into a failure once fixed.
"""

from __future__ import annotations

import dataclasses
import os
import random
from pathlib import Path
from typing import Mapping

#: the commands that read a system file, in the order they run
COMMANDS = ("check", "recast", "continue", "simulate")

GOOD = """\
name: corpus
parameters: {zeta: 0.05, gamma: 0.1, F: 0.18, omega: 0.5}
equations:
  x: "x' = v"
  v: "v' = -2*zeta*v - x - gamma*x*r + F*cos(omega*t)"
  r: "0 = r - x*x"
harmonics: 3
continuation: {parameter: omega, start: 0.5, end: 1.6, max_steps: 2}
"""
#: lines of GOOD
L_PARAMS, L_X, L_V, L_R, L_HARM, L_CONT = 2, 4, 5, 6, 7, 8
PARAMS = "zeta: 0.05, gamma: 0.1, F: 0.18, omega: 0.5"
CONT = "parameter: omega, start: 0.5, end: 1.6, max_steps: 2"
V_RHS = "-2*zeta*v - x - gamma*x*r + F*cos(omega*t)"


@dataclasses.dataclass(frozen=True)
class Case:
    """One input and what must come of it.

    kind: its class (one of CLASSES).  name: a short id within the class.
    text: the file's content (str or bytes), or None for a `special` file.
    special: "fifo", "dir", "missing", "dangling", "loop", "sparse", "big", "slash",
        "nul", "long", "symlink" (see :func:`materialize`).
    fails: the commands that must refuse it (exit 2); passes: those that must succeed;
        any other command may do either.
    line: the line the message must name (for the commands in `line_on`, default `fails`).
    words: what the message must contain (for the commands in `fails`).
    argv: a command line instead of the standard ones ("{file}" and "{out}" are replaced):
        the CLI-argument cases.
    names: the message must name this instead of the file (e.g. an option), for argv cases.
    deep: run it through continue and simulate in the fast part too.
    only: run it under these commands only (a valid input too heavy to continue).
    known: command -> reason, for a strict xfail (a failure in code the corpus owner does not
        own).
    """

    kind: str
    name: str
    text: str | bytes | None = None
    special: str | None = None
    fails: tuple[str, ...] = COMMANDS
    passes: tuple[str, ...] = ()
    line: int | None = None
    line_on: tuple[str, ...] | None = None
    words: tuple[str, ...] = ()
    argv: tuple[str, ...] | None = None
    names: str | None = None
    deep: bool = False
    only: tuple[str, ...] | None = None
    known: Mapping[str, str] = dataclasses.field(default_factory=dict)

    @property
    def id(self) -> str:
        return f"{self.kind}/{self.name}"

    @property
    def commands(self) -> tuple[str, ...]:
        return (self.argv[0],) if self.argv else self.only or COMMANDS


def v(rhs: str) -> str:
    """GOOD with the right side of v's equation (line 5) replaced."""
    return GOOD.replace(V_RHS, rhs)


def params(text: str) -> str:
    """GOOD with the parameters' flow mapping (line 2) replaced."""
    return GOOD.replace(PARAMS, text)


def cont(text: str) -> str:
    """GOOD with the continuation's flow mapping (line 8) replaced."""
    return GOOD.replace(CONT, text)


def line(n: int, text: str) -> str:
    """GOOD with line n replaced."""
    lines = GOOD.splitlines()
    lines[n - 1] = text
    return "\n".join(lines) + "\n"


def drop(n: int) -> str:
    lines = GOOD.splitlines()
    del lines[n - 1]
    return "\n".join(lines) + "\n"


def one(equation: str, parameters: str = "omega: 1.0, F: 0.1", extra: str = "") -> str:
    """A one-unknown system with the equation of x on line 4."""
    return (f"name: one\nparameters: {{{parameters}}}\nequations:\n  x: \"{equation}\"\n"
            f"harmonics: 3\ncontinuation: {{parameter: omega, start: 0.5, end: 1.5, "
            f"max_steps: 2}}\n{extra}")


def _case(kind, name, text=None, **kw) -> Case:
    return Case(kind, name, text, **kw)


CHECKS = ("check", "recast")
LATE = ("continue", "simulate")
#: the commands that build the quadratic form (simulate integrates the natural equations)
HB = ("check", "recast", "continue")

# --------------------------------------------------------------------------------------------


def yaml_syntax():
    k = "yaml"
    yield _case(k, "unclosed-flow", GOOD.replace("omega: 0.5}", "omega: 0.5"), line=3,
                words=("YAML syntax error",))
    yield _case(k, "bad-indent", GOOD.replace('  x: "x', '   x: "x'), line=5,
                words=("YAML syntax error",))
    yield _case(k, "tab-indent", GOOD.replace('  v: "v', '\tv: "v'), line=5,
                words=("YAML syntax error",))
    yield _case(k, "unclosed-quote", GOOD.replace('"x\' = v"', '"x\' = v'), words=("YAML",))
    yield _case(k, "colon-colon", line(L_HARM, "harmonics: : 3"), line=L_HARM)
    yield _case(k, "duplicate-key", GOOD + "harmonics: 4\n", line=9, words=("appears twice",))
    yield _case(k, "duplicate-parameter", params(PARAMS + ", zeta: 0.1"), line=L_PARAMS,
                words=("appears twice",))
    yield _case(k, "alias", GOOD.replace("parameters: {", "parameters: &p {") + "other: *p\n",
                line=9, words=("aliases",))
    yield _case(k, "recursive-alias", "a: &a [*a]\n", line=1, words=("aliases",))
    yield _case(k, "two-documents", GOOD + "---\nname: again\n", line=9)
    yield _case(k, "directive", "%YAML 2.0\n---\n" + GOOD, line=1)
    yield _case(k, "nul-char", GOOD.replace("corpus", "cor\x00pus"), line=1,
                words=("character",))
    yield _case(k, "bell-char", GOOD.replace("harmonics: 3", "harmonics: 3\x07"), line=L_HARM)
    yield _case(k, "bad-escape", line(1, 'name: "\\u"'), line=1)
    yield _case(k, "complex-key", GOOD + "? [a, b]\n: 1\n", line=9)
    yield _case(k, "python-tag", GOOD + "x: !!python/object:os.system echo\n", line=9,
                words=("constructor",))
    yield _case(k, "bool-maybe", "a: !!bool maybe\n", line=1, words=("maybe", "!!bool"))
    yield _case(k, "bool-maybe-in-system", line(L_HARM, "harmonics: !!bool maybe"),
                line=L_HARM, words=("maybe",))
    yield _case(k, "int-0x", line(L_HARM, "harmonics: !!int 0x"), line=L_HARM)
    yield _case(k, "float-abc", params("zeta: !!float abc, gamma: 0.1, F: 0.18, omega: 0.5"),
                line=L_PARAMS)
    yield _case(k, "timestamp", line(L_HARM, "harmonics: !!timestamp nope"), line=L_HARM)
    yield _case(k, "binary", line(L_HARM, "harmonics: !!binary '***'"), line=L_HARM)
    yield _case(k, "set", line(L_HARM, "harmonics: !!set {a, b}"), line=L_HARM)
    yield _case(k, "omap-parameters", line(L_PARAMS, "parameters: !!omap [{omega: 1}]"),
                line=L_PARAMS)
    yield _case(k, "str-tag-number", line(L_HARM, "harmonics: !!str 3"), line=L_HARM)
    yield _case(k, "custom-tag", line(L_HARM, "harmonics: !custom 3"), line=L_HARM)
    yield _case(k, "int-5000-digits", line(L_HARM, "harmonics: " + "7" * 5000), line=L_HARM)
    yield _case(k, "deep-flow", "a: " + "[" * 200 + "]" * 200 + "\n", line=1)
    yield _case(k, "too-deep-flow", "a: " + "[" * 1200 + "]" * 1200 + "\n", line=1)
    yield _case(k, "deep-block", "".join(" " * i + "k:\n" for i in range(40)) + " " * 40 + "k: 1\n")
    yield _case(k, "only-comment", "# nothing here\n", words=("empty",))
    yield _case(k, "only-separator", "---\n", words=("empty",))
    yield _case(k, "only-end", "...\n", words=("YAML",))
    yield _case(k, "null", "null\n", words=("empty",))
    yield _case(k, "tilde", "~\n", words=("empty",))
    yield _case(k, "scalar", "hello\n", words=("mapping",))
    yield _case(k, "number", "3\n", words=("mapping",))
    yield _case(k, "list", "- 1\n- 2\n", words=("mapping",))
    yield _case(k, "empty-mapping", "{}\n", words=("missing",))
    yield _case(k, "flow-document", "{" + GOOD.replace("\n", ", ") + "}\n")
    yield _case(k, "json", '{"name": "j", "parameters": {"omega": 1}, "equations": '
                           '{"x": "x\' = -x + cos(omega*t)"}, "continuation": '
                           '{"parameter": "omega", "start": 0.5, "end": 1.5}}\n',
                fails=(), passes=("check", "recast"))
    yield _case(k, "crlf", GOOD.replace("\n", "\r\n"), fails=(), passes=COMMANDS, deep=True)
    yield _case(k, "cr-only", GOOD.replace("\n", "\r"), fails=(), passes=("check", "recast"))
    yield _case(k, "comments-everywhere", "\n".join(f"{ln}  # note" if ln else ln
                                                    for ln in GOOD.splitlines()) + "\n",
                fails=(), passes=CHECKS)
    yield _case(k, "block-style", GOOD.replace(f"{{{PARAMS}}}",
                                               "\n  zeta: 0.05\n  gamma: 0.1\n  F: 0.18\n"
                                               "  omega: 0.5"), fails=(), passes=CHECKS)
    yield _case(k, "folded-equation", GOOD.replace(f'  v: "v\' = {V_RHS}"',
                                                   "  v: >-\n    v' = -2*zeta*v - x\n"
                                                   "    - gamma*x*r + F*cos(omega*t)"),
                fails=(), passes=CHECKS)


def schema():
    k = "schema"
    yield _case(k, "missing-name", drop(1), words=("missing required key `name`",))
    yield _case(k, "missing-parameters", drop(2), words=("`parameters`",))
    yield _case(k, "missing-equations", "\n".join(ln for i, ln in enumerate(GOOD.splitlines(), 1)
                                                  if i not in (3, 4, 5, 6)) + "\n",
                words=("`equations`",))
    yield _case(k, "unknown-key", GOOD + "harmonic: 3\n", line=9, words=("unknown key",))
    yield _case(k, "misspelt-key", line(L_HARM, "harmonix: 3"), line=L_HARM,
                words=("did you mean 'harmonics'",))
    yield _case(k, "unknown-setting", cont(CONT + ", strat: 0.5"), line=L_CONT,
                words=("strat",))
    yield _case(k, "missing-start", cont("parameter: omega, end: 1.6"), line=L_CONT,
                words=("start",))
    yield _case(k, "missing-end", cont("parameter: omega, start: 0.5"), line=L_CONT,
                words=("end",))
    yield _case(k, "missing-parameter", cont("start: 0.5, end: 1.6"), line=L_CONT,
                words=("parameter",))
    yield _case(k, "no-continuation", drop(L_CONT), fails=("continue",), deep=True,
                words=("continuation",))
    yield _case(k, "null-continuation", line(L_CONT, "continuation: ~"), fails=("continue",),
                deep=True)
    yield _case(k, "equations-list", GOOD.replace('  x: "x', '  - "x').replace('  v: "v', '  - "v')
                .replace('  r: "0', '  - "0'), line=3, words=("`equations` must be a mapping",))
    yield _case(k, "equations-string", line(3, 'equations: "x\' = -x"').replace(
        '  x: "x\' = v"\n', "").replace(f'  v: "v\' = {V_RHS}"\n', "").replace(
        '  r: "0 = r - x*x"\n', ""), line=3)
    yield _case(k, "equations-null", line(3, "equations:").replace('  x: "x\' = v"\n', "")
                .replace(f'  v: "v\' = {V_RHS}"\n', "").replace('  r: "0 = r - x*x"\n', ""),
                line=3)
    yield _case(k, "equations-empty", line(3, "equations: {}").replace('  x: "x\' = v"\n', "")
                .replace(f'  v: "v\' = {V_RHS}"\n', "").replace('  r: "0 = r - x*x"\n', ""),
                line=3)
    yield _case(k, "equation-mapping", line(L_X, '  x: {rhs: "x\' = v"}'), line=L_X,
                words=("must be a string",))
    yield _case(k, "equation-list", line(L_X, '  x: ["x\' = v"]'), line=L_X)
    yield _case(k, "equation-number", line(L_X, "  x: 3"), line=L_X)
    yield _case(k, "equation-null", line(L_X, "  x:"), line=L_X)
    yield _case(k, "parameters-list", line(L_PARAMS, "parameters: [1, 2]"), line=L_PARAMS)
    yield _case(k, "parameters-string", line(L_PARAMS, "parameters: omega"), line=L_PARAMS)
    yield _case(k, "parameters-null", line(L_PARAMS, "parameters:"))
    yield _case(k, "parameter-nested", params("zeta: {value: 0.05}, gamma: 0.1, F: 0.18, "
                                              "omega: 0.5"), line=L_PARAMS)
    yield _case(k, "continuation-list", line(L_CONT, "continuation: [omega, 0.5, 1.6]"),
                line=L_CONT)
    yield _case(k, "continuation-string", line(L_CONT, "continuation: omega"), line=L_CONT)
    yield _case(k, "continuation-nested", cont("parameter: {name: omega}, start: 0.5, end: 1.6"),
                line=L_CONT)
    yield _case(k, "guess-list", GOOD + "initial_guess: [1, 2]\n", line=9)
    yield _case(k, "guess-unknown", GOOD + "initial_guess: {y: 1}\n", line=9,
                words=("'y'",))
    yield _case(k, "guess-coefficient-name", GOOD + "initial_guess: {x: {q1: 1}}\n", line=9)
    yield _case(k, "guess-s0", GOOD + "initial_guess: {x: {s0: 1}}\n", line=9)
    yield _case(k, "guess-nested", GOOD + "initial_guess: {x: {c1: {a: 1}}}\n", line=9)
    yield _case(k, "guess-huge-index", GOOD + "initial_guess: {x: {c99999999: 0.1}}\n",
                fails=(), deep=True)
    yield _case(k, "guess-5000-digit-index", GOOD + "initial_guess: {x: {c" + "9" * 5000
                + ": 0.1}}\n", line=9)
    yield _case(k, "definitions-list", GOOD + "definitions: [r]\n", line=9)
    yield _case(k, "definitions-unknown", GOOD + 'definitions: {y: "x*x"}\n', line=9,
                words=("'y'",))
    yield _case(k, "definitions-number", GOOD + "definitions: {r: 3}\n", line=9)
    yield _case(k, "definitions-bad-expr", GOOD + 'definitions: {r: "x**"}\n', line=9)
    yield _case(k, "integer-keys", GOOD + "1: 2\n", line=9)
    yield _case(k, "integer-unknown", line(L_X, '  1: "x\' = v"'), line=L_X)
    yield _case(k, "empty-unknown-name", line(L_X, '  "": "x\' = v"'), line=L_X)
    yield _case(k, "null-name", line(1, "name:"), line=1)
    yield _case(k, "empty-name", line(1, 'name: ""'), line=1)
    yield _case(k, "parameters-empty", "name: e\nparameters: {}\nequations: {x: \"x' = -x\"}\n",
                words=("parameter",))
    yield _case(k, "gears-key-without-content", "gears: 3\n", words=())
    yield _case(k, "pump-key-only", "pistons: 3\n", words=())


def types():
    k = "types"
    yield _case(k, "harmonics-string", line(L_HARM, 'harmonics: "3"'), line=L_HARM,
                words=("`harmonics`",))
    yield _case(k, "harmonics-float", line(L_HARM, "harmonics: 3.5"), line=L_HARM)
    yield _case(k, "harmonics-float-integral", line(L_HARM, "harmonics: 3.0"), fails=())
    yield _case(k, "harmonics-bool", line(L_HARM, "harmonics: true"), line=L_HARM)
    yield _case(k, "harmonics-list", line(L_HARM, "harmonics: [3]"), line=L_HARM)
    yield _case(k, "period-float", GOOD + "period: 1.5\n", line=9)
    yield _case(k, "period-string", GOOD + "period: two\n", line=9)
    yield _case(k, "recast-string", GOOD + "recast: yes please\n", line=9)
    yield _case(k, "recast-int", GOOD + "recast: 1\n", line=9)
    yield _case(k, "autonomous-string", GOOD + "autonomous: maybe\n", line=9)
    yield _case(k, "free-number", GOOD + "free: 3\n", line=9)
    yield _case(k, "free-unknown", GOOD + "free: x\n", line=9)
    yield _case(k, "name-number", line(1, "name: 123"), line=1)
    yield _case(k, "name-list", line(1, "name: [a]"), line=1)
    yield _case(k, "description-list", GOOD + "description: [1, 2]\n", line=9)
    yield _case(k, "output-number", GOOD + "output: 5\n", line=9)
    yield _case(k, "parameter-string", params("zeta: abc, gamma: 0.1, F: 0.18, omega: 0.5"),
                line=L_PARAMS, words=("'zeta'",))
    yield _case(k, "parameter-bool", params("zeta: true, gamma: 0.1, F: 0.18, omega: 0.5"),
                line=L_PARAMS)
    yield _case(k, "parameter-null", params("zeta: ~, gamma: 0.1, F: 0.18, omega: 0.5"),
                line=L_PARAMS)
    yield _case(k, "parameter-list", params("zeta: [1], gamma: 0.1, F: 0.18, omega: 0.5"),
                line=L_PARAMS)
    yield _case(k, "parameter-date", params("zeta: 2020-01-01, gamma: 0.1, F: 0.18, omega: 0.5"),
                line=L_PARAMS)
    yield _case(k, "parameter-quoted-number", params('zeta: "0.05", gamma: 0.1, F: 0.18, '
                                                     'omega: 0.5'), line=L_PARAMS)
    yield _case(k, "start-string", cont("parameter: omega, start: a, end: 1.6"), line=L_CONT)
    yield _case(k, "end-bool", cont("parameter: omega, start: 0.5, end: true"), line=L_CONT)
    yield _case(k, "order-float", cont(CONT + ", order: 2.5"), line=L_CONT)
    yield _case(k, "tolerance-string", cont(CONT + ', tolerance: "1e-8"'), line=L_CONT)
    yield _case(k, "max-steps-float", cont("parameter: omega, start: 0.5, end: 1.6, "
                                           "max_steps: 2.5"), line=L_CONT)
    yield _case(k, "solver-number", cont(CONT + ", solver: 3"), line=L_CONT)
    yield _case(k, "solver-bogus", cont(CONT + ", solver: fast"), line=L_CONT)
    yield _case(k, "lattice-bogus", cont(CONT + ", lattice: half"), line=L_CONT)
    yield _case(k, "linear-solver-bogus", cont(CONT + ", linear_solver: magic"), line=L_CONT)
    yield _case(k, "solver-and-lattice", cont(CONT + ", solver: full, lattice: auto"),
                line=L_CONT)
    yield _case(k, "parameter-number", cont("parameter: 5, start: 0.5, end: 1.6"), line=L_CONT)
    yield _case(k, "guess-string", GOOD + "initial_guess: {x: big}\n", line=9)
    yield _case(k, "guess-bool", GOOD + "initial_guess: {x: true}\n", line=9)


def numbers():
    k = "numbers"
    for h in ("-1", "0", "5001", "1000000000", "1e308", ".inf", ".nan"):
        yield _case(k, f"harmonics={h}", line(L_HARM, f"harmonics: {h}"), line=L_HARM,
                    words=("`harmonics`",))
    for p in ("0", "-1", ".inf"):
        yield _case(k, f"period={p}", GOOD + f"period: {p}\n", line=9, words=("`period`",))
    yield _case(k, "period=1e12", GOOD + "period: 1000000000000\n", line=L_V,
                words=("the period 1000000000000",))
    for val in (".nan", ".inf", "-.inf"):
        yield _case(k, f"parameter={val}", params(f"zeta: {val}, gamma: 0.1, F: 0.18, "
                                                  f"omega: 0.5"), line=L_PARAMS,
                    words=("finite",))
    yield _case(k, "parameter=1e308-in-product", params("zeta: 1e308, gamma: 0.1, F: 0.18, "
                                                        "omega: 0.5"), line=L_V,
                words=("not a finite number",), fails=HB)
    yield _case(k, "parameter=1e308-squared", v(V_RHS + " + zeta*zeta*x"), fails=(),
                passes=CHECKS)
    yield _case(k, "parameter-overflow-squared", params("zeta: 1e200, gamma: 0.1, F: 0.18, "
                                                        "omega: 0.5").replace(V_RHS, V_RHS +
                                                                              " + zeta*zeta*x"),
                line=L_V, words=("not a finite number",), fails=HB)
    yield _case(k, "parameter-tiny", params("zeta: 1e-320, gamma: 0.1, F: 0.18, omega: 0.5"),
                fails=(), passes=CHECKS, deep=True)
    for start in ("1e308", "-1e308", ".nan", ".inf", "-.inf", "1e-320"):
        huge = start in ("1e308", "-1e308")
        fails = ("continue",) if huge else COMMANDS if start in (".nan", ".inf", "-.inf") else ()
        yield _case(k, f"start={start}", cont(f"parameter: omega, start: {start}, end: 1.6, "
                                              f"max_steps: 2"),
                    line=L_CONT if fails == COMMANDS else None, fails=fails, deep=True)
    for end in (".nan", ".inf", "1e308"):
        yield _case(k, f"end={end}", cont(f"parameter: omega, start: 0.5, end: {end}, "
                                          f"max_steps: 2"),
                    fails=() if end == "1e308" else COMMANDS, deep=True,
                    line=None if end == "1e308" else L_CONT)
    yield _case(k, "start=end", cont("parameter: omega, start: 0.5, end: 0.5"), line=L_CONT)
    for key, bad in (("order", "0"), ("order", "1"), ("order", "-3"), ("order", "100000"),
                     ("tolerance", "0"), ("tolerance", "-1"), ("tolerance", ".nan"),
                     ("tolerance", "1e308"), ("max_steps", "0"), ("max_steps", "-1"),
                     ("residual_tol", "-1"),
                     ("newton_tol", "0"), ("newton_tol", ".nan"), ("max_newton", "0"),
                     ("max_newton", "-5"), ("min_step", "0"), ("min_step", "-1"),
                     ("max_step", "0"), ("max_step", "1e-12"), ("max_step", ".inf")):
        yield _case(k, f"{key}={bad}", cont(f"parameter: omega, start: 0.5, end: 1.6, "
                                            f"{key}: {bad}"), line=L_CONT, words=(key,),
                    fails=HB if bad == "1e-12" else COMMANDS,
                    )
    yield _case(k, "max_steps=1e9-ok", cont("parameter: omega, start: 0.5, end: 1.6, "
                                            "max_steps: 1000000000"), fails=())
    yield _case(k, "guess=1e308", GOOD + "initial_guess: {x: 1e308}\n", fails=LATE,
                deep=True)
    yield _case(k, "guess-coefficient=1e300", GOOD + "initial_guess: {x: {c1: 1e300}}\n",
                fails=LATE, deep=True)
    yield _case(k, "guess=nan", GOOD + "initial_guess: {x: .nan}\n", line=9)
    yield _case(k, "guess-coefficient=inf", GOOD + "initial_guess: {x: {c1: .inf}}\n", line=9)
    yield _case(k, "harmonic-multiple-huge", v(V_RHS + " + cos(1000000*omega*t)"), line=L_V,
                words=("harmonic",))
    yield _case(k, "harmonic-multiple-1e308", v(V_RHS + " + cos(1e308*omega*t)"), line=L_V)
    yield _case(k, "harmonic-multiple-fraction", v(V_RHS + " + cos(0.5*omega*t)"), line=L_V,
                words=("integer",))
    yield _case(k, "harmonic-multiple-tiny", v(V_RHS + " + cos(1e-300*omega*t)"), line=L_V)
    yield _case(k, "harmonic-multiple-parameter", params(PARAMS + ", k: 2.5").replace(
        V_RHS, V_RHS + " + cos(k*omega*t)"), line=L_V)
    yield _case(k, "forcing-above-H", v(V_RHS + " + cos(7*omega*t)"), fails=(), passes=CHECKS,
                deep=True)
    yield _case(k, "literal-1e999", v(V_RHS + " + 1e999*x"), line=L_V, words=("finite",))
    yield _case(k, "literal-power-overflow", v(V_RHS + " + 10.0**400*x"), line=L_V)
    yield _case(k, "literal-int-power", v(V_RHS + " + 10**400*x"), line=L_V)
    yield _case(k, "literal-tower", v(V_RHS + " + 9**9**9*x"), line=L_V)
    yield _case(k, "literal-product-overflow", v(V_RHS + " + 1e300*1e300*x"), line=L_V,
                words=("beyond the range",))
    yield _case(k, "literal-big-int", v(V_RHS + " + " + "9" * 4000 + "*x"), line=L_V)
    yield _case(k, "literal-huge-int", v(V_RHS + " + " + "9" * 5000 + "*x"), line=L_V)
    yield _case(k, "big-int-product", v(V_RHS + " + " + "*".join(["9" * 1000] * 6) + "*x"),
                line=L_V)
    yield _case(k, "exp-1e6", one("x' = -x + exp(1e6)*cos(omega*t)"), line=4,
                words=("overflows", "exp"))
    yield _case(k, "exp-1000", one("x' = -x + exp(1000)*cos(omega*t)"), line=4,
                words=("overflows",))
    yield _case(k, "exp-tower", one("x' = -x + exp(exp(exp(exp(10))))*cos(omega*t)"), line=4)
    yield _case(k, "exp-of-parameter", one("x' = -x + exp(a)*cos(omega*t)",
                                           "omega: 1.0, a: 1e6"), line=4,
                words=("not a finite number",), fails=HB)
    yield _case(k, "exp-of-big-int", one("x' = -x + exp(" + "*".join(["9" * 300] * 2)
                                         + ")*cos(omega*t)"), line=4)
    yield _case(k, "sin-of-huge", one("x' = -x + sin(2**999)*cos(omega*t)"), fails=(),
                passes=CHECKS)
    yield _case(k, "log-0", one("x' = -x + log(0)*cos(omega*t)"), line=4)
    yield _case(k, "log-negative", one("x' = -x + log(-1)*cos(omega*t)"), line=4)
    yield _case(k, "sqrt-negative", one("x' = -x + sqrt(-2)*cos(omega*t)"), line=4)
    yield _case(k, "cube-root-negative", one("x' = -x + (-8)**(1/3)*cos(omega*t)"), line=4)
    yield _case(k, "divide-by-zero", one("x' = -x/0 + cos(omega*t)"), line=4)
    yield _case(k, "zero-to-negative", one("x' = -x + 0**-1*cos(omega*t)"), line=4)
    yield _case(k, "parameter-divide-by-zero", one("x' = -x/a + cos(omega*t)", "omega: 1.0, a: 0"),
                line=4, fails=HB)
    yield _case(k, "power-above-64", one("x' = -x**65 + cos(omega*t)"), line=4, words=("64",))
    yield _case(k, "power-1001", one("x' = -x**1001 + cos(omega*t)"), line=4)
    yield _case(k, "power-tiny", one("x' = -x - x**1e-13 + cos(omega*t)"), fails=(),
                passes=CHECKS)
    yield _case(k, "power-float-integer", one("x' = -x - x**3.0 + cos(omega*t)"), fails=(),
                passes=CHECKS)
    yield _case(k, "power-of-parameter", one("x' = -x**a + cos(omega*t)", "omega: 1.0, a: 1e308"),
                line=4)
    yield _case(k, "complex-literal", one("x' = -x + 1j*cos(omega*t)"), line=4)


def names():
    k = "names"
    yield _case(k, "unknown-name", v(V_RHS + " + foo*x"), line=L_V, words=("unknown name 'foo'",))
    yield _case(k, "misspelt-parameter", v(V_RHS.replace("gamma", "gama")), line=L_V,
                words=("did you mean 'gamma'",))
    yield _case(k, "unknown-function", v(V_RHS + " + foo(x)"), line=L_V,
                words=("unknown function",))
    yield _case(k, "unicode-unknown", GOOD.replace("  r: \"0 = r - x*x\"", "  ξ: \"0 = ξ - x*x\"")
                .replace("gamma*x*r", "gamma*x*ξ"), line=L_R,
                words=("'ξ'", "not an ASCII identifier", "'xi'"))
    yield _case(k, "unicode-unknown-capital", one("Ξ' = -Ξ + cos(omega*t)").replace(
        '  x: "', '  Ξ: "'), line=4, words=("'Ξ'", "'Xi'"))
    yield _case(k, "unicode-parameter", params("ζ: 0.05, gamma: 0.1, F: 0.18, omega: 0.5")
                .replace("2*zeta", "2*ζ"), line=L_PARAMS, words=("'ζ'", "ASCII"))
    yield _case(k, "unicode-in-expression", v(V_RHS + " + ξ*x"), line=L_V,
                words=("'ξ'", "column", "ASCII"))
    yield _case(k, "fullwidth-letter", v(V_RHS + " + ｘ"), line=L_V, words=("ASCII",))
    yield _case(k, "unicode-minus", v(V_RHS + " − x"), line=L_V, words=("ASCII",))
    yield _case(k, "unicode-left-side", line(L_X, '  x: "ξ\' = v"'), line=L_X, words=("ASCII",))
    yield _case(k, "accented-unknown", one("é' = -é + cos(omega*t)").replace('  x: "', '  é: "'),
                line=4, words=("'e'",))
    yield _case(k, "emoji-unknown", one("x' = -x + cos(omega*t)").replace('  x: "', '  x😀: "'),
                line=4)
    for kw in ("lambda", "if", "class", "None", "True", "import"):
        yield _case(k, f"keyword-parameter-{kw}", params(PARAMS + f", {kw}: 1.0"), line=L_PARAMS,
                    words=("reserved",) if kw != "True" else ())   # `True:` is a boolean key
    yield _case(k, "keyword-unknown", one("lambda' = -lambda + cos(omega*t)").replace(
        '  x: "', '  lambda: "'), line=4)
    yield _case(k, "function-parameter", params(PARAMS + ", exp: 1.0"), line=L_PARAMS,
                words=("reserved",))
    yield _case(k, "pi-parameter", params(PARAMS + ", pi: 3.0"), line=L_PARAMS)
    yield _case(k, "t-parameter", params(PARAMS + ", t: 1.0"), line=L_PARAMS, words=("`t`",))
    yield _case(k, "t-unknown", line(L_R, '  t: "0 = t - x*x"').replace("x*r", "x*t"),
                line=L_R, words=("`t`",))
    yield _case(k, "parameter-is-unknown", params(PARAMS + ", x: 1.0"), line=L_PARAMS)
    yield _case(k, "aux-unknown", GOOD.replace('  r: "0 = r - x*x"', '  aux_r: "0 = aux_r - x*x"')
                .replace("gamma*x*r", "gamma*x*aux_r"), line=L_R, words=("aux_",), fails=HB)
    yield _case(k, "dot-clash", one("x'' = -x + cos(omega*t)", "omega: 1.0, x_dot: 2.0"),
                line=4, words=("x_dot",))
    yield _case(k, "rate-suffix-parameter", params(PARAMS + ", x__rate: 1.0"), line=L_PARAMS,
                words=("reserved",))
    yield _case(k, "cyclic-name", params(PARAMS + ", x__cyclic2: 1.0"), line=L_PARAMS)
    yield _case(k, "cyclic_sum-parameter", params(PARAMS + ", cyclic_sum: 1.0"), line=L_PARAMS)
    yield _case(k, "dunder-import", v(V_RHS + " + __import__('os')"), line=L_V)
    yield _case(k, "attribute", v(V_RHS + " + x.real"), line=L_V, words=("attribute",))
    yield _case(k, "subscript", v(V_RHS + " + x[0]"), line=L_V)
    yield _case(k, "lambda-expression", v("(lambda: x)()"), line=L_V)
    yield _case(k, "string-literal", v(V_RHS + " + 'x'"), line=L_V)
    yield _case(k, "keyword-argument", v(V_RHS + " + cos(x=1)"), line=L_V)
    yield _case(k, "omega-missing", one("x' = -x + cos(w*t)", "w: 1.0").replace(
        "parameter: omega", "parameter: w"), line=4, words=("omega",))
    yield _case(k, "continuation-parameter-unknown", cont("parameter: x, start: 0.5, end: 1.6"),
                line=L_CONT)
    yield _case(k, "left-side-other", line(L_X, '  x: "v\' = v"'), line=L_X,
                words=("left side",))
    yield _case(k, "third-derivative", line(L_X, "  x: \"x''' = v\""), line=L_X)
    yield _case(k, "derivative-on-right", v(V_RHS + " + zeta'"), line=L_V)
    yield _case(k, "no-equals", line(L_X, '  x: "x\' v"'), line=L_X, words=("'='",))
    yield _case(k, "double-equals", line(L_X, '  x: "x\' == v"'), line=L_X)
    yield _case(k, "empty-right-side", line(L_X, '  x: "x\' ="'), line=L_X, words=("empty",))
    yield _case(k, "not-determined", GOOD.replace('  r: "0 = r - x*x"', '  r: "0 = x - 1"')
                .replace("gamma*x*r", "gamma*x"), line=L_R, words=("'r' does not appear",),
                fails=HB)
    yield _case(k, "structurally-singular", one("x' = v").replace(
        '  x: "x\' = v"', '  x: "x\' = v"\n  v: "v\' = -x + cos(omega*t)"\n  a: "0 = a + b"\n'
        '  b: "0 = v - x"'), line=7, words=("structurally singular",), fails=HB)
    yield _case(k, "constant-equation", GOOD.replace('  r: "0 = r - x*x"',
                                                     '  r: "0 = r - x*x"\n  q: "0 = 1 + F"'),
                line=7)
    yield _case(k, "autonomous-with-forcing", cont("parameter: F, start: 0.1, end: 0.2")
                + "autonomous: true\n", line=L_V,
                fails=CHECKS, words=("autonomous",))


def sizes():
    k = "sizes"
    yield _case(k, "flat-sum-1000", v(V_RHS + " + " + " + ".join(["0.001*x"] * 1000)),
                fails=(), passes=COMMANDS, deep=True)
    yield _case(k, "flat-sum-1000-distinct", v(V_RHS + " + " + " + ".join(
        f"{j}e-6*x*x" for j in range(1000))), fails=(), passes=CHECKS)
    yield _case(k, "flat-difference-4000", v(V_RHS + " + " + "-".join(["x"] * 4000)), fails=(),
                passes=HB)      # stiff: RK4 at 64 steps diverges
    yield _case(k, "flat-difference-3000", v(V_RHS + " - " + "-".join(["F*x"] * 3000)),
                fails=(), passes=CHECKS)
    yield _case(k, "flat-product-1000", one("x' = -x + " + "*".join(["1.0"] * 1000)
                                            + "*cos(omega*t)"), fails=(), passes=CHECKS)
    yield _case(k, "long-sum-with-bad-term", v(V_RHS + " + " + "+".join(["x"] * 4000) + "+ foo"),
                line=L_V, words=("foo",))
    yield _case(k, "long-sum-syntax-error", v(V_RHS + " + " + "+".join(["x"] * 4000) + "+ ("),
                line=L_V, words=("cannot parse",))
    yield _case(k, "equation-20001-chars", v(V_RHS + " + " + "x" * 20001), line=L_V,
                words=("20000",))
    yield _case(k, "equation-1MB", v(V_RHS + " + " + "+".join(["x"] * 500000)), line=L_V,
                words=("20000",))
    yield _case(k, "definition-huge", GOOD + "definitions: {r: \"" + "+".join(["x*x"] * 10000)
                + "\"}\n", line=9, words=("20000",))
    yield _case(k, "nested-parentheses-150", v(V_RHS + " + 0.01*" + "(" * 150 + "x" + ")" * 150),
                fails=(), passes=CHECKS)
    yield _case(k, "nested-parentheses-300", v(V_RHS + " + " + "(" * 300 + "x" + ")" * 300),
                line=L_V)
    yield _case(k, "nested-signs-50", v(V_RHS + " + 0.01*" + "-" * 50 + "x"), fails=(),
                passes=CHECKS)
    yield _case(k, "nested-signs-5000", v(V_RHS + " + " + "-" * 5000 + "x"), line=L_V,
                words=("nested",))
    yield _case(k, "nested-signs-15000", v(V_RHS + " + " + "-" * 15000 + "x"), line=L_V)
    yield _case(k, "nested-exp-100", one("x' = -x + " + "exp(" * 100 + "x" + ")" * 100),
                line=4, words=("nested", "60"))
    yield _case(k, "nested-sin-20", one("x' = -x + 0.1*" + "sin(" * 20 + "x" + ")" * 20
                                        + " + cos(omega*t)"), fails=(), passes=CHECKS)
    yield _case(k, "power-tower", one("x' = -x + " + "x**" * 100 + "2"), line=4)
    yield _case(k, "sum-power-expansion", one("x' = -x + (x + F + omega + 1)**64"), line=4,
                words=("10000",))
    yield _case(k, "product-of-sums", v(V_RHS + " + " + "*".join(
        "(" + "+".join(f"{j}*x" for j in range(1, 12)) + f"+{i})" for i in range(12))),
                line=L_V, words=("terms",))
    yield _case(k, "high-degree-product", one("x' = -x + (x*F + 1)**64*(x + 2)**64"), line=4,
                words=("degree",))
    yield _case(k, "power-64-ok", one("x' = -x - 1e-30*(x + 1)**64 + cos(omega*t)"), fails=(),
                passes=CHECKS)
    yield _case(k, "many-time-functions", one("x' = -x + " + " + ".join(
        f"1e-3*x*cos({j}*omega*t)" for j in range(1, 200))), fails=(), passes=CHECKS)
    yield _case(k, "many-parameters", params(PARAMS + "".join(f", p{j}: {j}.0"
                                                              for j in range(5000))),
                fails=(), passes=CHECKS)
    yield _case(k, "many-equations", "name: many\nparameters: {omega: 1.0}\nequations:\n"
                + "".join(f'  x{j}: "x{j}\' = -x{j} + cos(omega*t)"\n' for j in range(300))
                + "harmonics: 2\ncontinuation: {parameter: omega, start: 0.5, end: 1.5, "
                  "max_steps: 2}\n", fails=(), passes=CHECKS, only=CHECKS)  # continue: > 90 s
    yield _case(k, "long-description", GOOD + "description: " + "d" * 1_000_000 + "\n",
                fails=(), passes=CHECKS)
    yield _case(k, "long-name", line(1, "name: " + "n" * 100000), fails=(), passes=CHECKS)
    yield _case(k, "file-5MiB", None, special="big", words=("4194304",))
    yield _case(k, "sparse-64MiB", None, special="sparse", words=("4194304",))


def files():
    k = "files"
    yield _case(k, "fifo", None, special="fifo", words=("FIFO", "not a regular file"))
    yield _case(k, "directory", None, special="dir", words=("directory",))
    yield _case(k, "missing", None, special="missing", words=("cannot read",))
    yield _case(k, "dangling-symlink", None, special="dangling", words=("cannot read",))
    yield _case(k, "symlink-loop", None, special="loop", words=("cannot read",))
    yield _case(k, "trailing-slash", None, special="slash", fails=(), passes=CHECKS)  # pathlib
    yield _case(k, "nul-in-path", None, special="nul", words=("cannot read",))
    yield _case(k, "path-too-long", None, special="long", words=("cannot read",))
    yield _case(k, "symlink-to-good", None, special="symlink", fails=(), passes=COMMANDS)
    yield _case(k, "latin-1", (GOOD + "description: caf\xe9\n").encode("latin-1"), line=9,
                words=("UTF-8",))
    yield _case(k, "utf-16", GOOD.encode("utf-16"), line=1, words=("UTF-8",))
    yield _case(k, "utf-8-bom", b"\xef\xbb\xbf" + GOOD.encode(), fails=(), passes=CHECKS)
    yield _case(k, "binary", bytes(random.Random(7).randrange(256) for _ in range(4000)),
                words=("UTF-8",))
    yield _case(k, "nul-bytes", GOOD.encode() + b"\x00" * 100, words=("character",))
    yield _case(k, "empty", b"", words=("empty",))
    yield _case(k, "whitespace", b"   \n\n\t\n", words=())
    yield _case(k, "unicode-description", GOOD + "description: Δ ≈ 0.1 µm, ξ\n", fails=(),
                passes=CHECKS)


def quadratic():
    """Terms the quadratic form cannot hold, with `recast: false`."""
    k = "quadratic"
    for name, term, words in (("cubic", "x*x*x", ("cubic",)), ("power-3", "x**3", ("cubic",)),
                              ("quartic", "x*x*x*x", ("quartic",)),
                              ("division", "1/(1 + x*x)", ("auxiliary",)),
                              ("sqrt", "sqrt(1 + x*x)", ("auxiliary",)),
                              ("half-power", "(1 + x*x)**0.5", ("auxiliary",)),
                              ("exp", "exp(x)", ()), ("sin", "sin(x)", ()),
                              ("omega-cubic", "omega*x*v", ("cubic",)),
                              ("abs", "abs(x)", ("smooth_abs",)),
                              ("deadzone", "deadzone(x, 1, 0.1)", ()),
                              ("smooth-abs", "smooth_abs(x, 0.1)", ()),
                              ("negative-power", "x**-2", ("auxiliary",)),
                              ("time-division", "1/(2 + cos(omega*t))", ())):
        yield _case(k, name, v(V_RHS + f" + {term}") + "recast: false\n", line=L_V,
                    words=words, fails=HB)
    yield _case(k, "max", v(V_RHS + " + max(x, 0)"), line=L_V, words=("smooth_max",))
    yield _case(k, "sign", v(V_RHS + " + sign(x)"), line=L_V, words=("smooth_sign",))
    yield _case(k, "heaviside", v(V_RHS + " + Heaviside(x)"), line=L_V)
    yield _case(k, "abs-of-parameter", v(V_RHS + " + abs(zeta)*x"), fails=(), passes=CHECKS)
    yield _case(k, "exponent-unknown", v(V_RHS + " + 2**x"), line=L_V, words=("exponent",))
    yield _case(k, "time-outside-trig", v(V_RHS + " + t*x"), line=L_V, words=("time",),
                fails=HB)
    yield _case(k, "exp-of-time", v(V_RHS + " + exp(t)"), line=L_V)
    yield _case(k, "nonlinear-time", v(V_RHS + " + cos(omega*t*t)"), line=L_V)
    yield _case(k, "phase-unknown", v(V_RHS + " + cos(omega*t + x)"), line=L_V)
    yield _case(k, "recast-ok-natural", v(V_RHS + " - 0.01*x**3/(1 + x**2) - 0.01*sin(x)"),
                fails=(), passes=COMMANDS, deep=True)


def functions():
    """Arguments of the smoothed forms and the other functions out of their ranges."""
    k = "functions"
    for call, what in (("deadzone(x, 1, 0)", "eta"), ("deadzone(x, 1, -0.1)", "eta"),
                       ("deadzone(x, -1, 0.1)", "half_gap"), ("deadzone(x, 0, 0.1)", "half_gap"),
                       ("deadzone(x, 1, 1e-200)", "eta"), ("deadzone(x, 1, eta)", "eta"),
                       ("deadzone(x, gap, 0.1)", "half_gap"),
                       ("smooth_abs(x, 0)", "eta"), ("smooth_abs(x, -1)", "eta"),
                       ("smooth_sign(x, 0)", "eta"), ("smooth_sign(x, -0.5)", "eta"),
                       ("smooth_max(x, v, 0)", "eta"), ("smooth_max(x, 0, -1)", "eta"),
                       ("smooth_min(x, v, 0)", "eta"), ("smooth_min(x, 0, -1e-3)", "eta"),
                       ("smooth_abs(x, 1e200)", "eta")):
        yield _case(k, call.replace(" ", ""), params(PARAMS + ", eta: 0, gap: -0.5")
                    .replace(V_RHS, V_RHS + f" + {call}"), line=L_V,
                    words=(what, "positive", "equation 'v'"))
    for call in ("deadzone(x, 1)", "deadzone(x, 1, 0.1, 2)", "smooth_abs(x)",
                 "smooth_max(x, 0.1)", "deadzone(x, v, 0.1)", "smooth_abs(x, v)",
                 "deadzone(x, cos(omega*t), 0.1)"):
        yield _case(k, call.replace(" ", ""), v(V_RHS + f" + {call}"), line=L_V)
    for call in ("deadzone(x, 1, 0.1)", "smooth_abs(x, 0.01)", "smooth_max(x, v, 0.1)",
                 "deadzone(x, gap, eta)"):
        yield _case(k, "ok-" + call.replace(" ", ""), params(PARAMS + ", eta: 0.05, gap: 0.5")
                    .replace(V_RHS, V_RHS + f" + 0.01*{call}"), fails=(), passes=COMMANDS,
                    deep=call == "deadzone(x, 1, 0.1)")
    for call in ("exp()", "exp(x, v)", "atan(x, v)", "cos()", "sqrt(x, 2)", "log(x, 10)"):
        yield _case(k, call.replace(" ", ""), v(V_RHS + f" + {call}"), line=L_V)
    for call in ("cyclic_sum(x, 0)", "cyclic_sum(x, -2)", "cyclic_sum(x, 2.5)",
                 "cyclic_sum(x + 1, 2)", "cyclic_sum(x)", "cyclic_sum(foo, 2)",
                 "cyclic_sum(x, n)"):
        yield _case(k, call.replace(" ", ""), params(PARAMS + ", n: 1.5").replace(
            V_RHS, V_RHS + f" + {call}"), line=L_V)
    yield _case(k, "cyclic_sum-huge", v(V_RHS + " + 0.01*cyclic_sum(x, 1000000000)"),
                fails=(), passes=CHECKS)
    for name, term in (("log-of-unknown-at-zero", "0.01*log(x)"),
                       ("sqrt-of-unknown-at-zero", "0.01*sqrt(x)"),
                       ("division-by-unknown-at-zero", "0.01/x"),
                       ("power-of-negative", "0.01*(x - 2)**0.3")):
        yield _case(k, name, v(V_RHS + f" + {term}"), fails=LATE, deep=True, line=L_V,
                    line_on=("continue",))    # simulate: the integration diverges


def numerics():
    """Values that overflow later: at the start point, in the definitions."""
    k = "numerics"
    yield _case(k, "start-not-converging", GOOD.replace('"0 = r - x*x"', '"0 = r*r - x*x - 1"'),
                fails=("continue",), deep=True, words=("did not converge",))
    yield _case(k, "huge-forcing", params("zeta: 0.05, gamma: 0.1, F: 1e300, omega: 0.5"),
                fails=(), deep=True)
    yield _case(k, "tiny-damping", params("zeta: 1e-300, gamma: 0.1, F: 0.18, omega: 0.5"),
                fails=(), deep=True)
    yield _case(k, "definition-overflow", GOOD + 'definitions: {r: "x*x"}\ninitial_guess: '
                '{x: 1e200}\n', fails=("continue",), deep=True, line=9)
    yield _case(k, "harmonics-5000", line(L_HARM, "harmonics: 5000"), fails=(),
                passes=CHECKS, only=CHECKS)     # a continuation at H = 5000 takes minutes


def cli():
    """Command-line arguments around the good file ("{file}"; "{out}" a fresh folder)."""
    k = "cli"
    cont_ = ("continue", "{file}", "--no-plot", "--no-progress", "-o", "{out}/o.h5")
    sim = ("simulate", "{file}", "--no-plot", "--no-progress", "-o", "{out}/s.h5",
           "--steps-per-period", "64")

    def c(name, *args, names=None, words=(), base=cont_, known=None, fails=None):
        argv = base + args
        return _case(k, name, GOOD, argv=argv, names=names, words=words,
                     fails=(argv[0],) if fails is None else fails, known=known or {})

    for h in ("0", "-1", "100000"):
        yield c(f"continue-harmonics={h}", "--harmonics", h, names="harmonics",
                words=("harmonics",))
    yield c("continue-harmonics=abc", "--harmonics", "abc", names="--harmonics")
    for o in ("0", "1", "-3", "100000"):
        yield c(f"continue-order={o}", "--order", o, names="order", words=("order",))
    for m in ("0", "-1"):
        yield c(f"continue-max-steps={m}", "--max-steps", m, names="max_steps")
    yield c("continue-solver=bogus", "--solver", "bogus", names="--solver")
    yield c("continue-var=nosuch", "--var", "nosuch", names="nosuch")
    yield c("continue-plot=xyz", "--plot", "{out}/p.xyz", base=cont_[:2] + cont_[3:],
            names="p.xyz")
    yield c("continue-output=directory", base=cont_[:-1] + ("{out}",), names="directory")
    yield c("continue-output=unwritable", base=cont_[:-1] + ("{file}/o.h5",), names="{file}")
    yield c("continue-from=yaml", base=("continue", "--from", "{file}", "--point", "1",
                                        "--no-plot", "--no-progress", "-o", "{out}/o.h5"),
            names="{file}")
    yield c("continue-from=missing", base=("continue", "--from", "{out}/missing.h5", "--point",
                                           "1", "--no-plot", "--no-progress", "-o",
                                           "{out}/o.h5"), names="missing.h5")
    yield c("continue-from-without-point", base=("continue", "--from", "{file}", "--no-plot"),
            names="--point")
    yield c("continue-without-system", base=("continue", "--no-plot"), names="system file")
    for at in ("nan", "inf", "-inf", "0"):
        yield c(f"simulate-at={at}", "--at", at, base=sim, names="--at")
    yield c("simulate-at=1e308", "--at", "1e308", base=sim, names="--at")
    yield c("simulate-at=-1", "--at", "-1", base=sim, fails=())   # a negative frequency
    for s, why in (("0", "ZeroDivisionError in timeint.steady_state"),
                   ("-5", "MLIRError in timeint.rk4: invalid tensor dimension")):
        yield c(f"simulate-steps-per-period={s}", "--at", "1", base=sim[:-1] + (s,),
                names="steps")
    yield c("simulate-steps-per-period=1", "--at", "1", base=sim[:-1] + ("1",), fails=())
    for p, why in (("0", "IndexError in io.save_simulation"),
                   ("-2", "ValueError of numpy.linspace in cli._simulate")):
        yield c(f"simulate-points={p}", "--sweep", "up", "--points", p, base=sim, names="points")
    yield c("simulate-range=nan", "--sweep", "up", "--range", "nan", "1", base=sim,
            names="range")
    for r, why in ((("1", "1", "0"), "ValueError 'need at least one array to concatenate' in "
                                     "timeint.ramp"),
                   (("0.5", "1", "-10"), "the same ValueError in timeint.ramp"),
                   (("0.5", "1", "1e308"), "OverflowError 'cannot convert float infinity to "
                                           "integer' in timeint.ramp"),
                   (("nan", "1", "10"), "ValueError 'cannot convert float NaN to integer' in "
                                        "timeint.ramp")):
        yield c(f"simulate-ramp={'_'.join(r)}", "--ramp", *r, base=sim, names="ramp")
    yield c("simulate-orders=0", "--ramp", "0.5", "1", "10", "--orders", "0", base=sim,
            fails=())                                  # order 0: the mean, tracked
    yield c("simulate-var=nosuch", "--at", "1", "--var", "nosuch", base=sim, names="nosuch")
    yield c("simulate-spectrum-without-at", "--sweep", "up", "--spectrum", base=sim,
            names="--spectrum")
    yield c("simulate-max-order-without-ramp", "--at", "1", "--max-order", "3", base=sim,
            names="--max-order")
    for o in ("0", "nan", "1e9"):
        yield c(f"simulate-max-order={o}", "--ramp", "0.5", "1", "10", "--max-order", o,
                base=sim, names="--max-order")
    yield c("simulate-output=directory", "--at", "1", base=sim[:-3] + ("{out}",) + sim[-2:],
            names="directory")
    yield c("recast-output=directory", base=("recast", "{file}", "-o", "{out}"),
            names="directory")
    yield c("recast-output=unwritable", base=("recast", "{file}", "-o", "{file}/q.yaml"),
            names="{file}")
    yield c("check-extra-argument", base=("check", "{file}", "extra"), names="extra")
    yield c("plot-yaml", base=("plot", "{file}", "-o", "{out}/p.png"), names="{file}")
    yield c("plot-missing", base=("plot", "{out}/missing.h5"), names="missing.h5")


CLASSES = {"yaml": yaml_syntax, "schema": schema, "types": types, "numbers": numbers,
           "names": names, "sizes": sizes, "files": files, "quadratic": quadratic,
           "functions": functions, "numerics": numerics, "cli": cli}


def cases() -> list[Case]:
    """Every case of every class."""
    out = [c for make in CLASSES.values() for c in make()]
    ids = [c.id for c in out]
    dup = {i for i in ids if ids.count(i) > 1}
    assert not dup, f"duplicate case ids: {sorted(dup)}"
    return out


# --------------------------------------------------------------------------------------------

_SNIPPETS = ["harmonics: -1", "period: x", "equations: 3", "continuation: []",
             "parameters: {a: b}", '  q: "0 = q"', "initial_guess: 5", "  - 1", "name:",
             "harmonics: 2.5", "foo: bar", "continuation: {parameter: zeta, start: 1, end: 1}",
             "recast: false", "autonomous: true", "free: zeta", "period: 2",
             'definitions: {r: "x*x"}', "initial_guess: {x: {c1: 0.5}}",
             "  x: \"x'' = -x\"", '  v: "v\' = 1/x"', '  v: "v\' = sqrt(x)"',
             '  v: "v\' = exp(1e6)"', '  v: "v\' = deadzone(x, 1, 0)"', "harmonics: 1",
             "continuation: {parameter: omega, start: 1e308, end: 1.6}"]
_CHARS = "abcxyz019 .,:-+*/()[]{}'\"#&*!|>%@`\t\n\\=_^~?"


def mutations(n: int, seed: int = 22) -> list[Case]:
    """`n` seeded random edits of GOOD (characters deleted, inserted or replaced, lines
    swapped or replaced by snippets): any outcome but a clean one is a failure."""
    rng = random.Random(seed)
    out = []
    for j in range(n):
        text = GOOD
        for _ in range(rng.randint(1, 4)):
            kind = rng.choice(["delete", "insert", "replace_line", "swap", "duplicate"])
            i = rng.randrange(len(text) + 1)
            if kind == "delete":
                text = text[:i] + text[i + rng.randint(1, 12):]
            elif kind == "insert":
                text = text[:i] + "".join(rng.choice(_CHARS) for _ in range(rng.randint(1, 6))) \
                    + text[i:]
            else:
                lines = text.split("\n")
                a, b = rng.randrange(len(lines)), rng.randrange(len(lines))
                if kind == "replace_line":
                    lines[a] = rng.choice(_SNIPPETS)
                elif kind == "swap":
                    lines[a], lines[b] = lines[b], lines[a]
                else:
                    lines.insert(a, lines[b])
                text = "\n".join(lines)
        out.append(Case("mutation", f"{seed}-{j}", text, fails=()))
    return out


def materialize(case: Case, folder: Path) -> str:
    """Write the case's input into `folder`; the path to give the command line."""
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "system.yaml"
    special = case.special
    if special is None:
        if isinstance(case.text, bytes):
            path.write_bytes(case.text)
        else:
            path.write_bytes(case.text.encode("utf-8", "surrogatepass"))
    elif special == "fifo":
        os.mkfifo(path)
    elif special == "dir":
        path.mkdir()
    elif special == "missing":
        pass
    elif special == "dangling":
        path.symlink_to(folder / "nowhere.yaml")
    elif special == "loop":
        (folder / "a.yaml").symlink_to(folder / "b.yaml")
        (folder / "b.yaml").symlink_to(folder / "a.yaml")
        path = folder / "a.yaml"
    elif special == "sparse":
        with open(path, "wb") as f:
            f.truncate(64 * 2**20)         # 64 MiB of zeros, no disk used
    elif special == "big":
        path.write_text(GOOD + ("# " + "x" * 78 + "\n") * (5 * 2**20 // 80))
    elif special == "slash":
        path.write_text(GOOD)
        return str(path) + "/"
    elif special == "nul":
        return str(path) + "\x00.yaml"
    elif special == "long":
        return str(folder / ("n" * 5000 + ".yaml"))
    elif special == "symlink":
        (folder / "real.yaml").write_text(GOOD)
        path.symlink_to(folder / "real.yaml")
    else:
        raise ValueError(f"unknown special file {special!r}")
    return str(path)
