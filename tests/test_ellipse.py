"""The idler bearing-force ellipse against an independent computation: the singular values and
vectors of the 2x2 map from (cos, sin) to the force components."""

import sys

import numpy as np
import pytest

from conftest import ROOT

sys.path.insert(0, str(ROOT / "systems"))
import ellipse as E  # noqa: E402


def test_semi_axes_and_orientation_match_the_svd_over_a_random_sweep():
    rng = np.random.default_rng(0)
    for _ in range(2000):
        A, B = rng.uniform(0.1, 20, 2)
        alpha, Gamma = rng.uniform(0.05, np.pi / 2 - 0.05), rng.uniform(-np.pi, np.pi)
        e = E.ellipse(A, B, alpha, Gamma)
        M = np.array([[e.a, e.b], [e.c, -e.d]])
        U, s, _ = np.linalg.svd(M)
        assert e.major == pytest.approx(s[0], rel=1e-12, abs=1e-12 * s[0])
        assert e.minor == pytest.approx(s[1], rel=1e-9, abs=1e-12 * s[0])
        # orientation of the major axis: same line as the first left singular vector
        u = np.array([np.cos(e.theta), np.sin(e.theta)])
        if s[0] - s[1] > 1e-9 * s[0]:
            assert abs(abs(u @ U[:, 0]) - 1) < 1e-12


def test_the_trajectory_is_the_ellipse():
    e = E.ellipse(10.0, 7.0, np.radians(30), np.radians(45))     # the thesis' base case
    fx, fy = E.trajectory([(1, 10.0, 7.0, np.radians(45))], np.radians(30),
                          np.linspace(0, 2 * np.pi, 500))
    # rotate into the ellipse frame: (x'/major)^2 + (y'/minor)^2 = 1 (eq. 83)
    c, s = np.cos(e.theta), np.sin(e.theta)
    xp, yp = c * fx + s * fy, -s * fx + c * fy
    np.testing.assert_allclose((xp / e.major) ** 2 + (yp / e.minor) ** 2, 1.0, atol=1e-12)


def test_degenerate_cases():
    line = E.ellipse(10.0, 7.0, np.radians(30), 0.0)        # Gamma = 0: in phase, a segment
    assert line.line and line.minor == 0.0
    fx, fy = E.trajectory([(1, 10.0, 7.0, 0.0)], np.radians(30), np.linspace(0, 2 * np.pi, 400))
    assert np.max(np.hypot(fx, fy)) == pytest.approx(line.major, rel=1e-6)
    zero = E.ellipse(0.0, 0.0, np.radians(30), 1.0)
    assert zero.major == 0.0 and zero.minor == 0.0


def test_parametric_study_plots(tmp_path):
    E.parametric_study(tmp_path / "ell.png")
    assert (tmp_path / "ell.png").read_bytes()[:4] == b"\x89PNG"


def test_thesis_formulas_84_85_give_the_same_semi_axes():
    rng = np.random.default_rng(1)
    for _ in range(200):
        A, B = rng.uniform(1, 20, 2)
        alpha, Gamma = rng.uniform(0.1, 1.4), rng.uniform(0.2, 3.0)
        e = E.ellipse(A, B, alpha, Gamma)
        K, J, d, th = e.K, e.J, e.delta, e.theta
        num = K**2 * J**2 * np.sin(d) ** 2
        p2 = num / (J**2 * np.cos(th) ** 2 + K**2 * np.sin(th) ** 2
                    - 2 * K * J * np.cos(d) * np.sin(th) * np.cos(th))
        q2 = num / (K**2 * np.cos(th) ** 2 + J**2 * np.sin(th) ** 2
                    + 2 * K * J * np.cos(d) * np.sin(th) * np.cos(th))
        np.testing.assert_allclose(sorted([np.sqrt(p2), np.sqrt(q2)]), [e.minor, e.major],
                                   rtol=1e-8)
