"""The idler bearing-force ellipse against an independent computation: the singular values and
vectors of the 2x2 map from (cos, sin) to the force components."""


import numpy as np
import pytest

from conftest import ROOT

from anm.gears import ellipse as E  # noqa: E402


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


def test_dynamic_bearing_ellipse_matches_the_analytic_one_at_low_speed():
    """Table 8 idler train by HBM + ANM: the idler's bearing-force ellipse (harmonic 1 of the
    mesh frequency) against the analytic ellipse of eqs. 66-85 fed with the HBM meshing forces'
    amplitudes A, B and phase Gamma; quasi-static, so they agree at low speed (fig. 50)."""
    import anm
    from anm import gears
    from anm.gears.forces import gear_forces

    m = gears.model(gears.load_train(ROOT / "systems/trains/table8_idler.yaml"), harmonics=4,
                    fundamental="mesh")
    b = anm.continuation(m.system.replace(continuation={"start": float(m.omega(50)),
                                                        "end": float(m.omega(2000))}))
    al = np.radians(50)
    u12, u23 = np.array([np.cos(al), np.sin(al)]), np.array([np.cos(al), -np.sin(al)])
    gaps = []
    for rpm in (100, 200, 1000):
        F = gear_forces(m, b, b.at(float(m.omega(rpm)))[0], "g2")
        f12, f23 = u12 @ F.harmonic("g1_g2"), u23 @ F.harmonic("g2_g3")
        A, B = np.hypot(*f12), np.hypot(*f23)
        Gamma = np.arctan2(-f12[1], f12[0]) - np.arctan2(-f23[1], f23[0])
        an = E.ellipse(A, B, al, Gamma)
        U, s, _ = np.linalg.svd(F.harmonic("bearing"))
        theta = np.arctan2(U[1, 0], U[0, 0])
        d_theta = abs((theta - an.theta + np.pi / 2) % np.pi - np.pi / 2)
        gaps.append(max(abs(s[0] - an.major), abs(s[1] - an.minor)) / an.major)
        if rpm < 500:
            assert gaps[-1] < 0.01 and d_theta < 0.01 * np.pi, (rpm, s, an)
    assert gaps[2] > 5 * gaps[0]      # inertia opens a gap as the first mode (~450 Hz) nears
