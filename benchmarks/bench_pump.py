"""The axial piston pump: ANM branch in speed against an RK4 sweep, same smoothed pump.

ANM: `PumpModel.branch()` from 1000 to 3000 rpm (its start included: one RK4 period), then the
pumping orders at every speed of a grid from the continuous branch.  RK4: a quasi-static sweep
over the same grid, all nine chambers, each steady state started from the one before and
converged to 1e-12 (stroboscopic).  Agreement = the largest relative difference of pumping
orders 1-3 over the grid.  Both in one process, warm (a first run compiles).

    python benchmarks/bench_pump.py [--points 11] [--no-write]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import machine, write_section  # noqa: E402
from anm import pump  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=11, help="speeds of the grid")
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args(argv)
    pp = pump.load(ROOT / "systems/pump/axial_piston_9.yaml")
    pm = pump.PumpModel(pp, 100e5)
    grid = np.linspace(1000.0, 3000.0, args.points)
    pm.branch(max_steps=2)                          # compile
    pm.steady_state(grid[0])
    t0 = time.perf_counter()
    branch = pm.branch()
    t_branch = time.perf_counter() - t0
    anm_orders = np.array([pm.orders(branch.coefficients("pg", branch.at(float(pm.omega(v)))[0]))
                           for v in grid])
    t_anm = time.perf_counter() - t0
    t_cont = branch.stats["wall_time"]          # the continuation itself, its start included
    t0 = time.perf_counter()
    rk4_orders, y = [], None
    periods = 0
    for v in grid:
        st = pm.steady_state(v, y0=y, peaks=False)     # the orders need no peaks
        y = st.y_end
        periods += st.periods
        rk4_orders.append(pm.orders(st.coefficients["pg"]))
    t_rk4 = time.perf_counter() - t0
    err = float(np.max(np.abs(anm_orders - np.array(rk4_orders)) / np.array(rk4_orders)))
    table = "\n".join([
        "| method | what | time [s] |",
        "|---|---|---|",
        f"| ANM, H = {pm.harmonics} ({branch.points.shape[1]} unknowns) | {len(branch.steps)} "
        f"steps 1000-3000 rpm + start + {len(grid)} grid points | {t_anm:.1f} |",
        f"| of which: the start (one RK4 period of the full model at 1000 rpm from a constant state, the start vector) | | "
        f"{t_branch - t_cont:.1f} |",
        f"| of which: continuation ({branch.stats['solver']}) | start Newton + "
        f"{len(branch.steps)} ANM steps | {t_cont:.1f} |",
        f"| of which: the orders on the grid | {len(grid)} points of the branch | "
        f"{t_anm - t_branch:.1f} |",
        f"| RK4, 9 chambers, dt = {pm.time_step() * 1e3:.2f} us | {len(grid)} steady states, "
        f"{periods} periods | {t_rk4:.1f} |",
    ])
    text = (f"{table}\n\nRK4 / ANM = **{t_rk4 / t_anm:.1f}**; largest relative difference of "
            f"pumping orders 1-3 over the grid: {err:.1e}.")
    print(text)
    if not args.no_write:
        write_section("Pump", f"""## Axial piston pump: ANM against an RK4 sweep (`benchmarks/bench_pump.py`)

The smoothed pump of `systems/pump/axial_piston_9.yaml` at 100 bar: the ANM branch
(one chamber and a cyclic sum) against a quasi-static RK4 sweep of all nine chambers over
{len(grid)} speeds, both warm, in one process. Machine: {machine()}.

{text}

Both sides compute what the comparison needs, the coefficients: the RK4 steady states skip
their peak search (`peaks=False`; a Newton search per signal at 1e5 samples a period).
The ANM branch is continuous: every speed, not only the grid, and unstable parts if any.
RK4 is stiff here (a chamber relaxes through an open port in about 0.1 ms), hence the step.
""")


if __name__ == "__main__":
    main()
