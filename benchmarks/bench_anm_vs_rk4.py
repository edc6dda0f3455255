"""ANM branch versus RK4 steady states: the whole frequency response, same grid, matched accuracy.

For each case the ANM branch is continued (warm: compiled once before) and evaluated on a
frequency grid (all coexisting solutions, stable and unstable); RK4 computes the steady states on
the same grid by a quasi-static run-up (state carried from point to point, the fastest way to
sweep with a time integrator; it only finds the stable attractor it is on). Accuracy criterion:
the RMS of the response agrees between the two to `--match` (relative) at every grid point
outside the folds' neighbourhood; the RK4 step is the coarsest of 64, 128, 256, 512, 1024 steps
per period that meets it. Prints the time ratio RK4 / ANM (the thesis reports 95:1 for its gear
case) and writes the table to benchmarks/RESULTS.md.

    python benchmarks/bench_anm_vs_rk4.py [--points 100]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import anm  # noqa: E402
from anm import timeint  # noqa: E402
from _common import machine, write_section  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
def _files(anm_file, rk_file):
    return lambda: (anm.load_system(ROOT / "systems" / anm_file),
                    anm.load_system(ROOT / "systems" / rk_file))


def _table1_4dof():
    """The thesis' own case: Table 1 pair, 4 DOF (eq. 34), 400 shaft harmonics; RK4 on the
    same (smoothed) equations."""
    from anm import gears

    m = gears.model(gears.load_train(ROOT / "systems/trains/table1_pair.yaml"), level="lateral",
                    harmonics=400, fundamental="shaft")
    return m.system, m.ode(exact=False)


CASES = [
    # name, (ANM system, RK4 system or ODE), harmonics, variable, match, RK4 steps per period
    ("Duffing (duffing.yaml)", _files("duffing.yaml", "duffing.yaml"), 15, "x", 1e-6,
     (64, 128, 256, 512, 1024)),
    ("gear pair, eq. 29 / eq. 26", _files("gear_pair.yaml", "gear_pair_natural.yaml"), 30, "x",
     1e-5, (64, 128, 256, 512, 1024)),
    # 1 %: the thesis compares RMS curves by eye; the gear tests hold ANM to RK4 at 1 %
    ("Table 1 pair, 4 DOF (eq. 34), shaft fundamental", _table1_4dof, 400, "d_g1_g2", 1e-2,
     (3200, 6400)),
]
#: RK4 periods allowed per grid point (a point that has not settled by then counts as it is)
MAX_PERIODS = {"Table 1 pair, 4 DOF (eq. 34), shaft fundamental": 400}


def timed(fn, repeats):
    out, times = None, []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return out, statistics.median(times)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=100)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--no-write", action="store_true")
    ap.add_argument("--only", help="run the cases whose name contains this")
    args = ap.parse_args(argv)
    rows = []
    for title, load, H, var, match, spps in CASES:
        if args.only and args.only not in title:
            continue
        s_anm, s_rk = load()
        lo, hi = s_anm.continuation.start, s_anm.continuation.end
        grid = np.linspace(lo, hi, args.points)

        def run_anm():
            b = anm.continuation(s_anm, harmonics=H)
            return b, b.at_many(grid)

        run_anm()                                         # compile
        (branch, per_w), t_anm = timed(run_anm, args.repeats)
        _, t_branch = timed(lambda: anm.continuation(s_anm, harmonics=H), args.repeats)
        folds = [f["param"] for f in branch.folds()]
        near = np.zeros(len(grid), bool)
        for f in folds:
            near |= np.abs(grid - f) < 2 * (grid[1] - grid[0])
        chosen = None
        for spp in spps:
            kw = dict(steps_per_period=spp, tol=1e-9, harmonics=H,
                      max_periods=MAX_PERIODS.get(title, 5000))
            timeint.sweep(s_rk, grid[:2], **kw)           # compile
            states, t_rk = timed(lambda: timeint.sweep(s_rk, grid, **kw), 1)
            c = timeint.compare(branch, states, var)
            err = max(r["distance"] for r, n in zip(c["points"], near) if not n)
            chosen = (spp, states, t_rk, err)
            if err <= match:
                break
        spp, states, t_rk, err = chosen
        n_sol = sum(len(p) for p in per_w)
        rows.append((title, H, args.points, len(branch.steps), n_sol, t_branch, t_anm, spp,
                     sum(s.periods for s in states), t_rk, err, t_rk / t_anm))
        print(f"{title}: ANM {t_anm * 1e3:.0f} ms (branch alone {t_branch * 1e3:.0f} ms; "
              f"{len(branch.steps)} steps, {n_sol} solutions "
              f"on {args.points} frequencies) | RK4 {t_rk:.2f} s ({spp} steps/period, "
              f"{rows[-1][8]} periods, RMS agreement {err:.1e}) | ratio RK4/ANM "
              f"{t_rk / t_anm:.2f}", flush=True)
    lines = ["## ANM versus RK4 steady states (`benchmarks/bench_anm_vs_rk4.py`)", "",
             f"Machine: {machine()}.", "",
             "Whole frequency response over the system's continuation range on a grid of "
             f"{args.points} frequencies. ANM: warm continuation + evaluation of every solution on "
             "the grid (median of repeats). RK4: quasi-static run-up over the same grid, state "
             "carried, stroboscopic convergence 1e-9, the coarsest step meeting the accuracy "
             "criterion (RMS of the response equal to the ANM branch's to the stated tolerance at "
             "every grid point not next to a fold); RK4 finds only the stable solutions.", "",
             "| case | H | grid | ANM steps | ANM solutions on grid | ANM branch (ms) | ANM branch + grid (ms) | RK4 steps/period | RK4 periods | RK4 (s) | RMS agreement | RK4 / ANM |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for (title, H, pts, steps, nsol, tb, ta, spp, per, tr, err, ratio) in rows:
        lines.append(f"| {title} | {H} | {pts} | {steps} | {nsol} | {tb * 1e3:.0f} | "
                     f"{ta * 1e3:.0f} | {spp} | {per} | {tr:.2f} | {err:.1e} | {ratio:.2f} |")
    lines += ["", "Reading: our RK4 is compiled JAX (about 0.1-0.6 us per step for these models), "
              "not the interpreted block-diagram integrator of the thesis' 95:1; on one-DOF "
              "models a carried sweep of stable states is cheap, and the ANM advantage is the "
              "unstable solutions, the folds and the continuous branch. The last row is the "
              "thesis' own case, the 4-DOF pair at 400 shaft harmonics (solved on its harmonic "
              "lattice, see the gear pair section), against RK4 of the same smoothed equations "
              f"at {MAX_PERIODS['Table 1 pair, 4 DOF (eq. 34), shaft fundamental']} periods at "
              "most per speed (a point not settled by then is compared as it is). Accuracy "
              "targets, in row order: " + ", ".join(f"{c[4]:g}" for c in CASES) + "."]
    if not args.no_write:
        write_section("bench_anm_vs_rk4", "\n".join(lines))
        print("updated benchmarks/RESULTS.md")


if __name__ == "__main__":
    main()
