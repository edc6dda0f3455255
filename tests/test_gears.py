"""Gear library (issue 6): descriptions, model levels, exact vs smoothed forms, modes, ANM vs RK4.

References independent of the library: closed-form natural frequencies, stiffness and mass
matrices written out by hand here, the thesis' published 28040 Hz mode of the Table 8 train,
RK4 steady states of the exact non-smooth model, and the power balance of the physics.
"""

import copy
import math

import re

import numpy as np
import pytest
import yaml
from scipy.linalg import eigh

import anm
from anm import gears
from anm import timeint as ti
from anm.stability import floquet

from conftest import SYSTEMS

TRAINS = SYSTEMS / "trains"
TABLE1 = TRAINS / "table1_pair.yaml"


def _ac_rms(c):
    return float(np.sqrt(np.sum(np.asarray(c)[1:] ** 2) / 2))


@pytest.fixture(scope="module")
def table1():
    """Table 1 pair, torsional, mesh fundamental (8 mesh harmonics = 400 shaft harmonics),
    continued from 1000 to 12000 rpm."""
    tr = gears.load_train(TABLE1)
    m = gears.model(tr, harmonics=16, fundamental="mesh")
    b = anm.continuation(m.system)
    return m, b


# --- descriptions ------------------------------------------------------------------------------


def _table1_in_python():
    gear = {"mass": 1.11, "inertia": 0.0015, "teeth": 50, "module": 3.0e-3,
            "pressure_angle": 20, "bearing": {"stiffness": 2.0e8, "damping": 300}}
    return {"name": "table1_pair", "model": "torsional", "harmonics": 16, "fundamental": "mesh",
            "smoothing": 0.02,
            "speed": {"gear": "g1", "rpm": [1000, 12000]},
            "gears": {"g1": copy.deepcopy(gear), "g2": copy.deepcopy(gear)},
            "meshes": [{"gears": ["g1", "g2"], "backlash": 20.0e-6, "damping": 950,
                        "stiffness": {"iso6336": {"face_width": 0.020}, "terms": 8}}],
            "links": [{"gears": ["g1", "motor"], "stiffness": 1000, "damping": 0.1}],
            "torques": {"g2": {"mean": 200}}}


@pytest.mark.parametrize("level", ["torsional", "lateral", "planar"])
def test_yaml_and_python_build_identical_equations(level):
    from_yaml = gears.model(gears.load_train(TABLE1), level).equations
    from_py = gears.model(gears.train_from_dict(_table1_in_python()), level).equations
    assert from_yaml.equations == from_py.equations
    assert from_yaml.parameters == from_py.parameters
    assert from_yaml.initial_guess == from_py.initial_guess


def test_a_train_file_is_a_system_file():
    s = anm.load_system(TABLE1)
    assert s.equations == gears.model(gears.load_train(TABLE1)).equations.equations
    assert "d_g1_g2" in s.equations and s.harmonics == 16


def _bad(tmp_path, mutate):
    d = _table1_in_python()
    mutate(d)
    p = tmp_path / "train.yaml"
    p.write_text(yaml.safe_dump(d, sort_keys=False))
    with pytest.raises(anm.InputError) as e:
        gears.model(gears.load_train(p))
    return str(e.value)


def test_bad_descriptions_fail_clearly(tmp_path):
    msg = _bad(tmp_path, lambda d: d["meshes"][0].update(gears=["g1", "g3"]))
    assert "train.yaml:" in msg and "'g3', which is not a gear" in msg
    msg = _bad(tmp_path, lambda d: d["gears"].update(g3=copy.deepcopy(d["gears"]["g1"])))
    assert "disconnected" in msg and "g3" in msg
    msg = _bad(tmp_path, lambda d: d["links"][0].update(stiffness=-1000))
    assert "must be positive" in msg and "stiffness" in msg
    msg = _bad(tmp_path, lambda d: d["gears"]["g1"].update(inertia=-1))
    assert "inertia" in msg and "positive" in msg
    msg = _bad(tmp_path, lambda d: d["meshes"][0].update(
        stiffness={"table": {"angle": [0, 2, 4, 6, 8, 10], "stiffness": [3e8, 4e8, 5e8, 4e8,
                                                                          3e8, 3e8]}}))
    assert "one mesh period is 360/50 = 7.2 deg" in msg
    msg = _bad(tmp_path, lambda d: d["meshes"][0].update(backlsh=1e-5))
    assert "unknown key 'backlsh'" in msg and "did you mean" in msg and "backlash" in msg
    msg = _bad(tmp_path, lambda d: d.update(model="torsion"))
    assert "torsional" in msg
    # line numbers point at the offending entry
    d = _table1_in_python()
    d["torques"]["g2"]["meen"] = 1
    p = tmp_path / "t.yaml"
    p.write_text(yaml.safe_dump(d, sort_keys=False))
    with pytest.raises(anm.InputError) as e:
        gears.load_train(p)
    line = next(i for i, t in enumerate(p.read_text().splitlines(), 1) if "meen" in t)
    assert f"t.yaml:{line}:" in str(e.value)


def test_a_locked_loop_is_refused(tmp_path):
    # a shaft joining two gears that mesh with each other: the ratios around the loop clash
    msg = _bad(tmp_path, lambda d: d["links"].append({"gears": ["g1", "g2"], "stiffness": 10.0}))
    assert "loop" in msg and "lock" in msg


def test_mesh_table_gives_its_fourier_series():
    # a table of k(angle) = k0 (1 + 0.1 cos(phi) + 0.05 sin(3 phi)) over one mesh period
    d = _table1_in_python()
    ang = np.linspace(0, 7.2, 91)
    phi = 2 * np.pi * ang / 7.2
    k = 3e8 * (1 + 0.1 * np.cos(phi) + 0.05 * np.sin(3 * phi))
    d["meshes"][0]["stiffness"] = {"table": {"angle": ang.tolist(), "stiffness": k.tolist()},
                                   "terms": 4}
    mesh = gears.train_from_dict(d).meshes[0]
    assert mesh.mean == pytest.approx(3e8, rel=1e-3)
    np.testing.assert_allclose(mesh.cos, [0.1, 0, 0, 0], atol=2e-4)
    np.testing.assert_allclose(mesh.sin, [0, 0, 0.05, 0], atol=2e-4)


# --- linear analysis ---------------------------------------------------------------------------


def test_one_dof_pair_natural_frequency_closed_form():
    d = _table1_in_python()
    del d["links"]
    d["damping"] = {"alpha": 1.0}
    m = gears.model(gears.train_from_dict(d))
    assert m.reduced == ["th_g1"]            # the rigid rotation is removed
    k0 = m.train.meshes[0].mean
    R, J = m.train.gears["g1"].base_radius, 0.0015
    meq = 1 / (R**2 / J + R**2 / J)          # thesis eq. 19
    f = m.modes()["frequency"]
    assert f[0] == 0.0
    assert f[1] == pytest.approx(math.sqrt(k0 / meq) / (2 * math.pi), rel=1e-12)
    assert m.omega_r == pytest.approx(math.sqrt(k0 / meq), rel=1e-12)


def test_lateral_pair_modes_match_eq30_by_hand():
    m = gears.model(gears.load_train(TABLE1), "lateral")
    k0 = m.train.meshes[0].mean
    R, J, mass, kb, kt = m.train.gears["g1"].base_radius, 0.0015, 1.11, 2e8, 1000.0
    # eq. 30 with q = (x1, th1, x2, th2), x_r = R th1 + R th2 + x2 - x1 (ccw convention)
    g = np.array([-1.0, R, 1.0, R])
    K = k0 * np.outer(g, g) + np.diag([kb, kt, kb, 0.0])
    M = np.diag([mass, J, mass, J])
    ref = np.sqrt(eigh(K, M, eigvals_only=True)) / (2 * np.pi)
    np.testing.assert_allclose(m.modes()["frequency"], ref, rtol=1e-9)


def _torsional_by_hand(train):
    names = list(train.gears)
    n = len(names)
    K, M = np.zeros((n, n)), np.diag([train.gears[g].inertia for g in names])
    for mesh in train.meshes:
        i, j = (names.index(g) for g in mesh.gears)
        r = np.zeros(n)
        r[i], r[j] = train.gears[mesh.gears[0]].base_radius, train.gears[mesh.gears[1]].base_radius
        K += mesh.mean * np.outer(r, r)
    for ln in train.links:
        r = np.zeros(n)
        r[names.index(ln.gears[0])] = 1
        if ln.gears[1] != "motor":
            r[names.index(ln.gears[1])] = -1
        K += ln.stiffness * np.outer(r, r)
    return np.sqrt(np.abs(eigh(K, M, eigvals_only=True))) / (2 * np.pi)


@pytest.mark.parametrize("name", ["table3_three_gears", "table5_four_gears",
                                  "table67_ten_gears"])
def test_train_modes_match_a_direct_eigen_solve(name):
    tr = gears.load_train(TRAINS / f"{name}.yaml")
    m = gears.model(tr)
    np.testing.assert_allclose(m.modes()["frequency"], _torsional_by_hand(tr), rtol=1e-9)


def test_ten_gear_train_topology():
    tr = gears.load_train(TRAINS / "table67_ten_gears.yaml")
    hub = [m.name for m in tr.meshes if "g4" in m.gears]
    assert len(hub) == 3                                   # the hub gear meshes three gears
    r = tr.speed_ratios()
    assert r["g4"] == -r["g1"] * 25 / 36                   # through 2 idlers: z1/z4, sign -1^3
    assert len({tr.mesh_order(m) for m in tr.meshes}) == 1  # one mesh frequency in the train


def test_idler_train_highest_mode_is_the_thesis_28040_hz():
    # thesis ch. 5.3.1: "Its eigenvalue is at 28040 Hz ... mainly the rotation of gear 1"
    m = gears.model(gears.load_train(TRAINS / "table8_idler.yaml"))
    modes = m.modes()
    assert modes["frequency"][-1] == pytest.approx(28040, rel=2e-4)
    shape = modes["shapes"][:, -1]
    assert np.argmax(np.abs(shape)) == m.coords.index("th_g1")
    assert modes["frequency"][0] == pytest.approx(470, rel=0.1)   # "the first mode around 470 Hz"


# --- exact and smoothed forms ------------------------------------------------------------------


@pytest.mark.parametrize("level", ["torsional", "lateral", "planar"])
def test_exact_model_equals_the_exact_twin_of_the_equations(level):
    """Two independent routes to the exact model: the JAX matrices (anm.gears.exact) and the
    generated equations parsed with their non-smooth twins (anm.timeint, exact=True)."""
    d = _table1_in_python()
    d["damping"] = {"alpha": 3.0, "beta": 2e-5}
    d["torques"]["g2"].update(amplitude=20.0, order=3, phase=30)
    d["fundamental"] = "shaft"
    m = gears.model(gears.train_from_dict(d), level, harmonics=200)
    o1, o2 = m.ode(exact=True), ti.ode(m.system, exact=True)
    assert o1.names == o2.names and o1.params == o2.params
    rng = np.random.default_rng(0)
    p = o1.p(omega=0.3)
    for _ in range(20):
        y = rng.normal(size=len(o1.names)) * 2.0
        t = rng.uniform(0, 50)
        a, b = np.asarray(o1.f(t, y, p)), np.asarray(o2.f(t, y, p))
        np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-9 * np.max(np.abs(b)))


def test_exact_only_features():
    d = _table1_in_python()
    tr0 = gears.train_from_dict(d)
    mesh = tr0.meshes[0]
    # a load table equal to the Fourier stiffness at every load changes nothing
    ang = np.linspace(0, 7.2, 2881)[:-1]
    row = mesh.stiffness(2 * np.pi * ang / 7.2).tolist()
    d1 = copy.deepcopy(d)
    d1["meshes"][0]["load_table"] = {"transmission_error": [-1e-4, 1e-4], "angle": ang.tolist(),
                                     "stiffness": [row, row]}
    # squeeze film inside the backlash
    d2 = copy.deepcopy(d)
    sq = {"viscosity": 0.05, "thickness": 4e-3, "radius": 0.01}
    d2["meshes"][0]["squeeze"] = sq
    m0, m1, m2 = (gears.model(gears.train_from_dict(x)) for x in (d, d1, d2))
    o0, o1, o2 = m0.ode(), m1.ode(), m2.ode()
    p = o0.p(omega=0.2)
    rng = np.random.default_rng(1)
    for _ in range(5):
        y = rng.normal(size=4) * 0.5 + np.array([0.0, 0.0, 2.0, 0.0])
        t = rng.uniform(0, 10)
        np.testing.assert_allclose(o1.f(t, y, p), o0.f(t, y, p), rtol=1e-4)
    # a state inside the backlash, teeth approaching the drive flank: F = C(gap) * delta'
    y = np.array([0.0, 0.3, 0.5, 0.2])          # th_g1, v_th_g1, th_g2, v_th_g2 (units of L)
    assert o0.names == ("th_g1", "v_th_g1", "th_g2", "v_th_g2")
    diff = np.asarray(o2.f(0.0, y, p)) - np.asarray(o0.f(0.0, y, p))
    L, wr = m0.L, m0.omega_r
    delta, rate = 0.5 * L, 0.5 * L * wr             # d = th1 + th2 in units of L; d' likewise
    gap = 1e-5 - delta
    F = 12 * np.pi * sq["viscosity"] * sq["thickness"] * (sq["radius"] / (2 * gap)) ** 1.5 * rate
    R, J = m0.train.gears["g1"].base_radius, 0.0015
    # acceleration of R*theta/L of each gear: -R F / J * R / L / wr^2
    expect = -R * F / J * R / L / wr**2
    np.testing.assert_allclose(diff[[1, 3]], [expect, expect], rtol=1e-9)


def test_max_rk4_step_closed_form():
    """An oscillator of frequency w needs dt <= 0.5/w (accuracy), a decaying rate r only
    dt <= 2/r (stability); and at that step RK4's amplification of every mode is at most 1."""
    w, r = 3.0, 40.0
    assert ti.max_rk4_step([1j * w, -1j * w]) == pytest.approx(0.5 / w, rel=1e-15)
    assert ti.max_rk4_step([-r, -0.1]) == pytest.approx(2.0 / r, rel=1e-15)
    assert ti.max_rk4_step([0.0, 0.0]) == math.inf
    rng = np.random.default_rng(3)
    lam = -rng.uniform(0, 50, 40) + 1j * rng.uniform(-100, 100, 40)
    z = ti.max_rk4_step(lam) * lam
    assert np.all(np.abs(1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24) <= 1.0)


@pytest.mark.parametrize("which", ["table1", "load_table", "squeeze", "table67_ten_gears",
                                   "table8_idler", "bearing_table"])
def test_stiffest_eigenvalues_bound_the_models_rates(which):
    """The step bound of a train's time integration comes from GearModel.stiffest_eigenvalues:
    no state or mesh phase of the exact model has a faster rate (the spectral radius of its
    Jacobian, by JAX), and in contact at the mesh's stiffest phase it comes close."""
    import jax

    d = _table1_in_python()
    if which == "load_table":
        mesh = gears.train_from_dict(d).meshes[0]
        ang = np.linspace(0, 7.2, 721)[:-1]
        row = mesh.stiffness(2 * np.pi * ang / 7.2)
        d["meshes"][0]["load_table"] = {"transmission_error": [0.0, 1e-4],
                                        "angle": ang.tolist(),
                                        "stiffness": [row.tolist(), (1.5 * row).tolist()]}
    elif which == "squeeze":
        d["meshes"][0]["squeeze"] = {"viscosity": 0.05, "thickness": 4e-3, "radius": 0.01}
    if which == "bearing_table":            # planar idler, a hardening bearing on g2
        d = yaml.safe_load((TRAINS / "table8_idler.yaml").read_text())
        d["gears"]["g2"]["bearing"]["table"] = {"displacement": [0.0, 1e-6, 1e-5],
                                                "stiffness": [1e7, 1e7, 4e7]}
    m = (gears.model(gears.train_from_dict(d)) if which in ("table1", "load_table", "squeeze",
                                                             "bearing_table")
         else gears.model(gears.load_train(TRAINS / f"{which}.yaml")))
    o = m.ode(exact=True)
    bound = np.max(np.abs(m.stiffest_eigenvalues())) / m.omega_r     # model time
    assert o.max_step == pytest.approx(ti.max_rk4_step(m.stiffest_eigenvalues()) * m.omega_r)
    p = o.p(omega=float(m.omega(3000)))
    jac = jax.jit(jax.jacfwd(o.f, argnums=1))
    rng = np.random.default_rng(0)
    top = 0.0
    for _ in range(12):
        y = rng.normal(size=len(o.names)) * (3.0 if which != "bearing_table" else 30.0)
        t = rng.uniform(0, 50)
        top = max(top, float(np.max(np.abs(np.linalg.eigvals(np.asarray(jac(t, y, p)))))))
    assert top <= bound * (1 + 1e-9)
    assert top >= 0.2 * bound


def test_an_excitation_in_hz_makes_the_balance_quasi_periodic(tmp_path):
    """A torque given in Hz is the second base frequency omega2 of a quasi-periodic balance
    (2 pi f in the model's time); a ramp and a second frequency in Hz stay time integration's."""
    m = gears.model(gears.load_train(TRAINS / "table5_four_gears.yaml"))
    qp = m.system.quasi_periodic
    assert qp.frequency == "omega2" and qp.harmonics == 5 and not qp.free
    assert np.isclose(m.system.parameters["omega2"], 2 * np.pi * 30 / m.omega_r)
    assert "sin(omega2*t)" in "".join(m.system.equations.values())
    assert m.ode().names[0] == "th_g1"          # time integration takes it too
    text = (TRAINS / "table5_four_gears.yaml").read_text()
    for change, message in (("{amplitude: 25, frequency: 30, start: 0.3}",
                             "a ramp (`slope`) is for time integration only"),
                            ("{amplitude: 25, frequency: 30, start: 0.3}\n  g3: {amplitude: 5, "
                             "frequency: 50}", "a second frequency in Hz (50 besides 30)")):
        path = tmp_path / "t.yaml"
        new = change.replace("start: 0.3}", "start: 0.3, slope: 1}") \
            if "ramp" in message else change
        path.write_text(text.replace("{amplitude: 25, frequency: 30, start: 0.3}", new))
        with pytest.raises(anm.InputError, match=re.escape(message)):
            gears.model(gears.load_train(path)).system


# --- ANM against RK4 ---------------------------------------------------------------------------


def test_anm_matches_rk4_steady_states_table1(table1):
    m, b = table1
    assert b.status == "end"
    o_exact = m.ode(exact=True)
    checked = exact_checked = 0
    for rpm in [2000, 3000, 4000, 4500, 6000, 9000, 11000]:
        w = float(m.omega(rpm))
        s = ti.steady_state(o_exact, w, steps_per_period=256, tol=1e-9)
        d = s.coefficients["d_g1_g2"]
        from anm.branch import synthesize

        # within two smoothing widths (2 eta each) of contact loss the two forms differ by
        # design: there, and under impacts, compare with the smoothed form the HBM solves
        d_min = np.min(synthesize(d, np.linspace(0, 2 * np.pi, 2048)))
        grazing = d_min < 1.0 + 2 * (2 * m.train.smoothing)
        exact_checked += not grazing
        if grazing:
            s = ti.steady_state(m.system, w, steps_per_period=256, tol=1e-9)
            d = s.coefficients["d_g1_g2"]
        assert s.periodic
        ref = _ac_rms(d)
        stable = [U for U in b.at(w) if floquet(b, U).stable]
        got = [_ac_rms(b.coefficients("d_g1_g2", U)) for U in stable]
        err = min(abs(g - ref) / ref for g in got)
        assert err < 0.01, (rpm, ref, got)
        checked += 1
    assert checked >= 5 and exact_checked >= 3


def test_sweeps_jump_at_the_anm_folds(table1):
    m, b = table1
    folds = sorted(m.rpm(f["param"]) for f in b.folds() if 4000 < m.rpm(f["param"]) < 5000)
    assert len(folds) == 2
    lo, hi = folds
    step = 40
    up_rpm = np.arange(lo - 160, hi + 160, step)
    kw = dict(steps_per_period=128, tol=1e-7)
    up = ti.sweep(m.system, m.omega(up_rpm), **kw)
    down = ti.sweep(m.system, m.omega(up_rpm[::-1]), **kw)
    ju = ti.compare(b, up, "d_g1_g2")["jumps"]
    jd = ti.compare(b, down, "d_g1_g2")["jumps"]
    assert len(ju) == 1 and len(jd) == 1
    assert m.rpm(ju[0].before) <= hi <= m.rpm(ju[0].after) + 1e-6
    assert m.rpm(jd[0].after) <= lo <= m.rpm(jd[0].before) + 1e-6


def test_lateral_model_matches_rk4():
    tr = gears.load_train(TABLE1)
    m = gears.model(tr, "lateral", harmonics=16, fundamental="mesh")
    b = anm.continuation(m.system.replace(continuation={"end": float(m.omega(4500))}))
    o = m.ode(exact=True)
    for rpm in [2000, 3500, 4500]:
        w = float(m.omega(rpm))
        s = ti.steady_state(o, w, steps_per_period=256, tol=1e-9)
        ref = _ac_rms(s.coefficients["d_g1_g2"])
        got = [_ac_rms(b.coefficients("d_g1_g2", U)) for U in b.at(w)]
        assert min(abs(g - ref) / ref for g in got) < 0.01, (rpm, ref, got)


@pytest.mark.filterwarnings("ignore:a known time function reaches harmonic")
def test_shaft_and_mesh_fundamentals_give_the_same_solution():
    tr = gears.load_train(TABLE1)
    ms = gears.model(tr, harmonics=100, fundamental="shaft")       # 2 mesh harmonics
    mm = gears.model(tr, harmonics=2, fundamental="mesh")
    w_s, w_m = float(ms.omega(3000)), float(mm.omega(3000))
    assert w_m == pytest.approx(50 * w_s, rel=1e-14)
    def d_coefficients(model, w, solver="auto"):
        U = anm.periodic_solution(model.system, start=w, solver=solver)
        qs = anm.build(model.system)
        i = qs.variables.index("d_g1_g2")
        w_ = (U.size - 1) // qs.n       # the layout's coefficients (the auxiliaries' harmonics)
        return U[i * w_:i * w_ + 2 * model.system.harmonics + 1]

    # all 100 shaft harmonics solved (solver: full), against the mesh harmonics
    cs, cm = d_coefficients(ms, w_s, "full"), d_coefficients(mm, w_m)
    np.testing.assert_allclose(cs[[0, 99, 100, 199, 200]], cm, atol=1e-10)
    mask = np.ones(201, bool)
    mask[[0, 99, 100, 199, 200]] = False
    assert np.max(np.abs(cs[mask])) < 1e-10
    # the default solves the lattice of 50 shaft harmonics: the same solution
    np.testing.assert_allclose(d_coefficients(ms, w_s), cs, atol=1e-10)


# --- power balance -----------------------------------------------------------------------------


def test_power_balance_torsional():
    # teeth in contact (below the contact loss near 3230 rpm): holds to 1e-6 at H = 48
    m = gears.model(gears.load_train(TABLE1), harmonics=48, fundamental="mesh")
    b = anm.continuation(m.system.replace(continuation={"end": float(m.omega(3150))}))
    for U in b.points[:: max(1, len(b.points) // 6)]:
        pb = m.power_balance(b, U)
        assert pb["dissipated"] > 0
        assert abs(pb["input"] - pb["dissipated"]) < 1e-6 * pb["dissipated"], pb


def test_power_balance_converges_under_impacts():
    # with contact loss (3300 rpm) the smoothed contact needs many harmonics: the imbalance
    # is the truncation error and falls with H
    errs = []
    for H in (64, 128):
        m = gears.model(gears.load_train(TABLE1), harmonics=H, fundamental="mesh")
        b = anm.continuation(m.system.replace(continuation={"start": float(m.omega(3200)),
                                                            "end": float(m.omega(3300))}))
        U = b.at(float(m.omega(3290)))[0]
        from anm.branch import synthesize

        assert synthesize(b.coefficients("d_g1_g2", U), np.linspace(0, 6.3, 999)).min() < 1
        pb = m.power_balance(b, U, n=8192)
        errs.append(abs(pb["input"] - pb["dissipated"]) / pb["dissipated"])
    assert errs[1] < 2e-6 and errs[1] < errs[0] / 10, errs


def test_power_balance_planar_idler():
    m = gears.model(gears.load_train(TRAINS / "table8_idler.yaml"), harmonics=4,
                    fundamental="mesh")
    b = anm.continuation(m.system.replace(continuation={"end": float(m.omega(2000))}))
    assert b.status == "end"
    for U in b.points[:: max(1, len(b.points) // 4)]:
        pb = m.power_balance(b, U)
        assert abs(pb["input"] - pb["dissipated"]) < 1e-6 * pb["dissipated"], pb


def test_torque_ramp_is_exact_only():
    d = _table1_in_python()
    d["torques"]["g2"].update(slope=100.0, start=0.01)
    m = gears.model(gears.train_from_dict(d))
    with pytest.raises(anm.InputError, match="ramp"):
        m.system
    o = m.ode()
    from anm.gears.exact import forcing

    p = dict(zip(o.params, np.asarray(o.p())))
    t = np.array([0.0, 0.02]) * m.omega_r
    T = forcing(m, t, p["omega"] * t, p)
    i = m.coords.index("th_g2")
    np.testing.assert_allclose(T[i], [200.0, 200.0 + 100.0 * 0.01])


def test_gears_that_cannot_mesh_are_refused(tmp_path):
    def bad_radius(d):
        d["gears"]["g2"].pop("module")
        d["gears"]["g2"]["base_radius"] = 0.05
    msg = _bad(tmp_path, bad_radius)
    assert "cannot mesh" in msg and "base pitches differ" in msg
    msg = _bad(tmp_path, lambda d: d.update(harmonics=0))
    assert "positive integer" in msg
