"""The `anm` command line: the main job, its summary and files, and clean errors."""

import os
import signal
import subprocess
import sys
import time

import pytest

import anm
from anm.cli import main

from conftest import SYSTEMS

ENV = {**os.environ, "MPLBACKEND": "Agg"}


def run(*args, timeout=300):
    return subprocess.run([sys.executable, "-m", "anm", *map(str, args)], capture_output=True,
                          text=True, timeout=timeout, env=ENV)


def test_continue_duffing_writes_h5_png_and_summary(tmp_path):
    out, png = tmp_path / "d.h5", tmp_path / "d.png"
    r = run("continue", SYSTEMS / "duffing.yaml", "-o", out, "--plot", png)
    assert r.returncode == 0, r.stderr
    for word in ("reached omega = 1.6", "steps", "points", "Newton corrections",
                 "[1] fold at omega = 1.1033778", "[2] fold at omega = 1.1001550", "stability (monodromy)",
                 "2 unstable", "wall time", str(out), str(png), "d_multipliers.png"):
        assert word in r.stdout
    assert "Traceback" not in r.stderr
    b = anm.load(out)
    assert b.status == "end" and len(b.folds()) == 2 and b.has_stability()
    assert png.stat().st_size > 10_000 and png.read_bytes()[:4] == b"\x89PNG"
    # the unstable interval is bounded by the located folds, not by the computed points
    f1, f2 = (f"{p['param']:.10g}" for p in b.special_points())
    assert f"unstable on omega = {f1} [1] .. {f2} [2]" in r.stdout


def test_default_output_next_to_cwd(tmp_path):
    r = subprocess.run([sys.executable, "-m", "anm", "continue", str(SYSTEMS / "duffing.yaml"),
                        "--no-progress", "--harmonics", "5", "--order", "15"], cwd=tmp_path,
                       capture_output=True, text=True, env=ENV, timeout=300)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "duffing.h5").exists() and (tmp_path / "duffing.png").exists()
    assert anm.load(tmp_path / "duffing.h5").H == 5


@pytest.mark.parametrize("text, words", [
    ("name: t\nrecast: false\nparameters: {omega: 1}\nequations: {x: \"x' = -x*x*x\"}\n"
     "continuation: {parameter: omega, start: 1, end: 2}\n", [":4:", "cubic"]),
    ("name: t\nparameters: {omega: 1}\nequations: {x: \"x' = -abs(x)\"}\n"
     "continuation: {parameter: omega, start: 1, end: 2}\n", [":3:", "smooth_abs(x, eta)"]),
    ("name: t\nparameters: {omega: 1\n", ["YAML syntax error"]),
    ("name: t\nparameters: {omega: 1}\nequations: {x: \"x' = -y\"}\n"
     "continuation: {parameter: omega, start: 1, end: 2}\n", ["unknown name 'y'"]),
])
def test_bad_input_one_line_exit_2(tmp_path, text, words):
    p = tmp_path / "bad.yaml"
    p.write_text(text)
    r = run("continue", p, "-o", tmp_path / "o.h5")
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1 and r.stderr.startswith("anm: error: ")
    assert "Traceback" not in r.stderr
    for w in words:
        assert w in r.stderr
    r = run("--debug", "continue", p)
    assert r.returncode != 0 and "Traceback" in r.stderr


def test_missing_file_and_nonconverging_start(tmp_path, capsys):
    assert main(["continue", str(tmp_path / "none.yaml")]) == 2
    assert "cannot read" in capsys.readouterr().err
    p = tmp_path / "s.yaml"
    p.write_text("name: t\nparameters: {omega: 1, F: 1}\n"
                 "equations: {x: \"x' = v\", v: \"v' = -x - r*x + F*cos(omega*t)\","
                 " r: \"0 = r*r - 1 - x*x\"}\nharmonics: 3\n"
                 "continuation: {parameter: omega, start: 0.5, end: 2}\n")
    assert main(["continue", str(p), "--no-progress", "--no-plot"]) == 2
    err = capsys.readouterr().err
    assert "did not converge" in err and err.count("\n") == 1


def test_check_prints_quadratic_form(capsys):
    assert main(["check", str(SYSTEMS / "gear_pair.yaml")]) == 0
    out = capsys.readouterr().out
    assert "R[v1] (algebraic)" in out and "v1*v1" in out


def test_ctrl_c_writes_what_was_computed(tmp_path):
    p = tmp_path / "slow.yaml"
    text = (SYSTEMS / "duffing.yaml").read_text().replace(
        "continuation: {parameter: omega, start: 0.5, end: 1.6}",
        "continuation: {parameter: omega, start: 0.5, end: 1.6, order: 4, tolerance: 1e-15, "
        "max_steps: 100000}")
    p.write_text(text)
    out = tmp_path / "slow.h5"
    # a user's Ctrl-C in a terminal: SIGINT is not ignored in the child, even when the tests
    # themselves run as a background job (which inherits SIGINT ignored)
    proc = subprocess.Popen([sys.executable, "-m", "anm", "continue", str(p), "-o", str(out),
                             "--no-plot"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            env=ENV,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    os.set_blocking(proc.stderr.fileno(), False)
    seen, t0 = b"", time.time()
    while b"omega=" not in seen and time.time() - t0 < 120 and proc.poll() is None:
        time.sleep(0.2)
        seen += proc.stderr.read() or b""
    assert b"omega=" in seen, "no progress bar output"
    time.sleep(0.5)
    proc.send_signal(signal.SIGINT)
    proc.communicate(timeout=60)
    assert proc.returncode == 130
    b = anm.load(out)
    assert b.status == "interrupted" and len(b.steps) >= 1
    assert b.param[-1] < 1.6


@pytest.mark.slow
def test_branch_switching_from_the_cli(tmp_path):
    sysfile = tmp_path / "md.yaml"
    sysfile.write_text("name: md\nparameters: {zeta: 0.02, eps: 0.3, gamma: 0.5, omega: 1.5}\n"
                       "equations:\n  x: \"x'' = -2*zeta*x' - (1 + eps*cos(omega*t))*x - gamma*x**3\"\n"
                       "harmonics: 8\ncontinuation: {parameter: omega, start: 1.5, end: 2.5}\n")
    r = run("continue", sysfile, "-o", tmp_path / "p1.h5", "--no-plot", "--no-progress")
    assert r.returncode == 0 and "[1] period_doubling at omega = 1.85257" in r.stdout, r.stdout
    r = run("continue", "--from", tmp_path / "p1.h5", "--point", "1", "-o", tmp_path / "p2.h5",
            "--no-plot", "--no-progress")
    assert r.returncode == 0, r.stderr
    b2 = anm.load(tmp_path / "p2.h5")
    assert b2.period == 2 and b2.param[-1] == pytest.approx(2.5)
    r = run("continue", "--from", tmp_path / "p1.h5", "--point", "7", "--no-plot")
    assert r.returncode == 2 and "has 2 special points" in r.stderr


@pytest.mark.parametrize("name", sorted(p.name for p in SYSTEMS.glob("*.yaml")))
def test_every_bundled_system_checks(name, capsys):
    assert main(["check", str(SYSTEMS / name)]) == 0
    assert "unknowns" in capsys.readouterr().out
