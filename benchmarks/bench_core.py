"""Core engine speed: the Duffing branch of systems/duffing.yaml at H = 5, 25, 100.

For each H: ANM steps, wall time of the whole branch (warm: compiled once before, median of
repeats), time per step, and the ratio (time per step) / (one dense LU factorisation of a matrix
the size of the Jacobian, scipy.linalg.lu_factor, measured in the same run) -- our distance from
the per-step limit of a method that factorises once per step.  Also the cold time (first call,
JIT compilation included).  Writes the table to benchmarks/RESULTS.md.

    python benchmarks/bench_core.py [--repeats 5]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import scipy.linalg

sys.path.insert(0, str(Path(__file__).resolve().parent))
import anm  # noqa: E402
from _common import machine, write_section  # noqa: E402

SYSTEM = Path(__file__).resolve().parents[1] / "systems" / "duffing.yaml"


def time_lu(n: int, repeats: int) -> float:
    rng = np.random.default_rng(0)
    A = rng.normal(size=(n, n))
    times = []
    for _ in range(max(repeats, 5) * 4):
        t0 = time.perf_counter()
        scipy.linalg.lu_factor(A, check_finite=False)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--harmonics", type=int, nargs="*", default=[5, 25, 100])
    ap.add_argument("--no-write", action="store_true", help="do not update RESULTS.md")
    args = ap.parse_args(argv)
    system = anm.load_system(SYSTEM)
    rows = []
    for H in args.harmonics:
        t0 = time.perf_counter()
        b = anm.continuation(system, harmonics=H)
        cold = time.perf_counter() - t0
        walls = []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            b = anm.continuation(system, harmonics=H)
            walls.append(time.perf_counter() - t0)
        wall = statistics.median(walls)
        size = b.points.shape[1]
        lu = time_lu(size - 1 + 1, args.repeats)
        steps = len(b.steps)
        per_step = wall / steps
        rows.append((H, size, steps, b.stats["newton_corrections"], cold, wall, per_step, lu,
                     per_step / lu, [f["param"] for f in b.folds()]))
        print(f"H={H:4d} size={size:5d} steps={steps:3d} corrections={rows[-1][3]} "
              f"cold={cold:.2f}s warm={wall * 1e3:.1f}ms per-step={per_step * 1e3:.2f}ms "
              f"LU={lu * 1e3:.3f}ms ratio={per_step / lu:.1f}", flush=True)
    lines = ["## Core engine: Duffing branch (`benchmarks/bench_core.py`)", "",
             f"Machine: {machine()}.", "",
             "`systems/duffing.yaml` (omega 0.5 -> 1.6, both folds), order 20, tolerance 1e-8. "
             "Warm = median of "
             f"{args.repeats} runs after a compiling run; cold = first call in the process "
             "(JIT included). LU = one `scipy.linalg.lu_factor` of a dense matrix of the "
             "Jacobian's size, measured in the same run; ratio = (time per step) / LU.", "",
             "| H | unknowns | steps | Newton corrections | cold (s) | warm branch (ms) | per step (ms) | one LU (ms) | per step / LU | folds (omega) |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for H, size, steps, corr, cold, wall, ps, lu, ratio, folds in rows:
        lines.append(f"| {H} | {size} | {steps} | {corr} | {cold:.2f} | {wall * 1e3:.1f} | "
                     f"{ps * 1e3:.2f} | {lu * 1e3:.3f} | {ratio:.1f} | "
                     f"{', '.join(f'{f:.9f}' for f in folds)} |")
    if not args.no_write:
        write_section("bench_core", "\n".join(lines))
        print("updated benchmarks/RESULTS.md")


if __name__ == "__main__":
    main()
