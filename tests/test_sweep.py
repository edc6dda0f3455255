"""`anm sweep`: parameter studies on Dask distributed (a LocalCluster over loopback)."""

import os
import signal
import threading
import time

import h5py
import numpy as np
import pytest

import anm
from anm.sweep import load_run, load_study, run_study, summary

from conftest import SYSTEMS

distributed = pytest.importorskip("distributed", reason="anm sweep needs dask[distributed]")


def _study(tmp_path, runs_yaml):
    p = tmp_path / "study.yaml"
    p.write_text(f"name: s\nsystem: {SYSTEMS / 'duffing.yaml'}\n{runs_yaml}")
    return load_study(p)


@pytest.mark.slow
def test_twenty_runs_survive_a_killed_worker_and_resume(tmp_path):
    grid = "grid:\n  F: [0.12, 0.14, 0.16, 0.18, 0.2]\n  gamma: [0.08, 0.1, 0.12, 0.14]\n"
    study = _study(tmp_path, grid)
    assert len(study.runs) == 20
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                       dashboard_address=None)
    client = distributed.Client(cluster)
    try:
        killed = {}

        def killer():   # kill one worker process once some results are on disk
            while not killed:
                time.sleep(0.2)
                try:
                    with h5py.File(study.output, "r") as f:
                        n = len(f["runs"]) if "runs" in f else 0
                except OSError:
                    continue
                if n >= 3:
                    pids = client.run(os.getpid)
                    pid = next(iter(pids.values()))
                    os.kill(pid, signal.SIGKILL)
                    killed["pid"], killed["at"] = pid, n

        th = threading.Thread(target=killer, daemon=True)
        th.start()
        r = run_study(study, client=client, progress=False)
        th.join(timeout=5)
    finally:
        client.close()
        cluster.close()
    assert killed and killed["at"] < 20        # the worker died mid-study
    assert sorted(r["done"]) == [n for n, _ in study.runs] and not r["failed"]
    rows = summary(study.output)
    assert len(rows) == 20 and all(row["status"] == "done" for row in rows)
    # a result equals the same continuation run here
    row = next(x for x in rows if x["F"] == 0.18 and x["gamma"] == 0.1)
    direct = anm.continuation(anm.load_system(SYSTEMS / "duffing.yaml"))
    folds = sorted(f["param"] for f in direct.folds())
    np.testing.assert_allclose(sorted(eval(row["folds"])), folds, rtol=1e-9)
    b = load_run(study.output, row["run"])
    assert len(b.folds()) == 2
    # resuming skips every finished run (no cluster is even started)
    again = run_study(study, progress=False)
    assert again["done"] == [] and len(again["skipped"]) == 20


def test_a_failed_run_is_recorded_and_the_others_finish(tmp_path):
    study = _study(tmp_path, "runs:\n  - {F: 0.1}\n  - {continuation.order: 1}\n  - {F: 0.15}\n")
    r = run_study(study, workers=1, progress=False)
    assert sorted(r["done"]) == ["run_0000", "run_0002"] and r["failed"] == ["run_0001"]
    rows = {x["run"]: x for x in summary(study.output)}
    assert "order" in rows["run_0001"]["error"] and rows["run_0001"]["status"] == "failed"
    with pytest.raises(anm.InputError, match="failed"):
        load_run(study.output, "run_0001")


def test_bad_study_keys_fail_before_any_worker(tmp_path):
    with pytest.raises(anm.InputError, match="neither a parameter"):
        _study(tmp_path, "grid:\n  Fx: [0.1]\n")
    with pytest.raises(anm.InputError, match="grid"):
        _study(tmp_path, "grid:\n  F: []\n")


def test_bundled_gear_study_builds_its_runs():
    from anm.sweep import build_system

    study = load_study(SYSTEMS / "studies" / "table1_load_damping.yaml")
    assert len(study.runs) == 12
    a = build_system(study, {"torques.g2.mean": 100, "meshes.0.damping": 500})
    b = build_system(study, {"torques.g2.mean": 400, "meshes.0.damping": 1500})
    assert a.parameters["T_g2"] == 100 and b.parameters["T_g2"] == 400
    assert a.equations != b.equations and a.harmonics == 16     # damping is in the equations


def test_resume_recomputes_runs_whose_values_changed(tmp_path):
    study = _study(tmp_path, "runs:\n  - {F: 0.1}\n  - {F: 0.15}\n")
    assert len(run_study(study, workers=1, progress=False)["done"]) == 2
    changed = _study(tmp_path, "runs:\n  - {F: 0.1}\n  - {F: 0.12}\n")
    r = run_study(changed, workers=1, progress=False)
    assert r["skipped"] == ["run_0000"] and r["done"] == ["run_0001"]
    assert [row["F"] for row in summary(changed.output)] == [0.1, 0.12]
    with pytest.raises(anm.InputError, match="variable"):
        _study(tmp_path, "variable: xx\nruns:\n  - {F: 0.1}\n")
