"""The bad-input corpus (tests/bad_inputs.py) through the command line, in process.

Every input goes through ``anm.cli.main`` under a time limit; the outcome must be exit 2 with
one line ``anm: error: ...`` naming the file (and its line where the case knows it), or a
successful run (exit 0); never exit 1 (internal error), a traceback, a numpy RuntimeWarning,
or more than 10 s to refuse.  A case also fixes which commands must refuse it, which must pass
and what the message must say.  ``anm recast -o`` output that was written must pass
``anm check``.

The fast part (every case through check and recast, the `deep` ones and the command-line
cases through continue and simulate) runs in the normal suite.  The full part (every case
through every command, and 300 seeded random mutations of a good file) is marked slow and
skipped unless asked for: ``pytest -m slow tests/test_corpus.py`` or ``ANM_CORPUS=full``.
"""

from __future__ import annotations

import contextlib
import dataclasses
import faulthandler
import io
import os
import signal
import sys
import threading
import time
import warnings

import pytest

import bad_inputs as corpus
from anm.cli import main

#: an input refused later than this is a failure (s)
REFUSE_WITHIN = 10.0
#: the run is stopped after this (s): a successful continuation may compile first
STOP_AFTER = {"check": 20.0, "recast": 20.0, "continue": 90.0, "simulate": 90.0}

pytestmark = pytest.mark.xdist_group("corpus")     # one worker: one warm-up


class _Stopped(BaseException):
    """Raised by the alarm (not an Exception: the CLI's handlers must not catch it)."""


@contextlib.contextmanager
def _time_limit(seconds: float):
    if threading.current_thread() is not threading.main_thread() or \
            not hasattr(signal, "setitimer"):
        yield
        return

    def stop(signum, frame):
        raise _Stopped(f"stopped after {seconds:g} s")

    previous = signal.signal(signal.SIGALRM, stop)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    # a hang inside C code that never returns to Python: dump the stacks and end the run
    # rather than hang the suite
    faulthandler.dump_traceback_later(seconds + 120, exit=True, file=sys.__stderr__)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
        faulthandler.cancel_dump_traceback_later()


@dataclasses.dataclass
class Outcome:
    rc: int | str
    out: str
    err: str
    warnings: list
    seconds: float


def run(argv, seconds: float) -> Outcome:
    """anm.cli.main(argv) in process: exit code ("stopped" past the limit), stdout, stderr,
    the warnings raised and the wall time."""
    out, err = io.StringIO(), io.StringIO()
    t0 = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught, contextlib.redirect_stdout(out), \
            contextlib.redirect_stderr(err):
        warnings.simplefilter("always")
        try:
            with _time_limit(seconds):
                rc = main(list(argv))
        except SystemExit as exc:            # argparse: usage and the error, exit 2
            rc = exc.code
        except _Stopped:
            rc = "stopped"
    return Outcome(rc, out.getvalue(), err.getvalue(), list(caught), time.perf_counter() - t0)


def standard_argv(command: str, path: str, out) -> list[str]:
    return {"check": ["check", path],
            "recast": ["recast", path, "-o", str(out / "quadratic.yaml")],
            "continue": ["continue", path, "--max-steps", "2", "--no-plot", "--no-progress",
                         "-o", str(out / "branch.h5")],
            "simulate": ["simulate", path, "--at", "1", "--steps-per-period", "64",
                         "--no-plot", "--no-progress", "-o", str(out / "steady.h5")]}[command]


def verify(case: corpus.Case, command: str, tmp_path) -> Outcome:
    """Run one case under one command and check its outcome (see the module docstring)."""
    path = corpus.materialize(case, tmp_path / "in")
    out = tmp_path / "out"
    out.mkdir()
    if case.argv:
        argv = [a.replace("{file}", path).replace("{out}", str(out)) for a in case.argv]
    else:
        argv = standard_argv(command, path, out)
    o = run(argv, STOP_AFTER.get(command, 20.0))
    what = f"{case.id} under `anm {command}`"
    shown = f"\nstderr: {o.err[-2000:]!r}\nstdout: {o.out[-500:]!r}"
    assert o.rc != "stopped", f"{what}: no answer in {STOP_AFTER.get(command, 20.0):g} s{shown}"
    assert "Traceback" not in o.err, what + shown
    assert o.rc in (0, 2), f"{what}: exit {o.rc}{shown}"
    numeric = [w for w in o.warnings if issubclass(w.category, RuntimeWarning)]
    assert not numeric, f"{what}: {[str(w.message) for w in numeric]}{shown}"
    if o.rc == 2:
        assert o.seconds <= REFUSE_WITHIN, f"{what}: refused after {o.seconds:.1f} s{shown}"
        lines = o.err.splitlines()
        usage = case.argv is not None and lines and lines[0].startswith("usage:") and \
            ": error: " in lines[-1]
        assert usage or (len(lines) == 1 and lines[0].startswith("anm: error: ")), \
            f"{what}: not one line `anm: error: ...`{shown}"
        if case.names and "{" not in case.names:    # an option: not within the paths
            names, said = case.names, o.err.replace(path, "<file>").replace(str(out), "<out>")
        else:
            names = case.names.replace("{file}", path).replace("{out}", str(out)) \
                if case.names else path
            said = o.err
        assert names in said, f"{what}: the message does not name {names!r}{shown}"
        if case.line and command in (case.fails if case.line_on is None else case.line_on):
            assert f"{path}:{case.line}:" in o.err, \
                f"{what}: the message does not name line {case.line}{shown}"
    if command in case.fails:
        assert o.rc == 2, f"{what}: exit {o.rc}, expected a refusal (2){shown}"
        said = o.err.replace(path, "<file>").replace(str(out), "<out>")   # the test's name
        for w in case.words:
            assert w in said, f"{what}: {w!r} not in the message{shown}"
    if command in case.passes:
        assert o.rc == 0, f"{what}: exit {o.rc}, expected success{shown}"
    if command == "recast" and o.rc == 0:                # the written form must read back
        back = run(["check", str(out / "quadratic.yaml")], STOP_AFTER["check"])
        assert back.rc == 0, f"{what}: its quadratic form is refused: {back.err!r}"
    return o


def _params(items):
    out = []
    for case, command in items:
        marks = []
        if command in case.known:
            marks.append(pytest.mark.xfail(strict=True, reason=case.known[command]))
        out.append(pytest.param(case, command, marks=marks, id=f"{case.id}-{command}"))
    return out


CASES = corpus.cases()
FAST = [(c, cmd) for c in CASES for cmd in c.commands
        if c.argv or cmd in ("check", "recast") or c.deep]
FULL = [(c, cmd) for c in CASES for cmd in c.commands if (c, cmd) not in FAST] + \
    [(c, cmd) for c in corpus.mutations(300) for cmd in corpus.COMMANDS]


def _full_requested(config) -> bool:
    expr = config.getoption("markexpr", "") or ""
    return os.environ.get("ANM_CORPUS") == "full" or ("slow" in expr and "not slow" not in expr)


def pytest_generate_tests(metafunc):
    if metafunc.function.__name__ == "test_full_corpus":
        if _full_requested(metafunc.config):
            metafunc.parametrize("case, command", _params(FULL))
        else:
            metafunc.parametrize("case, command", [pytest.param(
                None, None, id="skipped", marks=pytest.mark.skip(
                    reason="the full corpus runs with `-m slow` or ANM_CORPUS=full"))])


@pytest.fixture(scope="module")
def warm(tmp_path_factory):
    """Imports and compilation once, before the timed runs: the good file passes all."""
    case = corpus.Case("good", "good", corpus.GOOD, fails=(), passes=corpus.COMMANDS)
    for command in corpus.COMMANDS:
        verify(case, command, tmp_path_factory.mktemp(f"warm-{command}"))


@pytest.mark.parametrize("case, command", _params(FAST))
def test_corpus(case, command, tmp_path, warm):
    verify(case, command, tmp_path)


@pytest.mark.slow
def test_full_corpus(case, command, tmp_path, warm):
    verify(case, command, tmp_path)


def test_the_corpus_covers_its_classes():
    kinds = {c.kind for c in CASES}
    assert kinds == set(corpus.CLASSES)
    assert len(CASES) >= 300 and sum(1 for c in CASES if c.deep) >= 20


def test_the_checks_can_fail(tmp_path):
    """The verifier rejects a wrong expectation, a missing line and a timed-out input."""
    good = corpus.Case("t", "good", corpus.GOOD)                 # expected to fail: it passes
    with pytest.raises(AssertionError, match="expected a refusal"):
        verify(good, "check", tmp_path / "a")
    bad = corpus.Case("t", "line", corpus.v(corpus.V_RHS + " + foo"), line=7)
    with pytest.raises(AssertionError, match="does not name line 7"):
        verify(bad, "check", tmp_path / "b")
    assert run(["check", "--help"], 5).rc == 0
    with _time_limit(0.2), pytest.raises(_Stopped):
        time.sleep(5)


# -- the readers (anm.system.read_text, load_yaml), directly ---------------------------------

def test_read_text_refuses_a_fifo_without_blocking(tmp_path, monkeypatch):
    from anm.system import read_text

    fifo = tmp_path / "fifo.yaml"
    os.mkfifo(fifo)
    with _time_limit(5), pytest.raises(corpus_errors()) as exc:
        read_text(fifo)
    assert "a FIFO (named pipe), not a regular file" in str(exc.value)
    # a FIFO put in place of a file between the look and the open: the non-blocking open
    # returns at once (no writer) and the opened file is checked again
    real = os.stat
    monkeypatch.setattr(os, "stat", lambda p, *a, **k: _Regular(real(p, *a, **k)))
    with _time_limit(5), pytest.raises(corpus_errors(), match="FIFO"):
        read_text(fifo)


class _Regular:
    """A stat result that claims a small regular file."""

    def __init__(self, st):
        self.st_mode = 0o100644
        self.st_size = 10


def corpus_errors():
    from anm import InputError

    return InputError


def test_read_text_caps_what_it_reads(tmp_path, monkeypatch):
    from anm.system import MAX_FILE_BYTES, read_text

    big = tmp_path / "sparse.yaml"
    with open(big, "wb") as f:
        f.truncate(16 * MAX_FILE_BYTES)                # zeros, as the zero device gives
    real_open = os.open

    def no_open(*args, **kw):
        raise AssertionError("opened")

    monkeypatch.setattr(os, "open", no_open)            # refused from its size, unopened
    with pytest.raises(corpus_errors()) as exc:
        read_text(big)
    assert f"above the limit of {MAX_FILE_BYTES} bytes (4 MiB)" in str(exc.value)
    monkeypatch.setattr(os, "open", real_open)
    # a file that grows after its size was looked at: at most the limit (and a byte) is read
    real = os.stat
    monkeypatch.setattr(os, "stat", lambda p, *a, **k: _Regular(real(p, *a, **k)))
    reads = []
    real_read = os.read
    monkeypatch.setattr(os, "read", lambda fd, n: reads.append(n) or real_read(fd, n))
    with pytest.raises(corpus_errors(), match="longer than the limit of"):
        read_text(big)
    assert sum(reads) <= MAX_FILE_BYTES + 1


def test_read_text_names_the_line_of_bad_utf8_and_drops_a_bom(tmp_path):
    from anm.system import read_text

    p = tmp_path / "latin.yaml"
    p.write_bytes(b"name: a\r\ndescription: caf\xe9\n")
    with pytest.raises(corpus_errors()) as exc:
        read_text(p)
    assert str(exc.value).startswith(f"{p}:2: the system file is not UTF-8 text (byte 0xe9")
    p.write_bytes(b"\xef\xbb\xbfname: a\r\nb: 1\rc: 2\n")
    assert read_text(p) == "name: a\nb: 1\nc: 2\n"


@pytest.mark.parametrize("text, line, words", [
    ("a: !!bool maybe\n", 1, "'maybe' is not a valid !!bool (true or false)"),
    ("a: 1\nb: !!int 0x\n", 2, "'0x' is not a valid !!int"),
    ("a: 1\nb: " + "7" * 5000 + "\n", 2, "an integer of 5000 characters is too long"),
    ("a: " + "[" * 40 + "]" * 40 + "\n", 1, "nested more than 32 levels"),
    ("a: 1\nb: \x07\n", 2, "control characters are not allowed"),
])
def test_yaml_values_that_cannot_be_constructed_name_their_line(text, line, words):
    """`a: !!bool maybe` was an internal KeyError."""
    from anm.system import load_yaml

    with pytest.raises(corpus_errors()) as exc:
        load_yaml(text, "f.yaml")
    assert str(exc.value).startswith(f"f.yaml:{line}: ") and words in str(exc.value), \
        str(exc.value)


def test_libyaml_and_pyyaml_read_the_same(monkeypatch):
    """The fast loader (libyaml) gives the data and the lines PyYAML's own parser gives."""
    from conftest import SYSTEMS

    import anm.system as system

    texts = [p.read_text() for p in sorted(SYSTEMS.rglob("*.yaml"))] + [corpus.GOOD]
    fast = [system.load_yaml(t, "s") for t in texts]
    bad = ["a: {b: 1\n", "a: 1\n  b: 2\n", "a: &x [*x]\n", "a: 1\na: 2\n", "a: !!bool nope\n"]
    fast_lines = []
    for t in bad:
        with pytest.raises(corpus_errors()) as exc:
            system.load_yaml(t, "s")
        fast_lines.append(exc.value.line)
    monkeypatch.setattr(system, "_FastLoader", system._Loader)
    assert [system.load_yaml(t, "s") for t in texts] == fast
    for t, line in zip(bad, fast_lines):
        with pytest.raises(corpus_errors()) as exc:
            system.load_yaml(t, "s")
        assert exc.value.line == line, t
