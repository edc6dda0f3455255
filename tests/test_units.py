"""Units end to end (issue 24): rpm in and out, transmission error in um, the HDF5's physical
quantities and the CSV export.

References independent of the code under test: the torsional pair's highest natural frequency
from its 2x2 matrices written out here and the mesh frequency z n / 60 (the rpm conversion),
RK4 time series of the same equations reduced with numpy (the transmission error's mean,
alternating RMS and peak-to-peak), the HDF5 datasets read with h5py (the CSV round trip).
"""

import math

import h5py
import numpy as np
import pytest
import yaml

import anm
from anm import gears, timeint, units
from anm.cli import main
from anm.export import read_csv

from conftest import SYSTEMS

TABLE1 = SYSTEMS / "trains" / "table1_pair.yaml"
PUMP = SYSTEMS / "pump" / "axial_piston_9.yaml"


# -- the conversions -------------------------------------------------------------------------------


def test_rpm_of_a_train_is_its_mesh_frequency_over_the_highest_natural_frequency():
    tr = gears.load_train(TABLE1)
    mesh = tr.meshes[0]
    g1, g2 = tr.gears["g1"], tr.gears["g2"]
    # Table 1 written out: J th'' + K th = 0, the link to the motor on g1, the mean mesh
    # stiffness on R1 th1 + R2 th2 (base radii m z / 2 cos 20 deg)
    R = 3.0e-3 * 50 / 2 * math.cos(math.radians(20))
    assert g1.base_radius == pytest.approx(R, rel=1e-12) == g2.base_radius
    K = mesh.mean * np.outer([R, R], [R, R]) + np.diag([1000.0, 0.0])
    omega_r = math.sqrt(np.max(np.linalg.eigvals(K / 0.0015).real))
    for fundamental, order in (("mesh", 50), ("shaft", 1)):
        gm = gears.model(tr, fundamental=fundamental)
        u = gm.system.units
        # omega = (order x shaft speed [rad/s]) / omega_r
        assert u.speed.unit == "rpm" and u.time.unit == "s"
        assert u.speed.scale == pytest.approx(omega_r / order * 60 / (2 * math.pi), rel=1e-10)
        assert u.time.scale == pytest.approx(1 / omega_r, rel=1e-10)
        np.testing.assert_allclose(gm.omega(3000.0), u.omega(3000.0), rtol=1e-14)
        np.testing.assert_allclose(gm.rpm(0.3), u.rpm(0.3), rtol=1e-14)
        # one period of the solution (2 pi / omega model time) is one mesh (or shaft) period
        T = 2 * math.pi / u.omega(3000.0) * u.time.scale
        assert T == pytest.approx(60 / (order * 3000.0), rel=1e-12)
    assert gm.system.units.unknowns["d_g1_g2"].scale == pytest.approx(10.0)   # L = 10 um


def test_pump_speed_is_rpm_and_its_pressures_bar():
    from anm import pump

    pm = pump.PumpModel(pump.load(PUMP), pressure=100e5)
    u = pm.system.units
    assert u.speed.scale == pytest.approx(60 / (2 * math.pi) / 1e-3, rel=1e-14)   # rad/ms
    assert 2 * math.pi / u.omega(1500.0) * u.time.scale == pytest.approx(60 / 1500, rel=1e-13)
    assert u.unknowns["pg"].unit == "bar" and u.unknowns["pg"].scale == 1.0
    assert u.unknowns["Qo"].unit == "L/s" and u.show == ("pg",)


def test_a_pump_point_is_reported_in_bar_and_rpm(tmp_path):
    from anm import pump

    s = pump.PumpModel(pump.load(PUMP), pressure=100e5).system
    H, n = s.harmonics, len(s.equations)
    U = np.zeros(n * (2 * H + 1) + 1)
    U[-1] = s.units.omega(1500.0)
    i = list(s.equations).index("pg") * (2 * H + 1)
    U[i] = 100.0                          # pg = 100 + 2 cos(9 phi) bar: the pumping order
    U[i + 2 * 9 - 1] = 2.0
    b = anm.Branch(system=s, variables=list(s.equations), H=H, parameter="omega", steps=[],
                   points=U[None], status="end", message="", stats={})
    t = units.table(b)
    assert t["speed"][0] == pytest.approx(1500.0, rel=1e-14) and t.units["pg.rms"] == "bar"
    assert t["pg.mean"][0] == 100.0 and t["pg.rms"][0] == pytest.approx(2 / math.sqrt(2))
    assert t["pg.p2p"][0] == pytest.approx(4.0, rel=1e-12)
    assert t["pg.max"][0] == pytest.approx(102.0, rel=1e-12)
    b.save(tmp_path / "p.h5")
    assert anm.load(tmp_path / "p.h5").physical.units["Qo.mean"] == "L/s"


def test_a_dimensionless_system_stays_dimensionless(write_yaml):
    s = anm.load_system(SYSTEMS / "duffing.yaml")
    assert s.units is None and "units" not in s.to_dict()
    # a system file may say its units; they survive replace and the stored text
    text = (SYSTEMS / "duffing.yaml").read_text() + (
        "units:\n  speed: {unit: rpm, scale: 600.0, label: motor speed}\n"
        "  unknowns: {x: {unit: mm, scale: 2.0, label: deflection}}\n  show: [x]\n")
    s = anm.load_system(write_yaml(text))
    assert s.units.rpm(0.5) == 300.0 and s.units.label("x") == "deflection"
    again = anm.System.from_yaml_text(s.replace(harmonics=3).text)
    assert again.units == s.units


@pytest.mark.parametrize("block, words", [
    ("units: {speed: {unit: rpm}}", ["units.speed", "scale"]),
    ("units: {speed: {unit: rpm, scale: -1}}", ["positive"]),
    ("units: {unknowns: {xx: {unit: mm, scale: 1}}}", ["'xx'", "not an unknown",
                                                        "did you mean 'x'"]),
    ("units: {show: [v]}", ["'v'", "no unit"]),
    ("units: {norm: rmss}", ["units.norm", "rms, p2p"]),
    ("units: {speeed: {unit: rpm, scale: 1}}", ["unknown key 'speeed'", "did you mean"]),
])
def test_bad_units_are_input_errors_with_their_line(write_yaml, block, words):
    text = (SYSTEMS / "duffing.yaml").read_text() + block + "\n"
    p = write_yaml(text)
    with pytest.raises(anm.InputError) as e:
        anm.load_system(p)
    msg = str(e.value)
    assert f"system.yaml:{text.count(chr(10))}:" in msg, msg
    for w in words:
        assert w in msg, msg


def test_speeds_and_durations_on_the_command_line():
    s = anm.load_system(TABLE1)
    assert units.parse_speed("3000rpm", s, "--at") == (pytest.approx(s.units.omega(3000.0),
                                                                     rel=1e-15), True)
    assert units.parse_speed("3000 RPM", s, "--at")[1] and units.parse_speed("0.3", s, "--at") \
        == (0.3, False)
    assert units.parse_duration("0.5s", s, "--ramp")[0] == pytest.approx(0.5 / s.units.time.scale)
    with pytest.raises(anm.InputError, match="unknown unit 'rps'.*in rpm"):
        units.parse_speed("50rps", s, "--at")
    with pytest.raises(anm.InputError, match="give a number"):
        units.parse_speed("fast", s, "--at")


def test_a_trains_continuation_range_may_be_given_in_rpm():
    d = yaml.safe_load(TABLE1.read_text())
    d["continuation"] = {"start": "2000rpm", "end": "2500rpm", "max_steps": 7}
    s = gears.model(gears.train_from_dict(d)).system
    assert s.continuation.start == pytest.approx(s.units.omega(2000.0), rel=1e-14)
    assert s.continuation.end == pytest.approx(s.units.omega(2500.0), rel=1e-14)
    d["continuation"] = {"end": "2500rps"}
    with pytest.raises(anm.InputError, match="continuation.end.*3000rpm"):
        gears.model(gears.train_from_dict(d))


# -- the command line refuses units where there are none ----------------------------------------


@pytest.mark.parametrize("argv, words", [
    (["--at", "3000rpm"], ["duffing", "no speed scale", "give omega as a bare number"]),
    (["--sweep", "up", "--range", "0.5rpm", "1.5rpm"], ["--range 0.5rpm", "no speed scale"]),
    (["--ramp", "0.5", "1.5", "2s"], ["--ramp 2s", "no time scale",
                                      "model time units"]),
])
def test_units_on_a_dimensionless_system_are_refused(tmp_path, capsys, argv, words):
    code = main(["simulate", str(SYSTEMS / "duffing.yaml"), *argv, "-o",
                 str(tmp_path / "s.h5"), "--no-progress"])
    err = capsys.readouterr().err
    assert code == 2 and err.startswith("anm: error: ") and err.count("\n") == 1, err
    for w in words:
        assert w in err, err
    assert not (tmp_path / "s.h5").exists()


@pytest.mark.parametrize("argv, words", [
    (["--sweep", "up", "--range", "1000rpm", "0.4"], ["both speeds with their unit (rpm)"]),
    (["--ramp", "1000rpm", "2000rpm", "3"], ["give the duration in s", "0.5s"]),
    (["--at", "3000rps"], ["unknown unit 'rps'", "3000rpm"]),
    (["--ramp", "1000rpm", "2000rpm", "0.5min"], ["unknown unit 'min'", "in s"]),
])
def test_inconsistent_units_on_a_train_are_refused(tmp_path, capsys, argv, words):
    code = main(["simulate", str(TABLE1), *argv, "-o", str(tmp_path / "s.h5"), "--no-progress"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1, err
    for w in words:
        assert w in err, err


@pytest.mark.slow
def test_at_3000rpm_is_the_steady_state_at_omega_of_3000rpm(tmp_path, capsys):
    s = anm.load_system(TABLE1)
    w = s.units.omega(3000.0)
    a, b = tmp_path / "a.h5", tmp_path / "b.h5"
    args = ["--steps-per-period", "128", "--no-progress", "--no-plot"]
    assert main(["simulate", str(TABLE1), "--at", "3000rpm", "-o", str(a), *args]) == 0
    out = capsys.readouterr().out
    assert main(["simulate", str(TABLE1), "--at", repr(w), "-o", str(b), *args]) == 0
    assert "3000 rpm (omega = 0.28725189)" in out and "transmission error g1-g2 (d_g1_g2)" in out
    sa, sb = anm.io.load_simulation(a), anm.io.load_simulation(b)
    assert sa["points/value"][0] == w
    for key in ("points/value", "points/coefficients/d_g1_g2", "points/physical/d_g1_g2/rms"):
        np.testing.assert_array_equal(sa[key], sb[key])
    t = sa["physical"]
    assert t["speed"][0] == pytest.approx(3000.0, rel=1e-14) and t.units["speed"] == "rpm"
    # the summary says the stored numbers, in um
    assert f"alternating RMS {t['d_g1_g2.rms'][0]:.5g} um" in out


# -- the transmission error against RK4, the HDF5 and the CSV ------------------------------------


@pytest.fixture(scope="module")
def near_2000rpm(tmp_path_factory):
    """The Table 1 pair's branch over 1900-2100 rpm (teeth in contact), saved."""
    gm = gears.model(gears.load_train(TABLE1))
    s = gm.system
    b = anm.continuation(s, start=s.units.omega(1900.0), end=s.units.omega(2100.0),
                         progress=False)
    b.stability()
    path = tmp_path_factory.mktemp("units") / "b.h5"
    b.save(path)
    return gm, b, path


@pytest.mark.slow
def test_transmission_error_norms_match_an_rk4_time_series(near_2000rpm):
    gm, b, _ = near_2000rpm
    t = units.table(b)
    k = len(b) // 2
    assert 1900 < t["speed"][k] < 2100
    st = timeint.steady_state(gm.system, b.param[k], steps_per_period=256)
    assert st.periodic
    # the transmission error [um] from the RK4 states, by the model's own geometry, in numpy
    te = gm.physical({n: st.Y[:, i] for i, n in enumerate(st.names)})["d_g1_g2"] * 1e6
    assert t.units["d_g1_g2.rms"] == "um"
    assert t["d_g1_g2.mean"][k] == pytest.approx(np.mean(te), rel=1e-6)
    assert t["d_g1_g2.rms"][k] == pytest.approx(np.std(te), rel=1e-5)     # mean removed
    assert t["d_g1_g2.rms"][k] < 0.2 * t["d_g1_g2.mean"][k]               # (not the mean's)
    # the sampled extremes fall short of the series' by the sampling only
    assert t["d_g1_g2.p2p"][k] == pytest.approx(np.ptp(te), rel=2e-4)
    assert t["d_g1_g2.p2p"][k] >= np.ptp(te)
    # and Parseval against the branch's own orbit sampled densely
    _, x = b.time_series(k, "d_g1_g2", n=4096)
    assert t["d_g1_g2.rms"][k] == pytest.approx(np.std(x) * 10.0, rel=1e-12)
    # RK4's own norms (anm simulate's) are the same numbers
    rk = units.states_table(gm.system, [st.value], [st])
    assert rk["d_g1_g2.rms"][0] == pytest.approx(np.std(te), rel=1e-12)
    assert rk["d_g1_g2.p2p"][0] == pytest.approx(np.ptp(te), rel=1e-12)


@pytest.mark.slow
def test_mesh_forces_balance_the_driven_gears_torque_and_inertia(near_2000rpm, tmp_path):
    from anm.gears.forces import physical_table

    gm, b, _ = near_2000rpm
    t = physical_table(gm, b)
    assert t.units["F_g1_g2.rms"] == "N" and "mesh force g1-g2" in t.meanings["F_g1_g2.rms"]
    # g2 turns on the mesh alone: J2 th2'' + R2 F = T2, so the mean mesh force is T2 / R2 ...
    tr = gm.train
    R2, J2 = tr.gears["g2"].base_radius, tr.gears["g2"].inertia
    np.testing.assert_allclose(t["F_g1_g2.mean"], 200.0 / R2, rtol=1e-7)
    # ... and its alternating part J2 th2'' / R2: the RMS of the branch's acceleration of g2
    # (Parseval on d/dt of v_th_g2, harmonic k at k omega)
    X = b.coefficients("v_th_g2")
    k = np.repeat(np.arange(1, b.H + 1), 2)
    acc = gm.scale("v_th_g2") * gm.omega_r * k * b.param[:, None] * X[:, 1:]
    np.testing.assert_allclose(t["F_g1_g2.rms"], J2 / R2 * np.sqrt(0.5 * np.sum(acc ** 2, 1)),
                               rtol=1e-6)
    assert np.all(t["F_g1_g2.max"] >= t["F_g1_g2.mean"] + 0.5 * t["F_g1_g2.p2p"] - 1e-9)
    # kept as they are where the branch is written and read
    b.physical = t
    try:
        b.save(tmp_path / "f.h5")
    finally:
        b.physical = None
    back = anm.load(tmp_path / "f.h5").physical
    np.testing.assert_array_equal(back["F_g1_g2.max"], t["F_g1_g2.max"])
    assert back.units["F_g1_g2.max"] == "N"


@pytest.mark.slow
def test_the_hdf5_stores_the_physical_quantities_and_the_csv_round_trips_them(near_2000rpm,
                                                                              tmp_path):
    _, b, path = near_2000rpm
    with h5py.File(path, "r") as f:
        g = f["points/physical"]
        assert g["speed"].attrs["unit"] == "rpm" and g["d_g1_g2/rms"].attrs["unit"] == "um"
        assert "alternating RMS" in g["d_g1_g2/rms"].attrs["meaning"]
        stored = {c: g[c.replace(".", "/")][()] for c in
                  ["speed", "d_g1_g2.mean", "d_g1_g2.rms", "d_g1_g2.p2p", "d_g1_g2.max"]}
        param = f["points/param"][()]
        stable = f["points/stable"][()]
    np.testing.assert_allclose(stored["speed"], b.system.units.rpm(param), rtol=1e-15)
    loaded = anm.load(path)
    for c, v in stored.items():
        np.testing.assert_array_equal(loaded.physical[c], v)
    out = tmp_path / "b.csv"
    assert main(["export", str(path), "--csv", str(out)]) == 0
    csv = read_csv(out)
    assert list(csv)[:4] == ["point", "s [model]", "omega [model]", "speed [rpm]"]
    header = {"speed": "speed [rpm]", "d_g1_g2.mean": "d_g1_g2 mean [um]",
              "d_g1_g2.rms": "d_g1_g2 rms [um]", "d_g1_g2.p2p": "d_g1_g2 p2p [um]",
              "d_g1_g2.max": "d_g1_g2 max [um]"}
    for c, h in header.items():
        np.testing.assert_array_equal(np.array(csv[h], dtype=float), stored[c])
    np.testing.assert_array_equal(np.array(csv["omega [model]"], dtype=float), param)
    np.testing.assert_array_equal(np.array(csv["stable"], dtype=int), stable.astype(int))
    # a file written before units (no points/physical, no `units` in its system) reads, and
    # exports in model units
    old = tmp_path / "old.h5"
    old.write_bytes(path.read_bytes())
    with h5py.File(old, "a") as f:
        del f["points/physical"]
        d = yaml.safe_load(f["system_yaml"][()].decode())
        del d["units"]
        del f["system_yaml"]
        f.create_dataset("system_yaml", data=yaml.safe_dump(d, sort_keys=False))
    b_old = anm.load(old)
    assert b_old.physical is None and b_old.system.units is None
    np.testing.assert_array_equal(b_old.points, loaded.points)
    csv = read_csv(anm.export.export_csv(old)[0])
    assert "speed [rpm]" not in csv and "d_g1_g2 rms [-]" in csv
    np.testing.assert_allclose(np.array(csv["d_g1_g2 rms [-]"], dtype=float) * 10.0,
                               stored["d_g1_g2.rms"], rtol=1e-14)


@pytest.mark.slow
def test_the_default_diagram_of_a_train_is_its_transmission_error_against_rpm(near_2000rpm):
    from anm.plot import physical_diagram

    _, b, _ = near_2000rpm
    ax = physical_diagram(b)
    assert ax.get_xlabel() == "speed of g1 [rpm]"
    assert ax.get_ylabel() == "transmission error g1-g2, alternating RMS [um]"
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert any(t.startswith("static mean (not drawn): 16.") and t.endswith(" um") for t in labels)
    x, y = ax.get_lines()[0].get_data()
    assert 1900 - 1e-6 <= np.nanmin(x) and np.nanmax(x) <= 2100 + 1e-6
    t = units.table(b)
    assert np.nanmax(y) == pytest.approx(np.max(t["d_g1_g2.rms"]), rel=0.05)
    ax = physical_diagram(b, norm="p2p")
    assert ax.get_ylabel() == "transmission error g1-g2, peak-to-peak [um]"
    ax = physical_diagram(b, var="th_g1", norm="max")
    assert ax.get_ylabel() == "vibratory rotation of g1, max |.| [rad]"


def test_a_dimensionless_branch_and_a_simulation_export_in_model_units(tmp_path):
    s = anm.load_system(SYSTEMS / "duffing.yaml")
    b = anm.continuation(s, harmonics=3, progress=False)
    path = tmp_path / "d.h5"
    b.save(path)
    with h5py.File(path, "r") as f:
        assert "physical" not in f["points"]
    out, rows, _ = anm.export.export_csv(path)
    assert out == tmp_path / "d.csv" and rows == len(b)
    csv = read_csv(out)
    np.testing.assert_array_equal(np.array(csv["omega [-]"], dtype=float), b.param)
    c = b.coefficients("x")
    np.testing.assert_array_equal(np.array(csv["x rms [-]"], dtype=float),
                                  np.sqrt(0.5 * np.sum(c[:, 1:] ** 2, axis=1)))
    np.testing.assert_array_equal(np.array(csv["x mean [-]"], dtype=float), c[:, 0])
    # steady states: the stored numbers, RK4's own
    st = [timeint.steady_state(s, w, steps_per_period=64) for w in (0.6, 0.7)]
    sim = tmp_path / "s.h5"
    anm.io.save_simulation(sim, s, "steady", st)
    out, rows, _ = anm.export.export_csv(sim, tmp_path / "s.csv")
    csv = read_csv(out)
    assert rows == 2
    with h5py.File(sim, "r") as f:
        for key, h in (("points/value", "omega [-]"), ("points/ac_rms/x", "x rms [-]"),
                       ("points/p2p/x", "x p2p [-]"), ("points/peak/x", "x max [-]")):
            np.testing.assert_array_equal(np.array(csv[h], dtype=float), f[key][()])
    assert [float(v) for v in csv["x rms [-]"]] == [pytest.approx(np.std(x.Y[:, 0]), rel=1e-12)
                                                    for x in st]
    with pytest.raises(anm.InputError, match="not a study"):
        anm.export.export_csv(sim, run="run_0000")
    # the diagram of a dimensionless system in another norm says it, with the unit [-]
    from anm.plot import physical_diagram

    ax = physical_diagram(b, norm="rms")
    assert ax.get_ylabel() == "alternating RMS of x [-]" and ax.get_xlabel() == "omega [-]"
    assert physical_diagram(b).get_ylabel() == "max |x(t)| [-]"


def test_a_ramp_in_rpm_and_seconds_and_its_order_table(tmp_path, write_yaml, capsys):
    # the Duffing with units: 600 rpm per unit of omega, 10 ms per unit of time
    text = (SYSTEMS / "duffing.yaml").read_text() + (
        "units:\n  speed: {unit: rpm, scale: 600.0}\n  time: {unit: s, scale: 0.01}\n"
        "  unknowns: {x: {unit: mm, scale: 2.0, label: deflection}}\n  show: [x]\n")
    p = write_yaml(text)
    out = tmp_path / "r.h5"
    assert main(["simulate", str(p), "--ramp", "480rpm", "720rpm", "2s", "-o", str(out),
                 "--no-progress", "--no-plot"]) == 0
    line = capsys.readouterr().out
    assert "ramp omega 0.8 -> 1.2 in 200 (480 rpm -> 720 rpm in 2 s)" in line
    sim = anm.io.load_simulation(out)
    during = sim["t"] <= 200.0                  # omega 0.8 -> 1.2 over 200 model time units
    np.testing.assert_allclose(sim["param"][during], 0.8 + 0.4 * sim["t"][during] / 200.0,
                               rtol=1e-13)
    assert sim["param"][-1] == 1.2 and sim["t"][-1] >= 200.0
    orders, samples = sim["physical/orders"], sim["physical/samples"]
    np.testing.assert_allclose(samples["t"], sim["t"] * 0.01, rtol=1e-15)
    np.testing.assert_allclose(orders["speed"], 600.0 * sim["order_param"], rtol=1e-15)
    np.testing.assert_allclose(orders["order_1.x"], 2.0 * sim["orders/order_1/x"], rtol=1e-15)
    assert orders.units["order_1.x"] == "mm"
    csv = read_csv(anm.export.export_csv(out)[0])
    np.testing.assert_array_equal(np.array(csv["order_1 x [mm]"], dtype=float),
                                  orders["order_1.x"])
    np.testing.assert_array_equal(np.array(csv["speed [rpm]"], dtype=float), orders["speed"])
    np.testing.assert_array_equal(np.array(csv["order_2 v [model]"], dtype=float),
                                  sim["orders/order_2/v"])


def test_export_refuses_what_is_not_an_anm_result(tmp_path, capsys):
    p = tmp_path / "x.h5"
    with h5py.File(p, "w") as f:
        f.attrs["format"] = "something"
    assert main(["export", str(p), "--csv"]) == 2
    assert "not an anm result file" in capsys.readouterr().err
    q = tmp_path / "y.yaml"
    q.write_text("name: t\n")
    assert main(["export", str(q), "--csv"]) == 2
    assert "not an HDF5 file" in capsys.readouterr().err


@pytest.mark.slow
def test_continue_says_folds_and_unstable_ranges_in_rpm(tmp_path):
    # the small loop of the Table 1 pair near 4400-4650 rpm (two folds, unstable between)
    d = yaml.safe_load(TABLE1.read_text())
    d["speed"]["rpm"] = [4300, 4800]
    p = tmp_path / "pair.yaml"
    p.write_text(yaml.safe_dump(d, sort_keys=False))
    out = tmp_path / "pair.h5"
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-m", "anm", "continue", str(p), "-o", str(out),
                        "--no-progress", "--no-estimate"], capture_output=True, text=True,
                       timeout=600, env={**__import__("os").environ, "MPLBACKEND": "Agg"})
    assert r.returncode == 0, r.stderr
    b = anm.load(out)
    u = b.system.units
    special = b.special_points()
    folds = [q for q in special if q["kind"] == "fold"]
    assert len(folds) == 2
    assert "omega reached [" in r.stdout and "= 4300 rpm .. 4800 rpm" in r.stdout
    for k, q in enumerate(special, 1):
        assert (f"[{k}] {q['kind']} at {u.rpm(q['param']):.7g} rpm (omega = "
                f"{q['param']:.10g})") in r.stdout
    lo, hi = sorted(u.rpm(q["param"]) for q in folds)
    assert 4350 < lo < hi < 4700
    assert f"unstable on {u.rpm(folds[0]['param']):.7g} [1] .. " in r.stdout
    assert " rpm\n" in r.stdout.split("unstable on")[1].split("[1] fold")[0] + "\n"
    t = b.physical
    k = int(np.argmax(t["d_g1_g2.rms"]))
    assert (f"alternating RMS up to {t['d_g1_g2.rms'][k]:.4g} um at "
            f"{u.rpm(b.param[k]):.7g} rpm") in r.stdout
    F = t["F_g1_g2.mean"]
    assert (f"mesh force g1-g2 (F_g1_g2): static mean {np.min(F):.4g} .. {np.max(F):.4g} N"
            in r.stdout)
    assert t.units["F_g1_g2.p2p"] == "N"
    assert (tmp_path / "pair.png").stat().st_size > 10_000


def test_a_study_exports_its_summary_with_speeds_and_a_run_as_a_branch(tmp_path):
    distributed = pytest.importorskip("distributed")
    from anm.sweep import load_study, run_study, summary

    text = (SYSTEMS / "duffing.yaml").read_text() + (
        "units:\n  speed: {unit: rpm, scale: 600.0}\n"
        "  unknowns: {x: {unit: mm, scale: 2.0}}\n  show: [x]\n")
    (tmp_path / "sys.yaml").write_text(text)
    (tmp_path / "st.yaml").write_text("name: st\nsystem: sys.yaml\nset: {harmonics: 3}\n"
                                      "grid:\n  F: [0.1, 0.18]\nvariable: x\n")
    study = load_study(tmp_path / "st.yaml")
    with distributed.Client(processes=False, n_workers=1, threads_per_worker=1,
                            dashboard_address=None) as client:
        run_study(study, client=client, progress=False)
    rows = summary(study.output)
    out = tmp_path / "st.csv"
    assert main(["export", str(study.output), "--csv", str(out)]) == 0
    csv = read_csv(out)
    assert [r["run"] for r in rows] == csv["run"]
    np.testing.assert_array_equal(np.array(csv["peak [model]"], dtype=float),
                                  [r["peak"] for r in rows])
    np.testing.assert_array_equal(np.array(csv["peak_at speed [rpm]"], dtype=float),
                                  [600.0 * r["peak_at"] for r in rows])
    np.testing.assert_array_equal(np.array(csv["peak physical [mm]"], dtype=float),
                                  [2.0 * r["peak"] for r in rows])
    assert [len(eval(r["folds"])) for r in rows] == [0, 2]      # F = 0.18 has its two folds
    for r, f, fr in zip(rows, csv["folds [model]"], csv["folds speed [rpm]"]):
        assert [float(v) for v in f.split(";") if v] == eval(r["folds"])
        assert [float(v) for v in fr.split(";") if v] == [600.0 * v for v in eval(r["folds"])]
    assert main(["export", str(study.output), "--csv", "--run", "run_0001"]) == 0
    csv = read_csv(tmp_path / "st_run_0001.csv")
    b = anm.sweep.load_run(study.output, "run_0001")
    np.testing.assert_array_equal(np.array(csv["speed [rpm]"], dtype=float), 600.0 * b.param)
    np.testing.assert_array_equal(np.array(csv["x rms [mm]"], dtype=float),
                                  b.physical["x.rms"])


@pytest.mark.slow
def test_bearing_forces_of_the_lateral_pair_carry_the_mesh_force():
    from anm.gears.forces import physical_table

    tr = gears.load_train(TABLE1)
    gm = gears.model(tr, "lateral")
    s = gm.system
    U = anm.periodic_solution(s, start=s.units.omega(2000.0))
    variables = anm.build(s).variables
    b = anm.Branch(system=s, variables=variables, H=(U.size - 1) // len(variables) // 2,
                   harmonics=s.harmonics, parameter="omega", steps=[], points=U[None],
                   status="end", message="", stats={})
    t = physical_table(gm, b)
    assert t.units["Fb_g1.mean"] == "N" and "bearing force of g1" in t.meanings["Fb_g1.mean"]
    # a periodic state: each gear's translation m u'' + (mesh force along u) + F_b = 0 has zero
    # mean, and the output torque sets the mean mesh force, T2 / R2
    static = 200.0 / tr.gears["g2"].base_radius
    np.testing.assert_allclose([t["Fb_g1.mean"][0], -t["Fb_g2.mean"][0]], static, rtol=1e-9)
    np.testing.assert_allclose(t["F_g1_g2.mean"][0], static, rtol=1e-6)
