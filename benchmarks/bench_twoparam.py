"""Where the Table 1 gear pair jumps, against its load torque: fold curves against a grid of branches.

The map of the jump region of `systems/trains/table1_pair.yaml` (16 mesh harmonics) over the
output torque T_g2 from 50 to 400 N m, two ways, in one process, both warm (after a run that
compiles everything):

- fold curves (`anm.twoparam.fold_curve`): every fold of the branch at 200 N m continued in
  T_g2 to 50 and to 400 N m;
- the brute-force way: one branch per torque on a grid of K torques (what `anm sweep` runs),
  its folds located on its series.

Accuracy: at the K torques of the grid, the fold speeds of the curves (`Curve.at`) are
compared with the grid branches' folds (the largest difference, relative); the curves give
them at every torque in between too, the grid only at its K.  Ratio = grid time / curves time.

    python benchmarks/bench_twoparam.py [--no-write] [--grid 8]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from _common import machine, write_section

ROOT = Path(__file__).resolve().parents[1]
LO, HI = 50.0, 400.0
#: the accuracy of the fold speeds that the grid is to reach between its torques (relative)
TARGET = 1e-6


def curves(anm, branch):
    from anm.twoparam import fold_curve

    return [fold_curve(branch, f, "T_g2", end=end) for f in branch.folds() for end in (LO, HI)]


def grid(anm, system, torques):
    out = []
    for T in torques:
        b = anm.continuation(system.replace(parameters={**system.parameters, "T_g2": T}))
        out.append(sorted(f["param"] for f in b.folds()))
    return out


def interpolation_error(cs, torques, ref):
    """The largest relative error of cubic-spline interpolation through the grid's fold speeds
    against the fold curves, over the fold lines that span the whole range (on 200 torques
    between the grid's first and last)."""
    from scipy.interpolate import CubicSpline

    lines = {}
    for c in cs:                                  # the curves that reach LO or HI directly
        if c.status == "end":
            lines.setdefault(round(c.lam[0], 9), []).append(c)
    worst = 0.0
    fine = np.linspace(torques[0], torques[-1], 200)
    for pair in lines.values():
        if len(pair) != 2:
            continue
        def exact(T):
            return next(x for c in pair for x in c.at(T))
        try:
            exact_fine = np.array([exact(T) for T in fine])
            line = [min(folds, key=lambda x: abs(x - exact(T))) for T, folds in zip(torques, ref)]
        except StopIteration:         # a torque at a curve's start: not on either side
            continue
        spline = CubicSpline(torques, line)
        worst = max(worst, float(np.max(np.abs(spline(fine) - exact_fine) / exact_fine)))
    return worst


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--no-write", action="store_true")
    ap.add_argument("--grid", type=int, default=8, help="torques of the grid (default 8)")
    args = ap.parse_args(argv)
    import anm

    system = anm.load_system(ROOT / "systems" / "trains" / "table1_pair.yaml")
    torques = np.linspace(LO, HI, args.grid + 2)[1:-1]     # inside the curves' range
    branch = anm.continuation(system)
    curves(anm, branch), grid(anm, system, torques[:1])     # compile
    t0 = time.perf_counter()
    branch = anm.continuation(system)
    cs = curves(anm, branch)
    t_curves = time.perf_counter() - t0
    t0 = time.perf_counter()
    ref = grid(anm, system, torques)
    t_grid = time.perf_counter() - t0
    torques2 = np.linspace(LO, HI, 2 * args.grid + 2)[1:-1]
    t0 = time.perf_counter()
    ref2 = grid(anm, system, torques2)
    t_grid2 = time.perf_counter() - t0
    worst, counted = 0.0, 0
    for T, folds in zip(torques, ref):
        got = []              # a curve through a cusp passes the other fold's too: once
        for x in sorted(x for c in cs for x in c.at(T)):
            if not got or x - got[-1] > 1e-5 * x:
                got.append(x)
        if len(got) != len(folds):
            raise SystemExit(f"at T_g2 = {T:g}: {len(got)} folds on the curves, {len(folds)} "
                             "on the branch")
        worst = max([worst] + [abs(a - b) / b for a, b in zip(got, folds)])
        counted += len(folds)
    e1, e2 = interpolation_error(cs, torques, ref), interpolation_error(cs, torques2, ref2)
    order = np.log2(e1 / e2) if e2 > 0 and e1 > e2 else np.nan
    # the grid torques whose cubic interpolation reaches TARGET (from the measured order)
    need = (2 * args.grid + 1) * (e2 / TARGET) ** (1 / order) - 1 if np.isfinite(order) \
        else np.nan
    t_need = max(need, 2 * args.grid) * t_grid2 / (2 * args.grid)
    cusps = [p for c in cs for p in c.cusps]
    rpm = system.units.rpm
    cusp = (f"{rpm(cusps[0].lam):.1f} rpm, T_g2 = {cusps[0].mu:.4f} N m" if cusps else "none")
    steps = sum(len(c.branch.steps) for c in cs)
    body = f"""## Fold curves against a grid of branches (`benchmarks/bench_twoparam.py`)

Machine: {machine()}.

`systems/trains/table1_pair.yaml` (16 mesh harmonics): where the pair jumps for output torques
T_g2 from {LO:g} to {HI:g} N m. Fold curves: the {len(branch.folds())} folds of the branch at
200 N m, each continued to {LO:g} and to {HI:g} N m ({len(cs)} curves, {steps} ANM steps in
all, the branch at 200 N m included in the time). Grid: one branch per torque at {args.grid}
torques. Both warm, in one run.

| method | wall [s] | what it gives |
|---|---|---|
| fold curves | {t_curves:.2f} | the fold speeds at every torque in [{LO:g}, {HI:g}] N m, and the cusp |
| grid of {args.grid} branches | {t_grid:.2f} | the fold speeds at {args.grid} torques |
| grid of {2 * args.grid} branches | {t_grid2:.2f} | the fold speeds at {2 * args.grid} torques |
| grid at equal accuracy ({TARGET:g} between its torques): about {need:.0f} branches | {t_need:.1f} (estimated) | |
| ratio grid of {args.grid} / curves | {t_grid / t_curves:.1f} | |
| **ratio at equal accuracy / curves** | **{t_need / t_curves:.1f}** | |

At the grid's {args.grid} torques the curves' {counted} fold speeds agree with the branches'
to {worst:.1e} (relative). Between the grid's torques, the fold speeds interpolated by cubic
splines through the grid's are off the curves by {e1:.1e} ({args.grid} torques) and {e2:.1e}
({2 * args.grid} torques), relative, on the fold lines that span the whole range: order
{order:.1f}; the number of branches that would reach {TARGET:g} is extrapolated from it, and
their time from the {2 * args.grid}-branch grid's time per branch. Cusp (two folds meet and
vanish): {cusp}.
"""
    print(body)
    if not args.no_write:
        write_section("Fold curves", body)


if __name__ == "__main__":
    main()
