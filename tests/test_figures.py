"""Every public plot function drawn with small data and checked against the figure rules
(tests/figure_rules.py: axis labels with units, titles that say what is shown, legends of at
least 8 pt without repeated entries); step markers only on request; the rattle-index axis
logarithmic with plain tick labels.  The branch is a stored one (no continuation runs)."""

import ast
import inspect
from pathlib import Path

import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import anm  # noqa: E402
from anm import plot  # noqa: E402
from anm.gears import ellipse  # noqa: E402
from anm.gears.rattle import RattleIndex  # noqa: E402
from conftest import ROOT  # noqa: E402
from figure_rules import problems  # noqa: E402

DATA = ROOT / "tests" / "data"

#: the drawing functions of anm.plot (each rendered below) and its helpers that draw no figure
DRAWING = {"branch_diagram", "multipliers_plot", "simulation_plot", "rattle_plot",
           "rattle_threshold_plot", "overlay_simulation", "rattle_axis", "sweep_plot",
           "ramp_plot", "order_map", "waterfall", "spectrum_plot", "physical_diagram",
           "fold_curve_plot", "torus_plot"}
HELPERS = {"check_arguments", "check_overlay", "legend", "figure_legend", "quantity",
           "speed_axis", "train_units"}
#: plot functions outside anm.plot (a public function that imports matplotlib or is named
#: *_plot), each rendered below
ELSEWHERE = {"anm/gears/ellipse.py": {"parametric_study"},
             "anm/gears/campbell.py": {"campbell_plot", "mode_shapes_plot"},
             "anm/gears/dynamic.py": {"dynamic_factor_plot"}}


@pytest.fixture(scope="module")
def branch():
    return anm.load(DATA / "duffing_format1_stability.h5")


@pytest.fixture(autouse=True)
def _close():
    yield
    plt.close("all")


def sweep(kind, values, peaks):
    return {"kind": kind, "variables": ["x"], "parameter": "omega", "system_name": "duffing",
            "points/value": np.asarray(values), "points/peak/x": np.asarray(peaks)}


def ramp():
    p = np.linspace(0.5, 1.5, 40)
    return {"kind": "ramp", "variables": ["x"], "parameter": "omega", "system_name": "duffing",
            "order_param": p, "orders/order_1/x": 1 / (1 + (p - 1) ** 2),
            "orders/order_3/x": 0.1 / (1 + (3 * p - 1) ** 2)}


def rattle_index(t, ri):
    z = {k: np.zeros_like(t) for k in ri}
    rms = {k: float(np.sqrt(np.mean(v ** 2))) for k, v in ri.items()}
    return RattleIndex(t=t, ri=ri, inertial=z, drive=z, threshold={k: 0.0 for k in ri}, rms=rms,
                       db={k: 20 * np.log10(v) for k, v in rms.items()})


def ok(fig):
    found = problems(fig)
    assert found == [], found


def test_every_plot_function_is_covered():
    public = {n for n, f in inspect.getmembers(plot, inspect.isfunction)
              if f.__module__ == "anm.plot" and not n.startswith("_")}
    assert public == DRAWING | HELPERS, "a new plot function: render it in tests/test_figures.py"
    # a public function outside anm.plot that imports matplotlib draws a figure: render it here
    for path in sorted((ROOT / "anm").rglob("*.py")):
        rel = path.relative_to(ROOT).as_posix()
        if rel == "anm/plot.py":
            continue
        tree = ast.parse(path.read_text())
        drawing = {f.name for f in tree.body if isinstance(f, ast.FunctionDef)
                   and not f.name.startswith("_")
                   and (f.name.endswith("_plot")
                        or any(isinstance(n, (ast.Import, ast.ImportFrom))
                               and any("matplotlib" in (a.name or "") for a in n.names)
                               | ("matplotlib" in (getattr(n, "module", "") or ""))
                               for n in ast.walk(f)))}
        assert drawing == ELSEWHERE.get(rel, set()), rel


def test_branch_diagram(branch):
    ax = plot.branch_diagram(branch, "x")
    ok(ax.figure)
    assert ax.get_xlabel() == "omega [-]" and ax.get_ylabel() == "max |x(t)| [-]"
    assert ax.get_title() == "duffing: max |x(t)| against omega (harmonic balance, H = 7)"
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels == ["ANM branch, stable", "ANM branch, unstable", "fold"]
    # no step markers by default: the only marked line is the folds'
    marked = [ln for ln in ax.get_lines() if ln.get_marker() not in ("None", None, "")]
    assert [ln.get_label() for ln in marked] == ["fold"]


def test_branch_diagram_markers_on_request(branch):
    ax = plot.branch_diagram(branch, "x", markers=True)
    ok(ax.figure)
    steps = [ln for ln in ax.get_lines() if ln.get_label() == "ANM branch: step ends"]
    assert len(steps) == 1 and len(steps[0].get_xdata()) == len(branch)
    np.testing.assert_array_equal(steps[0].get_xdata(), branch.param)


def test_branch_diagram_in_physical_units_and_overlays(branch):
    up = sweep("sweep-up", [0.6, 0.9, 1.2], [0.3, 1.0, 0.4])
    down = sweep("sweep-down", [1.2, 0.9, 0.6], [0.4, 0.9, 0.3])
    ax = plot.branch_diagram(branch, "x", measure="rms", x=lambda w: 60 * w, yscale=1e3,
                             xlabel="shaft speed [rpm]", ylabel="RMS x [mm]", overlays=[up, down])
    ok(ax.figure)
    assert ax.get_title() == "duffing: RMS x against shaft speed (harmonic balance, H = 7)"
    assert "RK4 run-up" in [t.get_text() for t in ax.get_legend().get_texts()]


def test_two_branches_on_one_axes_keep_one_entry_per_label(branch):
    ax = plot.branch_diagram(branch, "x")
    ax.set_title("two branches")
    plot.branch_diagram(branch, "x", ax=ax)                       # the same labels again
    plot.branch_diagram(branch, "x", ax=ax, label="second", color="C1")
    ok(ax.figure)
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert len(labels) == len(set(labels)) and "second, stable" in labels
    assert ax.get_title() == "two branches"                      # a title already set is kept


def test_legend_helper_dedupes_and_keeps_8_pt():
    fig, ax = plt.subplots()
    for _ in range(3):
        ax.plot([0, 1], [0, 1], label="ANM")
    leg = plot.legend(ax, fontsize=6)
    assert [t.get_text() for t in leg.get_texts()] == ["ANM"]
    assert leg.get_texts()[0].get_fontsize() == 8
    fig2, ax2 = plt.subplots()
    assert plot.legend(ax2) is None


def test_multipliers_plot(branch):
    ax = plot.multipliers_plot(branch)
    ok(ax.figure)
    assert ax.get_xlabel() == "Re(multiplier) [-]"


@pytest.mark.parametrize("sims", [[sweep("sweep-up", [0.6, 1.0], [0.3, 1.0])],
                                  [sweep("sweep-up", [0.6, 1.0], [0.3, 1.0]),
                                   sweep("sweep-down", [1.0, 0.6], [0.9, 0.3])],
                                  [ramp()]], ids=["sweep", "both", "ramp"])
def test_simulation_plot(sims):
    ax = None
    for sim in sims:
        ax = plot.simulation_plot(sim, ax=ax)
    ok(ax.figure)


def test_rattle_plot_log_axis_with_plain_ticks():
    t = np.linspace(0, 0.1, 2001)
    ri = {"g1_g2": 0.5 + 0.3 * np.sin(200 * t) + 80 * (np.abs(np.sin(60 * t)) > 0.999),
          "g2_g3": np.where(t > 0.05, 2.0, 0.2)}
    te = {k: 50e-6 * np.sin(300 * t) for k in ri}
    fig = plot.rattle_plot(rattle_index(t, ri), te, {k: 115e-6 for k in ri}, t_from=0.01)
    ok(fig)
    ri_axes = [ax for ax in fig.axes if ax.get_ylabel().startswith("RI")]
    assert len(ri_axes) == 2
    for ax in ri_axes:
        fig.canvas.draw()
        assert ax.get_yscale() == "log"
        ticks = [t.get_text() for t in ax.get_yticklabels() if t.get_text()]
        assert "1" in ticks and not any("-" in t or "10^" in t or "$" in t for t in ticks), ticks
        assert ax.get_ylim()[0] > 0


def test_rattle_threshold_plot_shows_the_removed_peaks():
    t = np.linspace(0, 0.1, 1001)
    raw = 0.4 + 0.2 * np.sin(100 * t)
    raw[[100, 400, 700]] = [30.0, 50.0, 5.0]             # spurious peaks: |F_D| near zero
    kept = raw.copy()
    kept[[100, 400, 700]] = 0.0
    kept[900] = 0.0                                      # removed, but below 1: not marked
    fig = plot.rattle_threshold_plot(rattle_index(t, {"g1_g2": raw}),
                                     rattle_index(t, {"g1_g2": kept}))
    ok(fig)
    ax = fig.axes[0]
    removed = next(ln for ln in ax.get_lines() if ln.get_label().startswith("removed"))
    np.testing.assert_array_equal(removed.get_xdata(), t[[100, 400, 700]])
    # the two curves are told apart: grey behind, colour in front
    raw_line, kept_line = ax.get_lines()[:2]
    assert raw_line.get_color() != kept_line.get_color()
    assert raw_line.get_zorder() <= kept_line.get_zorder()


def test_ellipse_parametric_study(tmp_path):
    fig = ellipse.parametric_study()
    ok(fig)


def test_figure_rules_catch_what_they_should():
    fig, (a, b) = plt.subplots(1, 2)
    a.plot([0, 1], [0, 1], label="ANM")
    a.plot([0, 1], [1, 0], label="ANM")
    a.legend(fontsize=6)
    a.set_xlabel("omega")
    a.set_title("table1_pair: H = 16, 193 ANM steps")
    b.plot([0, 1], [0, 1])
    found = " | ".join(problems(fig))
    for words in ("legend entries repeated", "6 pt", "x label 'omega' has no unit",
                  "an axes has no y label", "neither a suptitle", "says how it was computed"):
        assert words in found, (words, found)


def test_cli_markers_on_request(tmp_path, monkeypatch):
    from anm import cli

    seen = []
    real = plot.branch_diagram
    monkeypatch.setattr(plot, "branch_diagram", lambda *a, **k: seen.append(k) or real(*a, **k))
    src = DATA / "duffing_format1_stability.h5"
    assert cli.main(["plot", str(src), "-o", str(tmp_path / "a.png")]) == 0
    assert cli.main(["plot", str(src), "-o", str(tmp_path / "b.png"), "--markers"]) == 0
    assert [k["markers"] for k in seen] == [False, True]
    assert Path(tmp_path / "b.png").stat().st_size > 0


# --- the figures of anm simulate, the units and the NVH views (small data) -------------------

def test_sweep_plot_over_the_branch_with_jumps(branch):
    from anm.timeint import Jump

    up = sweep("sweep-up", [0.6, 0.9, 1.05, 1.2], [0.3, 1.0, 1.5, 0.4])
    down = sweep("sweep-down", [1.2, 1.05, 0.9, 0.6], [0.4, 0.5, 0.9, 0.3])
    jump = Jump("up", 1.05, 1.2, 1.5, 0.4, 5.0, 5.0)
    ax = plot.sweep_plot([up, down], branch=branch, jumps=[jump])           # default labels
    ok(ax.figure)


def test_ramp_plot_order_map_waterfall():
    from anm.timeint import OrderSpectra, Ramp

    p = np.linspace(0.5, 1.5, 30)
    r = Ramp("omega", ("x",), p, p[:, None], p, p, p,
             {1: {"x": 1 / (1 + (p - 1) ** 2)}, 2: {"x": 0.1 * p}})
    ok(plot.ramp_plot(r, "x").figure)
    orders = np.arange(0, 4.01, 0.25)
    amp = np.abs(np.sin(np.outer(p, orders))) + 1e-3
    spectra = OrderSpectra("x", p, orders, amp, 4)
    ok(plot.order_map(spectra).figure)
    ok(plot.waterfall(spectra, xlabel="shaft speed [rpm]", unit="um").figure)


def test_spectrum_plot():
    from anm.timeint import Spectrum

    k = np.arange(1, 6)
    s = [Spectrum(v, k, {"x": 1.0 / k ** v, "v": 0.5 / k}, {"x": 0.1, "v": 0.0},
                  {"x": "um", "v": "m/s"}, label=f"{v} rpm") for v in (1, 2)]
    ok(plot.spectrum_plot(s, order_of="mesh"))


def test_physical_diagram_of_a_dimensionless_branch(branch):
    ok(plot.physical_diagram(branch).figure)


def test_campbell_and_mode_shapes():
    from anm import gears

    c = gears.campbell(gears.load_train(anm.systems_path("trains/table1_pair.yaml")))
    ok(gears.campbell_plot(c).figure)
    fig = gears.mode_shapes_plot(c)
    ok(getattr(fig, "figure", fig))


def test_dynamic_factor_plot():
    from anm.gears.dynamic import DynamicFactor, dynamic_factor_plot

    rpm = np.linspace(1000, 9000, 40)
    kv = 1 + 0.5 / (1 + ((rpm - 6000) / 500) ** 2)
    df = DynamicFactor("table1_pair", "g1", np.arange(40.0), rpm, {"g1_g2": kv},
                       {"g1_g2": 1000 * kv}, {"g1_g2": np.full(40, 1000.0)}, None, [])
    ok(dynamic_factor_plot(df).figure)


def test_titles_give_the_primaries_harmonics(branch):
    # with auxiliaries of more harmonics than the primaries, the layout's H is theirs: the
    # title gives the system's harmonics
    import copy

    b = copy.copy(branch)
    b.harmonics = 3
    assert plot.branch_diagram(b, "x").get_title().endswith("(harmonic balance, H = 3)")
    assert plot.physical_diagram(b).get_title().endswith("(ANM, H = 3)")


def test_fold_curve_plot(branch):
    from anm.twoparam import fold_curve

    curve = fold_curve(branch, branch.folds()[0], "F", end=0.1)     # through its cusp
    assert curve.cusps
    ax = plot.fold_curve_plot(curve, crossings=curve.crossings())
    ok(ax.figure)
    labels = ax.get_legend_handles_labels()[1]
    assert "cusp" in labels and "multiple solutions (jumps)" in labels


def test_torus_plot():
    system = anm.load_system(ROOT / "systems" / "duffing_two_tone.yaml")
    b = anm.continuation(system, max_steps=2)
    fig = plot.torus_plot(b, -1)
    ok(fig)
    assert "quasi-periodic solution at omega" in fig._suptitle.get_text()
    with pytest.raises(ValueError, match="quasi-periodic"):
        plot.torus_plot(anm.load(DATA / "duffing_format1_stability.h5"))
