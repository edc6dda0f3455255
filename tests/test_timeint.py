"""RK4 time integration: order, agreement with DOP853 and harmonic balance, sweeps at folds."""

import numpy as np
import pytest

import anm
from anm import timeint as ti

from conftest import SYSTEMS


def test_rk4_is_fourth_order_on_an_exact_solution():
    # x'' = -x, x(0) = 1, x'(0) = 0: x = cos t
    s = anm.System(name="h", parameters={"omega": 1.0}, equations={"x": "x'' = -x"},
                   continuation={"parameter": "omega", "start": 1, "end": 2})
    o = ti.ode(s)
    errs, dts = [], [0.2, 0.1, 0.05, 0.025]
    for dt in dts:
        n = int(round(10.0 / dt))
        t, Y = ti.rk4(o, [1.0, 0.0], 0.0, dt, n, every=n)
        errs.append(abs(Y[-1, 0] - np.cos(10.0)))
    slope = np.polyfit(np.log(dts), np.log(errs), 1)[0]
    assert abs(slope - 4) < 0.2, (slope, errs)


@pytest.mark.parametrize("name, omega, y0", [("duffing.yaml", 1.05, [0.3, 0.0]),
                                             ("gear_pair_natural.yaml", 0.6, [1.4, 0.0])])
def test_rk4_matches_dop853(name, omega, y0):
    s = anm.load_system(SYSTEMS / name)
    o = ti.ode(s)
    T = 2 * np.pi / omega
    n = 20 * 400
    t, Y = ti.rk4(o, y0, 0.0, 20 * T / n, n, every=400, omega=omega)
    tr, Yr = ti.solve_ivp_reference(o, y0, (0.0, 20 * T), t_eval=t, omega=omega)
    assert np.max(np.abs(Y - Yr)) < 1e-8 * (1 + np.max(np.abs(Yr)))


def test_eliminates_algebraic_unknowns_and_needs_definitions_for_roots():
    o = ti.ode(anm.load_system(SYSTEMS / "duffing.yaml"))
    assert o.names == ("x", "v") and list(o.eliminated) == ["r"]
    gear = anm.load_system(SYSTEMS / "gear_pair.yaml")
    with pytest.raises(anm.InputError, match="definition"):
        ti.ode(gear.replace(definitions=None))


@pytest.fixture(scope="module")
def duffing():
    s = anm.load_system(SYSTEMS / "duffing.yaml")
    return s, anm.continuation(s, harmonics=15)


@pytest.mark.parametrize("omega", [0.7, 1.3])
def test_steady_state_matches_the_hbm_branch(duffing, omega):
    s, b = duffing
    st = ti.steady_state(s, omega)
    assert st.periodic
    U = b.at(omega)[0]
    X = b.coefficients("x", U)
    np.testing.assert_allclose(st.coefficients["x"][:15], X[:15], atol=1e-6 * np.max(np.abs(X)))
    assert st.rms["x"] == pytest.approx(float(b.rms("x", U=U)), rel=1e-6)


def test_steady_state_seeds_a_continuation(duffing):
    s, b = duffing
    st = ti.steady_state(s, 1.3)
    c = anm.continuation(s.replace(initial_guess=None), U_start=st.U(s), start=1.3, end=1.6)
    assert c.status == "end" and c.stats["start_newton_iterations"] <= 4
    ref = anm.continuation(s, start=1.6, end=1.3).points[-1]     # same H, from the other side
    np.testing.assert_allclose(c.points[0], ref, atol=1e-9)


def test_sweeps_jump_at_the_folds(duffing):
    s, b = duffing
    upper, lower = [f["param"] for f in b.folds()]
    kw = dict(steps_per_period=128, tol=1e-8, max_periods=3000)
    step = 0.0015
    up = ti.sweep(s, np.arange(1.095, 1.1101, step), **kw)
    down = ti.sweep(s, np.arange(1.110, 1.0949, -step), **kw)
    cu, cd = ti.compare(b, up), ti.compare(b, down)
    assert len(cu["jumps"]) == 1 and len(cd["jumps"]) == 1
    ju, jd = cu["jumps"][0], cd["jumps"][0]
    assert ju.amplitude_after < ju.amplitude_before and ju.before <= upper <= ju.after
    assert jd.amplitude_after > jd.amplitude_before and jd.after <= lower <= jd.before
    assert (ju.direction, jd.direction) == ("up", "down")
    # away from the folds every sweep point lies on the branch
    for r in cu["points"] + cd["points"]:
        if abs(r["value"] - upper) > step and abs(r["value"] - lower) > step:
            assert r["distance"] < 1e-4, r


def test_slow_ramp_tracks_the_branch_and_drops_after_the_upper_fold(duffing):
    s, b = duffing
    r = ti.ramp(s, 0.5, 1.6, 3000.0, orders=(1, 3))
    a1 = r.orders[1]["x"]
    # quasi-static away from the resonance: order 1 equals the HBM first harmonic
    for w, a in zip(r.order_param, a1):
        if 0.6 < w < 0.9 or 1.3 < w < 1.55:
            ref = b.amplitude("x", 1, U=np.array(b.at(w)))[0]
            assert a == pytest.approx(ref, rel=2e-2)
    # the run-up falls off the upper branch after its fold, the later the faster the ramp
    # (the delayed passage through a saddle-node)
    upper = b.folds()[0]["param"]

    def drop(rr):
        a = rr.orders[1]["x"]
        j = int(np.argmax(a))
        return rr.order_param[j + int(np.argmax(a[j:] < 0.5 * a[j]))]

    slow = ti.ramp(s, 0.5, 1.6, 12000.0, orders=(1,))
    assert upper < drop(slow) < drop(r) < upper + 0.06
    # order 3 (the cubic's harmonic) is small but present near the resonance
    assert 0 < np.max(r.orders[3]["x"]) < 0.1 * np.max(a1)


def test_cli_simulate_and_plot_overlay(tmp_path, capsys):
    from anm.cli import main
    from anm.io import load_simulation

    br = tmp_path / "b.h5"
    assert main(["continue", str(SYSTEMS / "duffing.yaml"), "-o", str(br), "--no-plot",
                 "--no-progress"]) == 0
    out = tmp_path / "sw.h5"
    assert main(["simulate", str(SYSTEMS / "duffing.yaml"), "--sweep", "both", "--range", "0.9",
                 "1.3", "--points", "9", "--branch", str(br), "-o", str(out),
                 "--no-progress"]) == 0
    text = capsys.readouterr().out
    assert "sweep-up, 9 points" in text and "branch folds" in text
    up = load_simulation(tmp_path / "sw_up.h5")
    assert up["kind"] == "sweep-up" and up["points/value"].shape == (9,)
    assert up["points/coefficients/x"].shape == (9, 15)
    assert "system_yaml" in up
    png = tmp_path / "o.png"
    assert main(["plot", str(br), "--overlay", str(tmp_path / "sw_up.h5"),
                 str(tmp_path / "sw_down.h5"), "-o", str(png)]) == 0
    assert png.read_bytes()[:4] == b"\x89PNG"
    assert main(["simulate", str(SYSTEMS / "gear_pair_natural.yaml"), "--at", "0.6",
                 "-o", str(tmp_path / "g.h5"), "--no-plot"]) == 0
    assert "periodic after" in capsys.readouterr().out
    assert main(["simulate", str(SYSTEMS / "duffing.yaml"), "--ramp", "0.8", "1.2", "200",
                 "-o", str(tmp_path / "r.h5")]) == 0
    r = load_simulation(tmp_path / "r.h5")
    assert r["kind"] == "ramp" and "orders/order_1/x" in r


def test_no_periodic_state_is_reported_honestly():
    # an undamped oscillator driven off resonance never settles: beating
    s = anm.System(name="beat", parameters={"F": 0.1, "omega": 0.9},
                   equations={"x": "x'' = -x + F*cos(omega*t)"},
                   continuation={"parameter": "omega", "start": 0.9, "end": 1.0})
    st = ti.steady_state(s, max_periods=100)
    assert not st.periodic and "no periodic state" in st.message and st.Y.shape[0] == 256 * 2


def test_steady_state_peak_and_orbit_match_shooting():
    from reference import shooting as S

    s = anm.load_system(SYSTEMS / "duffing.yaml")
    st = ti.steady_state(s, 0.7)
    rhs = S.duffing_rhs(0.05, 0.1, 0.18, 0.7)
    y0, _ = S.periodic_orbit(rhs, st.Y[0], 2 * np.pi / 0.7, t0=st.t[0])
    assert st.peak["x"] == pytest.approx(S.orbit_max(rhs, y0, 2 * np.pi / 0.7, t0=st.t[0])[0],
                                         rel=1e-8)
    np.testing.assert_allclose(st.Y[0], y0, atol=1e-8)
    # without the peaks (callers that need the coefficients only): the same state, no peaks
    bare = ti.steady_state(s, 0.7, peaks=False)
    assert bare.peak == {} and bare.periods == st.periods
    np.testing.assert_array_equal(bare.coefficients["x"], st.coefficients["x"])


@pytest.mark.parametrize("m", [20000, 101])
def test_peak_of_a_sampled_period_between_the_samples(m):
    """The peak of a period's samples (timeint._peak: Newton on the interpolant from the best
    of many samples, as a stiff model's are, else from an oversampled grid)
    against the exact signal's maximum, found by bounded scalar search on a dense grid (the
    interpolant of m > 80 samples is the signal itself)."""
    from scipy.optimize import minimize_scalar

    def x(t):
        return (0.3 + np.cos(t) - 0.7 * np.sin(3 * t + 0.4) + 0.2 * np.cos(17 * t - 1.0)
                + 1e-3 * np.sin(40 * t))

    samples = x(2 * np.pi * np.arange(m) / m)
    fine = np.linspace(0, 2 * np.pi, 200001)
    k = int(np.argmax(np.abs(x(fine))))
    h = fine[1] - fine[0]
    best = minimize_scalar(lambda t: -abs(x(t)), bounds=(fine[k] - h, fine[k] + h),
                           method="bounded", options={"xatol": 1e-13})
    peak = ti._peak(samples, ti.fourier_coefficients(samples, (m - 1) // 2))
    assert peak == pytest.approx(abs(x(best.x)), rel=1e-12)
    assert peak > np.max(np.abs(samples))              # the peak lies between two samples
