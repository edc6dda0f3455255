"""Curves of special points (anm.twoparam): a fold or period doubling of a branch continued
in a second parameter.

Checked against the shooting folds and cusp of tests/reference/shooting.py (the Duffing
oscillator of systems/duffing.yaml at five forcing amplitudes, on both sides of its cusp), for
the gear pair in natural form (square-root auxiliaries with more harmonics) against the folds
of one-parameter branches computed at other loads, and the period-doubling curve of the
Mathieu-Duffing oscillator against det(M + I) = 0 of the linear Mathieu equation (the tongue).
"""

import subprocess
import sys

import numpy as np
import pytest

import anm
from anm.errors import InputError
from anm.twoparam import Curve, fold_curve, fold_system
from anm.quadratic import build
from conftest import ROOT
from reference import shooting as S

ZETA, GAMMA = 0.05, 0.1


@pytest.fixture(scope="module")
def duffing():
    system = anm.load_system(ROOT / "systems" / "duffing.yaml")
    branch = anm.continuation(system)
    assert branch.status == "end" and len(branch.folds()) == 2
    return branch


@pytest.fixture(scope="module")
def upwards(duffing):
    return fold_curve(duffing, duffing.folds()[0], "F", end=0.6)


@pytest.fixture(scope="module")
def through_cusp(duffing):
    return fold_curve(duffing, duffing.folds()[0], "F", end=0.1)


def test_the_augmented_system_is_quadratic_with_the_null_vector_and_its_norm():
    system = anm.load_system(ROOT / "systems" / "duffing.yaml")
    qs = fold_system(build(system, "F", constant="omega"), "omega")
    assert qs.parameter == "F"
    assert qs.variables == ("x", "v", "r", "omega", "null_x", "null_v", "null_r", "null_norm")
    assert all(t.degree <= 2 for t in qs.terms)
    # the linearised equation of r = x^2: null_r - 2 x null_x (two terms x*null_x)
    lin = [t for t in qs.terms if t.equation == qs.variables.index("null_r")]
    assert sorted(float(t.coefficient) for t in lin) == [-1.0, -1.0, 1.0]
    assert qs.normalisation == ((3, 7, 1.0),)


def test_the_fold_curve_matches_the_shooting_folds(upwards):
    assert upwards.status == "end"
    for F in (0.2, 0.3, 0.45):
        got = upwards.at(F)
        ref = S.duffing_folds(ZETA, GAMMA, F)[0]
        assert len(got) == 1
        assert got[0] == pytest.approx(max(ref), abs=1e-8)   # (the issue asks 1e-7)


def test_through_the_cusp_onto_the_other_fold(duffing, through_cusp):
    c = through_cusp
    # from the upper fold through the cusp back to the start value of F on the lower fold
    assert c.status == "start"
    assert c.lam[-1] == pytest.approx(duffing.folds()[1]["param"], abs=1e-9)
    for F in (0.17, 0.175):
        got = sorted(c.at(F))
        ref = sorted(S.duffing_folds(ZETA, GAMMA, F)[0])
        assert len(got) == 2
        assert got == pytest.approx(ref, abs=1e-8)
    cusps = c.cusps
    assert len(cusps) == 1 and len(c.limit_points()) == 1
    # below the cusp the branch has no fold, just above it two close ones
    lo, hi = cusps[0].mu * (1 - 1e-3), cusps[0].mu * (1 + 1e-3)
    assert _folds_at(duffing.system, lo) == 0
    assert _folds_at(duffing.system, hi) == 2


def _folds_at(system, F):
    s = system.replace(parameters={**system.parameters, "F": F},
                       continuation={**system.continuation.to_dict(), "start": 1.0,
                                     "end": 1.2})
    return len(anm.continuation(s).folds())


def test_gear_pair_fold_curve_matches_branches_at_other_loads():
    system = anm.load_system(ROOT / "systems" / "gear_pair_natural.yaml")
    system = system.replace(harmonics=12, continuation={**system.continuation.to_dict(),
                                                        "start": 0.6, "end": 0.95})
    branch = anm.continuation(system)
    assert branch.H > branch.harmonics           # auxiliaries with more harmonics
    folds = branch.folds()
    assert len(folds) == 2
    curves = [fold_curve(branch, f, "F", end=0.62) for f in folds]
    for F in (0.52, 0.6):
        other = anm.continuation(system.replace(parameters={**system.parameters, "F": F}))
        ref = sorted(f["param"] for f in other.folds())
        got = sorted(x for c in curves for x in c.at(F))
        assert got == pytest.approx(ref, abs=1e-6)


def test_curve_files_and_the_cli(duffing, tmp_path):
    b = tmp_path / "d.h5"
    duffing.save(b)
    run = subprocess.run([sys.executable, "-m", "anm", "continue", "--from", str(b),
                          "--point", "1", "--free", "F", "--to", "0.1", "--no-progress",
                          "-o", str(tmp_path / "c.h5")], capture_output=True, text=True,
                         cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    assert "cusp (the two folds meet and vanish) at omega = 1.0901" in run.stdout
    assert (tmp_path / "c.png").exists()
    curve = anm.load(tmp_path / "c.h5")
    assert isinstance(curve, Curve) and curve.free == "F" and curve.parameter == "omega"
    # the curve read back locates the same cusp on its series; omega of its points is the fold's
    assert curve.cusps[0].mu == pytest.approx(fold_curve(
        duffing, duffing.folds()[0], "F", end=0.1).cusps[0].mu, abs=1e-12)
    assert np.allclose(curve.branch.omega, curve.lam)
    # the branch file as the positional argument, as `anm continue b.h5 --point K --free F`
    run = subprocess.run([sys.executable, "-m", "anm", "continue", str(b), "--point", "2",
                          "--free", "F", "--to", "0.3", "--no-progress", "--no-plot"],
                         capture_output=True, text=True, cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    assert "the fold at omega = 1.100155036 continued in F: reached F = 0.3" in run.stdout
    assert (tmp_path / "d_point2_F.h5").exists()
    run = subprocess.run([sys.executable, "-m", "anm", "plot", str(tmp_path / "c.h5")],
                         capture_output=True, text=True)
    assert run.returncode == 0 and "wrote" in run.stdout


@pytest.mark.parametrize("argv, says", [
    (["--point", "1", "--free", "F"], "--free P and --to VALUE go together"),
    (["--point", "1", "--free", "eta", "--to", "1"], "'eta' is not a parameter"),
    (["--point", "1", "--free", "omega", "--to", "1"], "must differ from"),
])
def test_cli_refuses_bad_fold_curve_requests(duffing, tmp_path, argv, says):
    b = tmp_path / "d.h5"
    duffing.save(b)
    run = subprocess.run([sys.executable, "-m", "anm", "continue", "--from", str(b), *argv,
                          "--no-progress", "--no-plot"], capture_output=True, text=True,
                         cwd=tmp_path)
    assert run.returncode == 2
    assert says in run.stderr


def test_a_fold_curve_starts_only_at_a_fold(duffing):
    point = dict(kind="branch_point", U=duffing.points[3], step=3, s=duffing.s[3],
                 param=duffing.param[3])
    with pytest.raises(InputError, match="starts at a fold"):
        fold_curve(duffing, point, "F", end=0.3)


def test_the_cusp_matches_the_shooting_cusp(duffing, through_cusp):
    ref = S.duffing_cusp(ZETA, GAMMA)
    p = through_cusp.cusps[0]
    assert p.lam == pytest.approx(ref["omega"], abs=1e-8)
    assert p.mu == pytest.approx(ref["F"], abs=1e-8)
    # to the series' accuracy: a tighter tolerance locates it closer (measured 4e-12)
    tight = fold_curve(duffing, duffing.folds()[0], "F", end=0.1, tolerance=1e-10).cusps[0]
    assert tight.lam == pytest.approx(ref["omega"], abs=1e-10)
    assert tight.mu == pytest.approx(ref["F"], abs=1e-10)


def _mathieu_det(eps, zeta=0.02):
    """det(M + I) of the linear Mathieu equation x'' + 2 zeta x' + (1 + eps cos wt) x = 0 at
    frequency w: zero at its period doublings (the trivial solution's tongue boundary)."""
    from scipy.integrate import solve_ivp

    def det(w):
        def f(t, z):
            k = 1 + eps * np.cos(w * t)
            return [z[1], -2 * zeta * z[1] - k * z[0], z[3], -2 * zeta * z[3] - k * z[2]]
        z = solve_ivp(f, (0, 2 * np.pi / w), [1, 0, 0, 1], method="DOP853", rtol=1e-12,
                      atol=1e-13).y[:, -1]
        return np.linalg.det(np.array([[z[0], z[2]], [z[1], z[3]]]) + np.eye(2))
    return det


@pytest.fixture(scope="module")
def mathieu_duffing():
    """The Mathieu-Duffing oscillator's trivial branch and its two period doublings."""
    s = anm.System(name="md", parameters={"zeta": 0.02, "eps": 0.3, "gamma": 0.5,
                                          "omega": 1.5},
                   equations={"x": "x'' = -2*zeta*x' - (1 + eps*cos(omega*t))*x - gamma*x**3"},
                   harmonics=8, continuation={"parameter": "omega", "start": 1.5, "end": 2.5})
    b = anm.continuation(s)
    return b, [r for r in b.special_points() if r["kind"] == "period_doubling"]


def test_period_doubling_curve_is_the_mathieu_tongue(mathieu_duffing):
    from scipy.optimize import brentq

    b, pd = mathieu_duffing
    assert len(pd) == 2
    # from the first period doubling down the tongue's edge, round its tip, up to the second
    c = fold_curve(b, pd[0], "eps", end=0.01)
    assert c.kind == "period_doubling" and c.status == "start"
    assert c.lam[-1] == pytest.approx(pd[1]["param"], abs=1e-9)
    tip = c.limit_points()
    assert len(tip) == 1 and not tip[0].cusp
    for eps in (0.1, 0.2):
        det = _mathieu_det(eps)
        got = sorted(c.at(eps))
        ref = [brentq(det, got[0] - 0.02, got[0] + 0.02, xtol=1e-13),
               brentq(det, got[1] - 0.02, got[1] + 0.02, xtol=1e-13)]
        assert got == pytest.approx(ref, abs=1e-7)
    # the tip: at its omega, below it the trivial solution is stable (det(M + I) > 0), above it
    # inside the tongue (a multiplier below -1)
    assert _mathieu_det(tip[0].mu * (1 - 1e-3))(tip[0].lam) > 0
    assert _mathieu_det(tip[0].mu * (1 + 1e-3))(tip[0].lam) < 0


def test_neimark_sacker_curve_of_the_forced_van_der_pol_against_shooting():
    from scipy.optimize import brentq

    mu = 0.2
    s = anm.System(name="fvdp", parameters={"mu": mu, "F": 0.3, "omega": 0.7},
                   equations={"x": "x'' = mu*(1 - x**2)*x' - x + F*cos(omega*t)"},
                   harmonics=15, initial_guess={"x": {"c1": 2.0}},
                   continuation={"parameter": "omega", "start": 0.7, "end": 1.3})
    b = anm.continuation(s)
    ns = [p for p in b.special_points() if p["kind"] == "neimark_sacker"]
    assert len(ns) == 2
    up = fold_curve(b, ns[0], "F", end=0.45)
    down = fold_curve(b, ns[0], "F", end=0.1)
    assert up.kind == "neimark_sacker" and up.status == "end"
    # towards smaller forcing the multipliers' angle closes to 0: the curve ends at the 1:1
    # resonance (a double multiplier 1), where omega and F both turn
    assert down.status == "resonance" and "1:1" in down.message
    nu = down.branch.coefficients("null_nu")[-1, 0]
    assert nu == pytest.approx(down.lam[-1], rel=1e-8)

    def shooting_ns(F, w0):
        """omega where the largest multiplier's modulus is 1 (shooting of the natural
        equation), near w0; the orbit's first guess from the curve's point."""
        U = (up if F > 0.3 else down).branch.at(F)[0]

        def excess(w):
            rhs = lambda t, y: [y[1], mu * (1 - y[0] ** 2) * y[1] - y[0] + F * np.cos(w * t)]  # noqa: E731
            _, info = S.periodic_orbit(rhs, start, 2 * np.pi / w)
            return np.max(np.abs(info["multipliers"])) - 1

        X, V = up.branch.coefficients("x", U), up.branch.coefficients("x_dot", U)
        start = np.array([X[0] + X[1::2].sum(), V[0] + V[1::2].sum()])
        return brentq(excess, w0 - 2e-3, w0 + 2e-3, xtol=1e-11)

    for curve, F in ((down, 0.23), (down, 0.27), (up, 0.4)):
        got = curve.at(F)
        assert len(got) == 1
        assert got[0] == pytest.approx(shooting_ns(F, got[0]), abs=1e-8)


def test_a_curve_file_exports_to_csv(through_cusp, tmp_path):
    from anm.export import export_csv, read_csv
    from anm.twoparam import save_curve

    save_curve(through_cusp, tmp_path / "c.h5")
    out, rows, _ = export_csv(tmp_path / "c.h5")
    table = read_csv(out)
    assert rows == len(through_cusp.branch)
    assert np.allclose([float(v) for v in table["F [-]"]], through_cusp.mu)
    assert np.allclose([float(v) for v in table["omega [-]"]], through_cusp.lam)


def test_bogdanov_takens_where_the_fold_and_neimark_sacker_curves_meet():
    # the forced van der Pol: its Neimark-Sacker curve ends at the 1:1 resonance; the fold
    # curves through that point report it as a Bogdanov-Takens point (a second multiplier 1),
    # two different augmented systems meeting at one point
    def vdp(F):
        return anm.System(name="fvdp", parameters={"mu": 0.2, "F": F, "omega": 0.7},
                          equations={"x": "x'' = mu*(1 - x**2)*x' - x + F*cos(omega*t)"},
                          harmonics=15, initial_guess={"x": {"c1": 2.0}},
                          continuation={"parameter": "omega", "start": 0.7, "end": 1.3})
    b = anm.continuation(vdp(0.3))
    ns = [p for p in b.special_points() if p["kind"] == "neimark_sacker"][0]
    end = fold_curve(b, ns, "F", end=0.1)
    assert end.status == "resonance"
    low = anm.continuation(vdp(0.18))
    fold = [f for f in low.folds() if abs(f["param"] - 0.957) < 0.01][0]
    curve = fold_curve(low, fold, "F", end=0.3)
    bt = curve.crossings()
    assert [p.meets for p in bt] == ["fold"] and bt[0].name.startswith("Bogdanov-Takens")
    assert bt[0].lam == pytest.approx(end.lam[-1], abs=1e-8)
    assert bt[0].mu == pytest.approx(end.mu[-1], abs=1e-8)
    assert np.allclose(bt[0].multipliers, 1, atol=1e-4)      # a double 1 (split as sqrt)
    # and both where shooting puts the double multiplier 1 (det(M - I) = 0, tr M = 2)
    ref = S.vdp_double_one(0.2, 0.95, 0.19)
    assert bt[0].lam == pytest.approx(ref["omega"], abs=1e-9)
    assert bt[0].mu == pytest.approx(ref["F"], abs=1e-9)
    assert end.lam[-1] == pytest.approx(ref["omega"], abs=1e-8)
    assert end.mu[-1] == pytest.approx(ref["F"], abs=1e-8)
    # the Duffing's fold curves meet nothing (its second multiplier stays inside the circle)
    duffing = anm.continuation(anm.load_system(ROOT / "systems" / "duffing.yaml"))
    assert fold_curve(duffing, duffing.folds()[0], "F", end=0.1).crossings() == []


def test_period_doubling_curve_of_the_twin_well_duffing_against_shooting():
    # a period doubling of a non-trivial orbit (the twin-well Duffing, one well), continued in
    # omega: the orbit stays on period 1 (its odd harmonics of the doubled balance zero), and
    # the forcing where shooting finds a multiplier -1 agrees
    from scipy.optimize import brentq

    d = 0.25
    s = anm.System(name="twinwell", parameters={"d": d, "F": 0.1, "omega": 1.0},
                   equations={"x": "x'' = -d*x' + x - x**3 + F*cos(omega*t)"}, harmonics=20,
                   initial_guess={"x": {"c0": 1.0}},
                   continuation={"parameter": "F", "start": 0.1, "end": 0.45})
    b = anm.continuation(s, stability=True)
    pd = [p for p in b.special if str(p.kind) == "period_doubling"]
    assert len(pd) == 1
    c = fold_curve(b, pd[0], "omega", end=1.3)
    assert c.status == "end"
    X = c.branch.coefficients("x")
    assert np.max(np.abs(X[:, 1::4])) == 0.0 and np.max(np.abs(X[:, 3::4])) > 0.1
    for w in (1.1, 1.25):
        got = c.at(w)
        assert len(got) == 1
        U = c.branch.at(w)[0]
        Xw, Vw = c.branch.coefficients("x", U), c.branch.coefficients("x_dot", U)
        # period 1 from the doubled balance: x(0) = sum of the cosines
        start = np.array([Xw[0] + Xw[1::2].sum(), Vw[0] + Vw[1::2].sum()])

        def det_plus(F, w=w):
            rhs = lambda t, y: [y[1], -d * y[1] + y[0] - y[0] ** 3 + F * np.cos(w * t)]  # noqa: E731
            _, info = S.periodic_orbit(rhs, start, 2 * np.pi / w)
            return np.linalg.det(info["monodromy"] + np.eye(2))

        ref = brentq(det_plus, got[0] - 2e-3, got[0] + 2e-3, xtol=1e-12)
        assert got[0] == pytest.approx(ref, abs=1e-7)


def test_a_curve_leaving_the_first_parameters_range_says_so(duffing):
    c = fold_curve(duffing, duffing.folds()[0], "F", end=0.6, range_=(0.5, 1.2))
    assert c.status == "left_range" and c.status.success
    assert "the fold's omega reached" in c.message and "the end of its range [0.5, 1.2]" in c.message
    # the last step is cut on the bound
    assert c.lam[-1] == pytest.approx(1.2, abs=1e-12)
    assert c.at(0.3) == [] and c.mu[-1] < 0.3           # (the fold reaches 1.213 at F = 0.3)


def test_a_period_doubling_curve_read_back_has_the_same_multipliers(mathieu_duffing, tmp_path):
    from anm.twoparam import save_curve

    b, pd = mathieu_duffing
    c = fold_curve(b, pd[0], "eps", end=0.5)
    save_curve(c, tmp_path / "pd.h5")
    back = anm.load(tmp_path / "pd.h5")
    assert back.kind == "period_doubling" and back.system.period == 1
    for U in c.branch.points:
        m = c.multipliers(U)
        assert np.min(np.abs(m + 1)) < 1e-7            # its own -1 (period 1, not squared)
        assert np.allclose(back.multipliers(U), m, atol=1e-10)


def test_refused_augmentations_say_why(duffing):
    from anm.twoparam import start_vector
    from anm.hbm import HarmonicBalance
    from anm.problem import PeriodicProblem

    s = duffing.system
    # an unknown whose copy would clash with the norm's auxiliary
    clash = s.replace(equations={"x": "x' = v", "v": "v' = -2*zeta*v - x - gamma*x*norm "
                                 "+ F*cos(omega*t)", "norm": "0 = norm - x*x"})
    with pytest.raises(InputError, match="repeat a name"):
        fold_system(build(clash, "F", constant="omega"), "omega")
    # lambda (here gamma) multiplying a product: the recast with it as an unknown differs
    g = s.replace(continuation={**s.continuation.to_dict(), "parameter": "gamma",
                                "start": 0.1, "end": 0.2})
    qs = fold_system(build(g, "F", constant="gamma"), "gamma")
    problem = PeriodicProblem(g, HarmonicBalance.build(qs, 7), "F")
    names = ("x", "v", "r", "aux_r_x")
    U = np.zeros(len(names) * 15 + 1)
    with pytest.raises(InputError, match="gamma multiplies a product"):
        start_vector(names, U, {"null_": U[:-1]}, problem, "gamma", 0.18)
    # an autonomous system
    vdp = anm.load_system(ROOT / "systems" / "vanderpol.yaml")
    fake = type("B", (), {"system": vdp, "parameter": "mu"})()
    with pytest.raises(InputError, match="autonomous"):
        fold_curve(fake, {"kind": "fold"}, "omega", end=1.0)


def test_a_train_curve_from_the_cli_in_rpm_and_newton_metres(tmp_path):
    from anm.gears.model import parameter_label

    assert parameter_label("T_g2") == "mean torque on g2 [N m]" and parameter_label("x") is None
    run = subprocess.run([sys.executable, "-m", "anm", "continue",
                          str(ROOT / "systems" / "trains" / "table1_pair.yaml"), "-o", "t.h5",
                          "--no-progress", "--no-plot", "--no-stability", "--no-estimate"],
                         capture_output=True, text=True, cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    run = subprocess.run([sys.executable, "-m", "anm", "continue", "t.h5", "--point", "3",
                          "--free", "T_g2", "--to", "220", "--no-progress", "--no-stability"],
                         capture_output=True, text=True, cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    assert "the fold at 8932.935 rpm (omega = 0.85533" in run.stdout
    assert "reached T_g2 = 220" in run.stdout and " rpm .. " in run.stdout
    assert (tmp_path / "t_point3_T_g2.png").exists()


def test_a_curve_file_of_an_unknown_kind_is_refused(through_cusp, tmp_path):
    import h5py

    from anm.twoparam import save_curve

    save_curve(through_cusp, tmp_path / "c.h5")
    with h5py.File(tmp_path / "c.h5", "a") as f:
        f.attrs["two_parameter"] = "hopf"
    with pytest.raises(InputError, match="damaged curve file.*'hopf'"):
        anm.load(tmp_path / "c.h5")
