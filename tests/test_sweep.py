"""`anm sweep`: parameter studies on Dask distributed (a LocalCluster over loopback).

The members are the Duffing at H = 3 (a fraction of a second each once compiled); the tests
that compute share one 2-worker cluster (`client`), started as `anm sweep` starts its own.
"""

import os
import signal
import subprocess
import sys

import h5py
import numpy as np
import pytest

import anm
from anm.sweep import (ONE_THREAD_XLA, counts, failures, load_run, load_study, local_cluster,
                       run_study, summary, worker_env)

from conftest import ROOT, SYSTEMS

distributed = pytest.importorskip("distributed", reason="anm sweep needs dask[distributed]")

# one xdist worker runs them all: they share the cluster
pytestmark = pytest.mark.xdist_group("sweep")


def _study(tmp_path, body, name="study.yaml"):
    p = tmp_path / name
    p.write_text(f"name: s\nsystem: {SYSTEMS / 'duffing.yaml'}\n{body}")
    return load_study(p)


@pytest.fixture(scope="module")
def client():
    cluster = local_cluster(workers=2, threads=1)
    c = distributed.Client(cluster)
    yield c
    c.close()
    cluster.close()


def _snapshot(path, names=None):
    """{run: (wall, member key, points)} of the finished members in a study file."""
    with h5py.File(path, "r") as f:
        return {n: (float(g.attrs["wall"]), str(g.attrs["member_key"]), g["points/U"][()])
                for n, g in f["runs"].items()
                if g.attrs["study_status"] == "done" and (names is None or n in names)}


def _same(a, b):
    assert a.keys() == b.keys()
    for n in a:
        assert a[n][:2] == b[n][:2], n
        np.testing.assert_array_equal(a[n][2], b[n][2])


# -- before any worker -------------------------------------------------------------------------

def test_bad_study_keys_fail_before_any_worker_naming_the_study_line(tmp_path):
    p = tmp_path / "study.yaml"
    cases = [  # (study body, line, what the message says)
        ("grid:\n  F: [0.1]\n  parameters.FF: [0.1, 0.2]\n", 5,
         "no 'FF' in `parameters` (zeta, gamma, F, omega) (did you mean 'F'?)"),
        ("grid:\n  Fx: [0.1]\n", 4, "neither a parameter of the system"),
        ("grid:\n  paramters.F: [0.1]\n", 4, "did you mean 'parameters'?"),
        ("runs:\n  - {F: 0.1}\n  - {F: 0.1,\n     gama: 0.2}\n", 6,
         "run_0001 (F = 0.1, gama = 0.2): study key 'gama'"),
        ("set: {continuation.max_stepz: 3}\ngrid:\n  F: [0.1]\n", 3,
         "unknown continuation setting 'max_stepz' (did you mean 'max_step'?)"),
        ("grid:\n  harmonics: [3, 0]\n", 4,
         "run_0001 (harmonics = 0): study key 'harmonics': `harmonics` must be an integer"),
        ("grid:\n  parameters.omega: [0.5]\n", 4, "'omega' is the continuation parameter"),
    ]
    for body, line, what in cases:
        with pytest.raises(anm.InputError) as e:
            _study(tmp_path, body)
        assert e.value.source == str(p) and e.value.line == line, (body, str(e.value))
        assert what in str(e.value) and "\n" not in str(e.value)
    with pytest.raises(anm.InputError, match="grid"):
        _study(tmp_path, "grid:\n  F: []\n")
    with pytest.raises(anm.InputError, match="variable"):
        _study(tmp_path, "variable: xx\nruns:\n  - {F: 0.1}\n")


def test_a_member_is_its_resolved_system(tmp_path):
    # the Duffing file has F = 0.18 and harmonics 7: the first four are the same system
    s = _study(tmp_path, "runs:\n  - {F: 0.18}\n  - {parameters.F: 0.18}\n  - {harmonics: 7}\n"
               "  - {F: 0.18, description: another text}\n  - {F: 0.18000001}\n"
               "  - {harmonics: 9}\n  - {continuation.max_steps: 40}\n")
    keys = [m.key for m in s.members]
    assert len(set(keys[:4])) == 1 and len(set(keys)) == 4
    assert s.members[5].system.harmonics == 9 and s.members[4].system.parameters["F"] == 0.18000001
    t = _study(tmp_path, "set: {harmonics: 9}\nruns:\n  - {F: 0.18}\n", "t.yaml")
    assert t.members[0].key == keys[5]


def test_bundled_gear_study_builds_its_runs():
    from anm.sweep import build_system

    study = load_study(SYSTEMS / "studies" / "table1_load_damping.yaml")
    assert len(study.runs) == 12 and len({m.key for m in study.members}) == 12
    a = build_system(study, {"torques.g2.mean": 100, "meshes.0.damping": 500})
    b = build_system(study, {"torques.g2.mean": 400, "meshes.0.damping": 1500})
    assert a.parameters["T_g2"] == 100 and b.parameters["T_g2"] == 400
    assert a.equations != b.equations and a.harmonics == 16     # damping is in the equations
    with pytest.raises(anm.InputError, match="did you mean 'damping'"):
        build_system(study, {"meshes.0.dampin": 500})


def test_a_gear_members_branch_holds_its_train_and_its_mesh_forces():
    """A member's train (the study's file with the member's values) is stored with its branch,
    and its mesh forces are in the branch's physical table: their mean is the member's own
    load over the base radius (torque balance: gear 2 carries only the mesh force and it; to the
    truncation error with the teeth in contact, measured 3e-12 at 16 harmonics)."""
    import math

    from anm import gears
    from anm.sweep import build_system, run_one
    from anm.system import load_yaml

    study = load_study(SYSTEMS / "studies" / "table1_load_damping.yaml")
    system = build_system(study, {"torques.g2.mean": 100, "meshes.0.damping": 500,
                                  "speed.rpm": [2000, 2500]})
    data, lines = load_yaml(system.subsystem_text, "member")
    train = gears.train_from_dict(data)
    assert train.torques[0].mean == 100 and train.meshes[0].damping == 500
    r = run_one(system, "m", "torques.g2.mean=100", "study.yaml", "d_g1_g2")
    assert r["ok"], r.get("error")
    F = r["branch"].physical["F_g1_g2.mean"]
    R = 3.0e-3 * 50 * math.cos(math.radians(20)) / 2
    assert len(F) >= 2
    np.testing.assert_allclose(F, 100 / R, rtol=1e-9)


def test_workers_get_one_thread_each_unless_told(client):
    assert worker_env(1)["XLA_FLAGS"] == ONE_THREAD_XLA and worker_env(1)["OMP_NUM_THREADS"] == "1"
    assert worker_env(4) == {v: "4" for v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS",
                                              "MKL_NUM_THREADS")}
    info = client.scheduler_info()["workers"]
    assert info and all(w["nthreads"] == 1 for w in info.values())

    def threads():
        import scipy.linalg  # noqa: F401 - its OpenBLAS too
        from threadpoolctl import threadpool_info

        return os.environ.get("XLA_FLAGS"), {i["num_threads"] for i in threadpool_info()
                                             if i["user_api"] == "blas"}

    for xla, blas in client.run(threads).values():
        assert xla == os.environ.get("XLA_FLAGS", ONE_THREAD_XLA) and blas == {1}


# -- on the cluster ----------------------------------------------------------------------------

def test_a_killed_worker_loses_no_finished_member(tmp_path, client):
    study = _study(tmp_path, "set: {harmonics: 3}\ngrid:\n  F: [0.12, 0.14, 0.16, 0.18]\n"
                   "  gamma: [0.1, 0.12]\n")
    pids = client.run(os.getpid)
    before, killed = {}, {}

    def kill_one(name, status):      # after the first result is on disk: kill a busy worker
        if killed:
            return
        before.update(_snapshot(study.output))
        busy = [w for w, keys in client.processing().items() if keys and w in pids]
        assert busy, "every member finished before the first result was handled"
        killed["pid"] = pids[busy[0]]
        os.kill(killed["pid"], signal.SIGKILL)

    r = run_study(study, client=client, progress=False, on_result=kill_one)
    assert killed and 1 <= len(before) < 8                  # the worker died mid-study
    assert killed["pid"] not in client.run(os.getpid).values()
    assert sorted(r["done"]) == [m.name for m in study.members] and not r["failed"]
    _same(_snapshot(study.output, before), before)          # what was finished is untouched
    rows = summary(study.output)
    assert len(rows) == 8 and all(row["status"] == "end" for row in rows)
    # the numbers: the member with the file's own values is the continuation run here, and
    # the peak grows with the forcing
    row = next(x for x in rows if x["F"] == 0.18 and x["gamma"] == 0.1)
    direct = anm.continuation(anm.load_system(SYSTEMS / "duffing.yaml"), harmonics=3,
                              progress=False)
    folds = sorted(f["param"] for f in direct.folds())
    assert len(folds) == 2
    np.testing.assert_allclose(sorted(eval(row["folds"])), folds, rtol=1e-9)
    np.testing.assert_allclose(row["peak"], direct.peak("x")["value"], rtol=1e-9)
    assert load_run(study.output, row["run"]).H == 3
    for g in (0.1, 0.12):
        peaks = [x["peak"] for x in sorted(rows, key=lambda x: x["F"]) if x["gamma"] == g]
        assert np.all(np.diff(peaks) > 0)


def test_a_changed_study_recomputes_exactly_its_changed_members(tmp_path, client):
    s1 = _study(tmp_path, "set: {harmonics: 3}\nruns:\n  - {F: 0.1}\n  - {F: 0.15}\n")
    assert sorted(run_study(s1, client=client, progress=False)["done"]) == ["run_0000",
                                                                          "run_0001"]
    first = _snapshot(s1.output)
    # reordered, and one member's harmonics changed: the other one is kept (moved)
    s2 = _study(tmp_path, "set: {harmonics: 3}\nruns:\n  - {F: 0.15}\n  - {F: 0.1, harmonics: 4}\n")
    r = run_study(s2, client=client, progress=False)
    assert r["skipped"] == ["run_0000"] and r["done"] == ["run_0001"]
    _same(_snapshot(s2.output, ["run_0000"]), {"run_0000": first["run_0001"]})
    assert load_run(s2.output, "run_0001").H == 4 and load_run(s2.output, "run_0000").H == 3
    # the case: the study's own setting changed (harmonics 3 -> 4)
    s3 = _study(tmp_path, "set: {harmonics: 4}\nruns:\n  - {F: 0.15}\n  - {F: 0.1}\n")
    r = run_study(s3, client=client, progress=False)
    assert r["skipped"] == ["run_0001"] and r["done"] == ["run_0000"]
    assert load_run(s3.output, "run_0000").H == 4
    assert [(x["run"], x["F"]) for x in summary(s3.output)] == [("run_0000", 0.15),
                                                                  ("run_0001", 0.1)]
    # unchanged: nothing to do, no cluster needed
    again = run_study(s3, progress=False)
    assert again["done"] == [] and again["skipped"] == ["run_0000", "run_0001"]


def test_members_are_counted_by_status_and_a_failed_one_names_the_study(tmp_path, client,
                                                                       capsys):
    study = _study(tmp_path, "set: {harmonics: 3}\nruns:\n  - {F: 0.1}\n"
                   "  - {equations.r: \"0 = r*r + 1\"}\n  - {continuation.min_step: 0.3}\n"
                   "  - {continuation.max_steps: 2}\n")
    r = run_study(study, client=client, progress=False)
    assert r["status"] == {"run_0000": "end", "run_0001": "failed",
                           "run_0002": "step_collapsed", "run_0003": "max_steps"}
    assert failures(r) == ["run_0001"]
    assert counts(study, r) == ("4 runs: 1 reached the end, 1 stopped at max_steps, 1 stopped "
                                "early (1 step_collapsed), 1 failed; 0 already done (not rerun)")
    rows = {x["run"]: x for x in summary(study.output)}
    assert rows["run_0001"]["error"].startswith(
        f"{study.source}: run_0001 (equations.r = 0 = r*r + 1): ConvergenceError: the start point")
    assert "collapsed" in rows["run_0002"]["message"] and rows["run_0003"]["status"] == "max_steps"
    # a column per key of any run: NaN (or "") where a run does not have it
    assert rows["run_0000"]["F"] == 0.1 and np.isnan(rows["run_0003"]["F"])
    assert rows["run_0003"]["continuation.max_steps"] == 2 and rows["run_0000"]["equations.r"] == ""
    with pytest.raises(anm.InputError, match="failed"):
        load_run(study.output, "run_0001")
    again = run_study(study, client=client, progress=False)      # the failed one is retried
    assert again["failed"] == ["run_0001"] and len(again["skipped"]) == 3
    assert counts(study, again).endswith("1 failed; 3 already done (not rerun)")
    # `anm sweep` on the running cluster: exit code 1 (a member failed), one line each
    from anm.cli import main

    assert main(["sweep", study.source, "--scheduler", client.scheduler.address,
                 "--no-progress"]) == 1
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("s: 4 runs: 1 reached the end, 1 stopped at max_steps, 1 stopped "
                             "early (1 step_collapsed), 1 failed; 3 already done (not rerun)")
    assert out[1].startswith(f"  {study.source}: run_0001 (equations.r = 0 = r*r + 1): "
                             "ConvergenceError: the start point")
    assert out[2].startswith(f"  {study.source}: run_0002 (continuation.min_step = 0.3): "
                             "step_collapsed: the step length collapsed")
    assert len(out) == 4 and out[3] == f"  wrote {study.output}"


# -- the command line --------------------------------------------------------------------------

def test_cli_sweep_counts_by_status_and_shuts_down_quietly(tmp_path):
    p = tmp_path / "study.yaml"
    p.write_text(f"name: s\nsystem: {SYSTEMS / 'duffing.yaml'}\nset: {{harmonics: 3}}\n"
                 "runs:\n  - {F: 0.1}\n  - {continuation.max_steps: 2}\n")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get(
        "PYTHONPATH", "")])}
    cmd = [sys.executable, "-m", "anm", "sweep", str(p), "--workers", "1", "--no-progress"]
    out = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=300)
    assert out.returncode == 0, out.stderr
    assert ("2 runs: 1 reached the end, 1 stopped at max_steps, 0 stopped early, 0 failed; 0 "
            "already done (not rerun)") in out.stdout
    assert "Traceback" not in out.stderr and "CommClosedError" not in out.stderr, out.stderr


def test_damaged_or_foreign_study_files_are_input_errors(tmp_path):
    import h5py

    from anm.errors import InputError
    from anm.sweep import _open_study

    text = tmp_path / "text.h5"
    text.write_text("not hdf5")
    foreign = tmp_path / "foreign.h5"
    with h5py.File(foreign, "w") as f:
        f.attrs["format"] = "anm-branch"
    empty = tmp_path / "empty.h5"
    with h5py.File(empty, "w"):
        pass
    for path, words in ((text, "cannot be opened as HDF5"), (foreign, "not an anm study"),
                        (tmp_path / "missing.h5", "does not exist"), (tmp_path, "regular file"),
                        (empty, "no group `runs`")):
        for call in (lambda: summary(path), lambda: load_run(path, "run_0000")):
            with pytest.raises(InputError, match=words) as exc:
                call()
            assert str(path) in str(exc.value)
    with pytest.raises(InputError, match="not an anm study"):
        _open_study(foreign, "a")
    _open_study(empty, "a").close()          # an empty HDF5 file may become the study's
