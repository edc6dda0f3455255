"""The axial piston pump (thesis appendix A): its file, valve plate, mass balance, pumping orders,
and the ANM branch of the smoothed pump against RK4 of all nine chambers."""

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from anm import pump
from anm.errors import InputError

ROOT = Path(__file__).resolve().parents[1]
FILE = ROOT / "systems/pump/axial_piston_9.yaml"
SPEEDS = (1200.0, 1600.0, 2200.0)
# one worker computes the module's RK4 fixtures (pytest-xdist, --dist loadgroup)
pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("pump")]


@pytest.fixture(scope="module")
def pp():
    return pump.load(FILE)


@pytest.fixture(scope="module")
def model(pp):
    return pump.PumpModel(pp, 100e5, speeds=(1000.0, 3000.0))


@pytest.fixture(scope="module")
def branch(model):
    return model.branch()


@pytest.fixture(scope="module")
def states(model, branch):
    """RK4 steady states of the full smoothed pump, started from the ANM points (the
    stroboscopic test decides periodicity, whatever the start)."""
    out = {}
    for rpm in SPEEDS:
        U = branch.at(float(model.omega(rpm)))[0]
        out[rpm] = model.steady_state(rpm, y0=model.full_state(branch, U))
        assert out[rpm].periodic, out[rpm].message
    return out


def test_file_geometry_and_leakage(pp):
    import yaml

    raw = yaml.safe_load(FILE.read_text())
    A = math.pi * raw["piston_diameter"] ** 2 / 4
    assert pp.pistons * A * pp.stroke == pytest.approx(raw["displacement_cm3"] * 1e-6, rel=1e-12)
    assert math.tan(math.radians(pp.swash_angle)) * 2 * raw["pitch_radius"] == \
        pytest.approx(pp.stroke, rel=1e-12)
    mu = raw["fluid"]["density"] * float(raw["fluid"]["viscosity"])
    vp = raw["leakage"]["valve_plate"]
    assert pp.leakage["valve_plate"] == pytest.approx(
        vp["width"] * vp["gap"] ** 3 / (12 * mu * vp["length"]), rel=1e-12)
    ps = raw["leakage"]["piston_slipper"]
    annulus = math.pi * raw["piston_diameter"] * ps["piston"]["gap"] ** 3 / (
        12 * mu * ps["piston"]["length"])
    pad = math.pi * ps["slipper"]["gap"] ** 3 / (6 * mu * math.log(
        ps["slipper"]["outer_radius"] / ps["slipper"]["inner_radius"]))
    assert pp.leakage["piston_slipper"] == pytest.approx(annulus + pad, rel=1e-12)


@pytest.mark.parametrize("edit, msg", [
    (lambda d: d.__setitem__("pistns", 9), "unknown key 'pistns' \\(did you mean 'pistons'\\?\\)"),
    (lambda d: d["fluid"].__setitem__("bulk_modulus", -1.0), "fluid.bulk_modulus` must be "
                                                            "positive"),
    (lambda d: d["valve_plate"].__setitem__("delivery", [[0, 0], [90, 5]]), "at least three"),
    (lambda d: d["valve_plate"].__setitem__("suction", [[0, 1], [90, 5], [180, 0]]),
     "open from and close to zero"),
    (lambda d: d.__delitem__("dead_volume"), "missing `dead_volume`"),
])
def test_bad_pump_files(edit, msg):
    import yaml

    d = yaml.safe_load(FILE.read_text())
    edit(d)
    with pytest.raises(InputError, match=msg):
        pump.from_text(yaml.safe_dump(d), source="bad.yaml")


def test_bad_file_names_its_line(tmp_path):
    text = FILE.read_text().replace("  density:", "  densty:")
    f = tmp_path / "p.yaml"
    f.write_text(text)
    with pytest.raises(InputError) as e:
        pump.load(f)
    line = next(i for i, t in enumerate(text.splitlines(), 1) if "densty" in t)
    assert f"p.yaml:{line}" in str(e.value) and "did you mean 'density'" in str(e.value)


def test_valve_plate_and_volume_series(pp, model):
    phi = 2 * np.pi * np.arange(20000) / 20000
    for port in ("delivery", "suction"):
        exact, smooth2 = pp.area(port, phi), pp.area2(port, phi, smoothed=True)
        assert smooth2.min() > -1e-9 * smooth2.max()            # non-negative
        # a Gaussian convolution keeps the mean area; the smoothed port is shut 4 sigma away
        assert np.mean(pp.area(port, phi, smoothed=True)) == pytest.approx(np.mean(exact),
                                                                           rel=1e-6)
        tab = getattr(pp, port)
        far = np.radians(tab[-1, 0] + 4 * pp.smoothing_width + 1)
        assert pp.area(port, far, smoothed=True) < 1e-2 * tab[:, 1].max()
    a0, a, _ = model.inverse_volume_series()
    k = np.arange(1, len(a) + 1)
    series = a0 + np.cos(np.outer(phi, k)) @ a
    np.testing.assert_allclose(series, 1e-6 / pp.volume(phi), rtol=1e-12)


def test_mass_balance_and_fundamental(model, states):
    for rpm, st in states.items():
        b = model.balance(st)
        # eq. 86 averaged over a period: outlet = suction - leakage + mean(sum p V')/K
        assert abs(b["imbalance"]) < 1e-8 * b["displacement"], rpm
        assert 0.95 < b["efficiency"] < 1.0
        # nine chambers: the line sees only multiples of 9 shaft orders, the 9th first
        c = st.coefficients["pg"]
        amp = np.hypot(c[1::2], c[2::2])
        k = np.arange(1, len(amp) + 1)
        assert amp[k % 9 != 0].max() < 1e-6 * amp[k % 9 == 0].max(), rpm
        assert amp[8] > 1e-3 * c[0]


def test_mean_flow_is_displacement_minus_leakage(pp):
    """Exact valve plate: D n - outlet - leakage (eq. 87 on the chamber pressures alone) is the
    compressibility loss, proportional to 1/K: extrapolated to an incompressible fluid it
    leaves only the ports' timing loss, a small part of D n, while the leakage is not small."""
    loss = []
    for f in (1.0, 2.0):
        pm = pump.PumpModel(dataclasses.replace(pp, bulk_modulus=f * pp.bulk_modulus), 100e5)
        b = pm.balance(pm.steady_state(2200.0, exact=True))
        # RK4's own error at the kinks of the piecewise-linear valve plate (1e-8 when smooth)
        assert abs(b["imbalance"]) < 1e-6 * b["displacement"]
        loss.append((b["displacement"] - b["outlet"] - b["leakage"]) / b["displacement"])
        assert b["leakage"] > 2e-3 * b["displacement"]
    assert loss[0] > 1.4 * loss[1] > 0                 # compressibility: about 1/K
    assert abs(2 * loss[1] - loss[0]) < 5e-3           # incompressible limit: timing only


def test_anm_branch_matches_rk4_at_three_speeds(model, branch, states):
    assert branch.status == "end"
    for rpm, st in states.items():
        U = branch.at(float(model.omega(rpm)))[0]
        anm_orders = model.orders(branch.coefficients("pg", U))
        rk4_orders = model.orders(st.coefficients["pg"])
        np.testing.assert_allclose(anm_orders, rk4_orders, rtol=1e-2)
        assert branch.coefficients("pg", U)[0] == pytest.approx(st.coefficients["pg"][0],
                                                                rel=1e-3)
        b = model.balance(branch, U)
        assert abs(b["imbalance"]) < 1e-3 * b["displacement"]
        assert b["efficiency"] == pytest.approx(model.balance(st)["efficiency"], abs=1e-3)
