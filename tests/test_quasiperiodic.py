"""Quasi-periodic solutions (anm.torus, anm.quasiperiodic): the two-frequency balance and the
tori born at Neimark-Sacker points, checked against long RK4 runs of the natural equations.

The references are independent of the balance: a long RK4 simulation (anm.timeint.record) of
the system as written, its RMS averaged with a Hann window, its spectral lines fitted by least
squares at k1 omega + k2 omega2 (the torus' frequency omega2 of a free torus found from the
simulation's own spectrum, not taken from the balance).
"""

import subprocess
import sys

import numpy as np
import pytest

import anm
from anm import timeint, torus
from anm.errors import InputError
from anm.quasiperiodic import torus_branch
from conftest import ROOT

W2 = np.sqrt(2.0)


def state0(branch, U, names):
    """The state at t = 0 of the torus of point U (theta1 = theta2 = 0)."""
    return [float(torus.grid(branch.coefficients(n, U[None])[0], 1, 1)[2][0, 0]) for n in names]


def compare(branch, value, periods=1200, discard=300, name="x"):
    """(rms of the torus, of RK4; the five largest lines (k1, k2, torus, RK4))."""
    U = branch.at(value)[0]
    system = branch.system
    o = timeint.ode(system)
    rec = timeint.record(system.replace(continuation={"start": value, "end": value + 1}), value,
                         y0=state0(branch, U, o.names), periods=periods, discard=discard,
                         steps_per_period=512)
    C = branch.coefficients(name, U[None])[0]
    t = branch.torus
    w1 = value / system.period
    if t.free:
        nu_hb = float(branch.coefficients(t.frequency, U[None])[0, 0])
        nu = rec.frequency(name, nu_hb, 0.01)         # the simulation's own frequency
        assert abs(nu - nu_hb) < 1e-6 * nu_hb
    else:
        nu = system.parameters[t.frequency]
    lines = torus.lines(C, w1, nu)
    fit = [(k1, k2) for k1, k2, _, a in lines if (k1, k2) != (0, 0) and a > 1e-10]
    _, amps = rec.lines(name, [k1 * w1 + k2 * nu for k1, k2 in fit])
    top = [(k1, k2, a, amps[fit.index((k1, k2))]) for k1, k2 in fit[:5]
           for a in [next(a for j1, j2, _, a in lines if (j1, j2) == (k1, k2))]]
    return float(branch.rms(name, U[None])[0]), rec.rms(name), top


# -- a Duffing oscillator forced at two incommensurate frequencies ------------------------------


@pytest.fixture(scope="module")
def two_tone():
    system = anm.load_system(ROOT / "systems" / "duffing_two_tone.yaml")
    return system.replace(continuation={"end": 1.2})


@pytest.fixture(scope="module")
def two_tone_branch(two_tone):
    b = anm.continuation(two_tone)
    assert b.status == "end"
    return b


def test_the_expansion_is_a_quadratic_system_of_the_slots(two_tone):
    p = anm.PeriodicProblem.from_system(two_tone)
    qs = p.qs
    assert qs.n == 3 * 11 and qs.variables[:3] == ("x@c0", "x@c1", "x@s1")
    assert all(t.degree <= 2 for t in qs.terms)
    assert all(k in ("cos", "sin") for t in qs.terms for k, _, _ in t.trig)
    # the forcing F2 cos(omega2 t) is the constant of the row x_dot@c1 alone
    i = qs.variables.index("x_dot@c1")
    forcing = [c for t, c in zip(qs.terms, qs.coefficients()) if t.degree == 0 and c]
    rows = {t.equation for t in qs.terms if t.degree == 0}
    assert rows == {qs.variables.index("x_dot@c0"), i} and len(forcing) == 2


@pytest.mark.parametrize("value", [0.8, 1.1])
def test_two_tone_duffing_agrees_with_rk4(two_tone_branch, value):
    rms, rms_rk4, top = compare(two_tone_branch, value)
    assert abs(rms - rms_rk4) < 1e-4
    assert {(k1, k2) for k1, k2, _, _ in top[:2]} == {(1, 0), (0, 1)}
    for k1, k2, a, b in top:
        assert abs(a - b) < 1e-3 * a, (k1, k2, a, b)


def test_two_tone_duffing_converges_in_the_second_harmonics(two_tone):
    """The combination line (2, -1) at H2 = 1..4 against H2 = 8: the error falls by more than
    ten per harmonic of omega2 (geometric convergence); at H2 = 5 it agrees with RK4's line to
    1e-6 (the RK4 run's own accuracy is about 4e-9 here)."""
    value = 0.8
    system = two_tone.replace(continuation={"start": value, "end": value + 0.01})

    def line(H2):
        s = system.replace(quasi_periodic={"frequency": "omega2", "harmonics": H2})
        b = anm.continuation(s, max_steps=1)
        return b, next(a for k1, k2, _, a in torus.lines(b.coefficients("x")[0], value, W2)
                       if (k1, k2) == (2, -1))

    _, best = line(8)
    err = [abs(line(H2)[1] - best) / best for H2 in (1, 2, 3, 4)]
    assert all(a > 10 * b for a, b in zip(err, err[1:])), err
    b, a5 = line(5)
    rec = timeint.record(system, value, y0=state0(b, b.points[0], ("x", "x_dot")),
                         periods=1200, discard=300, steps_per_period=512)
    fit = [(k1, k2) for k1, k2, _, a in torus.lines(b.coefficients("x")[0], value, W2)
           if (k1, k2) != (0, 0) and a > 1e-12]
    _, amps = rec.lines("x", [k1 * value + k2 * W2 for k1, k2 in fit])
    assert abs(a5 - amps[fit.index((2, -1))]) < 1e-6 * a5


# -- the forced van der Pol oscillator beyond its Neimark-Sacker point ------------------------


@pytest.fixture(scope="module")
def vdp_periodic(tmp_path_factory):
    """The periodic branch of the forced van der Pol oscillator over its Neimark-Sacker point
    at omega = 1.162, read back from its file, and that point's record."""
    system = anm.load_system(ROOT / "systems" / "forced_vanderpol.yaml")
    system = system.replace(harmonics=10, continuation={"end": 1.4})
    periodic = anm.continuation(system, stability=True)
    path = tmp_path_factory.mktemp("torus") / "periodic.h5"
    periodic.save(path)
    loaded = anm.load(path)                    # the torus starts from the file's record
    ns = [p for p in loaded.special_points() if p.kind == "neimark_sacker"]
    assert len(ns) == 2 and abs(ns[1]["param"] - 1.162) < 1e-3
    return loaded, ns[1]


@pytest.fixture(scope="module")
def vdp_torus(vdp_periodic):
    return torus_branch(*vdp_periodic, harmonics2=12, end=1.171)


def test_the_torus_starts_at_the_neimark_sacker_point(vdp_torus):
    b = vdp_torus
    assert b.status == "end", b.message
    assert b.system.quasi_periodic.free and b.torus.frequency == "omega2"
    assert abs(b.param[0] - 1.16202) < 1e-4
    # at the start the torus is the orbit (RMS 1) with a small mode; it grows beyond
    assert abs(b.rms("x")[0] - 1.0) < 1e-3 and b.rms("x")[-1] > 1.1


@pytest.mark.parametrize("value", [1.163, 1.166, 1.17])
def test_the_forced_van_der_pol_torus_agrees_with_rk4(vdp_torus, value):
    rms, rms_rk4, top = compare(vdp_torus, value)
    assert abs(rms - rms_rk4) < 1e-4
    assert (0, 1) in {(k1, k2) for k1, k2, _, _ in top}
    for k1, k2, a, b in top:
        assert abs(a - b) < 1e-3 * a, (k1, k2, a, b)


# -- breakdown and input --------------------------------------------------------------------


def test_a_torus_that_needs_more_harmonics_is_stopped(vdp_periodic):
    """With 4 harmonics of omega2 the same torus is under-resolved before omega = 1.171: the
    branch stops there with torus_unresolved and says what to raise."""
    b = torus_branch(*vdp_periodic, harmonics2=4, end=1.171)
    assert b.status == "torus_unresolved", b.message
    assert "quasi_periodic.harmonics" in b.message and b.param[-1] < 1.171
    assert not b.status.success


def test_quasi_periodic_input_errors(tmp_path):
    base = (ROOT / "systems" / "duffing_two_tone.yaml").read_text()
    cases = [
        (base.replace("frequency: omega2", "frequency: omega3"), "must name a parameter"),
        (base.replace("harmonics: 5}", "harmonic: 5}"), "unknown quasi_periodic setting"),
        (base.replace("F2*cos(omega2*t)", "F2*cos(0.5*omega2*t)"), "must be an integer"),
        (base.replace("quasi_periodic: {frequency: omega2, harmonics: 5}", ""),
         "quasi_periodic: {frequency: NAME}"),
        (base.replace("harmonics: 5}", "harmonics: 5, free: true}"), "solved for"),
        (base.replace("gamma*x**3", "gamma*exp(x)"), "transcendental"),
    ]
    for text, message in cases:
        path = tmp_path / "s.yaml"
        path.write_text(text)
        with pytest.raises(InputError) as e:
            system = anm.load_system(path)
            anm.PeriodicProblem.from_system(system)
        assert message in str(e.value), (message, str(e.value))
        assert "s.yaml" in str(e.value)


def test_anm_continue_runs_a_two_tone_file(tmp_path):
    out = tmp_path / "two.h5"
    r = subprocess.run([sys.executable, "-m", "anm", "continue",
                        str(ROOT / "systems" / "duffing_two_tone.yaml"), "-o", str(out),
                        "--max-steps", "6", "--no-progress"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "quasi-periodic: second frequency omega2 (forced, 1.4142136)" in r.stdout
    assert "|k1| <= 7, |k2| <= 5" in r.stdout
    assert "stability (Lyapunov exponents along the torus, RK4): 7 stable, 0 unstable" in r.stdout
    b = anm.load(out)
    assert b.torus is not None and b.torus.H2 == 5 and not b.torus.free
    assert b.rms("x").shape == (len(b),)
    assert (tmp_path / "two.png").exists() and (tmp_path / "two_torus.png").exists()
    import h5py

    with h5py.File(out) as f:                  # the file says what it holds
        g = f["quasi_periodic"]
        assert g.attrs["truncation"].startswith("box |k1| <= 7, |k2| <= 5")
        assert g["lines_k"].shape == (7 * 11 + 6, 2)
        assert np.allclose(g["rms/x"][()], b.rms("x")) and np.all(g["stable"][()])
        assert np.allclose(g["omega2"][()], W2)
    assert np.all(b.torus_stability[1])


def test_anm_continue_from_a_neimark_sacker_point_continues_its_torus(vdp_periodic, tmp_path):
    periodic, ns = vdp_periodic
    k = periodic.special_points().index(ns) + 1
    src = tmp_path / "periodic.h5"
    periodic.save(src)
    out = tmp_path / "torus.h5"
    r = subprocess.run([sys.executable, "-m", "anm", "continue", str(src), "--point", str(k),
                        "--harmonics2", "10", "--max-steps", "4", "-o", str(out),
                        "--no-progress", "--no-plot"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "quasi-periodic: second frequency omega2 (free, from 1.03" in r.stdout
    b = anm.load(out)
    assert b.torus.free and b.torus.H2 == 10 and abs(b.param[0] - ns["param"]) < 1e-4


def test_what_a_torus_does_not_have_is_refused(two_tone_branch, two_tone):
    with pytest.raises(ValueError, match="torus_stability"):
        two_tone_branch.stability()
    with pytest.raises(InputError, match="torus_stability"):
        anm.continuation(two_tone, stability=True, max_steps=1)
    with pytest.raises(InputError, match="TorusGuard"):
        anm.continuation(two_tone, max_error=1e-6, max_steps=1)
    from anm.twoparam import fold_curve

    fold = two_tone_branch.folds()[0]
    with pytest.raises(InputError, match="quasi-periodic branch"):
        fold_curve(two_tone_branch, fold, "F", end=0.3)


def test_the_torus_exponents_sum_to_the_mean_divergence_and_change_sign_between_folds(
        two_tone_branch):
    """Liouville: the Lyapunov exponents of the two-tone Duffing sum to its divergence -2 zeta;
    between its two folds (the middle, saddle tori) one exponent is positive, and RK4 started on
    such a torus leaves it, where it stays on a stable one."""
    from anm.quasiperiodic import lyapunov, torus_stable

    b = two_tone_branch
    folds = sorted(f["param"] for f in b.folds())
    assert len(folds) == 2
    s_folds = sorted(f["s"] for f in b.folds())
    middle = b.evaluate(0.5 * sum(s_folds))
    below = b.at(0.9)[0]
    e_mid, e_low = lyapunov(b, middle), lyapunov(b, below)
    assert abs(e_mid.sum() + 0.1) < 1e-6 and abs(e_low.sum() + 0.1) < 1e-6
    assert e_mid[0] > 0 and not torus_stable(b, e_mid)
    assert torus_stable(b, e_low)
    o = timeint.ode(b.system)
    for U, leaves in ((middle, True), (below, False)):
        value = float(U[-1])
        rec = timeint.record(b.system.replace(continuation={"start": value, "end": value + 1}),
                             value, y0=state0(b, U, o.names), periods=400, discard=0,
                             steps_per_period=512, samples_per_period=1)
        # the torus' own x at the same instants (theta1 = omega t, theta2 = omega2 t)
        C = b.coefficients("x", U[None])[0]
        from anm.fourier import synthesis_matrices

        E1, _ = synthesis_matrices(C.shape[1] // 2, value * rec.t)
        E2, _ = synthesis_matrices(C.shape[0] // 2, W2 * rec.t)
        drift = np.max(np.abs(rec.signal("x")[-50:] - np.einsum("tj,tk,jk->t", E2, E1, C)[-50:]))
        assert (drift > 1e-2) if leaves else (drift < 1e-7), (leaves, drift)


def test_a_guess_may_set_the_parts_in_theta2_and_the_csv_has_the_torus_norms(tmp_path):
    system = anm.load_system(ROOT / "systems" / "duffing_two_tone.yaml")
    p = anm.PeriodicProblem.from_system(system.replace(
        initial_guess={"x": {"c1": 0.3}, "x@c1": {"c0": 0.1}}))
    U = p.initial_vector(0.5)
    assert U[p.hb.index("x@c1", "c0")] == 0.1 and U[p.hb.index("x@c0", "c1")] == 0.3
    with pytest.raises(InputError, match="c5, s5"):
        system.replace(initial_guess={"x@c6": {"c0": 0.1}})
    b = anm.continuation(system, max_steps=3)
    out = tmp_path / "b.h5"
    b.save(out)
    from anm.export import branch_columns

    cols = dict(branch_columns(anm.load(out)))
    assert np.allclose(cols["x rms [-]"], np.sqrt(b.rms("x") ** 2 - b.coefficients("x")[:, 0, 0] ** 2))
    assert np.allclose(cols["omega2 [-]"], W2)


def test_continued_in_the_second_frequency_with_a_combination_forcing(two_tone):
    """omega2 as the continuation parameter (its derivative term a product with lambda) and a
    time function of both frequencies, sin(2 omega t - omega2 t + 0.3): against RK4."""
    s = two_tone.replace(
        equations={"x": "x'' = -2*zeta*x' - x - gamma*x**3 + F*cos(omega*t) + "
                        "F2*cos(omega2*t) + 0.02*sin(2*omega*t - omega2*t + 0.3)"},
        parameters={**two_tone.parameters, "omega": 0.8},
        continuation={"parameter": "omega2", "start": 1.3, "end": 1.6})
    b = anm.continuation(s)
    assert b.status == "end" and np.allclose(b.omega2, b.param)
    w2 = 1.4567
    U = b.at(w2)[0]
    rec = timeint.record(s, w2, y0=state0(b, U, ("x", "x_dot")), periods=1200, discard=300,
                         steps_per_period=512)
    lines = torus.lines(b.coefficients("x", U[None])[0], 0.8, w2)
    fit = [(k1, k2) for k1, k2, _, a in lines if (k1, k2) != (0, 0) and a > 1e-11]
    _, amps = rec.lines("x", [k1 * 0.8 + k2 * w2 for k1, k2 in fit])
    assert abs(b.rms("x", U[None])[0] - rec.rms("x")) < 1e-6
    assert fit[2] == (2, -1)             # the combination forcing's own line
    for k in fit[:5]:
        a = next(a for j1, j2, _, a in lines if (j1, j2) == k)
        assert abs(a - amps[fit.index(k)]) < 1e-6 * a, k
