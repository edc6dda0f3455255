"""Honest branch statuses: a branch that leaves its bounds stops with that status."""

import numpy as np
import pytest

import anm
from anm import InputError
from anm.fourier import max_abs
from anm.system import System, load_system

from conftest import DUFFING_YAML, SYSTEMS


def peaks(branch, var):
    """max_t |var(t)| at the points, by dense sampling (independent of max_abs's refinement)."""
    tau = np.linspace(0, 2 * np.pi, 4001)
    X = branch.coefficients(var)
    H = (X.shape[1] - 1) // 2
    k = np.arange(1, H + 1)
    vals = X[:, :1] + X[:, 1::2] @ np.cos(np.outer(k, tau)) + X[:, 2::2] @ np.sin(np.outer(k, tau))
    return np.max(np.abs(vals), axis=1)


def test_an_explicit_bound_stops_the_branch_where_it_is_crossed():
    s = load_system(SYSTEMS / "duffing.yaml").replace(bounds={"x": 1.0})
    b = anm.continuation(s)
    assert b.status == "out_of_bounds" and "x reached a peak" in b.message
    p = peaks(b, "x")
    assert p[-1] > 1.0 and np.all(p[:-1] <= 1.0)       # stopped at the first step beyond
    full = anm.continuation(load_system(SYSTEMS / "duffing.yaml"))
    assert np.array_equal(b.points, full.points[:len(b)])   # the same steps up to there


def test_the_default_bound_is_relative_to_the_start_point():
    s = load_system(SYSTEMS / "duffing.yaml")
    b = anm.continuation(s, bound_factor=3)
    start = max(peaks(b, "x")[0], peaks(b, "v")[0])
    assert b.status == "out_of_bounds"
    assert max(peaks(b, "x")[-1], peaks(b, "v")[-1]) > 3 * start
    assert np.all(np.maximum(peaks(b, "x"), peaks(b, "v"))[:-1] <= 3 * start * (1 + 1e-9))
    assert anm.continuation(s).status == "end"                 # 1e5 by default
    assert anm.continuation(s, bound_factor=0).status == "end"


@pytest.mark.parametrize("bounds, words", [
    ("{y: 1}", "not an unknown"), ("{x: -1}", "positive"), ("{x: abc}", "positive"),
    ("[1, 2]", "must map unknowns")])
def test_bad_bounds_are_refused_with_the_line(tmp_path, bounds, words):
    text = DUFFING_YAML.replace("harmonics: 7", f"harmonics: 7\nbounds: {bounds}")
    p = tmp_path / "s.yaml"
    p.write_text(text)
    with pytest.raises(InputError, match=words) as exc:
        System.from_yaml(p)
    line = next(i for i, t in enumerate(text.splitlines(), 1) if t.startswith("bounds:"))
    assert str(exc.value).startswith(f"{p}:{line}:")


def test_an_under_resolved_branch_stops_rather_than_winding_on():
    from anm.accuracy import error_estimates

    s = load_system(SYSTEMS / "duffing.yaml")
    full = anm.continuation(s, harmonics=2)
    est = error_estimates(full).error
    first = int(np.argmax(est > 1e-2))
    assert first > 0 and est[first] > 1e-2
    b = anm.continuation(s, harmonics=2, max_error=1e-2)
    assert b.status == "under_resolved" and "raise `harmonics`" in b.message
    assert len(b) == first + 1 and np.array_equal(b.points, full.points[:first + 1])
    # a user's callback still runs beside the guard
    seen = []
    b2 = anm.continuation(s, harmonics=2, max_error=1e-2, callback=seen.append)
    assert len(seen) == first and b2.status == "under_resolved"
    with pytest.raises(InputError, match="max_error"):
        anm.continuation(s, max_error=-1)
