"""Honest sweep comparison, order maps and spectra (`anm simulate`): the jumps a person sees,
found on closed forms, on a Duffing run-up and run-down against its ANM folds and on the
Table 1 pair's; order spectra of a ramp against harmonic balance; the spectrum of a steady
state against numpy's FFT of the RK4 record, the branch's coefficients and Newton's law."""

import numpy as np
import pytest

import anm
from anm import gears, timeint as ti
from anm.cli import main

from conftest import SYSTEMS

TABLE1 = SYSTEMS / "trains" / "table1_pair.yaml"


# --- jump detection on closed forms -------------------------------------------------------------

@pytest.mark.parametrize("zeta", [0.05, 0.02, 0.01, 0.005])
@pytest.mark.parametrize("step", [0.01, 0.0275, 0.05])
def test_a_resonance_peak_narrower_than_the_step_is_no_jump(zeta, step):
    # a linear oscillator's response F / |1 - w^2 + 2 i zeta w| at every offset of the grid:
    # a peak that rises and falls within a few points, however coarsely sampled, is no jump
    for off in np.linspace(0, step, 23, endpoint=False):
        w = np.arange(0.5 + off, 1.6, step)
        a = 0.18 / np.hypot(1 - w**2, 2 * zeta * w)
        assert ti.jumps(w, a) == [] and ti.jumps(w[::-1], a[::-1]) == [], (zeta, step, off)


def test_a_level_change_is_a_jump_with_its_place_and_amplitudes():
    w = np.linspace(0.0, 1.0, 21)
    a = 1.0 + 0.2 * w + np.where(w > 0.62, -0.8, 0.0)    # trend + a drop between 0.6 and 0.65
    (j,) = ti.jumps(w, a)
    assert (j.direction, j.before, j.after) == ("up", w[12], w[13])
    assert (j.amplitude_before, j.amplitude_after) == (a[12], a[13])
    assert j.hysteresis is None and j.change == pytest.approx(-0.8 + 0.2 * 0.05)
    (d,) = ti.jumps(w[::-1], a[::-1])
    assert (d.direction, d.before, d.after) == ("down", w[13], w[12])
    assert d.describe("max |x(t)|", "um", 10.0) == \
        "run-down: jump up between 0.65 and 0.6, max |x(t)| 3.3 -> 11.2 um"


def test_hysteresis_lets_a_smaller_jump_count():
    # the run-up leaves a branch that falls steeply after it: alone, the fall back to the
    # level before reads as a peak; where the run-down differs before it, it is a jump
    w = np.linspace(0.0, 1.0, 11)
    up = np.array([1.0, 1.05, 1.1, 1.2, 1.4, 2.0, 1.7, 1.42, 1.3, 1.25, 1.2])
    down = up.copy()
    down[2:5] = [1.9, 2.1, 2.3]                            # the upper branch, down to 0.2
    assert ti.jumps(w, up) == []
    (j,) = ti.jumps(w, up, other=(w[::-1], down[::-1]))
    assert (j.before, j.after, j.hysteresis) == (w[4], w[5], True)
    (k,) = ti.jumps(w[::-1], down[::-1], other=(w, up))
    assert (k.before, k.after, k.hysteresis, k.direction) == (w[2], w[1], True, "down")


# --- sweeps of a Duffing oscillator against its ANM folds ----------------------------------------

@pytest.fixture(scope="module")
def duffing_wide():
    """A Duffing oscillator with a wide hysteresis (F = 0.4: folds at omega 1.31 and 1.19)."""
    s = anm.load_system(SYSTEMS / "duffing.yaml")
    s = s.replace(parameters={**s.parameters, "F": 0.4}, continuation={"start": 0.8, "end": 1.8})
    return s, anm.continuation(s, harmonics=9)


def test_duffing_jumps_just_past_the_upper_fold_and_just_before_the_lower(duffing_wide):
    s, b = duffing_wide
    lower, upper = sorted(f["param"] for f in b.folds())
    assert upper - lower > 0.1
    grid = np.arange(1.01, 1.6, 0.03)
    kw = dict(steps_per_period=64, tol=1e-8)
    up, down = ti.sweep(s, grid, **kw), ti.sweep(s, grid[::-1], **kw)
    (ju,) = ti.sweep_jumps(up, "x", down)
    (jd,) = ti.sweep_jumps(down, "x", up)
    # the run-up leaves the upper branch at the first point past its fold, down; the
    # run-down the lower branch at the first point below its fold, up
    assert ju.direction == "up" and ju.before < upper <= ju.after and ju.after - upper < 0.03
    assert ju.amplitude_after < 0.3 * ju.amplitude_before and ju.hysteresis
    assert jd.direction == "down" and jd.after <= lower < jd.before and lower - jd.after < 0.03
    assert jd.amplitude_after > 2 * jd.amplitude_before and jd.hysteresis
    # each sweep alone finds its jump too, and the amplitudes are the sweep's peaks
    assert ti.sweep_jumps(up, "x") == [ti.Jump(**{**ju.__dict__, "hysteresis": None})]
    assert ju.amplitude_before == up[list(grid).index(ju.before)].peak["x"]
    c = ti.compare(b, up, "x", other=down)
    assert c["jumps"] == [ju] and sorted(c["folds"]) == [lower, upper]
    # off the jump, every sweep point lies on a stable branch point (alternating RMS)
    assert max(r["distance"] for r in c["points"]) < 1e-4


def test_cli_sweep_reports_the_jumps_and_draws_the_branch(duffing_wide, tmp_path, capsys):
    import yaml

    s, b = duffing_wide
    data = yaml.safe_load((SYSTEMS / "duffing.yaml").read_text())
    data["parameters"]["F"] = 0.4
    data["continuation"] = {"parameter": "omega", "start": 1.01, "end": 1.58}
    path = tmp_path / "duffing_wide.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    br = tmp_path / "b.h5"
    b.save(br)
    png = tmp_path / "sweep.png"
    assert main(["simulate", str(path), "--sweep", "both", "--points", "20", "--branch",
                 str(br), "-o", str(tmp_path / "sw.h5"), "--plot", str(png),
                 "--steps-per-period", "64", "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert out.count("run-up: jump down between") == 1
    assert out.count("run-down: jump up between") == 1
    assert out.count("hysteresis (the other sweep differs before it)") == 2
    assert "branch folds at omega = " in out and "alternating RMS of x" in out
    assert png.read_bytes()[:4] == b"\x89PNG"


def test_sweep_plot_says_what_it_shows(duffing_wide, tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    from anm.io import load_simulation, save_simulation
    from anm.plot import sweep_plot

    s, b = duffing_wide
    grid = np.linspace(1.1, 1.4, 7)
    up, down = ti.sweep(s, grid, steps_per_period=64), ti.sweep(s, grid[::-1],
                                                                steps_per_period=64)
    sims = []
    for kind, states in (("sweep-up", up), ("sweep-down", down)):
        save_simulation(tmp_path / f"{kind}.h5", s, kind, states)
        sims.append(load_simulation(tmp_path / f"{kind}.h5"))
    found = ti.sweep_jumps(up, "x", down) + ti.sweep_jumps(down, "x", up)
    ax = sweep_plot(sims, "x", branch=b, jumps=found)
    assert ax.get_title() == "duffing: run-up and run-down (RK4) over the ANM branch"
    assert ax.get_xlabel() == "omega [-]" and ax.get_ylabel() == "max |x(t)| [-]"
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels[:2] == ["ANM branch, stable", "ANM branch, unstable"]
    assert {"RK4 run-up", "RK4 run-down", "fold", "jumps found (2)"} <= set(labels)
    assert "step end points" not in labels                 # no step markers by default
    assert all(t.get_fontsize() >= 8 for t in ax.get_legend().get_texts())
    assert sweep_plot(sims[:1], "x").get_title() == "duffing: run-up (RK4)"
    assert sweep_plot(sims[1:], "x").get_title() == "duffing: run-down (RK4)"


# --- the Table 1 pair's run-up and run-down (exact model), the issue's runs ---------------------

@pytest.fixture(scope="module")
def table1():
    m = gears.model(gears.load_train(TABLE1))
    return m, anm.continuation(m.system)


@pytest.mark.slow
def test_table1_jumps_are_those_a_person_sees(table1):
    # the grid of `anm simulate table1_pair.yaml --sweep both` (41 points), from 2900 to
    # 10000 rpm: the superharmonic resonances below 3500 rpm included
    m, b = table1
    grid = np.linspace(m.system.continuation.start, m.system.continuation.end, 41)[7:34]
    system = m.system
    kw = dict(steps_per_period=128, exact=True, tol=1e-7)      # 5 s of RK4
    up, down = ti.sweep(system, grid, **kw), ti.sweep(system, grid[::-1], **kw)
    folds = sorted(f["param"] for f in b.folds())         # 0.4227 0.4436 0.6511 0.6950 ...
    for var in ("d_g1_g2", "th_g1"):
        ju = ti.sweep_jumps(up, var, down)
        jd = ti.sweep_jumps(down, var, up)
        assert len(ju) == 2 and len(jd) == 2, (var, ju, jd)
        # the run-up jumps up past the small loop's upper fold (4633 rpm) and past the main
        # resonance's (8933 rpm); the run-down jumps down before the lower folds (4415 and
        # 6800 rpm); nothing else
        assert [(j.before < f <= j.after) for j, f in zip(ju, (folds[1], folds[-1]))] == \
            [True, True], (var, ju)
        assert [(j.after <= f < j.before) for j, f in zip(jd, (folds[2], folds[0]))] == \
            [True, True], (var, jd)
        assert all(j.change > 0 and j.hysteresis for j in ju), ju
        assert all(j.change < 0 and j.hysteresis for j in jd), jd


# --- order spectra of a ramp ------------------------------------------------------------------

@pytest.fixture(scope="module")
def duffing():
    s = anm.load_system(SYSTEMS / "duffing.yaml")
    return s, anm.continuation(s, harmonics=15)


def test_order_spectra_of_a_slow_ramp_match_harmonic_balance(duffing):
    s, b = duffing
    r = ti.ramp(s, 0.5, 1.6, 3000.0, orders=(1, 3))
    sp = ti.order_spectra(r, "x", max_order=4)
    assert sp.orders[1] == 1 / 8 and sp.orders[-1] == 4
    one, three = (int(np.flatnonzero(np.isclose(sp.orders, k))[0]) for k in (1, 3))
    # at whole orders: the tracked orders (the same Hann-weighted sums)
    np.testing.assert_allclose(sp.amplitude[:, one], r.orders[1]["x"], rtol=1e-12)
    np.testing.assert_allclose(sp.param, r.order_param)
    # and harmonic balance where the ramp is quasi-static (one branch point, past the start)
    checked = 0
    for w, a in zip(sp.param, sp.amplitude):
        U = b.at(w)
        if len(U) != 1 or not (0.6 < w < 0.85 or 1.3 < w < 1.55):
            continue
        ref1, ref3 = (b.amplitude("x", k, U=np.array(U))[0] for k in (1, 3))
        assert a[one] == pytest.approx(ref1, rel=5e-3)       # the ramp lags the branch a little
        assert a[three] == pytest.approx(ref3, rel=3e-2)     # 1e-5 to 1e-3 of order 1
        # between the orders (two bins and more away): only the leak of the amplitude's
        # growth within a window (3e-3 of order 1 on the resonance's steep flank at 0.95)
        assert np.max(a[np.abs(sp.orders - np.round(sp.orders)) > 0.2]) < 5e-3 * a[one]
        checked += 1
    assert checked > 30
    # the eliminated unknown r = x^2 is a signal of the ramp: order 2 of it
    np.testing.assert_allclose(r.signal("r"), r.signal("x") ** 2, rtol=1e-12)


def test_ramp_plots_label_their_axes(duffing, tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    from anm.plot import order_map, ramp_plot, waterfall

    s, _ = duffing
    r = ti.ramp(s, 0.8, 1.2, 300.0, orders=(1, 2, 3))
    sp = ti.order_spectra(r, "x", max_order=3)
    ax = ramp_plot(r, "x", path=tmp_path / "r.png")
    assert ax.get_xlabel() == "omega [-]" and ax.get_ylabel() == "|x| of the order [-]"
    assert "tracked orders" in ax.get_title()
    ax = order_map(sp, xlabel="omega [-]", path=tmp_path / "m.png")
    assert ax.get_ylabel() == "order [-] (multiples of omega)" and "order map" in ax.get_title()
    cbar = [a for a in ax.figure.axes if a is not ax][0]
    assert cbar.get_ylabel() == "|x| of the order [-]"
    ax = waterfall(sp, xlabel="omega [-]", path=tmp_path / "w.png")
    assert ax.get_zlabel() == "|x| [-]" and ax.get_ylabel() == "omega [-]" and "waterfall" in \
        ax.get_title()
    for f in ("r.png", "m.png", "w.png"):
        assert (tmp_path / f).read_bytes()[:4] == b"\x89PNG"


def test_cli_ramp_writes_order_map_and_waterfall(tmp_path, capsys):
    assert main(["simulate", str(SYSTEMS / "duffing.yaml"), "--ramp", "0.8", "1.2", "200",
                 "--max-order", "3.5", "-o", str(tmp_path / "r.h5"), "--no-progress"]) == 0
    out = capsys.readouterr().out
    for f in ("r.png", "r_order_map.png", "r_waterfall.png"):
        assert f"wrote {tmp_path / f}" in out and (tmp_path / f).read_bytes()[:4] == b"\x89PNG"
    assert main(["simulate", str(SYSTEMS / "duffing.yaml"), "--at", "0.8", "--max-order",
                 "3"]) == 2
    assert "--max-order is for the order map of a ramp" in capsys.readouterr().err
    assert main(["simulate", str(SYSTEMS / "duffing.yaml"), "--sweep", "up",
                 "--spectrum"]) == 2
    assert "--spectrum is for steady states" in capsys.readouterr().err


# --- spectra of a geartrain's steady state ------------------------------------------------------

@pytest.mark.slow
def test_train_spectrum_against_fft_branch_and_newton(table1):
    from anm.floquet import floquet
    from anm.gears.forces import train_spectrum

    m, b = table1
    w = float(m.omega(3000))
    (U,) = b.at(w)
    assert floquet(b, U).stable
    st = ti.steady_state(m.system, w, steps_per_period=256, tol=1e-10)
    assert st.periodic
    sp = train_spectrum(m, st, label="3000 rpm")
    assert sp.units == {"d_g1_g2": "um", "F_g1_g2": "N"} and len(sp.harmonics) == 16
    # numpy's FFT of the RK4 record: the transmission error G q [um] from the states
    ph = m.physical({n: st.Y[:, i] for i, n in enumerate(st.names)})
    te = m.G["g1_g2"][0] @ ph["q"] * 1e6
    X = np.fft.rfft(te) / len(te)
    np.testing.assert_allclose(sp.amplitude["d_g1_g2"], 2 * np.abs(X[1:17]), rtol=1e-10,
                               atol=1e-12 * np.max(np.abs(X)))
    assert sp.mean["d_g1_g2"] == pytest.approx(X[0].real, rel=1e-12)
    # the harmonic-balance branch at the same speed (a stable point): the same spectrum
    hb = train_spectrum(m, b, U=U)
    for n in sp.amplitude:
        np.testing.assert_allclose(sp.amplitude[n], hb.amplitude[n],
                                   atol=1e-4 * np.max(hb.amplitude[n]))
        assert sp.mean[n] == pytest.approx(hb.mean[n], rel=1e-6)
    # Newton on gear 2 (no link, no bearing in the torsional model): J2 th2'' = T2 - R2 F,
    # so the mean mesh force carries the torque and its harmonics are J2 |th2''_k| / R2
    g2 = m.train.gears["g2"]
    assert sp.mean["F_g1_g2"] == pytest.approx(200.0 / g2.base_radius, rel=1e-6)
    rate = ph["qd"][m.coords.index("th_g2")]                # rad/s
    k = np.arange(1, 17)
    acc = np.abs(np.fft.rfft(rate)[1:17]) * 2 / len(rate) * k * w * m.omega_r
    np.testing.assert_allclose(sp.amplitude["F_g1_g2"], g2.inertia * acc / g2.base_radius,
                               rtol=1e-6, atol=1e-6 * np.max(sp.amplitude["F_g1_g2"]))


@pytest.mark.slow
def test_cli_spectrum_of_a_train(table1, tmp_path, capsys):
    import matplotlib

    matplotlib.use("Agg")
    m, _ = table1
    w = float(m.omega(3000))
    png = tmp_path / "s.png"
    assert main(["simulate", str(TABLE1), "--at", repr(w), "--spectrum", "-o",
                 str(tmp_path / "s.h5"), "--plot", str(png), "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert f"spectrum at {w:.8g} (3000 rpm)" in out
    assert "d_g1_g2 [um]" in out and "F_g1_g2 [N]" in out and "f [Hz]" in out
    # harmonic 1 of the mesh frequency: order 50 of g1, 2500 Hz at 3000 rpm
    row = next(line.split() for line in out.splitlines() if line.split()[:3] == ["1", "50",
                                                                                "2500"])
    assert float(row[3]) > 0.5                                # um of transmission error
    assert "rigid bearings" in out
    assert (tmp_path / "s_spectrum.png").read_bytes()[:4] == b"\x89PNG"


def test_spectrum_plot_labels(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    from anm.plot import spectrum_plot

    sp = ti.Spectrum(value=1.0, harmonics=np.arange(1, 4),
                     amplitude={"d": np.array([1.0, 0.1, 0.01]), "F": np.array([5, 2, 1.0])},
                     mean={"d": 2.0, "F": 30.0}, units={"d": "um", "F": "N"}, label="3000 rpm")
    fig = spectrum_plot([sp], order_scale=50, order_of="g1 speed", path=tmp_path / "s.png",
                        title="t: spectrum")
    a, f = fig.axes[:2]
    assert (a.get_ylabel(), f.get_ylabel()) == ("|d| [um]", "|F| [N]")
    assert a.get_xlabel() == "order [-] (multiples of g1 speed)" and a.get_yscale() == "log"
    assert [t.get_text() for t in a.get_legend().get_texts()] == ["3000 rpm"]
    assert fig._suptitle.get_text() == "t: spectrum"


@pytest.mark.slow
def test_train_axes_are_in_rpm_and_physical_units(table1):
    from anm.plot import speed_axis, train_units

    m, _ = table1
    x, label = speed_axis(m)
    assert label == "speed of g1 [rpm]" and float(x(m.omega(3000))) == pytest.approx(3000)
    assert train_units(m, "d_g1_g2") == (pytest.approx(m.L * 1e6), "um")
    assert train_units(m, "th_g1")[1] == "rad" and train_units(m, "v_th_g1")[1] == "rad/s"
    x, label = speed_axis(None, "omega")
    assert label == "omega [-]" and x(2.0) == 2.0


def test_cli_ramp_of_the_ten_gear_train_with_torques_in_hz(tmp_path, capsys):
    """Table 6-7's ten-gear train has load torques fluctuating at 30 Hz, not an order of the
    speed (a quasi-periodic balance's second frequency); the exact model integrates it (--exact).  Its order map
    shows the 30 Hz line where it must be, at order 30 Hz / shaft speed, in every window; the
    tracked orders are the mesh's (25, 50, 75: 25 teeth on the reference gear)."""
    from anm.io import load_simulation

    ten = SYSTEMS / "trains" / "table67_ten_gears.yaml"
    out = tmp_path / "ten.h5"
    assert main(["simulate", str(ten), "--ramp", "1000rpm", "3000rpm", "1s", "--exact",
                 "--no-progress", "--no-plot", "-o", str(out)]) == 0
    assert "orders [25, 50, 75] tracked" in capsys.readouterr().out
    d = load_simulation(out)
    assert np.all(np.isfinite(d["Y"]))
    r = ti.Ramp(parameter=d["parameter"], names=tuple(d["variables"]), t=d["t"], Y=d["Y"],
                param=d["param"], phase=d["phase"], order_param=d["order_param"], orders={})
    m = gears.model(gears.load_train(ten))
    for var in ("d_g1_g2", "d_g6_g7", "d_g9_g10"):
        sp = ti.order_spectra(r, var, max_order=3)
        rpm = m.rpm(sp.param)
        top = sp.orders[np.argmax(sp.amplitude, axis=1)]
        assert len(rpm) >= 6
        assert np.all(np.abs(top - 30 * 60 / rpm) <= 1 / r.window_periods), (var, top, rpm)
    # the smoothed equations take the 30 Hz torques as the second frequency of a
    # quasi-periodic balance (anm.torus); a steady state of the exact model is refused, naming
    # the way on
    assert m.system.quasi_periodic.frequency == "omega2"
    assert main(["simulate", str(ten), "--at", "2000rpm", "--exact"]) == 2
    assert "run a --ramp of the exact model" in capsys.readouterr().err
