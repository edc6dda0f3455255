"""Campbell diagram, critical speeds, mode shapes and the dynamic factor (issue 24, item 2).

References independent of anm.gears: the Table 1 pair's stiffness and mass matrices written out
here from Table 1 (J, module, teeth, pressure angle, the motor link) and their eigenvalues in
closed form and by scipy; the damped linear frequency response of those matrices; the
resonance peaks of an ANM branch at small excitation; torque balance for the static mesh
forces; RK4 steady states of the exact and the smoothed models with the mesh force written out
here (thesis eq. 2).
"""

import dataclasses
import math
from fractions import Fraction

import numpy as np
import pytest
from scipy.linalg import eigh
from scipy.optimize import minimize_scalar

import anm
from anm import cli, gears
from anm import timeint as ti

from conftest import SYSTEMS

TRAINS = SYSTEMS / "trains"
TABLE1 = TRAINS / "table1_pair.yaml"
TEN = TRAINS / "table67_ten_gears.yaml"

J = 0.0015                                   # Table 1
R = 3.0e-3 * 50 * math.cos(math.radians(20)) / 2   # base radius: module 3 mm, 50 teeth, 20 deg
K_LINK = 1000.0                              # gear 1 to the motor [N m/rad]


def _pair_by_hand(k):
    """M, K of the torsional pair with the motor link; q = (th1, th2), delta = R th1 + R th2."""
    g = np.array([R, R])
    return np.diag([J, J]), k * np.outer(g, g) + np.diag([K_LINK, 0.0]), g


def test_pair_modes_closed_form_and_scipy():
    tr = gears.load_train(TABLE1)
    k = tr.meshes[0].mean
    c = gears.campbell(gears.model(tr))
    # det(K - w^2 M) = J^2 w^4 - (2 J k R^2 + J k_t) w^2 + k_t k R^2 = 0
    a, b, cc = J * J, -(2 * J * k * R**2 + J * K_LINK), K_LINK * k * R**2
    w2 = np.sort([(-b - math.sqrt(b * b - 4 * a * cc)) / (2 * a),
                  (-b + math.sqrt(b * b - 4 * a * cc)) / (2 * a)])
    np.testing.assert_allclose(c.frequencies, np.sqrt(w2) / (2 * np.pi), rtol=1e-10)
    M, K, g = _pair_by_hand(k)
    lam, V = eigh(K, M)
    np.testing.assert_allclose(c.frequencies, np.sqrt(lam) / (2 * np.pi), rtol=1e-10)
    # strain energy shares from the hand eigenvectors
    mesh_share = k * (g @ V) ** 2 / np.einsum("ik,ij,jk->k", V, K, V)
    np.testing.assert_allclose(c.energy["mesh g1_g2"], mesh_share, rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(c.energy["mesh g1_g2"] + c.energy["link g1-motor"], 1.0,
                               rtol=1e-12)
    # without the link: one elastic mode, sqrt(k R^2 (1/J1 + 1/J2)) (thesis eq. 19)
    free = dataclasses.replace(tr, links=(), alpha=1.0)
    cf = gears.campbell(gears.model(free))
    assert cf.frequencies == pytest.approx([math.sqrt(k * R**2 * (2 / J)) / (2 * math.pi)],
                                           rel=1e-12)
    # critical speeds: the mesh mode crossed by the mesh orders 50 h (z = 50), n = 60 f / (50 h)
    f2 = math.sqrt(w2[1]) / (2 * math.pi)
    expected = sorted(60 * f2 / (50 * h) for h in (1, 2, 3) if 1000 <= 60 * f2 / (50 * h) <= 12000)
    assert [cs.rpm for cs in c.critical] == pytest.approx(expected, rel=1e-12)
    assert [cs.order.harmonic for cs in c.critical] == [3, 2, 1]
    assert all(cs.mode == 1 and cs.energy > 0.999 for cs in c.critical)
    assert c.shown_modes() == [0, 1]         # both below 3 x 50 x 12000/60 = 30 kHz


def _small_excitation_pair(eps=1e-3, damping=200.0):
    """Table 1 pair with the stiffness fluctuation scaled by eps (teeth stay in contact: the
    response is the linear one), light mesh damping, sharp smoothing."""
    tr = gears.load_train(TABLE1)
    mesh = tr.meshes[0]
    mesh = dataclasses.replace(mesh, cos=tuple(eps * v for v in mesh.cos),
                               sin=tuple(eps * v for v in mesh.sin), damping=damping)
    return dataclasses.replace(tr, meshes=(mesh,), harmonics=8, smoothing=0.002,
                               rpm=(3000.0, 12000.0))


@pytest.mark.slow
def test_critical_speeds_are_the_resonance_peaks_of_an_anm_branch():
    tr = _small_excitation_pair()
    m = gears.model(tr)
    c = gears.campbell(m, (3000.0, 12000.0))
    b = anm.continuation(m.system, progress=False)
    X = b.coefficients("d_g1_g2")                # in contact: min d(t) > b/2 (d = 1)
    assert np.all(X[:, 0] - np.sum(np.hypot(X[:, 1::2], X[:, 2::2]), axis=1) > 1.0)
    # the damped linear response of the hand matrices: |g^T (K - w^2 M + i w C)^-1 g|
    M, K, g = _pair_by_hand(tr.meshes[0].mean)
    C = tr.meshes[0].damping * np.outer(g, g) + np.diag([0.1, 0.0])    # + the link's damper
    f_n = c.frequencies[1]

    def response(w):
        return -abs(g @ np.linalg.solve(K - w * w * M + 1j * w * C, g))

    w_peak = minimize_scalar(response, bounds=(0.9 * 2 * np.pi * f_n, 1.1 * 2 * np.pi * f_n),
                             method="bounded", options={"xatol": 1e-9}).x
    zeta = tr.meshes[0].damping / (2 * math.sqrt(tr.meshes[0].mean * J / (2 * R**2)))
    by_harmonic = {cs.order.harmonic: cs.rpm for cs in c.critical}
    assert sorted(by_harmonic) == [1, 2, 3]
    for h, rpm in by_harmonic.items():
        got = float(m.rpm(b.peak("d_g1_g2", harmonic=h)["param"]))
        # ANM against the damped linear peak: the parametric coupling is O(eps) = 1e-3 of
        # the excitation (measured 4e-5 at eps = 1e-3, 4e-4 at eps = 1e-2)
        assert got == pytest.approx(w_peak / (2 * np.pi) * 60 / (50 * h), rel=1e-4)
        # the undamped critical speed lies above the damped peak by ~zeta^2
        assert got < rpm and got == pytest.approx(rpm, rel=zeta**2 + 1e-4)


def _ten_by_hand(train):
    names = list(train.gears)
    n = len(names)
    K, M = np.zeros((n, n)), np.diag([train.gears[g].inertia for g in names])
    for mesh in train.meshes:
        r = np.zeros(n)
        for g in mesh.gears:
            r[names.index(g)] = train.gears[g].base_radius
        K += mesh.mean * np.outer(r, r)
    for ln in train.links:
        r = np.zeros(n)
        r[names.index(ln.gears[0])] = 1.0
        K += ln.stiffness * np.outer(r, r)
    return M, K


def test_ten_gear_train_modes_orders_and_critical_speeds():
    tr = gears.load_train(TEN)
    c = gears.campbell(tr)
    M, K = _ten_by_hand(tr)
    f = np.sqrt(eigh(K, M, eigvals_only=True)) / (2 * np.pi)
    np.testing.assert_allclose(c.frequencies, f, rtol=1e-9)
    total = sum(c.energy.values())
    np.testing.assert_allclose(total, 1.0, rtol=1e-10)
    # one mesh frequency: z1 = 25 teeth on the reference gear
    mesh_orders = [o.order for o in c.orders if o.kind == "mesh"]
    assert mesh_orders == [25.0, 50.0, 75.0]
    assert {label for label, _ in c.fixed} == {"torque on g7", "torque on g10"}
    assert all(hz == 30.0 for _, hz in c.fixed)
    # every mode / mesh-order crossing in 1000-3000 rpm, found by scanning the speed
    rpm = np.linspace(1000, 3000, 200001)
    scanned = sorted(float(rpm[np.argmin(np.abs(o * rpm / 60 - fk))]) for o in mesh_orders
                     for fk in f if np.min(np.abs(o * rpm / 60 - fk)) < o / 60 * 0.01)
    assert [cs.rpm for cs in c.critical] == pytest.approx(scanned, abs=0.02)
    assert c.shown_modes() == [k for k in range(10) if f[k] < 75 * 3000 / 60]
    # shaft orders: once per revolution of each distinct speed, |z_ref / z_g| through the tree
    cs = gears.campbell(tr, shaft_orders=True)
    shafts = sorted(o.order for o in cs.orders if o.kind == "shaft")
    z = {g: tr.gears[g].teeth for g in tr.gears}
    assert shafts == pytest.approx(sorted({25 / z[g] for g in z}))


def test_excitation_orders_of_torques_and_the_mode_shapes():
    tr = gears.load_train(TABLE1)
    tq = dataclasses.replace(tr.torques[0], amplitude=5.0, order=Fraction(3))
    c = gears.campbell(dataclasses.replace(tr, torques=(tq,)), (100.0, 3000.0))
    ex = [o for o in c.orders if o.kind == "excitation"]
    assert [o.order for o in ex] == [3.0]
    # the link mode (92 Hz) is crossed by order 3 at 60 f / 3 rpm
    hit = [cs for cs in c.critical if cs.order.kind == "excitation"]
    assert [cs.rpm for cs in hit] == pytest.approx([60 * c.frequencies[0] / 3])
    assert math.isnan(hit[0].energy)
    # shapes: R theta counted in each gear's running direction (gear 2 turns the other way:
    # its counterclockwise angle changes sign), largest entry +1
    assert np.max(c.shapes, axis=0) == pytest.approx([1.0, 1.0])
    M, K, g = _pair_by_hand(tr.meshes[0].mean)
    _, V = eigh(K, M)
    for k in range(2):
        ref = V[:, k] * R * np.array([1.0, -1.0])
        ref = ref / ref[np.argmax(np.abs(ref))]
        np.testing.assert_allclose(c.shapes[:, k], ref, atol=1e-10)


def test_bad_arguments_are_refused():
    tr = gears.load_train(TABLE1)
    with pytest.raises(anm.InputError, match="speed range"):
        gears.campbell(tr, (3000, 1000))
    with pytest.raises(anm.InputError, match="mesh_harmonics"):
        gears.campbell(tr, mesh_harmonics=0)
    c = gears.campbell(tr, (1.0, 2.0))
    with pytest.raises(anm.InputError, match="no mode below"):
        gears.mode_shapes_plot(c)


# --- dynamic factor -----------------------------------------------------------------------------


def test_static_mesh_forces_follow_torque_balance():
    """Ten-gear train with loads on gears 7 and 10 (no drag): each idler passes its force on,
    the hub gear 4 splits it: F_34 = F_45 + F_48."""
    tr = gears.load_train(TEN)
    tr = dataclasses.replace(tr, torques=(gears.Torque(gear="g7", mean=-20.0),
                                          gears.Torque(gear="g10", mean=-12.0)), alpha=0.0)
    m = gears.model(tr)
    F = gears.static_mesh_forces(m)
    rb = {g: tr.gears[g].base_radius for g in tr.gears}
    f7, f10 = 20.0 / rb["g7"], 12.0 / rb["g10"]
    expected = {"g6_g7": f7, "g5_g6": f7, "g4_g5": f7, "g9_g10": f10, "g8_g9": f10,
                "g4_g8": f10, "g3_g4": f7 + f10, "g2_g3": f7 + f10, "g1_g2": f7 + f10}
    for name, v in expected.items():
        assert F[name] == pytest.approx(v, rel=1e-9), name
    # the Table 1 pair: 200 N m on gear 2 through the base radius
    assert gears.static_mesh_forces(gears.model(gears.load_train(TABLE1)))["g1_g2"] == \
        pytest.approx(200.0 / R, rel=1e-12)


@pytest.fixture(scope="module")
def pair_branch():
    m = gears.model(gears.load_train(TABLE1))
    b = anm.continuation(m.system, progress=False)
    return m, b


def test_mean_mesh_force_is_the_static_force(pair_branch):
    """Gear 2 carries only the mesh force and its load: over a period the mean mesh force is
    200 N m / R exactly.  The branch's forces rebuilt from its series keep it to the truncation
    error of the smoothed contact at H = 16: below 1e-9 where the teeth stay well in contact
    and the response is smooth, up to 4e-5 measured where they stay in contact close to its
    edge (1000-1500 rpm, 3800 rpm), 2e-3 through impacts."""
    m, b = pair_branch
    _, F = gears.mesh_forces(m, b, b.points)
    F = F["g1_g2"]
    err = np.abs(F.mean(axis=1) - 200.0 / R) / (200.0 / R)
    contact = F.min(axis=1) > 0.0
    assert contact.sum() >= 40 and (~contact).sum() >= 40
    assert np.max(err[contact]) < 1e-4
    assert np.min(err[contact]) < 1e-9
    assert np.max(err) < 5e-3                     # impacts


def _exact_force_by_hand(m, state):
    """Thesis eq. 2 for the pair from the RK4 state: delta = R th1 + R th2 (th in units of
    L/R), k(t) from the mesh's Fourier series, the constant mesh damper c_m delta'."""
    mesh = m.train.meshes[0]
    names = list(state.names)
    y = state.Y
    L, h = m.L, mesh.backlash / 2
    d = L * (y[:, names.index("th_g1")] + y[:, names.index("th_g2")])
    dv = L * (y[:, names.index("v_th_g1")] + y[:, names.index("v_th_g2")]) * m.omega_r
    k = mesh.stiffness(state.value * state.t)          # the fundamental is the mesh frequency
    return np.where(d > h, k * (d - h), np.where(d < -h, k * (d + h), 0.0)) + mesh.damping * dv


@pytest.mark.slow
def test_dynamic_factor_against_rk4_steady_states(pair_branch):
    """At 3000 rpm (teeth in contact) and 8000 rpm (in the multi-valued region, the branch
    point RK4 lands on): the ANM branch's K_v against the RK4 steady state of the smoothed
    model (the same equations: the truncation at H = 16, 7e-5 measured) and of the exact
    model (the smoothing eta = 0.02: the teeth come within 0.2 b/2 of contact loss, 8e-4)."""
    m, b = pair_branch
    df = gears.dynamic_factor(m, b)
    assert df.static["g1_g2"] == pytest.approx(np.full(len(df.rpm), 200.0 / R), rel=1e-12)
    for rpm in (3000.0, 8000.0):
        w = float(m.omega(rpm))
        _, Fb = gears.mesh_forces(m, b, np.array(b.at(w)))
        kv_branch = np.max(np.abs(Fb["g1_g2"]), axis=1) / (200.0 / R)
        for exact, tol in ((False, 2e-4), (True, 2e-3)):
            s = ti.steady_state(m.ode(exact=exact), w, steps_per_period=256, tol=1e-9)
            assert s.periodic
            got = gears.dynamic_factor_of_state(m, s, exact=exact)["g1_g2"][0]
            if exact:
                # the largest of the 256 samples, and the peak between them within the
                # sampling's reach ((2 pi / 256)^2 of the mesh-frequency curvature)
                ref = np.max(np.abs(_exact_force_by_hand(m, s))) / (200.0 / R)
                assert ref <= got <= ref * (1 + (2 * np.pi / 256) ** 2)
            nearest = kv_branch[np.argmin(np.abs(kv_branch - got))]
            assert nearest == pytest.approx(got, rel=tol), (rpm, exact, kv_branch, got)
        if rpm == 3000.0:               # single-valued there: the plotted curve through it
            low = df.rpm < 4000.0           # (before the first fold, rpm increases)
            assert np.all(np.diff(df.rpm[low]) > 0)
            assert np.interp(rpm, df.rpm[low], df.factor["g1_g2"][low]) == \
                pytest.approx(kv_branch[0], rel=1e-3)


def test_dynamic_factor_curve_folds_and_stability(pair_branch):
    m, b = pair_branch
    df = gears.dynamic_factor(m, b, per_step=4)
    assert len(df.rpm) == 4 * len(b.steps) + 1 and df.stable is None
    kv, at = df.maximum("g1_g2")
    assert 3.0 < kv < 10.0 and 6000 < at < 9000       # in the contact-loss region (folds)
    assert sorted(round(r) for r, _ in df.folds) == sorted(round(float(m.rpm(f["param"])))
                                                           for f in b.folds())
    # at low speed (far below the 8.7 kHz mode at 1000 rpm x 50 = 833 Hz) the force follows the
    # load and the stiffness steps: K_v above 1, below 2
    assert 1.0 < df.factor["g1_g2"][0] < 2.0


def test_model_of_branch(pair_branch, tmp_path):
    m, b = pair_branch
    path = tmp_path / "b.h5"
    b.save(path)
    loaded = anm.load(path)
    for gm in (gears.model_of_branch(loaded), gears.model_of_branch(loaded, TABLE1)):
        # the train stored in the file (subsystem_yaml), or the one named
        assert gm.level == "torsional" and gm.equations.equations == m.equations.equations
    # so a branch read from its file (anm continue --from) has its mesh forces: the mean of
    # the branch's mesh force is 200 N m / R where the teeth stay in contact (2000-3000 rpm)
    from anm.gears.forces import physical_of_branch

    t = physical_of_branch(loaded)
    rpm = t["speed"]
    inside = (rpm > 2000) & (rpm < 3000)
    assert inside.sum() >= 3
    np.testing.assert_allclose(t["F_g1_g2.mean"][inside], 200 / R, rtol=1e-8)
    import h5py

    with h5py.File(path, "a") as f:           # a file without it (older, or written so)
        del f["subsystem_yaml"]
    with pytest.raises(anm.InputError, match="train"):
        gears.model_of_branch(anm.load(path))
    with pytest.raises(anm.InputError, match="does not generate the equations"):
        gears.model_of_branch(loaded, TRAINS / "table2_pair.yaml")
    with pytest.raises(anm.InputError, match="omega"):
        gears.dynamic_factor(m, _Fake(b, "T_g2"))
    with pytest.raises(anm.InputError, match="points of the branch"):
        gears.mesh_forces(m, b, b.at(100.0))          # no point at omega = 100


class _Fake:
    """A branch continued in another parameter."""

    def __init__(self, b, parameter):
        self.parameter, self.system, self.steps = parameter, b.system, b.steps


# --- command line and figures -------------------------------------------------------------------


def test_cli_campbell(capsys, tmp_path):
    png = tmp_path / "c.png"
    assert cli.main(["campbell", str(TABLE1), "--plot", str(png)]) == 0
    out = capsys.readouterr().out
    assert "3481.3" in out and "5221.9" in out and "10443.8" in out and "8703.16" in out
    assert png.stat().st_size > 0 and (tmp_path / "c_modes.png").stat().st_size > 0
    assert cli.main(["campbell", str(TEN), "--rpm", "1000", "2000", "--shaft-orders"]) == 0
    out = capsys.readouterr().out
    assert "1313.3" in out and "2635.6" not in out and "shaft x1" in out
    for bad, words in ((["--rpm", "3000", "1000"], "--rpm"), (["--mesh-harmonics", "0"],
                                                              "--mesh-harmonics"),
                       (["--plot", str(tmp_path / "x.nope")], "--plot")):
        assert cli.main(["campbell", str(TABLE1), *bad]) == 2
        assert words in capsys.readouterr().err
    assert cli.main(["campbell", str(SYSTEMS / "duffing.yaml")]) == 2
    assert "not a geartrain" in capsys.readouterr().err


def test_cli_dynamic_factor(pair_branch, capsys, tmp_path):
    """The branch file holds the train file it was computed from (subsystem_yaml): --train is
    needed only where it does not, e.g. for a train changed in Python after reading it."""
    m, b = pair_branch
    path = tmp_path / "b.h5"
    b.save(path)
    assert anm.load(path).system.subsystem_text == TABLE1.read_text()
    changed = gears.model(dataclasses.replace(m.train, alpha=1e-3))
    assert changed.system.subsystem_text is None        # its text would describe another train
    bare = tmp_path / "bare.h5"
    anm.continuation(changed.system.replace(continuation={"max_steps": 2}),
                     progress=False).save(bare)
    assert cli.main(["plot", str(bare), "--dynamic-factor"]) == 2
    assert "--train" in capsys.readouterr().err
    kv, at = gears.dynamic_factor(m, b).maximum("g1_g2")
    for extra in ([], ["--train", str(TABLE1)]):
        assert cli.main(["plot", str(path), "--dynamic-factor", *extra]) == 0
        out = capsys.readouterr().out
        assert f"{kv:9.4g}" in out and f"{at:10.1f}" in out and "2837.8" in out
    assert (tmp_path / "b_dynamic_factor.png").stat().st_size > 0
    assert cli.main(["plot", str(path), "--train", str(TABLE1)]) == 2
    assert "--dynamic-factor" in capsys.readouterr().err
    assert cli.main(["plot", str(path), "--dynamic-factor", "--train", str(TABLE1),
                     "--var", "d_g1_g2"]) == 2
    assert "--var" in capsys.readouterr().err


def test_cli_dynamic_factor_of_the_ten_gear_train(capsys, tmp_path):
    """The ten-gear train under steady loads (table67_ten_gears_loaded.yaml) from the command
    line: `anm continue`, then `anm plot --dynamic-factor`.  Without the drag (alpha = 0) the
    static mesh forces follow from the torque balance alone: each mesh of the branch to g7
    carries 20 N m / R_b(g7), each of the branch to g10 20 N m / R_b(g10), the meshes up to
    the hub both; a dynamic factor is at least 1."""
    text = (TRAINS / "table67_ten_gears_loaded.yaml").read_text()
    assert "damping: {alpha: 5, beta: 8.0e-5}" in text
    train = tmp_path / "ten.yaml"
    train.write_text(text.replace("alpha: 5,", "alpha: 0,"))
    b = tmp_path / "ten.h5"
    assert cli.main(["continue", str(train), "--harmonics", "4", "-o", str(b), "--no-progress",
                     "--no-plot", "--no-stability"]) == 0
    capsys.readouterr()
    assert cli.main(["plot", str(b), "--dynamic-factor", "--train", str(train)]) == 0
    rows = {r.split()[0]: [float(v) for v in r.split()[1:]]
            for r in capsys.readouterr().out.splitlines()[2:] if r.startswith("  g")}
    rb = {g: 3.0e-3 * z * math.cos(math.radians(20)) / 2 for g, z in (("g7", 20), ("g10", 21))}
    f7, f10 = 20 / rb["g7"], 20 / rb["g10"]
    expect = {"g1_g2": f7 + f10, "g2_g3": f7 + f10, "g3_g4": f7 + f10, "g4_g5": f7,
              "g5_g6": f7, "g6_g7": f7, "g4_g8": f10, "g8_g9": f10, "g9_g10": f10}
    assert set(rows) == set(expect)
    for mesh, (static, kv, at, top) in rows.items():
        assert static == pytest.approx(expect[mesh], rel=1e-4), mesh
        assert kv >= 1 and 1000 <= at <= 3000 and top == pytest.approx(kv * static, rel=1e-3)
    assert (tmp_path / "ten_dynamic_factor.png").stat().st_size > 0


def _check_axes(ax):
    import re

    assert re.search(r"\[.+\]", ax.get_xlabel()) and re.search(r"\[.+\]", ax.get_ylabel())
    assert ax.get_title() or ax.figure.get_suptitle()
    leg = ax.get_legend()
    if leg is not None:
        assert all(t.get_fontsize() >= 8 for t in leg.get_texts())


def test_figures_have_labels_units_and_titles(pair_branch):
    import matplotlib.pyplot as plt

    m, b = pair_branch
    c = gears.campbell(gears.load_train(TEN), shaft_orders=True)
    ax = gears.campbell_plot(c)
    _check_axes(ax)
    assert "Campbell" in ax.get_title()
    fig = gears.mode_shapes_plot(c)
    assert len([a for a in fig.axes if a.get_visible()]) == len(c.shown_modes())
    assert "Mode shapes" in fig.get_suptitle()
    assert all("[-]" in a.get_ylabel() for a in fig.axes if a.get_visible() and a.get_ylabel())
    ax = gears.dynamic_factor_plot(gears.dynamic_factor(m, b, per_step=2))
    _check_axes(ax)
    assert "Dynamic factor" in ax.get_title()
    plt.close("all")
