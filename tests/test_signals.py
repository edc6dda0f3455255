"""Stop signals and output files: SIGINT, SIGTERM and SIGHUP stop a continuation at a step
boundary with every finished step kept bit for bit; no complete result is replaced by a partial
one; nothing but a regular file is ever replaced; a failed write still saves the branch."""

import hashlib
import os
import signal
import stat
import subprocess
import sys
import time

import h5py
import numpy as np
import pytest

import anm
from anm import interrupt
from anm.cli import main
from anm.system import System

from conftest import DUFFING_YAML

ENV = {**os.environ, "MPLBACKEND": "Agg"}
#: `anm` with the stop signals at their default action (a test run as a background job inherits
#: SIGINT ignored, and ignored signals stay ignored)
ANM = [sys.executable, "-c", "import signal, sys\nfor s in (signal.SIGINT, signal.SIGTERM, "
       "signal.SIGHUP): signal.signal(s, signal.SIG_DFL)\nfrom anm.cli import main\n"
       "sys.exit(main())"]
SIGNALS = [signal.SIGINT, signal.SIGTERM, signal.SIGHUP]
#: many short steps (a low order), so that a signal falls mid-branch
SLOW = DUFFING_YAML.replace(
    "continuation: {parameter: omega, start: 0.5, end: 1.6}",
    "continuation: {parameter: omega, start: 0.5, end: 1.6, order: 6, max_steps: 400}")
RUNS = int(os.environ.get("ANM_SIGNAL_RUNS", "10"))


@pytest.fixture(scope="module")
def reference():
    """The uninterrupted branch."""
    b = anm.continuation(System.from_yaml_text(SLOW))
    assert b.status == "end" and len(b.steps) > 100
    return b


@pytest.fixture
def guarded():
    """A recording handler outside the one under test: a signal that would arrive late can
    never take the test process down."""
    late = []
    previous = {s: signal.signal(s, lambda n, f: late.append(n)) for s in SIGNALS}
    yield late
    for s, h in previous.items():
        signal.signal(s, h)


@pytest.mark.parametrize("sig", SIGNALS, ids=lambda s: s.name)
def test_a_stop_signal_ends_the_run_at_a_step_boundary(sig, reference, guarded):
    rng = np.random.default_rng(sig)
    system = System.from_yaml_text(SLOW)
    for k in rng.integers(1, len(reference.steps) - 1, size=RUNS):
        def signal_at_step_k(step, n=[0]):
            n[0] += 1
            if n[0] == k:
                os.kill(os.getpid(), sig)

        with interrupt.stop_on_signals():
            b = anm.continuation(system, callback=signal_at_step_k)
        assert b.status == "interrupted" and sig.name in b.message
        assert len(b.steps) == k                     # stopped right after the step it came in
        assert np.array_equal(b.points, reference.points[:k + 1])     # bit for bit
        assert all(np.array_equal(s.series, r.series) for s, r in zip(b.steps, reference.steps))
    assert guarded == []


def test_a_second_signal_stops_at_once(reference, guarded):
    system = System.from_yaml_text(SLOW)

    def twice_at_step_5(step, n=[0]):
        n[0] += 1
        if n[0] == 5:
            os.kill(os.getpid(), signal.SIGTERM)
            os.kill(os.getpid(), signal.SIGTERM)     # raises KeyboardInterrupt here
            raise AssertionError("the second signal did not stop the run")

    with interrupt.stop_on_signals():
        b = anm.continuation(system, callback=twice_at_step_5)
    assert b.status == "interrupted" and "SIGTERM" in b.message
    assert np.array_equal(b.points, reference.points[:len(b.points)]) and len(b.steps) == 5


def _sha(path):
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _interrupt_cli(args, sig, tmp_path):
    """Run `anm continue` in a process, send `sig` once the progress bar shows steps."""
    proc = subprocess.Popen([*ANM, "continue", *map(str, args)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, env=ENV, cwd=tmp_path)
    os.set_blocking(proc.stderr.fileno(), False)
    seen, t0 = b"", time.time()
    while b"omega=" not in seen and time.time() - t0 < 120 and proc.poll() is None:
        time.sleep(0.05)
        seen += proc.stderr.read() or b""
    assert b"omega=" in seen, f"no progress bar output: {seen[-500:]!r}"
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=120)
    return proc.returncode, out.decode(), (seen + err).decode()


def test_cli_signals_keep_the_finished_steps_beside_a_complete_result(tmp_path, reference):
    sysfile = tmp_path / "slow.yaml"
    sysfile.write_text(SLOW.replace("max_steps: 400", "max_steps: 100000, tolerance: 1e-14"))
    out = tmp_path / "slow.h5"
    assert main(["continue", str(sysfile), "-o", str(out), "--no-plot", "--no-progress",
                 "--no-stability"]) == 0
    complete, digest = anm.load(out), _sha(out)
    partial = tmp_path / "slow.partial.h5"
    for sig in SIGNALS:
        rc, stdout, stderr = _interrupt_cli([sysfile, "-o", out, "--no-plot"], sig, tmp_path)
        assert rc == 128 + sig, stderr
        assert "Traceback" not in stderr and f"wrote {partial}" in stdout
        assert _sha(out) == digest                   # the complete result is left as it was
        b = anm.load(partial)                         # an earlier partial one is replaced
        assert b.status == "interrupted" and sig.name in b.message and len(b.steps) >= 1
        assert np.array_equal(b.points, complete.points[:len(b.points)])


def test_a_signal_during_start_up_stops_cleanly(tmp_path):
    sysfile = tmp_path / "d.yaml"
    sysfile.write_text(DUFFING_YAML)
    proc = subprocess.Popen([*ANM, "continue", str(sysfile), "--no-plot", "--no-progress"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=ENV, cwd=tmp_path,
                            text=True)
    time.sleep(1.0)                               # importing: before any step
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "internal error" not in err
    assert "interrupted" in out + err


def test_a_target_that_is_not_a_regular_file_is_refused_and_left_alone(tmp_path, capsys,
                                                                        write_yaml):
    sysfile = write_yaml(DUFFING_YAML)
    fifo = tmp_path / "out.h5"
    os.mkfifo(fifo)
    folder = tmp_path / "folder.h5"
    folder.mkdir()
    afile = tmp_path / "afile"
    afile.write_text("x")
    for target, words in ((fifo, "FIFO"), (folder, "directory"),
                          (afile / "out.h5", "Not a directory")):
        capsys.readouterr()
        assert main(["continue", str(sysfile), "-o", str(target), "--no-progress",
                     "--no-plot"]) == 2
        err = capsys.readouterr().err
        assert words in err and str(target) in err and len(err.strip().splitlines()) == 1
    assert stat.S_ISFIFO(os.stat(fifo).st_mode) and folder.is_dir() and afile.read_text() == "x"
    # the plot path too, checked before the computation
    assert main(["continue", str(sysfile), "-o", str(tmp_path / "ok.h5"), "--plot", str(fifo),
                 "--no-progress"]) == 2
    assert stat.S_ISFIFO(os.stat(fifo).st_mode) and not (tmp_path / "ok.h5").exists()


def test_a_target_replaced_by_a_fifo_during_the_run_is_left_alone(tmp_path, reference):
    fifo = tmp_path / "b.h5"

    def make_fifo(step, n=[0]):
        n[0] += 1
        if n[0] == 3:
            os.mkfifo(fifo)

    b = anm.continuation(reference.system, callback=make_fifo, max_steps=5)
    with pytest.raises(anm.InputError, match="FIFO"):
        b.save(fifo)
    assert stat.S_ISFIFO(os.stat(fifo).st_mode)
    assert [p.name for p in tmp_path.iterdir()] == ["b.h5"]     # no temporary file left


def test_a_failed_write_saves_the_branch_elsewhere_and_says_where(tmp_path, capsys, write_yaml,
                                                                  monkeypatch):
    import anm.writer

    sysfile = write_yaml(DUFFING_YAML)
    out = tmp_path / "out.h5"
    real = anm.writer.write_branch

    def full_disk(f, branch, run):       # the target's folder fails at write time
        if os.path.dirname(f.filename) == str(tmp_path):
            raise OSError(28, "No space left on device")
        return real(f, branch, run)

    monkeypatch.setattr(anm.writer, "write_branch", full_disk)
    assert main(["continue", str(sysfile), "-o", str(out), "--no-progress", "--no-plot"]) == 2
    text = capsys.readouterr().out
    assert "No space left on device" in text and not out.exists()
    spare = text.split("the branch is saved in ")[1].split()[0]
    try:
        b = anm.load(spare)
        assert b.status == "end" and len(b.steps) > 5
    finally:
        os.unlink(spare)
    assert [p.name for p in tmp_path.iterdir()] == ["system.yaml"]   # no temporary file left


def test_files_are_written_whole_or_not_at_all(tmp_path, reference):
    out = tmp_path / "b.h5"
    reference.save(out)
    with h5py.File(out, "r") as f:
        assert f.attrs["status"] == "end"
    assert [p.name for p in tmp_path.iterdir()] == ["b.h5"]


def test_a_missing_file_whose_temporary_twin_exists_says_so(tmp_path):
    import anm.writer

    target = tmp_path / "b[1].h5"                 # a name with glob characters
    with pytest.raises(RuntimeError):
        with anm.writer.replacing(target) as tmp:
            keep = tmp.with_name(tmp.name + ".kept")
            tmp.write_text("half written")
            os.link(tmp, keep)                   # what an interrupted writer leaves behind
            raise RuntimeError("the writer dies")
    os.rename(keep, keep.with_name(keep.name[:-len(".kept")]))
    with pytest.raises(anm.InputError, match=r"only \.b\[1\]\..*\.part\.h5 exists"):
        anm.load(target)
