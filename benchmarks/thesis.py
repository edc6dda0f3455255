"""The thesis' numbers and figures that anm reproduces, beside ours: the tables of docs/thesis.md.

One function per row of docs/thesis.md; each computes our value from the bundled systems (a
variant, where a row needs one, is built here from the bundled file: the models' defaults are
not changed) and returns the row: the thesis' item, its value, ours, and the agreement or the
reason we differ.  Rows that share a computation (the Table 1 branch, the rattle records, the
pump's working points) share it through a cache.

    python benchmarks/thesis.py              # full size: prints the rows, writes docs/thesis.md
    python benchmarks/thesis.py --small      # the test's size (tests/test_thesis.py): prints only
    python benchmarks/thesis.py --only table4_rms_rattle_index --no-write

Full size took 23 min on 2 shared cores (the rattle records at the thesis' 1e-6 s step and the
pump's 16 working points by RK4 dominate); --small about 2 min (50 s of CPU), most of it the
pump's RK4 and branch compilations.  The numbers of
docs/thesis.md are those of the last full run.
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import functools
import re
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "thesis.md"
TRAINS = ROOT / "systems" / "trains"
PUMP = ROOT / "systems" / "pump" / "axial_piston_9.yaml"

#: Table 4 of the thesis: A [rad/s^2] -> (RMS RI_12, RMS RI_23)
TABLE4 = {1000: (12.70, 15.51), 2500: (13.00, 16.32), 5000: (15.09, 18.46)}
#: Table 9: delivery pressure [bar] -> shaft speeds [rpm]
TABLE9 = {100: (1200, 1600, 2200), 150: (1200, 1600, 2200), 200: (1200, 1600, 2200),
          250: (1200, 1600, 2200), 300: (1200, 1600), 350: (1200, 1600)}


@dataclasses.dataclass
class Row:
    """One row of the table: the thesis' item and value, ours, and the verdict."""

    item: str
    thesis: str
    ours: str
    verdict: str
    function: str = ""
    details: str = ""        # markdown appended under "Details" (hypothesis tables, scans)
    values: dict = dataclasses.field(default_factory=dict)   # the numbers behind `ours`


ROWS = []


def row(f):
    """Register a row function (called with small=True or False, returns a Row)."""
    ROWS.append(f)
    return f


# --------------------------------------------------------------------------------------------
# helpers


def _load(path):
    from anm.system import load_yaml

    data, _ = load_yaml(Path(path).read_text(), Path(path).name)
    return data


def _train(name, mutate=None):
    from anm import gears

    d = _load(TRAINS / f"{name}.yaml")
    if mutate:
        mutate(d)
    return gears.train_from_dict(d)


def _ac_rms(c):
    c = np.asarray(c)
    return float(np.sqrt(np.sum(c[1:] ** 2) / 2))


def _r(x, nd=0):
    """A number for the table."""
    if nd == 0:
        return f"{x:.0f}"
    return f"{x:.{nd}f}"


def _folds_rpm(m, b):
    """The folds' speeds [rpm] in the order the branch passes them."""
    return [int(round(float(m.rpm(f["param"])))) for f in b.folds()]


def _jump(folds):
    """The main jump: of the consecutive folds where the branch turns back (a fold, then the
    next one below it: a hysteresis loop), the widest pair, as (lower, upper); and the other
    folds, sorted."""
    pairs = [(folds[i + 1], folds[i]) for i in range(len(folds) - 1) if folds[i] > folds[i + 1]]
    if not pairs:
        return None, sorted(folds)
    lo, hi = max(pairs, key=lambda p: p[1] - p[0])
    return (lo, hi), sorted(f for f in folds if f not in (lo, hi))


# --------------------------------------------------------------------------------------------
# chapter 3: the Table 1 pair


@functools.lru_cache(maxsize=None)
def _table1_branch(level="torsional", mesh_key=None, harmonics=16):
    """ANM branch 1000-12000 rpm of the Table 1 pair (mesh fundamental) at `level`;
    `mesh_key`: a frozen description of a mesh-stiffness variant (see _mesh_variant)."""
    import anm
    from anm import gears

    def mutate(d):
        if mesh_key is not None:
            d["meshes"][0]["stiffness"] = _mesh_variant(mesh_key)
    m = gears.model(_train("table1_pair", mutate), level, harmonics=harmonics,
                    fundamental="mesh")
    return m, anm.continuation(m.system)


def _mesh_variant(key):
    kind, value = key
    if kind == "face_width":
        return {"iso6336": {"face_width": value}, "terms": 8}
    raise ValueError(key)


@row
def table1_design(small):
    """Table 1: the pair's data, what we add, and the linear natural frequency."""
    from anm import gears

    tr = _train("table1_pair")
    m = gears.model(tr)
    g = tr.gears["g1"]
    mesh = tr.meshes[0]
    meq = 1 / (g.base_radius ** 2 / g.inertia * 2)
    f = m.modes()["frequency"]
    fl = gears.model(tr, "lateral").modes()["frequency"]
    return Row(
        "Table 1 (ch. 3.4): gear pair data",
        "z = 50/50, m = 3 mm, 20 deg, J = 0.0015 kg m^2, m = 1.11 kg, k_b = 2e8 N/m, c_m = 950, "
        "c_b = 300 kg/s, k_t = 1000 N m/rad, c_t = 0.1; mesh stiffness from Melot et al. "
        "(not tabulated), backlash and load not given",
        f"the same values (systems/trains/table1_pair.yaml); chosen: ISO 6336 stiffness, face "
        f"width 20 mm (mean {mesh.mean:.3g} N/m), backlash {mesh.backlash * 1e6:.0f} um, "
        f"{tr.torques[0].mean:.0f} N m on gear 2; base radius {g.base_radius * 1e3:.2f} mm, "
        f"m_eq {meq:.4f} kg; torsional modes {f[-1]:.0f} Hz (mesh), "
        f"4-DOF modes {', '.join(f'{x:.0f}' for x in fl)} Hz",
        "same data; the stiffness, backlash and load are our choices (the thesis takes the "
        "stiffness from Melot et al. [79] and does not tabulate it)",
        values={"k_mean": mesh.mean, "f_torsional": float(f[-1])})


@row
def fig19_mesh_stiffness(small):
    """Fig. 19: the mesh stiffness and its eight-term Fourier series."""
    tr = _train("table1_pair")
    mesh = tr.meshes[0]
    phi = np.linspace(0, 2 * np.pi, 20000, endpoint=False)
    k8 = mesh.stiffness(phi)
    from anm.gears.spec import contact_ratio, iso6336_stiffness

    g1, g2 = tr.gears["g1"], tr.gears["g2"]
    eps = contact_ratio(g1, g2)
    iso = iso6336_stiffness(g1, g2, 0.020)
    return Row(
        "Fig. 19: mesh stiffness over a mesh period, eight-term Fourier series",
        "Melot et al.'s computed curve and its 8-term series (a plot; no values in the text)",
        f"ISO 6336-1 single/double contact wave (single pair {iso['single'] / 1e6:.1f} "
        f"N/um, 20 mm face width) truncated to 8 terms: mean "
        f"{mesh.mean / 1e6:.1f} N/um, range {k8.min() / 1e6:.1f}-{k8.max() / 1e6:.1f} N/um, "
        f"contact ratio {eps:.3f}",
        "differs by choice: the thesis' curve is not given numerically, so we take the ISO "
        "6336 estimate of the same gears; the series has the thesis' 8 terms",
        values={"k_min": float(k8.min()), "k_max": float(k8.max()), "eps": eps})


@row
def fig20_torsional_jump(small):
    """Fig. 20: the torsional pair's jump (folds) against the thesis' 4700-5800 rpm."""
    m, b = _table1_branch()
    folds = _folds_rpm(m, b)
    (lo, hi), other = _jump(folds)
    from anm.branch import synthesize
    from anm.stability import floquet

    um = m.L * 1e6
    _, U = b.dense(8)
    rms = np.array([_ac_rms(b.coefficients("d_g1_g2", u)) for u in U]) * um
    peak = float(rms.max())
    # the solutions halfway between the folds: which are stable, which lose contact
    mid = (lo + hi) // 2
    sols = []
    for u in b.at(float(m.omega(mid))):
        d = synthesize(b.coefficients("d_g1_g2", u), np.linspace(0, 2 * np.pi, 2048))
        sols.append((_ac_rms(b.coefficients("d_g1_g2", u)) * um, floquet(b, u).stable,
                     d.min() < 1.0))
    sol = ", ".join(f"{r:.1f} um {'stable' if st else 'unstable'}"
                    f"{' with contact loss' if lost else ''}" for r, st, lost in sorted(sols))
    f_mesh = m.modes()["frequency"][-1]
    return Row(
        "Fig. 20: RMS transmission error of the torsional pair, ANM and RK4",
        "contact kept up to 4700 rpm (first fold); contact loss 4800-5800 rpm; the stable "
        "vibro-impact branch lasts up to 5800 rpm",
        f"main jump between the folds at {lo} and {hi} rpm; at {mid} rpm the solutions are "
        f"{sol} (alternating RMS TE); a small loop at {'/'.join(map(str, other[:2]))} rpm "
        f"(twice the mesh frequency, {2 * 4500 * 50 / 60:.0f} Hz, below the {f_mesh:.0f} Hz "
        f"mesh mode)"
        f"{', a loop at ' + '/'.join(map(str, other[2:])) + ' rpm on the vibro-impact branch' if other[2:] else ''}"
        f"; largest alternating RMS TE {peak:.1f} um; H = 16 mesh harmonics",
        f"same shape, {lo / 4700:.2f}-{hi / 5800:.2f} times higher in speed: the thesis' mesh "
        f"stiffness (Melot et al.) is not given and ours (ISO 6336, 20 mm face width) is "
        f"stiffer; see the next row",
        values={"folds": folds, "jump": (lo, hi), "peak_rms_um": peak, "mid": sols})


@row
def fig20_face_width(small):
    """Fig. 20 with the thesis' stiffness unknown: the face width that comes closest."""
    widths = [0.009, 0.020] if small else [0.007, 0.008, 0.009, 0.010, 0.012, 0.015, 0.020]
    scan = {}
    for w in widths:
        m, b = _table1_branch(mesh_key=("face_width", w))
        scan[w] = (_jump(_folds_rpm(m, b))[0], m.train.meshes[0].mean)
    # the width whose upper fold is the thesis' 5800 rpm (bisection between scan points)
    best_hi = None
    if not small:
        lo_w, hi_w = 0.007, 0.009
        for _ in range(8):
            mid = round((lo_w + hi_w) / 2, 6)
            m, b = _table1_branch(mesh_key=("face_width", mid))
            j = _jump(_folds_rpm(m, b))[0]
            if j is None or j[1] < 5800:
                lo_w = mid
            else:
                hi_w = mid
            best_hi = (mid, j)
    # the width whose fold ratio lo/hi is the thesis' 4700/5800
    ratios = {w: j[0] / j[1] for w, (j, _) in scan.items() if j}
    w_ratio = min(ratios, key=lambda w: abs(ratios[w] - 4700 / 5800))
    # the load: the parametric excitation acts on the static deflection, so without back-flank
    # contact the response scales with the load; where the vibro-impact motion reaches the back
    # flank, the backlash against the deflection matters
    from anm.branch import synthesize

    def jump_at(width, T):
        import anm
        from anm import gears

        def mutate(d):
            d["meshes"][0]["stiffness"] = _mesh_variant(("face_width", width))
            d["torques"]["g2"]["mean"] = T
        mt = gears.model(_train("table1_pair", mutate), harmonics=16, fundamental="mesh")
        bt = anm.continuation(mt.system)
        dmin = min(synthesize(bt.coefficients("d_g1_g2", u), np.linspace(0, 2 * np.pi, 512)).min()
                   for u in bt.dense(4)[1])
        return _jump(_folds_rpm(mt, bt))[0], dmin
    loads = {}
    for width, Ts in ((0.009, (100.0,) if small else (50.0, 100.0, 200.0)),
                      (0.020, () if small else (50.0, 100.0, 200.0))):
        for T in Ts:
            loads[width, T] = jump_at(width, T)
    lines = ["| face width [mm] | mean stiffness [N/m] | folds of the jump [rpm] | lower / upper |",
             "|---|---|---|---|"]
    for w, (j, k) in sorted(scan.items()):
        lines.append(f"| {w * 1e3:g} | {k:.3g} | {j[0]}-{j[1]} | {j[0] / j[1]:.3f} |" if j else
                     f"| {w * 1e3:g} | {k:.3g} | no jump | - |")
    lines.append("| thesis | - | 4700-5800 | 0.810 |")
    lines += ["", "The load (the thesis gives none; ours is 200 N m):", "",
              "| face width [mm] | load [N m] | folds of the jump [rpm] | smallest TE on the "
              "branch [b/2] |", "|---|---|---|---|"]
    for (w, T), (j, dmin) in sorted(loads.items()):
        lines.append(f"| {w * 1e3:g} | {T:.0f} | {j[0]}-{j[1]} | {dmin:.2f} |")
    move9 = [abs(j[i] - scan[0.009][0][i]) / scan[0.009][0][i]
             for (w, _), (j, _) in loads.items() if w == 0.009 for i in (0, 1)]
    details = ("Face-width scan of the Table 1 pair (torsional, H = 16 mesh harmonics, 200 N m; "
               "`fig20_face_width`):\n\n" + "\n".join(lines) + "\n\nThe only excitation is "
               "the stiffness fluctuation acting on the static deflection, so while the teeth "
               "stay off the back flank (TE above -1 b/2) the response scales with the load and "
               f"the folds do not move (9 mm: by {max(move9):.1%} at most); where the "
               "vibro-impact motion reaches the back flank, the backlash against the static "
               "deflection matters, and the load moves the lower fold (20 mm).")
    j9 = scan[0.009][0]
    ours = f"9 mm: {j9[0]}-{j9[1]} rpm"
    if best_hi:
        ours += (f"; {best_hi[0] * 1e3:.2f} mm puts the upper fold at {best_hi[1][1]} rpm, the "
                 f"lower at {best_hi[1][0]} rpm")
    ours += (f"; the fold ratio {ratios[w_ratio]:.3f} (thesis 0.810) at {w_ratio * 1e3:g} mm, "
             f"folds {scan[w_ratio][0][0]}-{scan[w_ratio][0][1]} rpm")
    jr = scan[w_ratio][0]
    return Row(
        "Fig. 20 with the thesis' stiffness: face width (our free choice) against the jump",
        "4700-5800 rpm (mesh stiffness of Melot et al., values not given)",
        ours,
        "no face width matches both folds: a softer mesh lowers the jump and narrows it "
        "(Details)"
        + (f"; matching the upper fold leaves the lower {best_hi[1][0] - 4700} rpm high"
           if best_hi and best_hi[1] else "")
        + f"; matching the width leaves both x{jr[0] / 4700:.2f}/x{jr[1] / 5800:.2f} high. "
        "The load and backlash (not given) move the lower fold only where the teeth reach the "
        "back flank"
        + (f" (20 mm: {loads[0.020, 50.0][0][0]} rpm at 50 N m against "
           f"{loads[0.020, 200.0][0][0]} at 200 N m)" if (0.020, 50.0) in loads else "")
        + "; the remaining freedom is the stiffness' shape (fluctuation, contact ratio), "
        "which Melot et al. computed and the thesis does not give",
        details=details,
        values={"scan": {w: j for w, (j, _) in scan.items()}, "best_hi": best_hi,
                "w_ratio": w_ratio, "loads": loads})


def _rk4_state(m, b, U, o):
    """The state of ODE `o` at t = 0 on branch point U (to start RK4 on that solution)."""
    from anm.branch import synthesize

    return np.array([float(synthesize(b.coefficients(n, U), np.array([0.0]))[0])
                     for n in o.names])


def _anm_vs_rk4(level, rpms, small):
    """ANM (stable points) against RK4 steady states: relative difference of the alternating
    RMS of each signal; exact model where the teeth keep clear of contact loss, the smoothed
    equations (those the ANM solves) under impacts."""
    from anm import timeint as ti
    from anm.branch import synthesize
    from anm.stability import floquet

    m, b = _table1_branch(level)
    o_exact, o_smooth = m.ode(exact=True), m.ode(exact=False)
    names = ["d_g1_g2"] + ([f"u_{g}" for g in ("g1", "g2")] if level == "lateral" else [])
    out = []
    spp = 128 if small else 256
    for rpm in rpms:
        w = float(m.omega(rpm))
        for U in b.at(w):
            if not floquet(b, U).stable:
                continue
            d = synthesize(b.coefficients("d_g1_g2", U), np.linspace(0, 2 * np.pi, 2048))
            grazing = d.min() < 1.0 + 4 * m.train.smoothing
            o = o_smooth if grazing else o_exact
            s = ti.steady_state(o, w, _rk4_state(m, b, U, o), steps_per_period=spp, tol=1e-9,
                                peaks=False)
            errs = {}
            for n in names:
                ref = _ac_rms(s.coefficients[n])
                errs[n] = abs(_ac_rms(b.coefficients(n, U)) - ref) / ref
            out.append({"rpm": rpm, "form": "smoothed" if grazing else "exact",
                        "contact_lost": bool(d.min() < 1.0), "back_flank": bool(d.min() < -1.0),
                        "periodic": s.periodic, "err": errs})
    return out


@row
def fig21_time_signals(small):
    """Fig. 21: transmission error below, on and above the resonance, ANM against RK4."""
    rpms = (3000, 8000) if small else (3000, 8000, 11000)
    res = _anm_vs_rk4("torsional", rpms, small)
    worst = max(r["err"]["d_g1_g2"] for r in res)
    desc = "; ".join(f"{r['rpm']} rpm ({'impacts, ' if r['contact_lost'] else ''}"
                     f"{r['form']} RK4) {r['err']['d_g1_g2']:.1e}" for r in res)
    return Row(
        "Fig. 21: transmission error in time, ANM against RK4 (below, on the vibro-impact "
        "branch, above the resonance)",
        "the two methods agree (a plot)",
        f"relative difference of the alternating RMS, stable ANM points: {desc}",
        f"agrees (largest {worst:.1e}); the signals are drawn in notebooks/gear_pair.ipynb",
        values={"worst": worst, "points": res})


@row
def fig22_lateral_jump(small):
    """Fig. 22: the 4-DOF pair's jump."""
    m, b = _table1_branch("lateral")
    folds = _folds_rpm(m, b)
    (lo, hi), other = _jump(folds)
    mt, bt = _table1_branch()
    lo_t, hi_t = _jump(_folds_rpm(mt, bt))[0]
    return Row(
        "Fig. 22: RMS transmission error of the 4-DOF pair (eq. 34)",
        "a jump as for the torsional pair, higher in speed: stable vibro-impacts around "
        "6000-8000 rpm (torsional: 4800-5800)",
        f"folds at {', '.join(map(str, folds))} rpm: the main jump {lo}-{hi} rpm, "
        f"x{hi / hi_t:.2f} the torsional pair's upper fold (H = 16 mesh harmonics)",
        f"same behaviour: the bearings raise the mesh mode (4-DOF {m.modes()['frequency'][-1]:.0f}"
        f" Hz, torsional {mt.modes()['frequency'][-1]:.0f} Hz) and the jump with it, as in the "
        f"thesis (about x1.3); higher in speed for the reason of fig. 20 (our stiffer mesh)",
        values={"folds": folds, "jump": (lo, hi)})


@row
def figs23_25_lateral_signals(small):
    """Figs. 23-25: 4-DOF transmission error and bearing displacements, ANM against RK4."""
    rpms = (3000,) if small else (3000, 8000, 11000)
    res = _anm_vs_rk4("lateral", rpms, small)
    worst = {n: max(r["err"][n] for r in res) for n in res[0]["err"]}
    back = sorted({r["rpm"] for r in res if r["back_flank"]})
    desc = "; ".join(f"{r['rpm']} rpm: " + ", ".join(f"{n} {e:.1e}" for n, e in r["err"].items())
                     for r in res)
    return Row(
        "Figs. 23-25: 4-DOF transmission error and radial displacements x_1, x_2, ANM against "
        "RK4",
        "agreement at low and high speed; only single-sided impacts",
        f"relative difference of the alternating RMS: {desc}; the teeth reach the back flank "
        f"(d < -b/2) at: {', '.join(f'{r} rpm' for r in back) if back else 'none'}",
        f"agrees (largest {max(worst.values()):.1e})"
        + ("; single-sided impacts as in the thesis" if not back else
           "; where the thesis sees single-sided impacts only, ours also touch the back flank "
           f"at {', '.join(map(str, back))} rpm. The 4-DOF model (the thesis' eq. 34 and our "
           "lateral level) puts that contact on the drive line of action, which is right for "
           "the torsional dynamics, not for the bearing forces (end of ch. 3.4); our planar "
           "level has both lines"),
        values={"worst": worst, "points": res})


@row
def speed_ratio_rk4_anm(small):
    """Ch. 3.4: RK4 over ANM computing time (95:1 in the thesis) from RESULTS.md."""
    text = (ROOT / "benchmarks" / "RESULTS.md").read_text()
    sec = re.search(r"<!-- bench_anm_vs_rk4:start -->(.*?)<!-- bench_anm_vs_rk4:end -->", text,
                    re.S)
    line = next(ln for ln in sec.group(1).splitlines() if ln.startswith("| Table 1 pair, 4 DOF"))
    cells = [c.strip() for c in line.strip("|").split("|")]
    ratio = float(cells[-1])
    return Row(
        "Ch. 3.4: computing time, RK4 over ANM, 4-DOF pair at 400 shaft harmonics",
        "95:1 (AMESim RK4 against MANLAB)",
        f"{ratio:g}:1 (benchmarks/bench_anm_vs_rk4.py, RESULTS.md; 100 speeds, RK4 "
        f"{cells[7]} steps a period, RMS agreement {cells[10]})",
        "same order, not a like-for-like figure: our RK4 is compiled (JAX, about 0.1-0.6 us a "
        "step), the thesis' is AMESim's, and our ANM solves only the harmonic lattice (the "
        "multiples of 50 shaft harmonics)",
        function="benchmarks/bench_anm_vs_rk4.py (RESULTS.md, read by "
                 "benchmarks/thesis.py::speed_ratio_rk4_anm)",
        values={"ratio": ratio})


# --------------------------------------------------------------------------------------------
# chapter 4: rattle index


def _rattle_settings(small):
    # dt: the thesis' 1e-6 s; 5e-6 s stays within RK4's stability (beta k / m ~ 2e5 1/s)
    return {"dt": 5e-6 if small else 1e-6, "every": 2 if small else 1}


@functools.lru_cache(maxsize=None)
def _rattle(name, small, duration, change=None):
    """RK4 record of a chapter-4 train (a variant: `change`, a key of _RATTLE_VARIANTS) and its
    rattle index with and without the threshold; transmission errors in units of half the
    backlash."""
    from anm import gears
    from anm.gears import rattle

    mutate = _RATTLE_VARIANTS[change[0]](*change[1:]) if change else None
    m = gears.model(_train(name, mutate))
    s = _rattle_settings(small)
    o, t, Y = rattle.simulate(m, duration, dt=s["dt"], every=s["every"])
    ri = rattle.from_states(m, o, t, Y)
    raw = rattle.from_states(m, o, t, Y, threshold=0.0)
    # transmission errors from the state (G q, eqs. 3, 31), in units of half the backlash
    q = (m.S[:, None] * m.B) @ Y[:, [o.names.index(c) for c in m.reduced]].T
    te = {k: m.G[k][0] @ q / m.L for k in ri.ri}
    return m, ri, raw, te


def _amplitude(A):
    def mutate(d):
        d["links"][0]["motion"]["acceleration"] = A
    return mutate


def _loaded_pair():
    """Table 2 pair loaded as in ch. 4.3.2: the speed controller of eq. 60 (our k_c, c_c of
    the Table 5 file) and T_e2 = B sin(2 pi f_t t) after 0.3 s (B = 25 N m, 30 Hz, Table 2)."""
    def mutate(d):
        d["links"][0].pop("motion")
        d["links"][0].update(stiffness=2000.0, damping=2.0)
        d["torques"] = {"g2": {"amplitude": 25.0, "frequency": 30.0, "start": 0.3}}
    return mutate


def _drive(A, k_link):
    """The three-gear train at amplitude A with a drive link of stiffness k_link (damping in
    proportion to the file's 2 N m s/rad at 1e6 N m/rad)."""
    def mutate(d):
        d["links"][0]["motion"]["acceleration"] = A
        d["links"][0].update(stiffness=k_link, damping=2.0 * k_link / 1e6)
    return mutate


_RATTLE_VARIANTS = {"A": _amplitude, "loaded": _loaded_pair, "drive": _drive}


def _engagements(d):
    """Indices where the transmission error returns to the drive flank (d crosses 1 upward)."""
    return np.flatnonzero((d[:-1] < 1.0) & (d[1:] >= 1.0))


def _peaks_at(ri, t, idx, half=0.3e-3):
    dt = t[1] - t[0]
    w = max(1, int(round(half / dt)))
    return np.array([ri[max(i - w, 0):i + w + 1].max() for i in idx])


@row
def table2_fig28_single_pair(small):
    """Table 2 / fig. 28: the unloaded pair, full contact then rattle after 0.3 s."""
    m, ri, _, te = _rattle("table2_pair", small, 0.38 if small else 1.0)
    t, a, d = ri.t, ri.ri["g1_g2"], te["g1_g2"]
    before, after = (t > 0.1) & (t < 0.3), t > 0.35
    eng = _engagements(np.where(after, d, 2.0))
    pk = _peaks_at(a, t, eng)
    return Row(
        "Table 2 / fig. 28: unloaded pair, TE and RI without and with the speed fluctuation",
        "RI below 1 in full contact (t < 0.3 s); after, double-sided impacts and a periodic RI "
        "peak above 1 at each impact",
        f"before 0.3 s: min TE {d[before].min():.2f} b/2 (contact), max RI "
        f"{a[before].max():.3f}; after: {len(eng) / (t[after][-1] - 0.35) / 30:.1f} drive-flank "
        f"impacts per 30 Hz cycle, back flank reached (min TE {d[after].min():.2f} b/2), RI at "
        f"the impacts {np.median(pk):.0f} (median), 1 in free flight, RMS "
        f"{np.sqrt(np.mean(a[after] ** 2)):.2f}",
        "agrees",
        values={"max_before": float(a[before].max()), "median_peak": float(np.median(pk))})


def _table4(small):
    duration = 0.38 if small else 1.0
    out = {}
    for A in ((1000, 5000) if small else TABLE4):
        _, ri, _, te = _rattle("table3_three_gears", small, duration, ("A", A))
        out[A] = (ri, te)
    return out


@row
def figs29_30_three_gear_peaks(small):
    """Figs. 29-30: which RI sees which impact in the three-gear train."""
    _, ri, _, te = _rattle("table3_three_gears", small, 0.38 if small else 1.0, ("A", 1000))
    t = ri.t
    late = t > 0.35
    r12, r23 = ri.ri["g1_g2"], ri.ri["g2_g3"]
    d12, d23 = (np.where(late, te[k], 2.0) for k in ("g1_g2", "g2_g3"))
    e12, e23 = _engagements(d12), _engagements(d23)
    in23 = np.mean(te["g2_g3"][e12] > 1.0)
    in12 = np.mean(te["g1_g2"][e23] > 1.0)
    a = {"12@12": np.median(_peaks_at(r12, t, e12)), "23@12": np.median(_peaks_at(r23, t, e12)),
         "12@23": np.median(_peaks_at(r12, t, e23)), "23@23": np.median(_peaks_at(r23, t, e23))}
    return Row(
        "Figs. 29-30: three gears (Table 3), which RI peaks at which impact",
        "RI_12 peaks twice per engagement cycle, RI_23 once: the 1-2 impact (2-3 out of contact) "
        "is seen by RI_12 only; the 2-3 impact (1-2 in contact) by RI_23 and, lower, by RI_12",
        f"at the 1-2 impacts mesh 2-3 is in contact {in23:.0%} of the time, RI_12 "
        f"{a['12@12']:.0f}, RI_23 {a['23@12']:.2f} (free flight); at the 2-3 impacts mesh 1-2 "
        f"is in contact {in12:.0%} of the time, RI_23 {a['23@23']:.0f}, RI_12 {a['12@23']:.0f} "
        "(medians, A = 1000 rad/s^2)",
        "agrees",
        values=a)


def _table4_hypotheses(res):
    """Candidate readings of Table 4's 'root mean square value ... in a logarithmic scale',
    computed from our records over the excitation (t > 0.3 s)."""
    H = {
        "RMS of RI": lambda r: np.sqrt(np.mean(r ** 2)),
        "20 log10 (RMS of RI) [dB re RI = 1]": lambda r: 20 * np.log10(np.sqrt(np.mean(r ** 2))),
        "10 log10 (RMS of RI)": lambda r: 10 * np.log10(np.sqrt(np.mean(r ** 2))),
        "RMS of 20 log10 RI": lambda r: np.sqrt(np.mean((20 * np.log10(r[r > 0])) ** 2)),
        "RMS of RI over the record 0-1 s": None,
    }
    out = {}
    for name, f in H.items():
        vals = []
        for A in sorted(res):
            ri, _ = res[A]
            sel = ri.t > 0.3 if f is not None else ri.t >= 0
            g = f or (lambda r: np.sqrt(np.mean(r ** 2)))
            vals.append([g(ri.ri[k][sel]) for k in ("g1_g2", "g2_g3")])
        out[name] = np.array(vals)          # (A, mesh)
    return out


@row
def table4_rms_rattle_index(small):
    """Table 4: RMS of RI_12 and RI_23 for A = 1000, 2500, 5000 rad/s^2, with the readings of
    the thesis' definition tested against ours."""
    res = _table4(small)
    hyp = _table4_hypotheses(res)
    As = sorted(res)
    T = np.array([TABLE4[A] for A in As])
    lines = [f"| reading | RI_12 (A = {' / '.join(map(str, As))}) | RI_23 | growth "
             f"{As[0]} -> {As[-1]} (RI_12, RI_23) | RI_23 against RI_12 | fit to Table 4 |",
             "|---|---|---|---|---|---|"]
    fits = {}
    for name, v in hyp.items():
        log = "log" in name
        if log:
            growth = v[-1] - v[0]
            rel = v[:, 1] - v[:, 0]
            off = np.mean(T - v)                       # the best common offset [dB]
            resid = np.sqrt(np.mean((T - v - off) ** 2))
            fit = f"offset {off:+.2f}, residual {resid:.2f}"
            g = f"{growth[0]:+.2f} / {growth[1]:+.2f}"
            rl = " / ".join(f"{x:+.2f}" for x in rel)
        else:
            growth = v[-1] / v[0]
            rel = v[:, 1] / v[:, 0]
            sc = np.sum(T * v) / np.sum(v * v)         # the best common scale
            resid = np.sqrt(np.mean((T - sc * v) ** 2))
            fit = f"scale {sc:.2f}, residual {resid:.2f}"
            g = f"x{growth[0]:.2f} / x{growth[1]:.2f}"
            rl = " / ".join(f"x{x:.2f}" for x in rel)
        fits[name] = resid
        lines.append(f"| {name} | {' / '.join(f'{x:.2f}' for x in v[:, 0])} | "
                     f"{' / '.join(f'{x:.2f}' for x in v[:, 1])} | {g} | {rl} | {fit} |")
    lines.append(f"| thesis, Table 4 | {' / '.join(f'{x:.2f}' for x in T[:, 0])} | "
                 f"{' / '.join(f'{x:.2f}' for x in T[:, 1])} | x{T[-1, 0] / T[0, 0]:.2f} / "
                 f"x{T[-1, 1] / T[0, 1]:.2f} (or {T[-1, 0] - T[0, 0]:+.2f} / "
                 f"{T[-1, 1] - T[0, 1]:+.2f} dB) | "
                 f"{' / '.join(f'x{x:.2f}' for x in T[:, 1] / T[:, 0])} (or "
                 f"{' / '.join(f'{x:+.2f}' for x in T[:, 1] - T[:, 0])} dB) | - |")
    lin = hyp["RMS of RI"]
    db = hyp["20 log10 (RMS of RI) [dB re RI = 1]"]
    drive = {}
    if not small:          # how the acceleration is imposed: a softer and a stiffer drive link
        for k_link in (1e5, 1e7):
            for A in (1000, 5000):
                _, ri, _, _ = _rattle("table3_three_gears", small, 1.0, ("drive", A, k_link))
                sel = ri.t > 0.3
                drive[k_link, A] = [float(np.sqrt(np.mean(ri.ri[k][sel] ** 2)))
                                    for k in ("g1_g2", "g2_g3")]
        lines.append("")
        lines.append("The drive (the thesis imposes the acceleration on gear 1; we use a link "
                     "of 1e6 N m/rad to a moving motor) does not matter: RMS of RI_12 / RI_23 "
                     "over t > 0.3 s with a link of " + "; ".join(
                         f"{k:.0e} N m/rad at A = {A}: {v[0]:.2f} / {v[1]:.2f}"
                         for (k, A), v in drive.items()) + ".")
    details = ("Table 4 readings (`table4_rms_rattle_index`): our three-gear records (Table 3 "
               "train, RK4 of the exact model, dt = 1e-6 s, 1 s, the excitation from 0.3 s), "
               "each statistic over t > 0.3 s unless stated; 'fit' allows our model a common "
               "scale (linear readings) or offset (logarithmic readings) and gives the RMS "
               "residual left against Table 4.\n\n" + "\n".join(lines))
    return Row(
        "Table 4: RMS of RI_12 / RI_23 for A = 1000 / 2500 / 5000 rad/s^2 (three gears)",
        "12.70 / 13.00 / 15.09 and 15.51 / 16.32 / 18.46 (no unit; the text: 'the root mean "
        "square value of the rattle index expressed in a logarithmic scale', after Singh [10])",
        f"RMS over t > 0.3 s: {' / '.join(f'{x:.2f}' for x in lin[:, 0])} and "
        f"{' / '.join(f'{x:.2f}' for x in lin[:, 1])}; as 20 log10 RMS: "
        f"{' / '.join(f'{x:.1f}' for x in db[:, 0])} and "
        f"{' / '.join(f'{x:.1f}' for x in db[:, 1])} dB",
        f"same trend (RI_23 > RI_12, both grow with A), other values and growth: no reading "
        f"reproduces the thesis' weak growth (x{T[-1, 0] / T[0, 0]:.2f} from A = 1000 to 5000; "
        f"ours x{lin[-1, 0] / lin[0, 0]:.2f} in RMS, {db[-1, 0] - db[0, 0]:+.1f} dB). A plain RMS "
        f"fits the thesis' RI_23 / RI_12 ratio (x{np.mean(T[:, 1] / T[:, 0]):.2f}; ours "
        f"x{np.mean(lin[:, 1] / lin[:, 0]):.2f}) better than 20 log10 RMS, which would need "
        f"{np.mean(T[:, 1] - T[:, 0]):.1f} dB (ours {np.mean(db[:, 1] - db[:, 0]):.1f}); see "
        "Details. Neither the drive's stiffness (tested: no effect) nor the RMS window (tested) "
        "explains it; the thesis does not say over which time the RMS is taken",
        details=details,
        values={"rms": lin.tolist(), "db": db.tolist(), "fits": fits})


@row
def figs32_34_loaded_pair(small):
    """Figs. 32-34: the loaded pair (Table 2 + T_e2 of eq. 59 + the controller of eq. 60)."""
    m, ri, raw, te = _rattle("table2_pair", small, 0.38 if small else 1.0, ("loaded",))
    k = "g1_g2"
    t, d = ri.t, te[k]
    late = t > 0.35
    D = np.abs(raw.drive[k])
    small_d = late & (D < 0.05 * D.max())
    contact = np.abs(d) > 1.0               # on the drive or the back flank
    spurious = small_d & contact
    lost = late & ~contact
    eng = _engagements(np.where(late, np.abs(d), 2.0))          # impacts on either flank
    pk = _peaks_at(ri.ri[k], t, eng) if len(eng) else np.array([0.0])
    return Row(
        "Figs. 32-34: loaded pair (Table 2, T_e2 = 25 sin(2 pi 30 t) after 0.3 s, speed "
        "controller of eq. 60)",
        "eq. 50 gives a spurious peak where T_e2 = alpha J_2 theta_2' (denominator ~ 0) with "
        "the teeth in contact; eq. 62 removes it; a periodic peak above 1 at each impact",
        f"with the teeth in contact and |F_D| < 5 % of its maximum, eq. 50 reaches "
        f"{raw.ri[k][spurious].max() if spurious.any() else 0:.3g} (RI = 0 there with eq. 62); "
        f"inside the backlash {lost.mean() / late.mean():.0%} of the time after 0.35 s (RI "
        f"{np.median(ri.ri[k][lost]) if lost.any() else 0:.2f} there, median); "
        f"{len(eng)} impacts, RI at them {np.median(pk):.1f} (median), "
        f"{np.mean(pk > 1):.0%} above 1",
        "agrees; the controller gains (2000 N m/rad, 2 N m s/rad) are ours (not given)",
        function="benchmarks/thesis.py::figs32_34_loaded_pair (variant of table2_pair.yaml)",
        values={"spurious_max": float(raw.ri[k][spurious].max()) if spurious.any() else 0.0})


@row
def table5_fig35_threshold(small):
    """Table 5 / fig. 35: the 5 % authenticity threshold on the loaded four-gear train."""
    m, ri, raw, te = _rattle("table5_four_gears", small, 0.38 if small else 1.0)
    t = ri.t
    late = t > 0.35
    parts = []
    masked_loss = 0.0
    for k in ri.ri:
        D = np.abs(raw.drive[k])
        zero = late & (D < ri.threshold[k])
        lost = late & (np.abs(te[k]) < 1.0)
        ratio = raw.ri[k][zero].max() / raw.ri[k][late & ~zero].max() if zero.any() else 0
        parts.append(f"{k}: {zero.mean() / late.mean():.1%} of the record zeroed, the raw "
                     f"index there x{ratio:.2g} its largest elsewhere")
        if lost.any():
            masked_loss = max(masked_loss, (zero & lost).sum() / lost.sum())
    return Row(
        "Table 5 / fig. 35: loaded four gears, the threshold of eq. 62",
        "threshold about 5 % of the largest delta-hat (eq. 61); it deletes the spurious peaks "
        "and loses part of the signal",
        "; ".join(parts) + f"; contact-loss samples zeroed: {masked_loss:.1%} at most",
        "agrees: 5 % is our default threshold; the controller gains are ours",
        values={"masked_loss": masked_loss})


@row
def tables67_figs37_39_ten_gears(small):
    """Tables 6-7 / figs. 37-39: the three-branch train; RI_48, RI_34, RI_23 at their own
    impacts and at the impacts of other meshes."""
    m, ri, _, te = _rattle("table67_ten_gears", small, 0.13 if small else 0.6)
    t = ri.t
    late = t > (0.11 if small else 0.15)

    def impacts(k):          # entering contact on either flank
        return _engagements(np.where(late, np.abs(te[k]), 2.0))

    def name(k):
        return k.replace("g", "").replace("_", "")

    parts, out = [], {}
    for own, other in (("g4_g8", "g1_g2"), ("g3_g4", "g4_g8"), ("g2_g3", "g1_g2")):
        e_own, e_oth = impacts(own), impacts(other)
        p_own = np.median(_peaks_at(ri.ri[own], t, e_own)) if len(e_own) else 0.0
        inside = np.mean(np.abs(te[own][e_oth]) < 1.0) if len(e_oth) else 0.0
        p_oth = np.median(_peaks_at(ri.ri[own], t, e_oth)) if len(e_oth) else 0.0
        w = max(1, int(round(0.3e-3 / (t[1] - t[0]))))
        fn = np.median([np.abs(ri.inertial[own][max(i - w, 0):i + w]).max() for i in e_own])
        fd = np.median([np.median(np.abs(ri.drive[own][max(i - w, 0):i + w])) for i in e_own])
        out[own] = {"own": float(p_own), "other": other, "inside": float(inside),
                    "at_other": float(p_oth), "F_N": float(fn), "F_D": float(fd)}
        parts.append(f"RI_{name(own)}: {p_own:.1f} at its own impacts, {p_oth:.1f} at the "
                     f"{name(other)} impacts (its teeth inside the backlash at {inside:.0%} "
                     "of them)")
    rms = {k: float(np.sqrt(np.mean(ri.ri[k][late] ** 2))) for k in ri.ri}
    return Row(
        "Tables 6-7 / figs. 37-39: three branches, ten gears, RI of every mesh",
        "RI_48 peaks at the 4-8 impact and again at the 1-2 impact (4-8 in contact); RI_34 "
        "peaks at its impact, slightly early (the 4-8 impact travels to it), and at the 1-2 "
        "impact; RI_23 one peak",
        "; ".join(parts) + " (medians); RMS RI " + ", ".join(f"{name(k)} {v:.2f}"
                                                             for k, v in rms.items()),
        f"differs in the response, not the index: in our train the 1-2 impacts find mesh 4-8 "
        f"inside its backlash, so they leave no second peak on RI_48; mesh 2-3 re-engages "
        f"gently, its inertial part at the impacts ({out['g2_g3']['F_N']:.0f} N, median peak) "
        f"no larger than the drive part the loads of gears 7 and 10 put through it "
        f"({out['g2_g3']['F_D']:.0f} N), so RI_23 stays near 1 (RI_48: "
        f"{out['g4_g8']['F_N']:.0f} against {out['g4_g8']['F_D']:.0f} N). The speed "
        "controller's gains are ours (not given). The index itself is checked against the "
        "contact law on this train (tests/test_rattle.py: every mesh force to 1e-6)",
        values={"cross": out, "rms": rms})


# --------------------------------------------------------------------------------------------
# chapter 5: the idler ellipse


@row
def fig42_alpha(small):
    """Fig. 42: the ellipse against the mounting angle alpha (A = 10 N, B = 7 N, Gamma = 45)."""
    from anm.gears import ellipse as E

    al = np.radians(np.linspace(0.0, 180.0, 361))
    es = [E.ellipse(10.0, 7.0, a, np.radians(45)) for a in al]
    ma, mi = np.array([e.major for e in es]), np.array([e.minor for e in es])
    th = np.array([e.theta for e in es])
    sym = max(np.max(np.abs(ma - ma[::-1])), np.max(np.abs(mi - mi[::-1])))
    i90 = 180
    base = E.ellipse(10.0, 7.0, np.radians(30), np.radians(45))
    # theta is anti-symmetric about 90 deg, modulo pi (an axis direction)
    asym = np.max(np.abs(((th + th[::-1]) + np.pi / 2) % np.pi - np.pi / 2)[1:-1])
    return Row(
        "Fig. 42: semi-axes and inclination against alpha (A = 10 N, B = 7 N, Gamma = 45 deg)",
        "semi-axes symmetric about alpha = 90 deg, theta anti-symmetric; at 90 deg the minor "
        "axis vanishes and the major is smallest; towards 0 and 180 deg the minor vanishes and "
        "the major is largest",
        f"symmetry defect {sym:.1e} N, anti-symmetry of theta {asym:.1e} rad; at 90 deg: minor "
        f"{mi[i90]:.1e} N, major {ma[i90]:.2f} N (smallest: {ma.min():.2f} N); at 0/180 deg: "
        f"minor {mi[0]:.1e} N, major {ma[0]:.2f} N (largest {ma.max():.2f} N); base case "
        f"(30 deg): {base.major:.3f} / {base.minor:.3f} N at {np.degrees(base.theta):.2f} deg",
        "agrees (eqs. 71-85; anm.gears.ellipse)",
        values={"major90": float(ma[i90]), "minor90": float(mi[i90])})


@row
def fig43_gamma(small):
    """Fig. 43: the ellipse against the meshing phase Gamma."""
    from anm.gears import ellipse as E

    G = np.radians(np.linspace(-180.0, 180.0, 361))
    es = [E.ellipse(10.0, 7.0, np.radians(30), g) for g in G]
    ma, mi = np.array([e.major for e in es]), np.array([e.minor for e in es])
    i0 = 180
    sym = max(np.max(np.abs(ma - ma[::-1])), np.max(np.abs(mi - mi[::-1])))
    small_g = E.ellipse(10.0, 7.0, np.radians(30), np.radians(10))
    zero = es[i0]
    return Row(
        "Fig. 43: semi-axes and inclination against Gamma (-180 to 180 deg)",
        "symmetric about Gamma = 0; at 0 the major axis is largest and the minor zero (a line); "
        "a phase shift turns the ellipse counterclockwise, the minor axis grows and the major "
        "shrinks",
        f"symmetry defect {sym:.1e} N; at 0: major {zero.major:.2f} N (largest "
        f"{ma.max():.2f}), minor {zero.minor:.1e} N, line {zero.line}; at 10 deg: "
        f"{small_g.major:.2f} / {small_g.minor:.2f} N, theta "
        f"{np.degrees(small_g.theta):.2f} deg against {np.degrees(zero.theta):.2f} at 0",
        "agrees",
        values={"major0": zero.major})


@row
def figs44_45_amplitudes(small):
    """Figs. 44-45: the ellipse against A and B (1 to 13 N)."""
    from anm.gears import ellipse as E

    v = np.linspace(1.0, 13.0, 121)
    eA = [E.ellipse(a, 7.0, np.radians(30), np.radians(45)) for a in v]
    eB = [E.ellipse(10.0, b, np.radians(30), np.radians(45)) for b in v]

    def trend(es):
        ma = np.array([e.major for e in es])
        mi = np.array([e.minor for e in es])
        th = np.unwrap(2 * np.array([e.theta for e in es])) / 2
        return bool(np.all(np.diff(ma) > 0)), bool(np.all(np.diff(mi) > 0)), np.degrees(th[-1] - th[0])

    a, b = trend(eA), trend(eB)
    return Row(
        "Figs. 44-45: semi-axes and inclination against the amplitudes A and B (1-13 N)",
        "semi-axes grow with A and with B; theta turns counterclockwise as A grows, clockwise "
        "as B grows",
        f"A: major grows {a[0]}, minor grows {a[1]}, theta turns {a[2]:+.1f} deg; B: major "
        f"grows {b[0]}, minor grows {b[1]}, theta turns {b[2]:+.1f} deg",
        "agrees" if (a[0] and b[0] and a[2] > 0 > b[2]) else "differs: see the values",
        values={"A": a, "B": b})


def _modes7(m):
    """Modes of the thesis' section 5.2 model: gears 1 and 3 translate only along their line
    of action, the idler in x and y (7 DOF), from the planar model's matrices."""
    from scipy.linalg import eigh

    tr = m.train
    ix = {c: i for i, c in enumerate(m.coords)}
    K = m.K.copy()
    for mesh in tr.meshes:
        gd = m.G[mesh.name][0]
        K += mesh.mean * np.outer(gd, gd)
    T = np.zeros((len(m.coords), 7))
    cols = 0
    for g, mesh in (("g1", "g1_g2"), ("g2", None), ("g3", "g2_g3")):
        T[ix[f"th_{g}"], cols] = 1
        cols += 1
        if mesh is None:
            T[ix[f"x_{g}"], cols] = 1
            T[ix[f"y_{g}"], cols + 1] = 1
            cols += 2
        else:
            gd = m.G[mesh][0]
            n = np.array([gd[ix[f"x_{g}"]], gd[ix[f"y_{g}"]]])
            n /= np.linalg.norm(n)
            T[ix[f"x_{g}"], cols], T[ix[f"y_{g}"], cols] = n
            cols += 1
    w2, V = eigh(T.T @ K @ T, T.T @ m.M @ T)
    shapes = T @ V
    part = {mesh.name: np.abs(m.G[mesh.name][0] @ shapes) for mesh in tr.meshes}
    return np.sqrt(np.abs(w2)) / (2 * np.pi), part


@row
def table8_fig47_modes(small):
    """Table 8 / fig. 47: the idler train's modes."""
    from anm import gears

    m = gears.model(_train("table8_idler"), dimensionless=False)
    f9 = m.modes()["frequency"]
    f7, part = _modes7(m)
    both = [i for i in range(7) if min(p[i] for p in part.values())
            > 0.2 * max(max(p) for p in part.values())]
    return Row(
        "Table 8 / figs. 46-47: the idler train's model and modes",
        "first mode around 470 Hz; highest 28040 Hz (gear 1's rotation on its shaft, not "
        "drawn); the fifth involves meshes 1-2 and 2-3 together, approached at 5000 rpm "
        "(2083 Hz mesh frequency)",
        f"planar model (9 DOF): {', '.join(f'{x:.0f}' for x in f9)} Hz; the 7-DOF model of "
        f"section 5.2 (gears 1 and 3 along their lines of action): "
        f"{', '.join(f'{x:.0f}' for x in f7)} Hz, its modes {', '.join(str(i + 1) for i in both)}"
        f" deflect both meshes ({', '.join(f'{f7[i]:.0f}' for i in both)} Hz)",
        f"agrees on 28040 Hz; first mode {f9[0]:.0f} Hz against ~470 (5 %); the 9-DOF model "
        "adds two bearing modes that no mesh excites (1021, 1453 Hz); with the 7-DOF "
        f"numbering our fifth mode ({f7[4]:.0f} Hz) deflects both meshes, as the thesis says",
        values={"f9": f9.tolist(), "f7": f7.tolist()})


@functools.lru_cache(maxsize=None)
def _idler_branch(small):
    import anm
    from anm import gears

    m = gears.model(_train("table8_idler"), harmonics=2 if small else 8, fundamental="mesh")
    b = anm.continuation(m.system.replace(continuation={
        "start": float(m.omega(200)), "end": float(m.omega(7600)), "max_steps": 2000}))
    return m, b


def _idler_forces(rpm, small):
    from anm.gears.forces import gear_forces

    m, b = _idler_branch(small)
    return gear_forces(m, b, b.at(float(m.omega(rpm)))[0], "g2", n=1024)


def _major(M):
    return float(np.linalg.svd(M, compute_uv=False)[0])


def _complex_amp(f, k=1):
    n = f.shape[-1]
    phi = 2 * np.pi * np.arange(n) / n
    return 2 * np.mean(f * np.exp(-1j * k * phi))


@row
def figs48_49_phase(small):
    """Figs. 48-49: phase between the idler's inertia force m_2 y_2'' and the meshing force
    f_m^y2 (first harmonic), and the speed where it turns over."""
    step = 500 if small else 100
    rpms = tuple(range(1000, 7001, step))
    ph = {}
    for rpm in rpms:
        F = _idler_forces(rpm, small)
        inertia = -(F.meshing[1] + F.bearing[1])      # m u'' = -(f_m + f_b), eq. 64
        z = _complex_amp(inertia) / _complex_amp(F.meshing[1])
        ph[rpm] = float(np.degrees(np.angle(z)))
    flip = next(r for r in rpms if abs(ph[r]) > 90)
    f7 = _modes7(_idler_branch(small)[0])[0]
    near = min(f7, key=lambda f: abs(f - flip * 25 / 60))
    shown = {r: ph[r] for r in rpms if r % 1000 == 0}
    return Row(
        "Figs. 48-49: phase of the idler's inertia force against the meshing force (y, first "
        "harmonic)",
        "almost no phase shift up to 3000 rpm; above, it approaches |pi|",
        ", ".join(f"{r} rpm {p:+.0f} deg" for r, p in shown.items())
        + f"; it passes 90 deg between {flip - step} and {flip} rpm",
        f"agrees in kind, the turn comes earlier: ours at {flip * 25 / 60:.0f} Hz mesh "
        f"frequency, past our {near:.0f} Hz mode, the thesis' between 3000 and 4000 rpm "
        "(1250-1670 Hz); in the opposite phase our bearing force still exceeds the meshing "
        "force up to 4000 rpm, because the inertia force is more than twice the meshing force "
        "(fig. 50's row)",
        values={"phase": ph, "flip": flip})


@row
def fig50_ellipses(small):
    """Fig. 50: bearing against meshing force ellipses on the idler, 200-7000 rpm."""
    from anm.gears import ellipse as E

    rpms = (200, 1000, 4000, 7000) if small else (200,) + tuple(range(1000, 7001, 1000))
    al = np.radians(50)
    u12, u23 = np.array([np.cos(al), np.sin(al)]), np.array([np.cos(al), -np.sin(al)])
    ratio = {}
    for rpm in rpms:
        F = _idler_forces(rpm, small)
        ratio[rpm] = _major(F.harmonic("bearing")) / _major(F.harmonic("meshing"))
    F = _idler_forces(200, small)
    f12, f23 = u12 @ F.harmonic("g1_g2"), u23 @ F.harmonic("g2_g3")
    an = E.ellipse(np.hypot(*f12), np.hypot(*f23), al,
                   np.arctan2(-f12[1], f12[0]) - np.arctan2(-f23[1], f23[0]))
    gap = abs(_major(F.harmonic("bearing")) - an.major) / an.major
    cross = [r for r in rpms if ratio[r] < 1.0]
    return Row(
        "Fig. 50: ellipses of the bearing and meshing forces on the idler against speed",
        "they match at low speed; near the first mode (470 Hz) the bearing force exceeds the "
        "meshing force, up to 1700 Hz (4000 rpm), where they overlap; above (toward the fifth "
        "mode) the meshing force exceeds the bearing force",
        "bearing / meshing major semi-axis (first harmonic): "
        + ", ".join(f"{r} rpm {v:.2f}" for r, v in ratio.items())
        + f"; at 200 rpm the bearing ellipse is the analytic one of eqs. 66-85 to {gap:.1e}",
        f"agrees: bearing > meshing below 4000 rpm, about equal at 4000, meshing > bearing "
        f"from {cross[0] if cross else '-'} rpm",
        values={"ratio": ratio, "gap200": gap})


@row
def fig51_harmonics(small):
    """Fig. 51: the meshing force of several harmonics: the sum of one ellipse per harmonic."""
    from anm.gears.forces import gear_forces

    m, b = _idler_branch(small)
    rpms = (3500, 7000) if small else tuple(range(1000, 7501, 250))
    h = {}
    for rpm in rpms:
        F = gear_forces(m, b, b.at(float(m.omega(rpm)))[0], "g2", n=1024)
        h[rpm] = [_major(F.harmonic("meshing", k)) for k in (1, 2, 3)]
    multi = max(h, key=lambda r: h[r][1] / h[r][0])
    # the trajectory is the sum of the harmonics' ellipses (superposition, eq. 66-68)
    F = gear_forces(m, b, b.at(float(m.omega(multi)))[0], "g2", n=1024)
    fm = F.meshing - F.meshing.mean(axis=1, keepdims=True)
    phi = 2 * np.pi * np.arange(fm.shape[1]) / fm.shape[1]
    s = sum(F.harmonic("meshing", k) @ np.vstack([np.cos(k * phi), np.sin(k * phi)])
            for k in range(1, m.system.harmonics + 1))
    sup = float(np.max(np.abs(s - fm)) / np.max(np.abs(fm)))
    f7 = _modes7(m)[0]
    return Row(
        "Fig. 51: meshing force on the idler at 7000 rpm, one ellipse per harmonic and their sum",
        "at 7000 rpm at least two harmonics; the trajectory is the sum of their ellipses",
        f"at 7000 rpm harmonic 2 / harmonic 1 = {h[7000][1] / h[7000][0]:.3f} (one ellipse); "
        f"the most multi-harmonic speed is {multi} rpm: harmonic 2 / 1 = "
        f"{h[multi][1] / h[multi][0]:.2f}, where twice the mesh frequency "
        f"({2 * multi * 25 / 60:.0f} Hz) meets our {f7[4]:.0f} Hz mode; the sum of the "
        f"ellipses gives the trajectory to {sup:.1e}",
        f"superposition agrees; the speed differs: at 7000 rpm the mesh frequency "
        f"({7000 * 25 / 60:.0f} Hz) excites our {f7[4]:.0f} Hz mode with harmonic 1, and harmonic "
        "2 (5833 Hz) meets no mode, so ours is mono-harmonic there; the thesis' modes "
        "(fig. 47) are not given numerically, so which of its modes harmonic 2 meets cannot "
        "be checked",
        values={"h": {r: v for r, v in h.items()}, "multi": multi, "superposition": sup})


# --------------------------------------------------------------------------------------------
# appendix A: the pump


def _pump_model(pressure_bar, variant=None, smoothing=None):
    from anm import pump

    d = _load(PUMP)
    if variant:
        d["line"]["hose"]["bulk_modulus"] = variant
    if smoothing:
        d["valve_plate"]["smoothing_width"] = smoothing
    return pump.PumpModel(pump.from_dict(d, source=str(PUMP)), pressure_bar * 1e5)


@functools.lru_cache(maxsize=None)
def _pump_point(pressure_bar, rpm, small, variant=None):
    """RK4 steady state of the exact pump (nine chambers, piecewise valve plate): the orders 1-3
    of the gallery pressure [bar] and the balance.  Small: three periods (not converged)."""
    pm = _pump_model(pressure_bar, variant)
    kw = {"max_periods": 1, "chunk": 1} if small else {}
    st = pm.steady_state(rpm, exact=True, peaks=False, **kw)
    return pm.orders(st.coefficients["pg"]), pm.balance(st), st.periodic


def _points(small):
    return {100: (1600,)} if small else TABLE9


@row
def table9_figs59_61_orders(small):
    """Table 9 / figs. 59-61: pumping orders 1-2 at the working points."""
    pts = _points(small)
    res = {(p, r): _pump_point(p, r, small) for p, rs in pts.items() for r in rs}
    by_speed = {}
    for (p, r), (o, _, _) in res.items():
        by_speed.setdefault(r, []).append(o[1] / o[0])
    periodic = all(v[2] for v in res.values())
    desc = "; ".join(f"{r} rpm: order 2 / order 1 = {min(v):.2f}-{max(v):.2f}"
                     for r, v in sorted(by_speed.items()))
    o100 = {r: res[(100, r)][0] for r in pts[100]}
    details = ("Pumping orders 1 / 2 / 3 of the gallery pressure [bar], exact pump by RK4 "
               "(`table9_figs59_61_orders`):\n\n| pressure [bar] | rpm | orders 1 / 2 / 3 | "
               "volumetric efficiency |\n|---|---|---|---|\n" + "\n".join(
                   f"| {p} | {r} | {' / '.join(f'{x:.2f}' for x in o)} | {b['efficiency']:.4f} |"
                   for (p, r), (o, b, _) in sorted(res.items())))
    return Row(
        "Table 9 / figs. 59-61: pressure ripple at the working points (orders 1 and 2)",
        "1200 rpm: order 2 (360 Hz) above order 1; 1600 rpm: 'at most similar'; 2200 rpm: order "
        "1 (330 Hz) clearly dominant; the ripple normalised (no values)",
        f"all {len(res)} working points periodic: {periodic}; {desc}; at 100 bar: "
        + ", ".join(f"{r} rpm {o[0]:.2f} / {o[1]:.2f} bar" for r, o in o100.items()),
        f"agrees at 1200 and 2200 rpm; differs at 1600 rpm, where our order 1 is "
        f"{o100[1600][0] / o100[1600][1]:.1f} times order 2: the line resonance (our choice: a "
        f"1 m hose, 0.5 GPa) lies at {_pump_resonance(small)[0]:.0f} Hz, nearer order 1 "
        "(240 Hz) than order 2 (480 Hz); see the next row",
        details=details,
        values={"orders100": {r: o.tolist() for r, o in o100.items()}, "periodic": periodic})


@row
def fig60_stiffer_hose(small):
    """Fig. 60 with a stiffer hose (0.9 GPa effective bulk modulus): orders 1 and 2 alike."""
    rpms = (1600,) if small else (1200, 1600, 2200)
    res = {r: _pump_point(100, r, small, 0.9e9) for r in rpms}
    o = {r: v[0] for r, v in res.items()}
    ok = (0.7 < o[1600][1] / o[1600][0] < 1.4 and (1200 not in o or o[1200][1] > o[1200][0])
          and (2200 not in o or o[2200][0] > 2 * o[2200][1]))
    return Row(
        "Fig. 60 with the resonance higher in the thesis' zone: hose effective bulk modulus "
        "0.9 GPa (a variant; our file has 0.5 GPa)",
        "1600 rpm: orders 1 and 2 similar; 1200 rpm: order 2 dominant; 2200 rpm: order 1 "
        "dominant",
        ", ".join(f"{r} rpm: {o[0]:.2f} / {o[1]:.2f} bar" for r, (o, _, _) in res.items())
        + " (orders 1 / 2, 100 bar)",
        f"{'agrees with all three statements' if ok else 'see the values'}: the branch's "
        f"order-1 peak moves from {_pump_resonance(small)[0]:.0f} to "
        f"{_pump_resonance(small, 0.9e9)[0]:.0f} Hz (ANM, smoothed pump), within the thesis' "
        "300-400 Hz zone; the hose stiffness is the uncertainty the thesis itself names (A.3)",
        function="benchmarks/thesis.py::fig60_stiffer_hose (variant of axial_piston_9.yaml)",
        values={r: o.tolist() for r, (o, _, _) in res.items()})


@functools.lru_cache(maxsize=None)
def _pump_resonance(small, variant=None):
    """The smoothed pump's ANM branch 1000-3000 rpm at 100 bar: the frequency [Hz] and
    amplitude [bar] where order 1 peaks, and its half-power band [Hz].  Small: a 15 deg
    valve-plate smoothing (fewer harmonics) and three steps."""
    pm = _pump_model(100, variant, smoothing=15.0 if small else None)
    b = pm.branch(**({"max_steps": 3} if small else {}))
    _, U = b.dense(10)
    rpm = pm.rpm(U[:, -1])
    o = pm.orders(b.coefficients("pg", U))
    i = int(np.argmax(o[:, 0]))
    band = rpm[o[:, 0] > o[i, 0] / np.sqrt(2)] * pm.N / 60
    return float(pm.N * rpm[i] / 60), float(o[i, 0]), (float(band.min()), float(band.max()))


@row
def figs57_58_resonance(small):
    """Figs. 57-58: the resonance zone of the run-up's order trend (ANM branch in speed)."""
    f1, amp, band = _pump_resonance(small)
    return Row(
        "Figs. 57-58: order trend of a 1000-3000 rpm run-up at 100 bar: the resonance zone",
        "experiment: 300-400 Hz; numerical (AMESim): 250-420 Hz",
        f"order 1 of the ANM branch peaks at {f1:.0f} Hz ({amp:.1f} bar), above half power "
        f"over {band[0]:.0f}-{band[1]:.0f} Hz (smoothed pump; the RK4 run-up of the exact pump "
        "peaks within 10 % of it: notebooks/pump.ipynb)",
        "agrees by construction: the hose (length, effective bulk modulus) was chosen for a "
        "line resonance in the 300-400 Hz zone",
        values={"peak_hz": f1, "band": band})


@row
def figs62_64_flow(small):
    """Figs. 62-64: mean delivery flow (volumetric efficiency) against pressure."""
    pts = _points(small)
    eff = {(p, r): _pump_point(p, r, small)[1]["efficiency"] for p, rs in pts.items()
           for r in rs}
    speeds = sorted({r for _, r in eff})
    desc = "; ".join(f"{r} rpm: " + ", ".join(f"{p} bar {eff[(p, r)]:.3f}" for p in sorted(pts)
                                               if (p, r) in eff) for r in speeds)
    return Row(
        "Figs. 62-64: mean delivery flow, numerical against experiment, over the working points",
        "normalised flow, the model follows the measured volumetric efficiency (no values: "
        "confidential)",
        f"volumetric efficiency (outlet / D n): {desc}",
        "cannot be compared in value: the thesis' flows are normalised and its pump's data "
        "confidential (ours are chosen, docs/pump.md). Ours falls with pressure (the fluid's "
        "compression in the chambers and the leakage both grow with it) and rises slightly "
        "with speed (the leakage per revolution falls)",
        values={f"{p}_{r}": v for (p, r), v in eff.items()})


# --------------------------------------------------------------------------------------------


def run(small: bool, only=None, progress=True):
    rows = []
    for f in ROWS:
        if only and f.__name__ not in only:
            continue
        t0 = time.perf_counter()
        r = f(small)
        r.function = r.function or f"benchmarks/thesis.py::{f.__name__}"
        r.values["seconds"] = time.perf_counter() - t0
        if progress:
            print(f"[{r.values['seconds']:6.1f} s] {f.__name__}: {r.ours}", file=sys.stderr)
        rows.append(r)
    return rows


def _cell(s: str) -> str:
    return s.replace("|", "/").replace("\n", " ")


def row_name(r: Row) -> str:
    """The row function's name, from the row's script cell."""
    return re.search(r"thesis\.py::(\w+)", r.function).group(1)


HEADER = ("| thesis item | thesis value | ours | script | agreement, or why we differ |\n"
          "|---|---|---|---|---|")


def table_line(r: Row) -> str:
    return (f"| {_cell(r.item)} | {_cell(r.thesis)} | {_cell(r.ours)} | `{_cell(r.function)}` | "
            f"{_cell(r.verdict)} |")


def details_block(r: Row) -> str:
    return f"<!-- row: {row_name(r)} -->\n{r.details}" if r.details else ""


def _section(text, name):
    start, end = f"<!-- thesis {name}:start -->", f"<!-- thesis {name}:end -->"
    if start not in text or end not in text:
        raise SystemExit(f"{DOC}: marker {start!r} or {end!r} missing")
    return start, end, text.split(start, 1)[1].split(end, 1)[0]


def write(rows, machine: str) -> None:
    """Write the rows into docs/thesis.md; rows not in `rows` (a partial run, ``--only``) keep
    their lines and details."""
    text = DOC.read_text()
    order = [f.__name__ for f in ROWS]
    new = {row_name(r): r for r in rows}
    _, _, old_table = _section(text, "table")
    lines = {}
    for ln in old_table.splitlines():
        m = re.search(r"thesis\.py::(\w+)", ln)
        if ln.startswith("| ") and m:
            lines[m.group(1)] = ln
    _, _, old_details = _section(text, "details")
    blocks = {m.group(1): m.group(0).strip() for m in
              re.finditer(r"<!-- row: (\w+) -->.*?(?=<!-- row: |\Z)", old_details, re.S)}
    for name, r in new.items():
        lines[name] = table_line(r)
        blocks.pop(name, None)
        if r.details:
            blocks[name] = details_block(r)
    table = HEADER + "\n" + "\n".join(lines[n] for n in order if n in lines)
    details = "\n\n".join(blocks[n] for n in order if n in blocks)
    minutes = sum(r.values["seconds"] for r in rows) / 60
    partial = len(new) < len(order)
    run_line = (f"{'Rows ' + ', '.join(new) + ' refreshed' if partial else 'Last full run'}: "
                f"{machine}; {minutes:.1f} min.")
    if partial:
        run_line = _section(text, "run")[2].strip() + "\n\n" + run_line
    for name, body in (("table", table), ("details", details), ("run", run_line)):
        start, end, _ = _section(text, name)
        text = re.sub(re.escape(start) + ".*?" + re.escape(end),
                      lambda _m: f"{start}\n{body}\n{end}", text, flags=re.S)
    DOC.write_text(text)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--small", action="store_true", help="the test's size; writes nothing")
    ap.add_argument("--only", nargs="*", help="row functions to run (full size: only their "
                    "rows of docs/thesis.md are rewritten)")
    ap.add_argument("--no-write", action="store_true", help="do not write docs/thesis.md")
    args = ap.parse_args(argv)
    import jax

    jax.config.update("jax_enable_x64", True)
    unknown = set(args.only or ()) - {f.__name__ for f in ROWS}
    if unknown:
        ap.error(f"--only: no row function {', '.join(sorted(unknown))}; the rows are "
                 f"{', '.join(f.__name__ for f in ROWS)}")
    rows = run(args.small, args.only)
    print(HEADER + "\n" + "\n".join(table_line(r) for r in rows))
    if not (args.small or args.no_write):
        sys.path.insert(0, str(Path(__file__).resolve().parent))
        from _common import machine

        write(rows, machine())


if __name__ == "__main__":
    main()
