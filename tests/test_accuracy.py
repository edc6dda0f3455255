"""Error estimates of the points (anm.accuracy) against the true error: the same branch at a
converged number of harmonics, compared at the same parameter value."""

import h5py
import numpy as np
import pytest

import anm
from anm.accuracy import error_estimates
from anm.fourier import synthesize
from anm.system import System, load_system

from conftest import SYSTEMS

VDP = (SYSTEMS / "vanderpol.yaml").read_text().replace("end: 3.0}", "end: 1.5}")


def true_errors(branch, reference, names):
    """(point index, unknown, true relative error) at the points of `branch`, against the
    solution of `reference` at the same parameter value nearest to it (where several coexist,
    between folds)."""
    tau = 2 * np.pi * np.arange(1024) / 1024

    def errors(U, R):
        out = []
        for name in names:
            x = synthesize(branch.coefficients(name, U[None])[0], tau)
            xr = synthesize(reference.coefficients(name, R[None])[0], tau)
            out.append(np.max(np.abs(x - xr)) / np.max(np.abs(xr)))
        return out

    rows = []
    for i, U in enumerate(branch.points):
        found = reference.at(U[-1])
        if found:
            e = min((errors(U, R) for R in found), key=sum)
            rows += [(i, name, ei) for name, ei in zip(names, e)]
    return rows


def check(branch, reference, floor):
    """Where the harmonics limit the accuracy (true error above `floor`, well above the
    continuation's own tolerance, and below 0.5: beyond, the point of the reference at the same
    parameter is another solution, across a fold that moved; and away from the ends of a fold's
    step), the estimate is within a factor 10 of the true error (the issue's bar), and
    typically within a few percent."""
    est = error_estimates(branch)
    # the ends of a step holding a fold: there the solution at a fixed parameter moves as the
    # square root of the fold's shift, which a linear correction cannot follow
    near_fold = {k for f in branch.folds() for k in (f["step"], f["step"] + 1)}
    rows = [(i, n, e) for i, n, e in true_errors(branch, reference, est.names)
            if floor < e < 0.5 and i not in near_fold]
    assert len(rows) >= 5
    ratios = np.array([est.errors[i, est.names.index(n)] / e for i, n, e in rows])
    bad = (ratios <= 0.1) | (ratios >= 10)
    assert not bad.any(), [(rows[j], ratios[j]) for j in np.flatnonzero(bad)]
    assert 0.9 < np.median(ratios) < 1.1, np.median(ratios)
    assert est.error == pytest.approx(est.errors.max(axis=1))
    return ratios


@pytest.mark.parametrize("H", [1, 2, 4])
def test_duffing_estimates_follow_the_true_error(H):
    s = load_system(SYSTEMS / "duffing.yaml")
    check(anm.continuation(s, harmonics=H), anm.continuation(s, harmonics=30), 1e-6)


def test_van_der_pol_autonomous_estimates_follow_the_true_error():
    s = System.from_yaml_text(VDP)
    reference = anm.continuation(s, harmonics=30)
    for H in (4, 6):
        check(anm.continuation(s, harmonics=H), reference, 1e-6)


@pytest.mark.slow
def test_the_recast_gear_pair_estimates_include_the_auxiliaries_error():
    """gear_pair_natural: the smoothed backlash recast with square-root auxiliaries truncated
    at H, which the natural equations judge."""
    s = load_system(SYSTEMS / "gear_pair_natural.yaml")
    check(anm.continuation(s, harmonics=10), anm.continuation(s, harmonics=45), 1e-5)


def test_estimates_are_written_and_summarised(tmp_path, capsys):
    from anm.cli import main

    out = tmp_path / "d.h5"
    assert main(["continue", str(SYSTEMS / "duffing.yaml"), "--harmonics", "3", "-o", str(out),
                 "--no-plot", "--no-progress", "--no-stability"]) == 0
    text = capsys.readouterr().out
    b = anm.continuation(load_system(SYSTEMS / "duffing.yaml"), harmonics=3)
    est = error_estimates(b)
    k = est.worst()
    assert (f"largest estimated error {est.error[k]:.1e} ({est.unknown[k]}) at omega = "
            f"{b.param[k]:.8g}") in text and "raise `harmonics` (now 3)" in text
    with h5py.File(out, "r") as f:
        assert np.allclose(f["points/error_estimate"][()], est.error, rtol=1e-6)
        assert f["points/error_estimates"].shape == (len(b), 2)
    back = anm.load(out).accuracy
    assert np.allclose(back.errors, est.errors, rtol=1e-6) and back.names == est.names
    assert back.unknown == est.unknown


@pytest.mark.slow
def test_the_table1_gear_pair_estimates_follow_the_true_error():
    """The Table 1 pair (torsional, smoothed backlash, 16 harmonics) against 48: the velocities'
    errors of 1e-3..1e-2 near contact loss and the angles' of 1e-7 both estimated."""
    s = load_system(SYSTEMS / "trains" / "table1_pair.yaml")
    # above the continuation's own residual (1e-7 relative), which bounds what the estimate
    # can see where the harmonics are converged
    check(anm.continuation(s), anm.continuation(s, harmonics=48), 1e-7)
