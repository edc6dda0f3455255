"""HDF5 files: round trip, self-description, partial branches."""

import json

import h5py
import numpy as np
import pytest

import anm

from conftest import SYSTEMS


@pytest.fixture(scope="module")
def branch():
    return anm.continuation(anm.load_system(SYSTEMS / "duffing.yaml"))


def test_round_trip(branch, tmp_path):
    path = tmp_path / "b.h5"
    branch.save(path)
    b = anm.load(path)
    np.testing.assert_array_equal(b.points, branch.points)
    assert len(b.steps) == len(branch.steps) and b.H == branch.H
    assert b.variables == branch.variables and b.parameter == "omega"
    for s in np.linspace(0, branch.length, 17):
        np.testing.assert_array_equal(b.evaluate(s), branch.evaluate(s))
    assert [f["param"] for f in b.folds()] == [f["param"] for f in branch.folds()]
    np.testing.assert_array_equal(b.amplitude("x"), branch.amplitude("x"))
    assert b.status == branch.status and b.stats["steps"] == branch.stats["steps"]


def test_file_explains_itself(branch, tmp_path):
    path = tmp_path / "b.h5"
    branch.save(path, settings={"note": "test"})
    with h5py.File(path) as f:
        assert f.attrs["format"] == "anm-branch" and f.attrs["anm_version"] == anm.__version__
        text = f["system_yaml"][()].decode()
        assert text == (SYSTEMS / "duffing.yaml").read_text()
        settings = json.loads(f["settings_json"][()])
        assert settings["harmonics"] == 7 and settings["continuation"]["order"] == 20
        assert settings["note"] == "test"
        assert json.loads(f.attrs["variables"]) == ["x", "v", "r"]
        assert "c0, c1, s1" in f.attrs["layout"]
        assert f["steps/series"].shape == (len(branch.steps), 21, branch.points.shape[1])
        assert list(f["special_points/kind"].asstr()[()]) == ["fold", "fold"]
        np.testing.assert_array_equal(f["points/param"][()], branch.param)


def test_partial_branch_is_saved(tmp_path):
    seen = []

    def interrupt(step):
        seen.append(step)
        if len(seen) == 2:
            raise KeyboardInterrupt

    b = anm.continuation(anm.load_system(SYSTEMS / "duffing.yaml"), callback=interrupt)
    b.save(tmp_path / "p.h5")
    back = anm.load(tmp_path / "p.h5")
    assert back.status == "interrupted" and len(back.steps) == 2 and len(back) == 3


def test_load_rejects_other_files(tmp_path):
    with pytest.raises(anm.InputError, match="cannot open"):
        anm.load(tmp_path / "missing.h5")
    p = tmp_path / "other.h5"
    with h5py.File(p, "w") as f:
        f["x"] = 1
    with pytest.raises(anm.InputError, match="not an anm branch"):
        anm.load(p)


def test_stability_is_stored(branch, tmp_path):
    stable, mult = branch.stable, branch.multipliers
    branch.save(tmp_path / "s.h5")
    back = anm.load(tmp_path / "s.h5")
    assert back.has_stability()
    np.testing.assert_array_equal(back.stable, stable)
    np.testing.assert_array_equal(back.multipliers, mult)
    assert (~stable).sum() >= 1                    # the middle branch


def test_written_files_have_the_usual_mode(branch, tmp_path):
    """The temporary file a result is written to (owner-only, from mkstemp) becomes a file with
    the mode the user's umask gives a new file, or the mode of the file it replaces."""
    import os
    import stat

    umask = os.umask(0o022)
    try:
        branch.save(tmp_path / "b.h5")
        assert stat.S_IMODE((tmp_path / "b.h5").stat().st_mode) == 0o644
        os.chmod(tmp_path / "b.h5", 0o640)
        branch.save(tmp_path / "b.h5")
        assert stat.S_IMODE((tmp_path / "b.h5").stat().st_mode) == 0o640
    finally:
        os.umask(umask)
