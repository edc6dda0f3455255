"""Rattle index (issue 7, thesis ch. 4): single pair, three-gear, loaded four-gear and ten-gear
trains, from RK4 records and from HBM orbits.

Independent references: the mesh force computed directly from the transmission error (the
contact law, eq. 2) must equal the sum of the two parts the index is made of, for every mesh of
the three-branch train; the transmission error itself shows when contact is lost.
"""


import numpy as np

import anm
from anm import gears
from anm import timeint as ti
from anm.gears import rattle

from conftest import SYSTEMS

TRAINS = SYSTEMS / "trains"


def _simulate(m, duration, dt=1e-6, every=10):
    o = m.ode()
    g = m.equations.initial_guess
    y0 = np.array([g.get(n, 0.0) for n in o.names])
    n = int(round(duration / dt / every)) * every
    t, Y = ti.rk4(o, y0, 0.0, dt * m.omega_r, n, every=every)
    return o, t, Y


def _train(name, **changes):
    from anm.system import load_yaml     # YAML 1.2 numbers (2e+08 is a float)

    d, _ = load_yaml((TRAINS / f"{name}.yaml").read_text(), name)
    for k, v in changes.items():
        d[k] = v
    return d


def test_single_pair_ri_below_one_in_contact_and_peaks_at_impacts():
    m = gears.model(gears.load_train(TRAINS / "table2_pair.yaml"))
    o, t, Y = _simulate(m, 0.6)
    ri = rattle.from_states(m, o, t, Y)
    # transmission error (units of half the backlash) from the state
    d = np.asarray(ti.vmapped(o.eliminated["d_g1_g2"])(t, Y, o.p()))[:, 0]
    T = ri.t
    a = ri.ri["g1_g2"]
    steady = (T > 0.1) & (T < 0.3)
    assert np.all(d[steady] > 1.0)                    # full contact before the excitation
    assert np.max(a[steady]) < 1.0
    late = T > 0.35
    lost = late & (d < 1.0)
    assert lost.any()                                  # the excitation makes the teeth separate
    # every contact-loss episode carries RI >= 1 (free flight: |F_N/F_D| = 1, impacts: peaks)
    idx = np.flatnonzero(lost)
    episodes = np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1)
    for ep in episodes:
        lo, hi = max(ep[0] - 50, 0), min(ep[-1] + 50, len(a))
        assert np.max(a[lo:hi]) >= 1.0
    assert np.max(a[late]) > 5.0                       # impact peaks


def test_three_gears_ri_rms_grows_with_the_excitation():
    rms = []
    for A in (1000, 2500, 5000):
        d = _train("table3_three_gears")
        d["links"][0]["motion"]["acceleration"] = A
        m = gears.model(gears.train_from_dict(d))
        o, t, Y = _simulate(m, 0.7)
        ri = rattle.from_states(m, o, t, Y)
        late = ri.t > 0.35
        rms.append([np.sqrt(np.mean(ri.ri[k][late] ** 2)) for k in ("g1_g2", "g2_g3")])
    rms = np.array(rms)
    assert np.all(np.diff(rms[:, 0]) > 0) and np.all(np.diff(rms[:, 1]) > 0), rms   # Table 4
    assert np.all(rms > 1.0)


def test_loaded_train_threshold_removes_spurious_peaks():
    m = gears.model(gears.load_train(TRAINS / "table5_four_gears.yaml"))
    o, t, Y = _simulate(m, 0.6)
    raw = rattle.from_states(m, o, t, Y, threshold=0.0)
    kept = rattle.from_states(m, o, t, Y)              # default threshold: 5 % of max |F_D|
    late = raw.t > 0.35
    for k in raw.ri:
        D = np.abs(raw.drive[k])
        small = late & (D < 0.05 * D.max())
        assert small.any()
        # without the threshold the index blows up where the denominator vanishes ...
        assert raw.ri[k][small].max() > 5 * raw.ri[k][late & ~small].max()
        # ... with it those points are set to zero and the rest is unchanged
        assert np.all(kept.ri[k][small] == 0.0)
        np.testing.assert_array_equal(kept.ri[k][late & ~small], raw.ri[k][late & ~small])


def test_ten_gear_train_every_mesh_force_matches_the_contact_law():
    m = gears.model(gears.load_train(TRAINS / "table67_ten_gears.yaml"))
    o, t, Y = _simulate(m, 0.2)
    ri = rattle.from_states(m, o, t, Y)
    assert len(ri.ri) == 9 and all(np.isfinite(ri.rms[k]) for k in ri.ri)
    # the mesh force from the contact law (eq. 2), computed here from the transmission error
    SB = m.S[:, None] * m.B
    pos = [o.names.index(c) for c in m.reduced]
    vel = [o.names.index("v_" + c) for c in m.reduced]
    q = SB @ Y[:, pos].T
    qd = SB @ Y[:, vel].T * m.omega_r
    phase = o.p()[o.params.index("omega")] * t
    for mesh in m.train.meshes:
        g = m.G[mesh.name][0]
        delta, rate = g @ q, g @ qd
        k = mesh.stiffness(m.orders[mesh.name] * phase)
        h = mesh.backlash / 2
        f = np.where(delta > h, k * (delta - h) + m.train.beta * k * rate,
                     np.where(delta < -h, k * (delta + h) + m.train.beta * k * rate, 0.0))
        f = f + mesh.damping * rate
        scale = np.max(np.abs(f))
        np.testing.assert_allclose(ri.force(mesh.name), f, atol=1e-6 * scale)


def test_ri_from_an_hbm_orbit_equals_ri_from_rk4():
    d = _train("table2_pair", harmonics=150)
    d["links"][0].update(stiffness=1.0e4, damping=0.5)
    d["links"][0]["motion"] = {"acceleration": 300, "order": 2}
    d["meshes"][0]["stiffness"]["terms"] = 1
    d["torques"] = {"g2": {"mean": 5.0}}    # a load keeps the smoothed contact meaningful
    m = gears.model(gears.train_from_dict(d))
    b = anm.continuation(m.system.replace(continuation={"end": float(m.omega(1001))}))
    U = b.points[0]
    hb = rattle.from_branch(m, b, U, n=16384)
    s = ti.steady_state(m.system, float(U[-1]), steps_per_period=16384, tol=1e-9)
    assert s.periodic
    rk = rattle.from_states(m, ti.ode(m.system), s.t, s.Y, exact=False)
    for k in hb.ri:
        scale = np.max(hb.ri[k])
        assert 0.005 < scale < 1.0                       # in contact: no rattle
        np.testing.assert_allclose(rk.ri[k], hb.ri[k], atol=1e-4 * scale)


def test_cli_rattle_writes_results(tmp_path):
    import h5py

    from anm.cli import main

    out = tmp_path / "r.h5"
    rc = main(["rattle", str(TRAINS / "table2_pair.yaml"), "--duration", "0.4", "--from", "0.1",
               "--no-progress", "-o", str(out)])
    assert rc == 0 and out.exists() and out.with_suffix(".png").exists()
    with h5py.File(out) as f:
        assert f.attrs["format"] == "anm-rattle-1" and "g1:" in f.attrs["train"]
        g = f["meshes/g1_g2"]
        assert g.attrs["rms"] > 0 and len(g["ri"]) == len(f["t"])
    assert main(["rattle", str(TRAINS / "nope.yaml")]) == 2


def test_a_step_rk4_cannot_take_is_refused_before_the_run(capsys):
    """The ten-gear train's beta-damped meshes have rates up to 1.8e5 1/s: RK4 at 2e-5 s
    amplifies them 3 times a step and the run overflows; `anm rattle` refuses such a --dt at
    once and names the step it can take, at which the same run stays bounded."""
    from anm.cli import main

    path = TRAINS / "table67_ten_gears.yaml"
    m = gears.model(gears.load_train(path))
    o = m.ode()
    guess = m.equations.initial_guess
    y0 = np.array([guess.get(n, 0.0) for n in o.names])
    for dt, bounded in ((2e-5, False), (ti.max_rk4_step(m.stiffest_eigenvalues()), True)):
        n = int(0.05 / dt)
        _, Y = ti.rk4(o, y0, 0.0, dt * m.omega_r, n, every=n)
        with np.errstate(invalid="ignore"):
            assert bool(np.all(np.abs(Y) < 1e3)) is bounded, dt
    assert main(["rattle", str(path), "--dt", "2e-5", "--duration", "0.01"]) == 2
    err = capsys.readouterr().err
    assert "--dt 2e-05 s: RK4 is unstable" in err and "at most 1.12e-05 s" in err
